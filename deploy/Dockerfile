# One image for both roles: `docker run IMAGE master run ...` or `docker run IMAGE worker
# --master ...` (see deploy/README.md). Build from the repository's root:
#   docker build -f deploy/Dockerfile -t eant-cluster .
# It needs BuildKit (the default since Docker 23) and no frontend image: the built-in
# Dockerfile syntax has RUN --mount.

# The toolchain of the official Rust image builds the two binaries; the gRPC code is
# generated with protox, so no protoc is needed.
FROM rust:1.95-slim-bookworm AS build
# Which binaries are the master and the worker: the built-in ones by default, or those of
# a crate with tasks of its own (docs/your-own-task.md), e.g. for the example:
#   --build-arg MASTER_PACKAGE=eant-mountain-car --build-arg MASTER_BIN=mountain-car-master
#   --build-arg WORKER_PACKAGE=eant-mountain-car --build-arg WORKER_BIN=mountain-car-worker
# They are installed as eant-master and eant-worker, so everything below stays the same.
ARG MASTER_PACKAGE=eant-master
ARG MASTER_BIN=eant-master
ARG WORKER_PACKAGE=eant-worker
ARG WORKER_BIN=eant-worker
WORKDIR /src
COPY . .
# The registry and target caches speed up rebuilds; the binaries are copied out of the
# cache mount in the same step, since it is not part of the image.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked -p "$MASTER_PACKAGE" -p "$WORKER_PACKAGE" \
      --bin "$MASTER_BIN" --bin "$WORKER_BIN" \
    && mkdir -p /out \
    && cp "target/release/$MASTER_BIN" /out/eant-master \
    && cp "target/release/$WORKER_BIN" /out/eant-worker

# The same Debian release as the build image, so the binaries find the glibc they were
# linked against; no package is added (TLS is rustls, the CA comes from a file).
FROM debian:bookworm-slim
COPY --from=build /out/eant-master /out/eant-worker /usr/local/bin/
COPY deploy/entrypoint.sh /usr/local/bin/eant-entrypoint
COPY experiments/*.toml /usr/share/eant/experiments/
RUN groupadd --system --gid 10001 eant \
    && useradd --system --uid 10001 --gid eant --home-dir /var/lib/eant --create-home eant
# Numeric, so Kubernetes can check runAsNonRoot against it.
USER 10001:10001
WORKDIR /var/lib/eant
# The master's run directory (config, generations, champion, checkpoint).
VOLUME ["/var/lib/eant"]
EXPOSE 50051
ENTRYPOINT ["/usr/local/bin/eant-entrypoint"]
CMD ["master", "run", "--config", "/usr/share/eant/experiments/quick.toml", "--out", "/var/lib/eant/run", "--continue"]
