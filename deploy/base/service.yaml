apiVersion: v1
kind: Service
metadata:
  name: quayplan
  labels:
    app.kubernetes.io/name: quayplan
    app.kubernetes.io/component: api
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: quayplan
  ports:
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
  # A job lives in the memory of the replica that accepted it: keep each
  # client's requests on one pod, so GET /v1/plans/{id} reaches the pod that
  # holds {id}. The timeout (refreshed by every request) outlasts a result's
  # life: QUAYPLAN_RESULT_TTL_S (900) + the longest ?wait= (60), doubled.
  # Behind an ingress every client has the ingress's address: see README.md.
  sessionAffinity: ClientIP
  sessionAffinityConfig:
    clientIP:
      timeoutSeconds: 1920
