# The service and a Prometheus that scrapes it. From the repository root:
#   docker compose -f docker/compose.yaml -p skycover up --build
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
    # The image's HEALTHCHECK (`skycover healthcheck` on /healthz) applies.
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
      skycover:
        condition: service_healthy
    restart: unless-stopped
volumes:
  prometheus-data: {}
