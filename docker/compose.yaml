# Two replicas of the service sharing one Redis swarm store (docs/swarm-store.md), and a
# Prometheus that scrapes both. From the repository root:
#   docker compose -f docker/compose.yaml -p skycover up --build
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
  # The image's HEALTHCHECK (`skycover healthcheck` on /healthz) applies.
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
    ports:
      - "9090:9090"
    depends_on:
      skycover-a:
        condition: service_healthy
      skycover-b:
        condition: service_healthy
    restart: unless-stopped
volumes:
  prometheus-data: {}
