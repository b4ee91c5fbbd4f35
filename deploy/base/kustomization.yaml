# The quayplan manifests, shared by deploy/ (jobs in each pod's memory) and
# deploy/overlays/redis/ (jobs on Redis). The image is set one level up.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - pdb.yaml
