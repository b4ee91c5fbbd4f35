# quayplan with its jobs on Redis:  kubectl apply -k deploy/overlays/redis/
# Any replica answers for any job, so the Service drops session affinity, and a
# pod that dies loses no job (another replica takes it over). See deploy/README.md.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
  - redis.yaml
# As in deploy/kustomization.yaml: cd deploy/overlays/redis && kustomize edit set image ...
images:
  - name: quayplan
    newTag: 0.1.0
patches:
  # No ClientIP affinity: every replica reads every job from Redis.
  - target:
      kind: Service
      name: quayplan
    patch: |-
      - op: replace
        path: /spec/sessionAffinity
        value: None
      - op: remove
        path: /spec/sessionAffinityConfig
  # Point the replicas at Redis. The lease after which another replica takes a
  # job over is QUAYPLAN_JOB_TIMEOUT_S (60) + QUAYPLAN_LEASE_MARGIN_S.
  - target:
      kind: Deployment
      name: quayplan
    patch: |-
      - op: add
        path: /spec/template/spec/containers/0/env/-
        value:
          name: QUAYPLAN_REDIS_URL
          value: redis://quayplan-redis:6379/0
      - op: add
        path: /spec/template/spec/containers/0/env/-
        value:
          name: QUAYPLAN_LEASE_MARGIN_S
          value: "10"
  # A removed pod no longer takes jobs or results with it: scale down after
  # five quiet minutes instead of a whole result TTL.
  - target:
      kind: HorizontalPodAutoscaler
      name: quayplan
    patch: |-
      - op: replace
        path: /spec/behavior/scaleDown/stabilizationWindowSeconds
        value: 300
