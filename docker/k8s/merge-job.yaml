# Merges the four shards of skycover-batch into /runs/paper/merged once every shard has written
# its results.json (written last, atomically). Use a fresh output path for each batch: shard
# directories left from an earlier batch would be merged too (merge then fails on mismatched
# options rather than mixing batches).
apiVersion: batch/v1
kind: Job
metadata:
  name: skycover-batch-merge
  labels:
    app.kubernetes.io/name: skycover
    app.kubernetes.io/component: batch-merge
spec:
  backoffLimit: 2
  template:
    metadata:
      labels:
        app.kubernetes.io/name: skycover
        app.kubernetes.io/component: batch-merge
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: merge
          image: skycover
          imagePullPolicy: IfNotPresent
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              until [ "$(ls /runs/paper/shard-*/results.json 2>/dev/null | wc -l)" -ge 4 ]; do sleep 10; done
              exec skycover merge /runs/paper/shard-0 /runs/paper/shard-1 /runs/paper/shard-2 /runs/paper/shard-3 --out /runs/paper/merged
          resources:
            requests:
              cpu: 250m
              memory: 256Mi
            limits:
              cpu: "1"
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: runs
              mountPath: /runs
      volumes:
        - name: runs
          persistentVolumeClaim:
            claimName: skycover-runs
