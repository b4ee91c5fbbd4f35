# Redis 7 for the quayplan job store: one instance, append-only file on a
# persistent volume (every write fsynced, so an accepted job survives a Redis
# restart). Valkey 7/8 works the same: change the image.
apiVersion: v1
kind: Service
metadata:
  name: quayplan-redis
  labels:
    app.kubernetes.io/name: quayplan-redis
    app.kubernetes.io/component: job-store
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: quayplan-redis
  ports:
    - name: redis
      port: 6379
      targetPort: redis
      protocol: TCP
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: quayplan-redis
  labels:
    app.kubernetes.io/name: quayplan-redis
    app.kubernetes.io/component: job-store
spec:
  serviceName: quayplan-redis
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: quayplan-redis
  template:
    metadata:
      labels:
        app.kubernetes.io/name: quayplan-redis
        app.kubernetes.io/component: job-store
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 999
        runAsGroup: 999
        fsGroup: 999
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: redis
          image: redis:7.2-alpine
          imagePullPolicy: IfNotPresent
          args:
            - --appendonly
            - "yes"
            - --appendfsync
            - always
            - --save
            - ""
            - --dir
            - /data
            # Results are bounded by QUAYPLAN_MAX_RETAINED_BYTES (256 MiB by
            # default); the queue and job hashes add little. Refuse writes
            # rather than evict job keys when full.
            - --maxmemory
            - 400mb
            - --maxmemory-policy
            - noeviction
          ports:
            - name: redis
              containerPort: 6379
              protocol: TCP
          readinessProbe:
            exec:
              command: ["redis-cli", "ping"]
            periodSeconds: 5
            timeoutSeconds: 2
          livenessProbe:
            exec:
              command: ["redis-cli", "ping"]
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: 250m
              memory: 512Mi
            limits:
              cpu: "1"
              memory: 512Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 2Gi
