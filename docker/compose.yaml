# The service, a Prometheus that scrapes it and a Grafana with the skycover dashboard
# (http://localhost:3000, anonymous viewer; docker/grafana/). From the repository root:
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
