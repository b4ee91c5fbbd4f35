# syntax=docker/dockerfile:1.7
#
# quayplan container image: build in a pinned Rust toolchain, run from distroless
# as the nonroot user (65532). Build with BuildKit (default since Docker 23):
#
#   docker build -t quayplan:0.1.0 \
#     --build-arg VERSION="$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n1)" \
#     --build-arg REVISION="$(git rev-parse HEAD)" \
#     --build-arg SOURCE="$(git remote get-url origin)" .
#
# Both stages are Debian 12 (bookworm), so the glibc the binary links against at
# build time is the one it finds at run time.

FROM rust:1.95.0-slim-bookworm AS build
WORKDIR /src
ENV CARGO_TERM_COLOR=never \
    CARGO_INCREMENTAL=0

# 1. Dependencies only. This layer is rebuilt only when Cargo.toml or Cargo.lock
#    change: the crate's own targets are placeholders (src/lib.rs, src/main.rs and
#    every [[bench]]/[[bin]]/[[test]]/[[example]] Cargo.toml declares). They are
#    deleted afterwards with the crate's fingerprints: COPY keeps the context's
#    mtimes, which can be older than the placeholders, and cargo would otherwise
#    ship the placeholder binary as up to date. The registry cache mount keeps
#    downloaded crates across builds even when the lock file changes.
COPY Cargo.toml Cargo.lock ./
COPY deploy/docker/stub-targets.sh /usr/local/bin/stub-targets
RUN --mount=type=cache,target=/usr/local/cargo/registry,sharing=locked \
    stub-targets Cargo.toml \
    && cargo build --release --locked --bin quayplan \
    && rm -rf src benches tests examples target/release/.fingerprint/quayplan-*

# 2. The crate itself (what .dockerignore lets through).
COPY . .
RUN --mount=type=cache,target=/usr/local/cargo/registry,sharing=locked \
    cargo build --release --locked --bin quayplan \
    && install -D -m 0755 target/release/quayplan /out/quayplan

FROM gcr.io/distroless/cc-debian12:nonroot AS runtime
ARG VERSION=0.1.0
ARG REVISION=unknown
# The repository's public URL is not recorded anywhere in the tree yet: pass
# SOURCE at build time. The license is Cargo.toml's (LICENSE-MIT, LICENSE-APACHE).
ARG SOURCE=unknown
LABEL org.opencontainers.image.title="quayplan" \
      org.opencontainers.image.description="HTTP service that plans UAV inspection flights around ship-to-shore quay cranes" \
      org.opencontainers.image.source="${SOURCE}" \
      org.opencontainers.image.licenses="MIT OR Apache-2.0" \
      org.opencontainers.image.version="${VERSION}" \
      org.opencontainers.image.revision="${REVISION}"

COPY --from=build /out/quayplan /usr/local/bin/quayplan

# Defaults for a container; every one can be overridden with -e / env:.
# The HEALTHCHECK below assumes the port stays 8080.
ENV QUAYPLAN_ADDR=0.0.0.0:8080 \
    QUAYPLAN_LOG=json \
    QUAYPLAN_SHUTDOWN_GRACE_S=20

# Numeric, so Kubernetes can verify runAsNonRoot without resolving a name.
USER 65532:65532
EXPOSE 8080

# The image has no shell and no curl: the binary probes itself.
HEALTHCHECK --interval=10s --timeout=3s --start-period=10s --retries=3 \
    CMD ["/usr/local/bin/quayplan", "healthcheck", "--url", "http://127.0.0.1:8080/healthz"]

# Exec form: quayplan is PID 1 and receives SIGTERM itself (graceful shutdown).
ENTRYPOINT ["/usr/local/bin/quayplan"]
CMD ["serve"]
