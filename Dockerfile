# syntax=docker/dockerfile:1
# notereach: the lab server and its browser UI in one image.
#   docker build -t notereach .
#   docker run --rm -p 8080:8080 -v notereach-data:/data notereach
# The build stage runs the same scripts as CI (install-deps, build, build-web); the runtime stage
# holds only the binary, the web files and the shared libraries the binary links.

FROM debian:12 AS build
WORKDIR /src
# A binary for any x86-64, not tuned to the build machine, and no tests (scripts/build.sh reads
# both): the image installs and builds only what serving needs, as scripts/start.sh does.
ENV NOTEREACH_NATIVE=OFF NOTEREACH_BUILD_TESTS=OFF
COPY . .
RUN bash scripts/install-deps.sh --serve
RUN bash scripts/build.sh release notereach
RUN bash scripts/build-web.sh

FROM debian:12-slim AS runtime
# Runtime libraries of build/release/server/notereach (see `ldd`): Bullet, FFTW, SQLite, OpenSSL's
# libcrypto; libstdc++ and libgcc come with the base image.
RUN apt-get update \
 && apt-get install -y --no-install-recommends libbullet3.24 libfftw3-double3 libsqlite3-0 libssl3 \
 && rm -rf /var/lib/apt/lists/*
RUN groupadd --system notereach \
 && useradd --system --gid notereach --home-dir /data --shell /usr/sbin/nologin notereach \
 && mkdir -p /data /opt/notereach \
 && chown notereach:notereach /data
COPY --from=build /src/build/release/server/notereach /usr/local/bin/notereach
COPY --from=build /src/web/dist /opt/notereach/web
USER notereach
VOLUME ["/data"]
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s --retries=3 CMD ["notereach", "healthcheck", "--port", "8080"]
CMD ["notereach", "serve", "--bind", "0.0.0.0", "--port", "8080", "--db", "/data/notereach.db", "--web", "/opt/notereach/web"]
