# navplan at scale: two replicas on one PostgreSQL map store, and a Prometheus that
# scrapes both. Put any load balancer in front of ports 8001 and 8002 (docs/deploy.md).
#   cd deploy
#   export NAVPLAN_API_TOKEN=$(openssl rand -hex 24) POSTGRES_PASSWORD=$(openssl rand -hex 24)
#   docker compose up --build -d
# POSTGRES_PASSWORD goes into a URL: keep it to letters and digits (hex is).

x-navplan: &navplan
  build:
    context: ..
  image: navplan:latest
  restart: unless-stopped
  depends_on:
    postgres:
      condition: service_healthy
  environment:
    NAVPLAN_HOST: 0.0.0.0
    NAVPLAN_PORT: "8000"
    NAVPLAN_DATABASE_URL: postgresql://navplan:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@postgres:5432/navplan
    NAVPLAN_DB_POOL_SIZE: "8"
    NAVPLAN_API_TOKEN: ${NAVPLAN_API_TOKEN:?set NAVPLAN_API_TOKEN}
    # Processes per container; a scrape of /metrics reads all of them. Scale with more
    # replicas, or with more workers where a container has the cores.
    NAVPLAN_WORKERS: "1"
    NAVPLAN_WORKER_THREADS: "2"
    NAVPLAN_SHUTDOWN_TIMEOUT_S: "30"
    NAVPLAN_LOG_LEVEL: info
  stop_grace_period: 40s

services:
  postgres:
    image: postgres:15.8-bookworm
    restart: unless-stopped
    environment:
      POSTGRES_USER: navplan
      POSTGRES_DB: navplan
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "navplan", "-d", "navplan"]
      interval: 5s
      timeout: 3s
      retries: 20

  navplan-a:
    <<: *navplan
    ports:
      - "8001:8000"

  navplan-b:
    <<: *navplan
    ports:
      - "8002:8000"

  prometheus:
    image: prom/prometheus:v2.53.2
    restart: unless-stopped
    depends_on:
      - navplan-a
      - navplan-b
    volumes:
      - ./prometheus.yml:/etc/prometheus/prometheus.yml:ro
    ports:
      - "9090:9090"

volumes:
  pgdata:
