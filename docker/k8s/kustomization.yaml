# Render with `kubectl kustomize docker/k8s`; apply with `kubectl apply -k docker/k8s`.
# Set the image you pushed here (or with `kustomize edit set image skycover=REGISTRY/skycover:TAG`).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/part-of: skycover
resources:
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - redis.yaml
  - runs-pvc.yaml
  - batch-job.yaml
  - merge-job.yaml
images:
  - name: skycover
    newName: skycover
    newTag: latest
