# otoc-server container image.
#
#   docker build -f docker/Dockerfile -t otoc .            (from the repository root)
#   docker run -d -p 127.0.0.1:8080:8080 -v otoc-data:/var/lib/otoc otoc
#
# Build arguments:
#   BASE_IMAGE  Debian 12 image for both stages (default debian:bookworm-slim); point it
#               at a local image where no registry can be reached (docker/provision.sh
#               makes one with debootstrap).
#   RUN_TESTS   1 (default) builds and runs the test suites in the build stage, the store
#               tests on a PostgreSQL cluster of their own (Debian's postgresql, installed
#               in the build stage only) and the responses they recorded against the
#               OpenAPI document (python3-jsonschema, likewise); 0 skips them.
#   UNITY_BUILD ON (default) or OFF: unity builds where the sources allow (OTOC_UNITY).
#   CTEST_EXCLUDE  regex of CTest names left out in the build stage: the browser tests,
#               the format check, the short hostile load and the schema checks (the build
#               context has no .git, formatters, browser, benchmark scripts, Python or
#               Node.js packages).
#   OTOC_COMMIT the git commit the sources are, which results carry as otoc_commit (the
#               build context has no .git): --build-arg OTOC_COMMIT=$(git rev-parse HEAD).
#   CMAKE_FLAGS more cmake arguments (CI: -DOTOC_WERROR=ON -DOTOC_UNITY=ON, as its builds).
#   CCACHE_REMOTE_STORAGE  a ccache remote storage to compile from, read-only (CI: what its
#               other builds compiled, over loopback HTTP); empty (default): no cache.
#   SRC         where the sources are compiled (default /src): a compiler cache hits for
#               the path it was filled at only.
#   PAYLOAD     build (default): the runtime stage takes the build stage's /out. Or an
#               image holding such an /out (docker/payload.sh's), which a builder that
#               skips unused stages (BuildKit) then takes instead, compiling nothing: .ci/run
#               does so with its host build's executables.
#
# The dashboard's npm package (uPlot) is taken from static/node_modules when the build
# context has it (scripts/setup.sh installs it there); otherwise the build stage runs
# `npm ci` with Debian's node, which needs the npm registry.
ARG BASE_IMAGE=debian:bookworm-slim
ARG PAYLOAD=build

########################################################################## build stage
FROM ${BASE_IMAGE} AS build
ARG DEBIAN_FRONTEND=noninteractive
ARG RUN_TESTS=1
ARG CCACHE_REMOTE_STORAGE=
# The build dependencies are scripts/setup.sh's, so that the image follows it.
COPY scripts/setup.sh /tmp/setup.sh
RUN apt-get update \
 && apt-get install -y --no-install-recommends $(bash /tmp/setup.sh --print build) \
      $(if [ "$RUN_TESTS" = 1 ]; then bash /tmp/setup.sh --print database; echo python3-jsonschema; fi) \
      ${CCACHE_REMOTE_STORAGE:+ccache} \
 && rm -rf /var/lib/apt/lists/*

ARG SRC=/src
WORKDIR ${SRC}
# Sources only (see .dockerignore): editing static/ or docker/ keeps the compile cached.
COPY CMakeLists.txt ./
COPY cmake cmake
COPY core core
COPY codec codec
COPY cli cli
COPY server server
COPY tests tests

# Unity builds of the targets that allow them (OTOC_UNITY, see CMakeLists.txt); if some
# sources ever clash when merged, the same build runs again file by file.
ARG UNITY_BUILD=ON
ARG CMAKE_FLAGS=
ARG OTOC_COMMIT=unknown
ENV CCACHE_REMOTE_ONLY=true CCACHE_DEPEND=true
RUN cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DOTOC_UNITY="$UNITY_BUILD" $CMAKE_FLAGS \
      -DOTOC_COMMIT="$OTOC_COMMIT" \
      ${CCACHE_REMOTE_STORAGE:+-DCMAKE_CXX_COMPILER_LAUNCHER=ccache} \
 && { cmake --build build -j"$(nproc)" --target otoc otoc-server \
      || { echo "build: unity build failed, building file by file"; \
           cmake -S . -B build -DOTOC_UNITY=OFF \
           && cmake --build build -j"$(nproc)" --target otoc otoc-server; }; } \
 && if [ -n "$CCACHE_REMOTE_STORAGE" ]; then ccache --show-stats | grep -E '^ *(Hits|Misses):' | head -2; fi

ARG CTEST_EXCLUDE=e2e|browser|chromium|^format$|hostile load|_schemas$
RUN if [ "$RUN_TESTS" = 1 ]; then \
      { cmake --build build -j"$(nproc)" \
        || { echo "build: unity build failed, building file by file"; \
             cmake -S . -B build -DOTOC_UNITY=OFF && cmake --build build -j"$(nproc)"; }; } \
      && cd build && ctest --output-on-failure -j"$(nproc)" -E "$CTEST_EXCLUDE" -LE e2e; \
    else echo "build: unit tests skipped (RUN_TESTS=$RUN_TESTS)"; fi

# The payload: the stripped executables, the packages of the libraries they load, and the
# dashboard with its one npm package.
COPY docker/payload.sh /tmp/payload.sh
COPY static static
RUN set -eu; \
    if [ -f static/package.json ] && [ ! -f static/node_modules/uplot/package.json ]; then \
      echo "build: static/node_modules not in the build context, running npm ci"; \
      apt-get update; \
      apt-get install -y --no-install-recommends nodejs npm ca-certificates; \
      (cd static && npm ci --no-audit --no-fund --loglevel=error --omit=dev); \
    fi; \
    bash /tmp/payload.sh build/bin static /out

FROM ${PAYLOAD} AS payload

######################################################################## runtime stage
FROM ${BASE_IMAGE} AS runtime
ARG DEBIAN_FRONTEND=noninteractive
COPY --from=payload /out/runtime-packages /tmp/runtime-packages
RUN apt-get update \
 && apt-get install -y --no-install-recommends $(cat /tmp/runtime-packages) \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /var/log/apt /var/log/dpkg.log /tmp/runtime-packages \
 && useradd --system --uid 10001 --user-group --home-dir /var/lib/otoc --no-create-home \
      --shell /usr/sbin/nologin otoc \
 && install -d -o otoc -g otoc -m 0750 /var/lib/otoc

COPY --from=payload /out/bin/ /usr/local/bin/
COPY --from=payload /out/static/ /usr/share/otoc/static/

ENV OTOC_HOST=0.0.0.0 \
    OTOC_PORT=8080 \
    OTOC_DATA_DIR=/var/lib/otoc \
    OTOC_STATIC_DIR=/usr/share/otoc/static \
    OTOC_SHUTDOWN_GRACE=8

USER otoc:otoc
WORKDIR /var/lib/otoc
VOLUME ["/var/lib/otoc"]
EXPOSE 8080

# No curl in the image: bash's /dev/tcp asks the server itself, on the port it listens on.
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
  CMD ["bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/${OTOC_PORT:-8080} && printf 'GET /api/v1/health HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && read -r -t 2 _ code _ <&3 && [ \"$code\" = 200 ]"]

# Exec form: otoc-server is PID 1 and receives docker stop's SIGTERM itself; its grace
# period (8 s above) fits in docker stop's default 10 s.
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/otoc-server"]
