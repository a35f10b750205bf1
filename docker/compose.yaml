# otoc-server with its job store on a named volume.
#
#   docker compose -f docker/compose.yaml up -d --build     (Compose v2)
#   docker-compose -f docker/compose.yaml up -d --build     (Debian's docker-compose 1.29)
#   then open http://127.0.0.1:8080/
#
# Settings come from the environment or an .env file beside this file, e.g.
#   OTOC_PUBLISH=0.0.0.0:8080 OTOC_API_TOKEN=secret docker compose -f docker/compose.yaml up -d
services:
  otoc:
    image: ${OTOC_IMAGE:-otoc:latest}
    build:
      context: ..
      dockerfile: docker/Dockerfile
      args:
        BASE_IMAGE: ${BASE_IMAGE:-debian:bookworm-slim}
    ports:
      # Loopback only by default: set OTOC_PUBLISH=0.0.0.0:8080 to serve other hosts.
      - "${OTOC_PUBLISH:-127.0.0.1:8080}:8080"
    environment:
      # Inside the container the server listens on all interfaces, on port 8080, and keeps
      # its store on the volume; these three are the image's own defaults.
      OTOC_HOST: 0.0.0.0
      OTOC_PORT: "8080"
      OTOC_DATA_DIR: /var/lib/otoc
      OTOC_WORKERS: ${OTOC_WORKERS:-2}
      OTOC_QUEUE_SIZE: ${OTOC_QUEUE_SIZE:-1000}
      OTOC_LOG_LEVEL: ${OTOC_LOG_LEVEL:-info}
      OTOC_LOG_FORMAT: ${OTOC_LOG_FORMAT:-json}
      OTOC_RETENTION_COUNT: ${OTOC_RETENTION_COUNT:-1000}
      OTOC_SHUTDOWN_GRACE: ${OTOC_SHUTDOWN_GRACE:-25}
      OTOC_API_TOKEN: ${OTOC_API_TOKEN:-}
      OTOC_CORS_ORIGIN: ${OTOC_CORS_ORIGIN:-}
    volumes:
      - otoc-data:/var/lib/otoc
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

volumes:
  otoc-data:
