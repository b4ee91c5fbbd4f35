# One replica per 4 jobs in the stream (waiting + running), 2 to 6 replicas.
# Each replica runs QUAYPLAN_WORKERS (2) jobs at once.
apiVersion: keda.sh/v1alpha1
kind: ScaledObject
metadata:
  name: quayplan
  labels:
    app.kubernetes.io/name: quayplan
    app.kubernetes.io/component: api
spec:
  scaleTargetRef:
    name: quayplan
  minReplicaCount: 2
  maxReplicaCount: 6
  pollingInterval: 10
  cooldownPeriod: 300
  triggers:
    - type: redis-streams
      metadata:
        address: quayplan-redis:6379
        stream: quayplan:queue
        consumerGroup: workers
        streamLength: "4"
        activationStreamLength: "1"
