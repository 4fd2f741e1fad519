# navplan: the planning service with the default model and the bundled maps.
#   docker build -t navplan .
#   docker run -p 8000:8000 -v navplan-data:/data -e NAVPLAN_API_TOKEN=... navplan
# It binds 0.0.0.0, so it refuses to start without NAVPLAN_API_TOKEN (writes to /maps
# open to anyone) unless NAVPLAN_ALLOW_OPEN_WRITES=1 says that is meant.
FROM python:3.11.14-slim-bookworm

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /app

# The exact CPU build of torch first, from the CPU wheel index, so that nothing
# later resolves the pin to a multi-GB CUDA build.
RUN pip install --no-cache-dir --index-url https://download.pytorch.org/whl/cpu torch==2.13.0

COPY pyproject.toml README.md ./
COPY app ./app
RUN pip install --no-cache-dir . && rm -rf build ./*.egg-info

COPY maps ./maps
# Only the default models: model_store/default and default-fine name their folders (tests
# check they agree).
COPY model_store/default model_store/default-fine ./model_store/
COPY model_store/edge-pointer-ensemble ./model_store/edge-pointer-ensemble
COPY model_store/edge-pointer-fine-averaged ./model_store/edge-pointer-fine-averaged

RUN groupadd --system --gid 10001 navplan \
    && useradd --system --uid 10001 --gid 10001 --no-create-home --home-dir /nonexistent navplan \
    && mkdir -p /data \
    && chown 10001:10001 /data

ENV NAVPLAN_HOST=0.0.0.0 \
    NAVPLAN_PORT=8000 \
    NAVPLAN_MAPS_DIR=/app/maps \
    NAVPLAN_MODEL_STORE=/app/model_store \
    NAVPLAN_DB_PATH=/data/navplan.sqlite3

USER 10001:10001
VOLUME ["/data"]
EXPOSE 8000
STOPSIGNAL SIGTERM

HEALTHCHECK --interval=15s --timeout=3s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import os, sys, urllib.request; url = 'http://127.0.0.1:%s/readyz' % os.environ.get('NAVPLAN_PORT', '8000'); sys.exit(0 if urllib.request.urlopen(url, timeout=2).status == 200 else 1)"]

CMD ["navplan", "serve"]
