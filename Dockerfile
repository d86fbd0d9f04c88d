# syntax=docker/dockerfile:1
#
# One image for the whole farm: dusk-coordinator, dusk-worker and
# dusk-render in /usr/local/bin, run as the unprivileged user dusk (UID and
# GID 10001). The Helm chart in deploy/kubernetes/dusk/ runs it.
#
#   docker build -t dusk:0.1.0 .
#   docker run --rm dusk:0.1.0                          # dusk-coordinator --help
#   docker run --rm dusk:0.1.0 dusk-worker --help
#   docker run --rm -p 8470:8470 dusk:0.1.0 dusk-coordinator --listen 0.0.0.0:8470 --data /var/lib/dusk
#
# There is no ENTRYPOINT: the command names the program, so the same image
# serves as coordinator, worker or renderer. The default command prints the
# coordinator's help.
#
# The renderer's build id hashes the compiler version and the target along
# with the sources and Cargo.lock (renderer/build.rs), and a job's tasks go
# only to workers of the build that started it. Every worker of a farm
# should therefore run one image; the pinned compiler below is the one
# `make build` uses (rustc 1.95.0), so an image built from a commit and a
# local `cargo build --release` of it give the same build id on x86-64.

ARG RUST_IMAGE=rust:1.95.0-slim-bookworm
ARG RUNTIME_IMAGE=debian:bookworm-slim

FROM ${RUST_IMAGE} AS build
WORKDIR /src
# Only what the workspace build reads (.dockerignore lets nothing else in).
# The crates' tests/ and benches/ come too: their manifests name them.
COPY Cargo.toml Cargo.lock clippy.toml ./
COPY renderer renderer
COPY coordinator coordinator
COPY worker worker
# The release profile (fat LTO, one codegen unit) is the one `make build`
# uses; the cache mounts keep the registry and target folder across builds.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked --workspace \
    && mkdir -p /out \
    && cp target/release/dusk-coordinator target/release/dusk-worker target/release/dusk-render /out/

FROM ${RUNTIME_IMAGE} AS runtime
# ca-certificates: the coordinator's S3 client and the worker verify TLS
# against the system roots. Nothing else is needed (rustls, SQLite bundled).
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates \
    && rm -rf /var/lib/apt/lists/* \
    && groupadd --system --gid 10001 dusk \
    && useradd --system --uid 10001 --gid dusk --home-dir /home/dusk --create-home --shell /usr/sbin/nologin dusk \
    && install -d -o dusk -g dusk -m 0750 /var/lib/dusk /home/dusk/.cache
COPY --from=build /out/dusk-coordinator /out/dusk-worker /out/dusk-render /usr/local/bin/
USER 10001:10001
WORKDIR /home/dusk
ENV HOME=/home/dusk
EXPOSE 8470
LABEL org.opencontainers.image.title="dusk" \
      org.opencontainers.image.description="dusk render farm: dusk-coordinator, dusk-worker, dusk-render" \
      org.opencontainers.image.licenses="MIT"
CMD ["dusk-coordinator", "--help"]
