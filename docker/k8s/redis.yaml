# The swarm store the service's replicas share (docs/swarm-store.md): one Redis, nothing on
# disk (swarm histories expire after their TTL anyway; a restart of this pod empties them).
# With a managed Redis instead, delete this file from kustomization.yaml and point
# SKYCOVER_SWARM_STORE in deployment.yaml at it.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: skycover-redis
  labels:
    app.kubernetes.io/name: skycover
    app.kubernetes.io/component: swarm-store
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: skycover
      app.kubernetes.io/component: swarm-store
  template:
    metadata:
      labels:
        app.kubernetes.io/name: skycover
        app.kubernetes.io/component: swarm-store
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 999
        runAsGroup: 999
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: redis
          image: redis:7.2-bookworm
          args: ["--save", "", "--appendonly", "no", "--maxmemory", "256mb",
                 "--maxmemory-policy", "volatile-ttl"]
          ports:
            - name: redis
              containerPort: 6379
          readinessProbe:
            exec:
              command: ["redis-cli", "ping"]
            periodSeconds: 5
            timeoutSeconds: 3
          livenessProbe:
            tcpSocket:
              port: redis
            periodSeconds: 10
            timeoutSeconds: 3
          resources:
            requests:
              cpu: 100m
              memory: 64Mi
            limits:
              cpu: "1"
              memory: 384Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: skycover-redis
  labels:
    app.kubernetes.io/name: skycover
    app.kubernetes.io/component: swarm-store
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: skycover
    app.kubernetes.io/component: swarm-store
  ports:
    - name: redis
      port: 6379
      targetPort: redis
