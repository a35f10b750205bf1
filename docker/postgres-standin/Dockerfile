# A stand-in for the official postgres:15 image, from Debian 12's own PostgreSQL 15, for
# machines that cannot pull images (docker/provision.sh builds it, tagged postgres:15, only
# when that tag is absent). It honours what docker/compose.cluster.yaml relies on, as the
# official image does: POSTGRES_PASSWORD, POSTGRES_USER (default postgres), POSTGRES_DB
# (default POSTGRES_USER), PGDATA (default /var/lib/postgresql/data), a database initialised
# on first start, password (scram-sha-256) logins over TCP on 5432, pg_isready on PATH, and
# SIGINT (fast shutdown) as the stop signal. Not a replacement for real deployments.
#
#   docker build -t postgres:15 --build-arg BASE_IMAGE=debian:bookworm-slim docker/postgres-standin
ARG BASE_IMAGE=debian:bookworm-slim
FROM ${BASE_IMAGE}
ARG DEBIAN_FRONTEND=noninteractive
# No cluster from the package's postinst: the entry point makes one in PGDATA.
RUN mkdir -p /etc/postgresql-common/createcluster.d \
 && echo 'create_main_cluster = false' >/etc/postgresql-common/createcluster.d/no-main.conf \
 && apt-get update \
 && apt-get install -y --no-install-recommends postgresql-15 \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin \
 && install -d -o postgres -g postgres -m 2775 /var/run/postgresql \
 && install -d -o postgres -g postgres -m 0700 /var/lib/postgresql/data
ENV PATH=/usr/lib/postgresql/15/bin:$PATH \
    PGDATA=/var/lib/postgresql/data
COPY docker-entrypoint.sh /usr/local/bin/docker-entrypoint.sh
VOLUME /var/lib/postgresql/data
EXPOSE 5432
STOPSIGNAL SIGINT
ENTRYPOINT ["docker-entrypoint.sh"]
CMD ["postgres"]
