#!/bin/bash
# The Redis store's added latency per `?wait` plan, end to end, paired:
#   benches/wait_pair.sh [BIN] [PAIRS] [FSYNC]
# starts one replica of BIN on the memory store and one on a redis-server of its own (AOF on,
# appendfsync FSYNC: always or everysec), 1 worker each, then posts `?wait` uqp plans alternated
# one by one between them (which goes first alternates too) and prints the median of the paired
# differences (Redis minus memory). Defaults: target/release/quayplan, 200 pairs, always.
set -euo pipefail
BIN=${1:-target/release/quayplan}; N=${2:-200}; FS=${3:-always}
DIR=$(mktemp -d); PIDS=()
cleanup() { kill "${PIDS[@]}" 2>/dev/null || true; redis-cli -p "$RP" shutdown nosave >/dev/null 2>&1 || true; rm -rf "$DIR"; }
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
MP=$(port); RQ=$(port); RP=$(port)
trap cleanup EXIT
redis-server --port "$RP" --dir "$DIR" --save "" --appendonly yes --appendfsync "$FS" --daemonize yes --logfile "$DIR/redis.log"
QUAYPLAN_ADDR=127.0.0.1:$MP QUAYPLAN_WORKERS=1 "$BIN" serve >"$DIR/mem.log" 2>&1 & PIDS+=($!)
QUAYPLAN_REDIS_URL=redis://127.0.0.1:$RP QUAYPLAN_ADDR=127.0.0.1:$RQ QUAYPLAN_WORKERS=1 "$BIN" serve >"$DIR/redis-replica.log" 2>&1 & PIDS+=($!)
for p in "$MP" "$RQ"; do
  for _ in $(seq 100); do curl -sf "http://127.0.0.1:$p/readyz" >/dev/null && break; sleep 0.2; done
done
python3 - "$N" "$MP" "$RQ" "$FS" <<'PY'
import sys, time, http.client, statistics
n, mem, red, fs = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
body = b'{"method":"uqp"}'
def once(port):
    c = http.client.HTTPConnection('127.0.0.1', port)
    t = time.perf_counter()
    c.request('POST', '/v1/plans?wait=60', body, {'content-type': 'application/json'})
    r = c.getresponse(); d = r.read(); dt = time.perf_counter() - t; c.close()
    assert r.status == 200, (r.status, d[:200])
    return dt * 1e3
for p in (mem, red):
    for _ in range(3): once(p)
m, r = [], []
for i in range(n):
    if i % 2: m.append(once(mem)); r.append(once(red))
    else: r.append(once(red)); m.append(once(mem))
d = [b - a for a, b in zip(m, r)]
print(f"?wait uqp plan, fsync {fs}: p50 memory {statistics.median(m):.2f} ms, redis {statistics.median(r):.2f} ms, "
      f"median of paired differences {statistics.median(d):+.2f} ms ({n} pairs)")
PY
