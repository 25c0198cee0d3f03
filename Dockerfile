# CDPR-Sag service: API + one background worker. Embedded storage under /data by default;
# set CDPR_DATABASE_URL / CDPR_QUEUE_URL for PostgreSQL / Redis, and CDPR_BOOTSTRAP_TOKEN.
FROM python:3.11-slim AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /src
COPY pyproject.toml README.md ./
COPY cdpr ./cdpr
COPY service ./service
COPY workers ./workers
COPY cdpr_cli ./cdpr_cli
RUN python -m venv /opt/venv && /opt/venv/bin/pip install .

FROM python:3.11-slim
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    CDPR_DATA_DIR=/data \
    MPLCONFIGDIR=/tmp/matplotlib
RUN useradd --system --uid 10001 --no-create-home --home-dir /app cdpr \
    && mkdir -p /app /data && chown cdpr /data
COPY --from=build /opt/venv /opt/venv
WORKDIR /app
# The migrations are read from the working directory (service/db/migrate.py).
COPY alembic.ini ./
COPY migrations ./migrations
USER cdpr
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=15s --timeout=3s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2).status != 200)"]
# Migrations first, then the API and the worker (serve would migrate too; this makes it explicit).
CMD ["sh", "-c", "cdpr-sag migrate && exec cdpr-sag serve --host 0.0.0.0 --port 8000 --workers ${CDPR_API_PROCESSES:-2}"]
