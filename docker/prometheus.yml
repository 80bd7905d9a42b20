# Prometheus scraping both replicas of the skycover service (docker/compose.yaml: services
# `skycover-a` and `skycover-b`).
global:
  scrape_interval: 15s
  evaluation_interval: 15s
scrape_configs:
  - job_name: skycover
    metrics_path: /metrics
    # A `read` token of the service's tokens file (docker/compose.yaml mounts it).
    authorization:
      type: Bearer
      credentials_file: /run/secrets/skycover-metrics-token
    static_configs:
      - targets: ["skycover-a:8080", "skycover-b:8080"]
