# Loads docker/grafana/dashboards/*.json (mounted at /etc/grafana/dashboards).
apiVersion: 1
providers:
  - name: skycover
    folder: skycover
    type: file
    disableDeletion: true
    allowUiUpdates: false
    options:
      path: /etc/grafana/dashboards
