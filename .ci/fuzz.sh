#!/usr/bin/env bash
# API fuzzing: start the release binary on 127.0.0.1 with a small pool, run schemathesis (pinned
# in .ci/tools-requirements.txt, installed by .ci/tools.sh) against openapi/openapi.json, then stop
# the server with SIGTERM and require exit status 0.
#
# usage: .ci/fuzz.sh [BINARY]     (default $QUAYPLAN_BIN, else target/release/quayplan, built if missing)
# env:
#   FUZZ_PORT          port on 127.0.0.1 (18181)
#   FUZZ_EXAMPLES      schemathesis --max-examples per operation (40)
#   FUZZ_TIMEOUT       seconds for the whole schemathesis run before it is killed (600)
#   FUZZ_MIN_REQUESTS  fewer requests than this counts as a failure (300)
#   FUZZ_SEED          for a local soak: random generation from this seed instead of the
#                      deterministic generation CI uses
#
# It fails when: schemathesis reports a failure (every check, in every phase: examples, coverage,
# fuzzing, stateful; no --checks flag, since one would override the few documented exceptions in
# .ci/schemathesis.toml), the server's
# own metrics count any 5xx answer (but /readyz's documented 503), fewer than FUZZ_MIN_REQUESTS requests were served, the server
# dies, logs a panic, or does not exit 0 after SIGTERM. It prints the request count by status
# (from the server's /metrics) and the server's peak RSS (VmHWM).
set -euo pipefail
# shellcheck source=.ci/lib.sh
. "$(dirname "$0")/lib.sh"
cd "$CI_ROOT"

bin=${1:-${QUAYPLAN_BIN:-$CI_ROOT/target/release/quayplan}}
PORT=${FUZZ_PORT:-18181}
EXAMPLES=${FUZZ_EXAMPLES:-40}
TIMEOUT=${FUZZ_TIMEOUT:-600}
MIN_REQUESTS=${FUZZ_MIN_REQUESTS:-300}
BASE="http://127.0.0.1:$PORT"
spec=openapi/openapi.json
grace=5

for cmd in curl timeout awk; do
  command -v "$cmd" >/dev/null || die "$cmd not installed (.ci/tools.sh)"
done
st=$(tool schemathesis)
if [ ! -x "$bin" ]; then
  say "building $bin"
  cargo build --release --locked || die "cargo build --release"
fi
[ -x "$bin" ] || die "binary not found: $bin"
if [ ! -f "$spec" ]; then
  say "no $spec: generating it"
  mkdir -p openapi
  "$bin" openapi --out "$spec" || die "quayplan openapi --out $spec"
fi

tmp=$(mktemp -d)
log="$tmp/server.log"
st_pid=
cleanup() {
  local rc=$?
  [ -z "$st_pid" ] || kill -TERM "$st_pid" 2>/dev/null || true
  server_kill
  [ "$rc" -eq 0 ] || server_log_tail "$log" 100
  rm -rf "$tmp"
  exit "$rc"
}
trap cleanup EXIT
trap 'die "interrupted"' INT TERM

say "starting $bin serve on 127.0.0.1:$PORT (2 workers, queue 4, job limit 5 s)"
server_start "$bin" "$BASE" "$log" QUAYPLAN_ADDR="127.0.0.1:$PORT" QUAYPLAN_WORKERS=2 \
  QUAYPLAN_QUEUE=4 QUAYPLAN_JOB_TIMEOUT_S=5 QUAYPLAN_RESULT_TTL_S=60 \
  QUAYPLAN_SHUTDOWN_GRACE_S=$grace QUAYPLAN_LOG=text
pid=$CI_SERVER_PID
say "server up (pid $pid)"

if [ -n "${FUZZ_SEED:-}" ]; then
  generation=(--seed "$FUZZ_SEED")
  mode="random from seed $FUZZ_SEED"
else
  generation=(--generation-deterministic)
  mode=deterministic
fi

# schemathesis in the background (so a signal reaches the trap at once), bounded by timeout.
say "schemathesis: max $EXAMPLES examples per operation, $mode, at most ${TIMEOUT}s"
# From $tmp, so schemathesis' own state (.schemathesis/) stays out of the repository.
# Deterministic generation (schemathesis then ignores --seed): the same requests every run.
# One worker: with two, hypothesis' lambda-source parsing under threads crashed CPython 3.11's
# ast.parse ("AST constructor recursion depth mismatch"), a tool error, not an API failure.
(
  cd "$tmp"
  exec timeout --kill-after=10 "$TIMEOUT" "$st" --config-file "$CI_ROOT/.ci/schemathesis.toml" \
    run "$CI_ROOT/$spec" \
    --url "$BASE" \
    --phases examples,coverage,fuzzing,stateful \
    --max-examples "$EXAMPLES" \
    "${generation[@]}" \
    --workers 1 \
    --request-timeout 75 \
    --suppress-health-check too_slow,data_too_large,filter_too_much \
    --no-color
) </dev/null &
st_pid=$!
rc=0
wait "$st_pid" || rc=$?
st_pid=
case $rc in
  0) say "schemathesis passed" ;;
  124 | 137) die "schemathesis did not finish within ${TIMEOUT}s" ;;
  *) die "schemathesis found failures (exit $rc, above)" ;;
esac
kill -0 "$pid" 2>/dev/null || die "the server died during the fuzzing"

# What the server saw, by its own count (schemathesis' requests; this script's few probes are
# /healthz and this one /metrics read).
metrics=$(curl -fsS --max-time 10 "$BASE/metrics") || die "could not read /metrics"
by_status=$(printf '%s\n' "$metrics" | awk '
  /^quayplan_http_requests_total\{/ {
    match($0, /status="[0-9]+"/); s = substr($0, RSTART + 8, 3); n[s] += $NF; total += $NF
  }
  END { for (s in n) printf "%s=%d ", s, n[s]; printf "total=%d\n", total }')
total=${by_status##*total=}
say "requests served by status: $by_status"
# Any 5xx fails, except the documented 503 of /readyz (queue full).
server_errors=$(printf '%s\n' "$metrics" | awk '
  /^quayplan_http_requests_total\{/ && /status="5[0-9][0-9]"/ && !/route="\/readyz".*status="503"/ { n += $NF }
  END { print n + 0 }')
[ "$server_errors" -eq 0 ] || die "the server answered $server_errors request(s) with 5xx: $(printf '%s\n' "$metrics" | grep 'status="5')"
[ "$total" -ge "$MIN_REQUESTS" ] || die "only $total requests were served, fewer than $MIN_REQUESTS"
hwm=$(awk '/^VmHWM/ { print $2, $3 }' "/proc/$pid/status" 2>/dev/null || echo unknown)
say "server peak RSS (VmHWM): $hwm"

say "stopping the server with SIGTERM"
kill -TERM "$pid"
deadline=$((SECONDS + grace + 15))
while kill -0 "$pid" 2>/dev/null; do
  [ "$SECONDS" -lt "$deadline" ] || die "server still running $((grace + 15))s after SIGTERM"
  sleep 0.2
done
rc=0; wait "$pid" || rc=$?; CI_SERVER_PID=
[ "$rc" -eq 0 ] || die "server exited with status $rc after SIGTERM (expected 0)"
! grep -n 'panicked at' "$log" >&2 || die "the server log shows a panic (above)"
say "fuzz: $total requests, no 5xx, no schema violation, server exited 0"
