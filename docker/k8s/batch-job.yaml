# A sharded batch as an Indexed Job: pod I of 4 runs `skycover run ... --shard I/4` into
# /runs/paper/shard-I. JOB_COMPLETION_INDEX is set by the Job controller in every pod of an
# Indexed Job; Kubernetes expands $(JOB_COMPLETION_INDEX) in args. Keep `completions` and the
# "/4" of --shard equal. merge-job.yaml combines the shards when all four are done.
apiVersion: batch/v1
kind: Job
metadata:
  name: skycover-batch
  labels:
    app.kubernetes.io/name: skycover
    app.kubernetes.io/component: batch
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 4
  template:
    metadata:
      labels:
        app.kubernetes.io/name: skycover
        app.kubernetes.io/component: batch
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
        - name: shard
          image: skycover
          imagePullPolicy: IfNotPresent
          command: ["skycover"]
          args:
            - run
            - paper-n15
            - paper-n20
            - --planners=ddpg,convex,lloyd,hover
            - --episodes=3
            - --seed=1
            - --policies=/app/policies
            - --shard=$(JOB_COMPLETION_INDEX)/4
            - --out=/runs/paper/shard-$(JOB_COMPLETION_INDEX)
          resources:
            requests:
              cpu: "1"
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
