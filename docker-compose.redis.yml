# quayplan with its jobs on Redis, two replicas on one host:
#   docker compose -f docker-compose.redis.yml up -d --build
# Either replica answers for any job (GET, ?wait, events, DELETE); a replica
# that dies loses no job. See deploy/README.md, "Jobs on Redis".
name: quayplan-redis
x-quayplan: &quayplan
  build:
    context: .
    args:
      VERSION: 0.1.0
  image: quayplan:0.1.0
  command: ["serve"]
  environment:
    QUAYPLAN_ADDR: 0.0.0.0:8080
    QUAYPLAN_REDIS_URL: redis://redis:6379/0
    QUAYPLAN_WORKERS: "1"
    QUAYPLAN_QUEUE: "64"
    QUAYPLAN_MAX_BODY_BYTES: "2097152"
    QUAYPLAN_JOB_TIMEOUT_S: "60"
    QUAYPLAN_LEASE_MARGIN_S: "10"
    QUAYPLAN_RESULT_TTL_S: "900"
    QUAYPLAN_LOG: json
    QUAYPLAN_SHUTDOWN_GRACE_S: "20"
  depends_on:
    redis:
      condition: service_healthy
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
  cpus: 1
  mem_limit: 512m
  restart: unless-stopped
services:
  redis:
    image: redis:7.2-alpine
    # Append-only file, fsynced on every write: an accepted job survives a
    # Redis restart.
    command: ["redis-server", "--appendonly", "yes", "--appendfsync", "always", "--save", "", "--maxmemory", "400mb", "--maxmemory-policy", "noeviction"]
    volumes:
      - redis-data:/data
    # The image's redis user: no root entrypoint step that would need
    # capabilities to chown /data.
    user: "999:999"
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 2s
      retries: 5
    read_only: true
    cap_drop:
      - ALL
    security_opt:
      - no-new-privileges:true
    restart: unless-stopped
  quayplan-1:
    <<: *quayplan
    ports:
      - "8080:8080"
  quayplan-2:
    <<: *quayplan
    ports:
      - "8081:8080"
volumes:
  redis-data:
