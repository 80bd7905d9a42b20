# skycover: the planner service image. Build from the repository root:
#   docker build -f docker/Dockerfile -t skycover:latest .
# The build command is the one CI and scripts/ use (`cargo build --release --locked`).

FROM rust:1-bookworm AS builder
WORKDIR /src
COPY . .
RUN cargo build --release --locked \
 && mkdir -p policies \
 && cp target/release/skycover /usr/local/bin/skycover \
 && /usr/local/bin/skycover --version

FROM debian:bookworm-slim
# A fixed non-root uid/gid, so Kubernetes' runAsNonRoot can check it and volumes can be chowned.
RUN groupadd --system --gid 10001 skycover \
 && useradd --system --uid 10001 --gid 10001 --home-dir /app --shell /usr/sbin/nologin skycover \
 && mkdir -p /app/runs && chown 10001:10001 /app/runs
WORKDIR /app
COPY --from=builder /usr/local/bin/skycover /usr/local/bin/skycover
# Bundled DDPG policies (policies/*.safetensors; the directory may be empty) and scenarios.
COPY --from=builder /src/policies /app/policies
COPY --from=builder /src/scenarios /app/scenarios
USER 10001:10001
EXPOSE 8080
# The service refuses to listen on 0.0.0.0 without tokens: mount a tokens file here (compose
# secret `skycover-tokens`, or a Kubernetes Secret with SKYCOVER_TOKENS_FILE pointing at it;
# docs/security.md). Without the file the container exits saying it cannot read it.
ENV SKYCOVER_TOKENS_FILE=/run/secrets/skycover-tokens
# The binary is its own probe (`skycover healthcheck`: a plain HTTP GET, 2xx or fail), so the
# image needs no curl or wget.
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s --retries=3 \
  CMD ["skycover", "healthcheck", "--url", "http://127.0.0.1:8080/healthz", "--timeout", "4"]
ENTRYPOINT ["skycover", "serve", "--addr", "0.0.0.0:8080"]
