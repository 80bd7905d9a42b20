apiVersion: v1
kind: Service
metadata:
  name: skycover
  labels:
    app.kubernetes.io/name: skycover
    app.kubernetes.io/component: service
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: skycover
    app.kubernetes.io/component: service
  ports:
    - name: http
      port: 8080
      targetPort: http
