# Prometheus scraping the skycover service (docker/compose.yaml: service name `skycover`).
global:
  scrape_interval: 15s
  evaluation_interval: 15s
scrape_configs:
  - job_name: skycover
    metrics_path: /metrics
    static_configs:
      - targets: ["skycover:8080"]
