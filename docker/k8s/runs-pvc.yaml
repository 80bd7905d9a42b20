# Shared storage for the sharded batch: every index of the Job writes its own shard directory
# here, and the merge Job reads them all. ReadWriteMany needs a storage class that offers it
# (NFS, CephFS, EFS, ...); on a single-node cluster ReadWriteOnce works too.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: skycover-runs
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 1Gi
