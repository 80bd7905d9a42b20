# The Prometheus of docker/compose.yaml, under the uid the dashboard's panels name.
apiVersion: 1
datasources:
  - name: Prometheus
    uid: skycover-prometheus
    type: prometheus
    access: proxy
    url: http://prometheus:9090
    isDefault: true
    editable: false
