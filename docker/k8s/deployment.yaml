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
        # /metrics needs a `read` token: a scraper reading these annotations must send one
        # (e.g. a ServiceMonitor's bearerTokenSecret, or `authorization.credentials_file`).
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        # The tokens Secret's files get this group, so mode 0440 lets the service read them.
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      terminationGracePeriodSeconds: 30
      containers:
        - name: skycover
          image: skycover
          imagePullPolicy: IfNotPresent
          # The image's entrypoint: skycover serve --addr 0.0.0.0:8080, with the tokens file
          # below. Create the Secret first (docs/security.md):
          #   kubectl create secret generic skycover-tokens --from-file=tokens=./tokens
          # A changed Secret is picked up within a minute or so (the service re-reads the file
          # when it changes), without a restart.
          env:
            - name: SKYCOVER_TOKENS_FILE
              value: /etc/skycover/tokens/tokens
            # Every replica reads and writes swarm histories in one Redis (redis.yaml), so a
            # dashboard behind the Service sees one history whichever replica answers.
            - name: SKYCOVER_SWARM_STORE
              value: redis://skycover-redis:6379/0
          volumeMounts:
            - name: tokens
              mountPath: /etc/skycover/tokens
              readOnly: true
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
      volumes:
        - name: tokens
          secret:
            secretName: skycover-tokens
            # Owner and group (fsGroup) may read; the service refuses a file others may read.
            defaultMode: 0440
