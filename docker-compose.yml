# quayplan on a single host:  docker compose up -d --build
name: quayplan
# Same hardening as deploy/ (non-root, read-only root, no capabilities); one
# replica, so the in-memory jobs need no affinity.
services:
  quayplan:
    build:
      context: .
      args:
        VERSION: 0.1.0
    image: quayplan:0.1.0
    command: ["serve"]
    ports:
      - "8080:8080"
    environment:
      QUAYPLAN_ADDR: 0.0.0.0:8080
      QUAYPLAN_WORKERS: "2"
      QUAYPLAN_QUEUE: "64"
      QUAYPLAN_MAX_BODY_BYTES: "2097152"  # 64 queued x 2 MiB fits in mem_limit
      QUAYPLAN_JOB_TIMEOUT_S: "60"
      QUAYPLAN_RESULT_TTL_S: "900"
      QUAYPLAN_LOG: json
      QUAYPLAN_SHUTDOWN_GRACE_S: "20"
    # SIGTERM, then QUAYPLAN_SHUTDOWN_GRACE_S for running jobs, plus margin,
    # before compose resorts to SIGKILL.
    stop_signal: SIGTERM
    stop_grace_period: 30s
    healthcheck:
      test: ["CMD", "/usr/local/bin/quayplan", "healthcheck", "--url", "http://127.0.0.1:8080/healthz"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 10s
    user: "65532:65532"
    read_only: true
    tmpfs:
      - /tmp:size=16m,mode=1777
    cap_drop:
      - ALL
    security_opt:
      - no-new-privileges:true
    cpus: 2
    mem_limit: 512m
    restart: unless-stopped
