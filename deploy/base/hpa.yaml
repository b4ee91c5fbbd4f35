apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: quayplan
  labels:
    app.kubernetes.io/name: quayplan
    app.kubernetes.io/component: api
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: quayplan
  minReplicas: 2
  maxReplicas: 6
  metrics:
    # Utilisation is relative to the 2-CPU request: 70 % means the two
    # workers of the average pod are busy most of the time.
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleUp:
      stabilizationWindowSeconds: 0
      policies:
        - type: Pods
          value: 2
          periodSeconds: 60
    # Removing a pod loses the jobs and results it holds. Scale down only
    # after load has been low for a whole result TTL (900 s), one pod at a
    # time, at most one every 5 minutes.
    scaleDown:
      stabilizationWindowSeconds: 900
      selectPolicy: Min
      policies:
        - type: Pods
          value: 1
          periodSeconds: 300
