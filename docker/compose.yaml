# Two replicas of the service sharing one Redis swarm store (docs/swarm-store.md), a Prometheus
# that scrapes both and a Grafana with the skycover dashboard (http://localhost:3000, anonymous
# viewer; docker/grafana/). From the repository root:
#   docker compose -f docker/compose.yaml -p skycover up --build
# First make the two secret files (docs/security.md, "Docker Compose"): docker/secrets/tokens
# (the service's tokens, mode 600, owned by uid 10001) and docker/secrets/metrics-token
# (Prometheus's read token alone, owned by uid 65534). docker/secrets/ is never committed nor
# copied into the image.
# Replica a answers on localhost:8080, replica b on localhost:8081; a swarm planned on either
# shows the same history on both. Redis keeps nothing on disk (swarm histories expire anyway).
x-skycover: &skycover
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: skycover:latest
  environment:
    SKYCOVER_SWARM_STORE: redis://redis:6379/0
  depends_on:
    redis:
      condition: service_healthy
  restart: unless-stopped
  read_only: true
  security_opt:
    - no-new-privileges:true
  # Mounted at /run/secrets/skycover-tokens, where the image's SKYCOVER_TOKENS_FILE points.
  secrets:
    - skycover-tokens
  # The image's HEALTHCHECK (`skycover healthcheck` on /healthz, which needs no token) applies.
services:
  redis:
    image: redis:7.2-bookworm
    command: ["redis-server", "--save", "", "--appendonly", "no",
              "--maxmemory", "256mb", "--maxmemory-policy", "volatile-ttl"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 5
    restart: unless-stopped
  skycover-a:
    <<: *skycover
    ports:
      - "8080:8080"
  skycover-b:
    <<: *skycover
    ports:
      - "8081:8080"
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
      skycover-a:
        condition: service_healthy
      skycover-b:
        condition: service_healthy
    restart: unless-stopped
  grafana:
    image: grafana/grafana:11.3.0
    environment:
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
      GF_DASHBOARDS_DEFAULT_HOME_DASHBOARD_PATH: /etc/grafana/dashboards/skycover.json
    volumes:
      - ./grafana/provisioning:/etc/grafana/provisioning:ro
      - ./grafana/dashboards:/etc/grafana/dashboards:ro
      - grafana-data:/var/lib/grafana
    ports:
      - "3000:3000"
    depends_on:
      - prometheus
    restart: unless-stopped
volumes:
  prometheus-data: {}
  grafana-data: {}
secrets:
  skycover-tokens:
    file: ./secrets/tokens
  skycover-metrics-token:
    file: ./secrets/metrics-token
