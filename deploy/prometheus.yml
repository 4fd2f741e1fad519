# Prometheus for deploy/compose.yaml: each replica scraped on its own, by service name.
global:
  scrape_interval: 15s
  evaluation_interval: 15s

scrape_configs:
  - job_name: navplan
    metrics_path: /metrics
    static_configs:
      - targets:
          - navplan-a:8000
          - navplan-b:8000
