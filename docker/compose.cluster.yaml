# otoc-server scaled out: one PostgreSQL database as the job store and queue, one API node
# that publishes the port, and any number of worker nodes that claim jobs from the database.
#
#   cp docker/cluster.env.example docker/cluster.env      (then set a password in it)
#   docker build -f docker/Dockerfile -t otoc .
#   docker compose -f docker/compose.cluster.yaml up -d --scale worker=4     (Compose v2)
#   docker-compose -f docker/compose.cluster.yaml up -d --scale worker=4     (Debian 12's 1.29)
#   then open http://127.0.0.1:8080/ ; GET /api/v1/nodes lists the nodes
#
# Scale the workers while running with the same `up -d --scale worker=N`. A worker that dies
# (docker kill, a lost machine) leaves its jobs leased; once the lease has expired
# (OTOC_LEASE_SECONDS) another node queues them again, up to OTOC_MAX_ATTEMPTS runs.
# Settings come from the environment or an .env file beside this file (see the example).
x-otoc: &otoc
  image: ${OTOC_IMAGE:-otoc:latest}
  env_file: ${OTOC_CLUSTER_ENV:-cluster.env}
  # libpq takes the password from PGPASSWORD, so that the URL below holds none; the one
  # variable of the environment file serves PostgreSQL and every node.
  entrypoint:
    - bash
    - -c
    - PGPASSWORD="$$POSTGRES_PASSWORD" exec /usr/local/bin/otoc-server "$$@"
    - otoc-server
  environment: &otoc-env
    OTOC_DATABASE_URL: postgresql://otoc@postgres:5432/otoc
    OTOC_HOST: 0.0.0.0
    OTOC_PORT: "8080"
    OTOC_LEASE_SECONDS: ${OTOC_LEASE_SECONDS:-30}
    OTOC_MAX_ATTEMPTS: ${OTOC_MAX_ATTEMPTS:-3}
    OTOC_LOG_LEVEL: ${OTOC_LOG_LEVEL:-info}
    OTOC_LOG_FORMAT: ${OTOC_LOG_FORMAT:-json}
    OTOC_SHUTDOWN_GRACE: ${OTOC_SHUTDOWN_GRACE:-25}
  depends_on:
    postgres:
      condition: service_healthy
  restart: unless-stopped
  # Longer than OTOC_SHUTDOWN_GRACE, so running jobs finish before any SIGKILL.
  stop_grace_period: 30s
  read_only: true
  tmpfs:
    - /tmp
  security_opt:
    - no-new-privileges:true
  cap_drop:
    - ALL

services:
  postgres:
    # The official image; docker/provision.sh builds a stand-in with this tag from Debian's
    # postgresql package (docker/postgres-standin) where no registry can be reached.
    image: postgres:15
    env_file: ${OTOC_CLUSTER_ENV:-cluster.env}
    environment:
      POSTGRES_USER: otoc
      POSTGRES_DB: otoc
      # A directory below the volume's root, as the official image recommends.
      PGDATA: /var/lib/postgresql/data/pgdata
    command: ["postgres", "-c", "max_connections=${OTOC_PG_MAX_CONNECTIONS:-200}"]
    volumes:
      - otoc-pg:/var/lib/postgresql/data
    healthcheck:
      # Over TCP: during its first start the official image runs a socket-only server.
      test: ["CMD-SHELL", "pg_isready -q -h 127.0.0.1 -U otoc -d otoc"]
      interval: 2s
      timeout: 3s
      retries: 30
      start_period: 10s
    restart: unless-stopped
    stop_grace_period: 30s
    shm_size: 256mb

  api:
    <<: *otoc
    command: ["--role", "api"]
    environment:
      <<: *otoc-env
      OTOC_API_TOKEN: ${OTOC_API_TOKEN:-}
      OTOC_CORS_ORIGIN: ${OTOC_CORS_ORIGIN:-}
      OTOC_QUEUE_SIZE: ${OTOC_QUEUE_SIZE:-1000}
      OTOC_RETENTION_COUNT: ${OTOC_RETENTION_COUNT:-1000}
    ports:
      # Loopback only by default: set OTOC_PUBLISH=0.0.0.0:8080 to serve other hosts.
      - "${OTOC_PUBLISH:-127.0.0.1:8080}:8080"

  worker:
    <<: *otoc
    command: ["--role", "worker"]
    environment:
      <<: *otoc-env
      # Solver threads per worker node.
      OTOC_WORKERS: ${OTOC_WORKERS:-2}

volumes:
  otoc-pg:
