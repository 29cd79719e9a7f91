# affnas on one machine: PostgreSQL, Redis, the API and CPU training workers.
#
#   docker compose up -d --build            # API on http://localhost:8000/api/v1
#   docker compose up -d --scale worker=4   # four workers (one torch thread each)
#   docker compose exec api affnas team create NAME
#
# Scaling across machines: a worker on another machine shares nothing with the API but
# the database, the Redis queue and the API's address. Run `affnas worker` there (this
# image, or a local install) with the same AFFNAS_DATABASE_URL and AFFNAS_REDIS_URL,
# pointing at this machine's PostgreSQL and Redis (publish their ports below, on a private
# network only), and with AFFNAS_API_URL and a worker token (`affnas worker-token create`)
# as AFFNAS_WORKER_TOKEN: it fetches the datasets it lacks from the API, at the snapshot
# each search recorded. Each worker takes one child at a time from the queue; add workers
# until the CPUs are busy. See docs/deploy.md ("Three machines, step by step").

x-affnas: &affnas
  build: .
  image: affnas:local
  environment: &affnas-env
    AFFNAS_DATABASE_URL: postgresql+psycopg://affnas:affnas@postgres:5432/affnas
    AFFNAS_REDIS_URL: redis://redis:6379/0
    AFFNAS_DATA_DIR: /data
  volumes:
    # Datasets, preprocessing caches and final-training artifacts, shared by all.
    - affnas-data:/data

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: affnas
      POSTGRES_PASSWORD: affnas
      POSTGRES_DB: affnas
    volumes:
      - pgdata:/var/lib/postgresql/data
    # ports: ["5432:5432"]    # for workers on other machines
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U affnas -d affnas"]
      interval: 5s
      timeout: 5s
      retries: 10
    restart: unless-stopped

  redis:
    image: redis:7
    # Append-only persistence, so that a Redis restart keeps the queued jobs (the
    # search state itself lives in PostgreSQL; the reconciler re-enqueues lost work).
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redisdata:/data
    # ports: ["6379:6379"]    # for workers on other machines
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 5s
      retries: 10
    restart: unless-stopped

  api:
    <<: *affnas
    # Apply the migrations, then serve (exec: uvicorn gets the container's signals).
    entrypoint: ["sh", "-c", "affnas db upgrade && exec affnas serve --host 0.0.0.0 --port 8000"]
    ports:
      - "8000:8000"
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    healthcheck:
      # The slim image has no curl; urlopen fails on any non-2xx answer.
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=5)"]
      interval: 10s
      timeout: 10s
      retries: 5
      start_period: 60s
    restart: unless-stopped

  worker:
    <<: *affnas
    command: ["worker"]
    environment:
      <<: *affnas-env
      # One torch thread per worker: scale with more workers, not more threads.
      AFFNAS_TORCH_THREADS: "1"
    # No container_name and no published ports, so `--scale worker=N` can start N.
    depends_on:
      api:
        condition: service_healthy   # healthy API: the migrations have run
      redis:
        condition: service_healthy
    # On SIGTERM (docker compose stop/down) a worker takes no new work and is given
    # this long to finish the child it is training (RQ's warm shutdown). One killed
    # mid-child loses nothing: the reconciler re-enqueues the child.
    stop_grace_period: 10m
    restart: unless-stopped

volumes:
  pgdata:
  redisdata:
  affnas-data:
