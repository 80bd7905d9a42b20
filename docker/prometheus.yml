# Prometheus scraping both replicas of the skycover service (docker/compose.yaml: services
# `skycover-a` and `skycover-b`).
global:
  scrape_interval: 15s
  evaluation_interval: 15s
scrape_configs:
  - job_name: skycover
    metrics_path: /metrics
    static_configs:
      - targets: ["skycover-a:8080", "skycover-b:8080"]
