# Optional: scale on the job stream's backlog with KEDA instead of CPU.
#   kubectl apply -k deploy/overlays/redis-keda/   (needs KEDA 2.x installed)
# KEDA makes its own HorizontalPodAutoscaler, so the CPU one is removed here.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../redis
  - scaledobject.yaml
patches:
  - target:
      kind: HorizontalPodAutoscaler
      name: quayplan
    patch: |-
      $patch: delete
      apiVersion: autoscaling/v2
      kind: HorizontalPodAutoscaler
      metadata:
        name: quayplan
