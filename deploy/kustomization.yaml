# Kustomize base for quayplan:  kubectl apply -k deploy/   (see deploy/README.md)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
# The manifests are in base/ (kustomize forbids an overlay inside its base, so
# the Redis overlay, overlays/redis/, uses base/ too).
resources:
  - base
# Point the Deployment at your registry without editing deployment.yaml:
#   cd deploy && kustomize edit set image quayplan=registry.example/quayplan:0.1.0
images:
  - name: quayplan
    newTag: 0.1.0
