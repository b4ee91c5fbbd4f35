#!/usr/bin/env bash
# README smoke test: start the release binary, run every ```sh smoke block of
# the README against it, stop it with SIGTERM and require exit status 0.
#
# usage: .ci/smoke.sh [README [BINARY]]
#   README  default $SMOKE_README, else README.md at the repository root
#   BINARY  default $QUAYPLAN_BIN, else target/release/quayplan
# env:
#   PORT                 port on 127.0.0.1 for the server (18080)
#   SMOKE_TIMEOUT        seconds for all blocks together (300)
#   SMOKE_START_TIMEOUT  seconds for /healthz to answer after start (30)
#   SMOKE_CURL_MAX_TIME  default --max-time of every curl in the blocks (90)
#   SMOKE_WORKERS, SMOKE_QUEUE, SMOKE_GRACE  QUAYPLAN_WORKERS (2), QUAYPLAN_QUEUE (16),
#                        QUAYPLAN_SHUTDOWN_GRACE_S (10) for the server
#
# The convention, README side: a fenced block whose info string is exactly
# `sh smoke` (opening fence ``` or ~~~ at column 0) is run; every other block
# is not. Blocks run in README order in ONE bash process with `set -euo
# pipefail`, from the README's directory, so a block can set variables for the
# next (ID=$(curl -fsS ... | jq -r .id)). Before running, `localhost:8080` and
# `127.0.0.1:8080` become 127.0.0.1:$PORT; `quayplan` on PATH is BINARY; PORT
# and BASE (http://127.0.0.1:$PORT) are exported. Any failing command fails the
# run: use `curl -fsS` so HTTP errors count, and `jq -e` to check answers.
# A panic in the server log fails the run too.
set -euo pipefail
# shellcheck source=.ci/lib.sh
. "$(dirname "$0")/lib.sh"

readme=${1:-${SMOKE_README:-$CI_ROOT/README.md}}
bin=${2:-${QUAYPLAN_BIN:-$CI_ROOT/target/release/quayplan}}
PORT=${PORT:-18080}
SMOKE_TIMEOUT=${SMOKE_TIMEOUT:-300}
SMOKE_START_TIMEOUT=${SMOKE_START_TIMEOUT:-30}
SMOKE_CURL_MAX_TIME=${SMOKE_CURL_MAX_TIME:-90}
grace=${SMOKE_GRACE:-10}
stop_timeout=$((grace + 10))
BASE="http://127.0.0.1:$PORT"

[ -f "$readme" ] || die "README not found: $readme"
[ -x "$bin" ] || die "binary not found or not executable: $bin (cargo build --release --locked first)"
readme=$(readlink -f "$readme")
bin=$(readlink -f "$bin")
for cmd in curl jq timeout awk; do
  command -v "$cmd" >/dev/null || die "$cmd not installed (.ci/tools.sh installs jq and curl)"
done

tmp=$(mktemp -d)
log="$tmp/server.log"
pid=
runner_pid=
cleanup() {
  local rc=$?
  # timeout passes the signal on to the blocks' bash.
  [ -z "$runner_pid" ] || kill -TERM "$runner_pid" 2>/dev/null || true
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  fi
  if [ "$rc" -ne 0 ] && [ -s "$log" ]; then
    printf '\n----- server log (last 200 lines of %s) -----\n' "$log" >&2
    tail -n 200 "$log" >&2
    printf -- '----- end of server log -----\n' >&2
  fi
  rm -rf "$tmp"
  exit "$rc"
}
trap cleanup EXIT
trap 'die "interrupted"' INT TERM

# 1. Extract the smoke blocks into $tmp/blocks/NNN-LINE.sh.
say "extracting \`\`\`sh smoke blocks from $readme"
mkdir -p "$tmp/blocks"
awk -v dir="$tmp/blocks" -v port="$PORT" '
  function run(s, c,   i) { i = 0; while (substr(s, i + 1, 1) == c) i++; return i }
  function fail(msg) { printf "%s:%d: %s\n", FILENAME, NR, msg > "/dev/stderr"; bad = 1; exit 1 }
  {
    line = $0
    if (!open) {
      c = substr(line, 1, 1)
      if ((c == "`" || c == "~") && run(line, c) >= 3) {
        fch = c; flen = run(line, c); open = 1; start = NR
        info = substr(line, flen + 1); gsub(/^[ \t]+|[ \t]+$/, "", info)
        smoke = (info == "sh smoke")
        if (!smoke && info ~ /(^|[ \t])smoke([ \t]|$)/)
          fail("info string \"" info "\" mentions smoke but is not exactly \"sh smoke\"")
        if (smoke) { n++; file = sprintf("%s/%03d-%d.sh", dir, n, NR); printf "" > file }
      } else if (line ~ /^[ \t]+(```|~~~)[ \t]*sh[ \t]+smoke[ \t]*$/) {
        fail("indented sh smoke fence: smoke fences must start at column 0")
      }
      next
    }
    k = run(line, fch)
    if (k >= flen && substr(line, k + 1) ~ /^[ \t]*$/) {
      open = 0; if (smoke) close(file); next
    }
    if (smoke) {
      gsub(/localhost:8080/, "127.0.0.1:" port, line)
      gsub(/127\.0\.0\.1:8080/, "127.0.0.1:" port, line)
      print line > file
    }
  }
  END {
    if (bad) exit 1
    if (open) { printf "%s:%d: fenced block never closed\n", FILENAME, start > "/dev/stderr"; exit 1 }
  }
' "$readme" || die "could not extract smoke blocks from $readme (above)"
shopt -s nullglob
blocks=("$tmp"/blocks/*.sh)
[ ${#blocks[@]} -gt 0 ] || die "no \`\`\`sh smoke blocks in $readme: nothing would be tested"
say "found ${#blocks[@]} smoke block(s)"

# 2. The runner: all blocks in one bash process, each printed before it runs.
runner="$tmp/runner.sh"
cat >"$runner" <<'RUNNER'
set -euo pipefail
__smoke_total=$#
__smoke_i=0
__smoke_where=
trap 'printf "\n!!! smoke block %s failed (exit %s) at: %s\n" "$__smoke_where" "$?" "$BASH_COMMAND" >&2' ERR
for __smoke_f in "$@"; do
  __smoke_i=$((__smoke_i + 1))
  __smoke_line=${__smoke_f##*-}
  __smoke_where="$__smoke_i/$__smoke_total (README line ${__smoke_line%.sh})"
  printf '\n--- smoke block %s ---\n' "$__smoke_where"
  sed 's/^/    /' "$__smoke_f"
  printf -- '--- output ---\n'
  set -euo pipefail # again, in case a block turned an option off
  # shellcheck disable=SC1090
  source "$__smoke_f"
  printf -- '--- block %s ok ---\n' "$__smoke_i"
done
: >"$SMOKE_DONE"
RUNNER
mkdir -p "$tmp/bin" "$tmp/curl"
ln -s "$bin" "$tmp/bin/quayplan"
# A default bound for every curl in the blocks; an explicit --max-time wins.
printf 'max-time = %s\nconnect-timeout = 5\n' "$SMOKE_CURL_MAX_TIME" >"$tmp/curl/.curlrc"

# 3. Start the server.
if curl -fs --max-time 2 -o /dev/null "$BASE/healthz" 2>/dev/null; then
  die "something already answers on $BASE: stop it or set PORT"
fi
say "starting $bin serve on 127.0.0.1:$PORT (log: $log)"
QUAYPLAN_ADDR="127.0.0.1:$PORT" QUAYPLAN_WORKERS="${SMOKE_WORKERS:-2}" QUAYPLAN_QUEUE="${SMOKE_QUEUE:-16}" \
  QUAYPLAN_SHUTDOWN_GRACE_S="$grace" QUAYPLAN_LOG=text \
  "$bin" serve >"$log" 2>&1 </dev/null &
pid=$!
say "waiting up to ${SMOKE_START_TIMEOUT}s for $BASE/healthz"
deadline=$((SECONDS + SMOKE_START_TIMEOUT))
until curl -fs --max-time 2 -o /dev/null "$BASE/healthz" 2>/dev/null; do
  if ! kill -0 "$pid" 2>/dev/null; then
    rc=0; wait "$pid" || rc=$?; pid=
    die "server exited (status $rc) before answering /healthz"
  fi
  [ "$SECONDS" -lt "$deadline" ] || die "no answer from $BASE/healthz within ${SMOKE_START_TIMEOUT}s"
  sleep 0.2
done
say "server up (pid $pid)"

# 4. Run the blocks, bounded as a whole.
say "running ${#blocks[@]} block(s) (at most ${SMOKE_TIMEOUT}s)"
# In the background, so a signal to this script is handled at once (bash
# defers traps until a foreground child ends); cleanup stops the runner.
(
  cd "$(dirname "$readme")"
  export PATH="$tmp/bin:$PATH" CURL_HOME="$tmp/curl" PORT BASE SMOKE_DONE="$tmp/done"
  exec timeout --kill-after=10 "$SMOKE_TIMEOUT" bash "$runner" "${blocks[@]}"
) </dev/null &
runner_pid=$!
rc=0
wait "$runner_pid" || rc=$?
runner_pid=
case $rc in
  0) ;;
  124 | 137) die "smoke blocks did not finish within ${SMOKE_TIMEOUT}s" ;;
  *) die "a smoke block failed (exit $rc, see above)" ;;
esac
[ -f "$tmp/done" ] || die "the blocks stopped before the last one ended (a block ran exit?)"
kill -0 "$pid" 2>/dev/null || die "the server died while the blocks ran"

# 5. Graceful shutdown must end in status 0.
say "stopping the server with SIGTERM (up to ${stop_timeout}s)"
kill -TERM "$pid"
deadline=$((SECONDS + stop_timeout))
while kill -0 "$pid" 2>/dev/null; do
  [ "$SECONDS" -lt "$deadline" ] || die "server still running ${stop_timeout}s after SIGTERM"
  sleep 0.2
done
rc=0; wait "$pid" || rc=$?; pid=
[ "$rc" -eq 0 ] || die "server exited with status $rc after SIGTERM (expected 0)"
! grep -n 'panicked at' "$log" >&2 || die "the server log shows a panic (above)"
say "server exited 0 after SIGTERM"
say "smoke: ${#blocks[@]} README block(s) passed"
