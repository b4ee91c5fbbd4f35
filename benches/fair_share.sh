#!/bin/bash
# Fair share between tenants, end to end:
#   benches/fair_share.sh [BIN] [STORE] [N] [QUOTA]
# starts one replica of BIN (2 workers; STORE memory or redis: a redis-server of its own, AOF
# everysec) with two tenants' keys and --tenant-quota QUOTA, then measures tenant B's latency
# of N default `?wait` plans posted one by one: first idle, then while tenant A floods the
# service from 30 clients (each posting default plans in a loop, backing off 50 ms on a 429).
# Prints B's p50/p99 idle and flooded, their ratio, and whether every B request was accepted.
# Defaults: target/release/quayplan, memory, 60, 4. BACKOFF_S (default 0.05) sets the flood's
# pause after a 429 (0: none, the harshest flood). With STORE redis, REPLICAS (default 1)
# replicas of WORKERS (default 2) workers each share the Redis; every client posts to the
# replicas in turn.
set -euo pipefail
BIN=${1:-target/release/quayplan}; STORE=${2:-memory}; N=${3:-60}; QUOTA=${4:-4}
DIR=$(mktemp -d); PIDS=(); RP=""
cleanup() {
  kill "${PIDS[@]}" 2>/dev/null || true
  [ -n "$RP" ] && redis-cli -p "$RP" shutdown nosave >/dev/null 2>&1 || true
  rm -rf "$DIR"
}
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
trap cleanup EXIT
REPLICAS=${REPLICAS:-1}; WORKERS=${WORKERS:-2}
[ "$STORE" = redis ] || REPLICAS=1
KA=alpha-0123456789abcdef; KB=beta-fedcba9876543210
ENV=(QUAYPLAN_WORKERS=$WORKERS QUAYPLAN_QUEUE=256
     QUAYPLAN_TENANT_QUOTA=$QUOTA QUAYPLAN_API_KEYS=alpha:$KA,beta:$KB)
if [ "$STORE" = redis ]; then
  RP=$(port)
  redis-server --port "$RP" --dir "$DIR" --save "" --appendonly yes --appendfsync everysec \
    --daemonize yes --logfile "$DIR/redis.log"
  ENV+=(QUAYPLAN_REDIS_URL=redis://127.0.0.1:$RP)
fi
PORTS=()
for r in $(seq "$REPLICAS"); do
  P=$(port); PORTS+=("$P")
  env "${ENV[@]}" QUAYPLAN_ADDR=127.0.0.1:$P "$BIN" serve >"$DIR/serve-$r.log" 2>&1 & PIDS+=($!)
done
for P in "${PORTS[@]}"; do
  for _ in $(seq 100); do curl -sf "http://127.0.0.1:$P/readyz" >/dev/null && break; sleep 0.2; done
done
python3 - "$(IFS=,; echo "${PORTS[*]}")" "$N" "$KA" "$KB" "$STORE" "$QUOTA" "${BACKOFF_S:-0.05}" "$WORKERS" <<'PY'
import sys, time, threading, http.client, statistics, itertools
ports = [int(p) for p in sys.argv[1].split(',')]
n, ka, kb, store, quota = int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5], sys.argv[6]
backoff, workers = float(sys.argv[7]), sys.argv[8]
turn = itertools.count()
body = b'{}'
def post(key, wait):
    port = ports[next(turn) % len(ports)]
    c = http.client.HTTPConnection('127.0.0.1', port, timeout=120)
    t = time.perf_counter()
    c.request('POST', '/v1/plans' + ('?wait=60' if wait else ''), body,
              {'content-type': 'application/json', 'authorization': 'Bearer ' + key})
    r = c.getresponse(); r.read(); dt = time.perf_counter() - t; c.close()
    return r.status, dt * 1e3
def p(xs, q):
    xs = sorted(xs); return xs[min(len(xs) - 1, int(q * len(xs)))]
def b_run():
    lat, bad = [], []
    for _ in range(n):
        s, ms = post(kb, True)
        (lat if s == 200 else bad).append(ms if s == 200 else s)
    return lat, bad
for _ in range(3): post(kb, True)
idle, bad_idle = b_run()
stop = threading.Event(); a_stats = {'ok': 0, '429': 0, 'other': 0}
def flood():
    while not stop.is_set():
        s, _ = post(ka, True)
        k = 'ok' if s == 200 else ('429' if s == 429 else 'other')
        a_stats[k] += 1
        if s == 429 and backoff > 0: time.sleep(backoff)
threads = [threading.Thread(target=flood, daemon=True) for _ in range(30)]
for t in threads: t.start()
time.sleep(2)
flooded, bad_flooded = b_run()
stop.set()
print(f"store {store}, {len(ports)} replica(s) of {workers} workers, quota {quota}, {n} B plans each phase, flood back-off {backoff} s")
print(f"B idle:    p50 {statistics.median(idle):.0f} ms, p99 {p(idle, .99):.0f} ms")
print(f"B flooded: p50 {statistics.median(flooded):.0f} ms, p99 {p(flooded, .99):.0f} ms")
print(f"p99 ratio flooded/idle: {p(flooded, .99) / p(idle, .99):.2f}; p50 ratio {statistics.median(flooded) / statistics.median(idle):.2f}")
print(f"B refused: idle {bad_idle}, flooded {bad_flooded}; A during the flood: {a_stats}")
PY
