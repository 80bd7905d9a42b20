apiVersion: apps/v1
kind: Deployment
metadata:
  name: skycover
  labels:
    app.kubernetes.io/name: skycover
    app.kubernetes.io/component: service
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: skycover
      app.kubernetes.io/component: service
  template:
    metadata:
      labels:
        app.kubernetes.io/name: skycover
        app.kubernetes.io/component: service
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      terminationGracePeriodSeconds: 30
      containers:
        - name: skycover
          image: skycover
          imagePullPolicy: IfNotPresent
          # The image's entrypoint: skycover serve --addr 0.0.0.0:8080
          env:
            # Every replica reads and writes swarm histories in one Redis (redis.yaml), so a
            # dashboard behind the Service sees one history whichever replica answers.
            - name: SKYCOVER_SWARM_STORE
              value: redis://skycover-redis:6379/0
          ports:
            - name: http
              containerPort: 8080
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 5
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          resources:
            requests:
              cpu: 250m
              memory: 128Mi
            limits:
              cpu: "1"
              memory: 512Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
