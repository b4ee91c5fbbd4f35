#!/usr/bin/env bash
# The reliability attacks of issues 4 and 12 (benches/load.py, benches/memory_attack.py) against a
# 3-replica cluster on one Redis (issue 15). Only 127.0.0.1 is contacted.
#
# Starts redis-server (AOF fsynced on every write, as the deployment runs it) on a free port and
# two replicas of the release binary on it; each attack script then starts the third replica
# itself (the scripts pass their environment on, so QUAYPLAN_REDIS_URL makes it a Redis replica)
# and attacks that one, while all three take the jobs from the shared queue. After each attack:
# every job the cluster accepted must be final (none queued or running once the queue drained,
# none lost), and the two other replicas must still be ready.
#
# usage: benches/cluster.sh [--short]     (BIN=target/release/quayplan by default)
# Exits 1 if an attack script fails or a job is left unfinished. Prints what it found.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-target/release/quayplan}
SHORT=${1:-}
command -v redis-server >/dev/null || { echo "redis-server is not installed" >&2; exit 2; }
[ -x "$BIN" ] || { echo "$BIN missing: cargo build --release" >&2; exit 2; }

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
DIR=$(mktemp -d /tmp/quayplan-cluster.XXXXXX)
RPORT=$(free_port)
PIDS=()
cleanup() {
  for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$DIR"
}
trap cleanup EXIT

redis-server --port "$RPORT" --bind 127.0.0.1 --dir "$DIR" --appendonly yes --appendfsync always \
  --save "" --protected-mode no >"$DIR/redis.log" 2>&1 &
PIDS+=($!)
for _ in $(seq 100); do redis-cli -p "$RPORT" ping >/dev/null 2>&1 && break; sleep 0.1; done
export QUAYPLAN_REDIS_URL="redis://127.0.0.1:$RPORT/"
export QUAYPLAN_WORKERS=1
R=()
for n in 1 2; do
  p=$(free_port)
  QUAYPLAN_ADDR="127.0.0.1:$p" "$BIN" serve >"$DIR/replica-$n.log" 2>&1 &
  PIDS+=($!)
  R+=("$p")
done
for p in "${R[@]}"; do
  for _ in $(seq 300); do curl -sf "http://127.0.0.1:$p/readyz" >/dev/null && break; sleep 0.1; done
done

# Every job hash the cluster holds is final once the queue has drained (bounded wait).
check_jobs() {
  local what=$1
  for _ in $(seq 600); do
    len=$(redis-cli -p "$RPORT" xlen quayplan:queue)
    [ "$len" = 0 ] && break
    sleep 0.2
  done
  local statuses
  statuses=$(redis-cli -p "$RPORT" --scan --pattern 'quayplan:job:*' |
    while read -r k; do redis-cli -p "$RPORT" hget "$k" status; done | sort | uniq -c | tr '\n' ' ')
  local stored
  stored=$(redis-cli -p "$RPORT" zcard quayplan:results)
  echo "$what: stream length $len, job hashes by status: ${statuses:-none}, stored results $stored"
  if [ "$len" != 0 ] || echo "$statuses" | grep -Eq ' (queued|running)( |$)'; then
    echo "$what: jobs left unfinished" >&2
    return 1
  fi
  for p in "${R[@]}"; do
    curl -sf "http://127.0.0.1:$p/readyz" >/dev/null || { echo "$what: replica on $p not ready" >&2; return 1; }
  done
}

fail=0
echo "== load.py (3 replicas, attacked through one)"
if [ "$SHORT" = --short ]; then LOAD_ARGS=(--duration 5 --overload-duration 5); else LOAD_ARGS=(); fi
python3 benches/load.py --workers 1 --port "$(free_port)" "${LOAD_ARGS[@]}" >"$DIR/load.json" || fail=1
cat "$DIR/load.json"; echo
check_jobs "after load.py" || fail=1

echo "== memory_attack.py (3 replicas, attacked through one)"
ATTACK_ARGS=(--workers 1 --port "$(free_port)")
[ "$SHORT" = --short ] && ATTACK_ARGS+=(--short)
QUAYPLAN_ATTACK_LOG="$DIR/attack.log" python3 benches/memory_attack.py "${ATTACK_ARGS[@]}" >"$DIR/attack.json" || fail=1
cat "$DIR/attack.json"; echo
check_jobs "after memory_attack.py" || fail=1

for n in 1 2; do
  echo "replica $n: $(grep -c '"level":"ERROR"\| ERROR ' "$DIR/replica-$n.log" || true) error lines, panics: $(grep -c 'panicked' "$DIR/replica-$n.log" || true)"
done
echo "redis used_memory_peak: $(redis-cli -p "$RPORT" info memory | grep '^used_memory_peak_human' | cut -d: -f2 | tr -d '\r')"
[ "$fail" = 0 ] && echo "cluster: ok" || echo "cluster: FAILED"
exit "$fail"
