apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: quayplan
  labels:
    app.kubernetes.io/name: quayplan
    app.kubernetes.io/component: api
spec:
  # Voluntary disruptions (node drains, cluster upgrades) evict at most down
  # to one serving replica.
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: quayplan
  # A pod that isn't ready serves nobody: let drains evict it rather than
  # block on it.
  unhealthyPodEvictionPolicy: AlwaysAllow
