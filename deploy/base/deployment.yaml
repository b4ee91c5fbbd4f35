apiVersion: apps/v1
kind: Deployment
metadata:
  name: quayplan
  labels:
    app.kubernetes.io/name: quayplan
    app.kubernetes.io/component: api
spec:
  # No `replicas:` on purpose: the HorizontalPodAutoscaler (hpa.yaml,
  # minReplicas: 2) owns the count and starts it at 2. With a fixed number here,
  # every `kubectl apply -k` would reset a scaled-out Deployment to that number
  # and kill pods that hold jobs in memory.
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: quayplan
  strategy:
    type: RollingUpdate
    rollingUpdate:
      # Bring the new pod up before an old one (and its jobs) goes away.
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: quayplan
        app.kubernetes.io/component: api
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      # preStop sleep (5) + QUAYPLAN_SHUTDOWN_GRACE_S (20) + 5 s margin for the
      # process to flush logs and exit. The kubelet's clock includes preStop.
      terminationGracePeriodSeconds: 30
      # The pod talks to nobody but its clients: no API token, and no
      # docker-link env vars (a Service named quayplan would otherwise inject
      # QUAYPLAN_PORT, QUAYPLAN_SERVICE_HOST... into the QUAYPLAN_* namespace
      # the binary reads its configuration from).
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        seccompProfile:
          type: RuntimeDefault
      # Spread replicas over nodes so one node drain doesn't take every job.
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: quayplan
      containers:
        - name: quayplan
          image: quayplan
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          env:
            - name: QUAYPLAN_ADDR
              value: 0.0.0.0:8080
            # One worker per CPU of the limit below: the planner is CPU-bound,
            # so more workers than CPUs only get throttled by the CFS quota.
            - name: QUAYPLAN_WORKERS
              value: "2"
            - name: QUAYPLAN_QUEUE
              value: "64"
            # 2 MiB instead of the 8 MiB default: a full queue of maximal
            # requests then holds 128 MiB, which the memory limit can afford
            # (64 x 8 MiB alone would be the whole 512Mi). See README "Sizing".
            - name: QUAYPLAN_MAX_BODY_BYTES
              value: "2097152"
            - name: QUAYPLAN_JOB_TIMEOUT_S
              value: "60"
            - name: QUAYPLAN_RESULT_TTL_S
              value: "900"
            - name: QUAYPLAN_LOG
              value: json
            # Keep terminationGracePeriodSeconds >= preStop + this + margin.
            - name: QUAYPLAN_SHUTDOWN_GRACE_S
              value: "20"
          resources:
            # requests == limits: Guaranteed QoS, so under node memory pressure
            # this pod (whose jobs exist nowhere else) is evicted last.
            # Memory: see deploy/README.md, "Sizing".
            requests:
              cpu: "2"
              memory: 512Mi
            limits:
              cpu: "2"
              memory: 512Mi
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 15
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          readinessProbe:
            # Not ready while workers are down or the queue is full, so the
            # Service sends new clients elsewhere. Three misses (15 s) before
            # leaving the endpoints, so a momentarily full queue doesn't break
            # the ClientIP affinity of clients polling this pod.
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 3
            successThreshold: 1
          lifecycle:
            # Keep serving for 5 s after the pod is marked Terminating, while
            # the endpoint removal reaches kube-proxy and ingresses; only then
            # does SIGTERM start the graceful shutdown. The image is distroless
            # (no /bin/sleep), so this is the kubelet's built-in sleep action
            # (Kubernetes >= 1.30, beta and on by default; GA in 1.34).
            preStop:
              sleep:
                seconds: 5
          securityContext:
            runAsNonRoot: true
            runAsUser: 65532
            runAsGroup: 65532
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            privileged: false
            capabilities:
              drop: ["ALL"]
            seccompProfile:
              type: RuntimeDefault
          volumeMounts:
            - name: tmp
              mountPath: /tmp
      volumes:
        # The service keeps jobs in memory and writes no files; a small /tmp
        # only so a library that wants a temp file doesn't fail on the
        # read-only root filesystem.
        - name: tmp
          emptyDir:
            medium: Memory
            sizeLimit: 16Mi
