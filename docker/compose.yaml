# The service and a Prometheus that scrapes it. From the repository root:
#   docker compose -f docker/compose.yaml -p skycover up --build
# First make the two secret files (docs/security.md, "Docker Compose"): docker/secrets/tokens
# (the service's tokens, mode 600, owned by uid 10001) and docker/secrets/metrics-token
# (Prometheus's read token alone, owned by uid 65534). docker/secrets/ is never committed nor
# copied into the image.
services:
  skycover:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: skycover:latest
    ports:
      - "8080:8080"
    restart: unless-stopped
    read_only: true
    security_opt:
      - no-new-privileges:true
    # Mounted at /run/secrets/skycover-tokens, where the image's SKYCOVER_TOKENS_FILE points.
    secrets:
      - skycover-tokens
    # The image's HEALTHCHECK (`skycover healthcheck` on /healthz, which needs no token) applies.
  prometheus:
    image: prom/prometheus:v2.53.0
    command:
      - --config.file=/etc/prometheus/prometheus.yml
      - --storage.tsdb.path=/prometheus
    volumes:
      - ./prometheus.yml:/etc/prometheus/prometheus.yml:ro
      - prometheus-data:/prometheus
    # /metrics needs a `read` token: prometheus.yml reads it from this file.
    secrets:
      - skycover-metrics-token
    ports:
      - "9090:9090"
    depends_on:
      skycover:
        condition: service_healthy
    restart: unless-stopped
volumes:
  prometheus-data: {}
secrets:
  skycover-tokens:
    file: ./secrets/tokens
  skycover-metrics-token:
    file: ./secrets/metrics-token
