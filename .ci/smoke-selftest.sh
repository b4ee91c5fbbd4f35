#!/usr/bin/env bash
# Self-test of .ci/smoke.sh, runnable without the quayplan binary: the sample
# README .ci/smoke-selftest.md against the stand-in server
# .ci/smoke-selftest-server.py, once as it is (must pass), then broken in one
# way per case (each must fail, and within its time bound).
# Prints "N passed, M failed" and exits non-zero when any case went wrong.
# env: PORT (18090).
set -euo pipefail
# shellcheck source=.ci/lib.sh
. "$(dirname "$0")/lib.sh"
cd "$CI_ROOT"

export PORT=${PORT:-18090}
smoke=.ci/smoke.sh
readme=.ci/smoke-selftest.md
server=.ci/smoke-selftest-server.py
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
passed=0
failed=0

# expect pass|fail NAME README [ENV=VALUE...]: run smoke.sh with a time bound.
expect() {
  local want=$1 name=$2 md=$3 rc=0 out="$work/$2.out"
  shift 3
  say "case $name: expect $want"
  env "$@" timeout 120 bash "$smoke" "$md" "$server" >"$out" 2>&1 || rc=$?
  if { [ "$want" = pass ] && [ "$rc" -eq 0 ]; } || { [ "$want" = fail ] && [ "$rc" -ne 0 ] && [ "$rc" -ne 124 ]; }; then
    say "    ok (exit $rc): $(grep -m1 -E '^!!!|smoke: ' "$out" || true)"
    passed=$((passed + 1))
  else
    say "    WRONG: exit $rc; output follows"
    sed 's/^/    | /' "$out"
    failed=$((failed + 1))
  fi
}

# variant NAME TEXT: a copy of the sample README with TEXT appended; prints its path.
variant() {
  local f="$work/$1.md"
  cat "$readme" >"$f"
  printf '%s\n' "$2" >>"$f"
  printf '%s\n' "$f"
}

expect pass sample "$readme"
grep -q 'false  # would fail' "$work/sample.out" && { say "    WRONG: a block without smoke was run"; failed=$((failed + 1)); }
grep -q 'exit 3' "$work/sample.out" && { say "    WRONG: a nested fence was run"; failed=$((failed + 1)); }

expect fail http-error "$(variant http-error $'```sh smoke\ncurl -fsS http://localhost:8080/no-such-page\n```')"
expect fail jq-check "$(variant jq-check $'```sh smoke\ncurl -fsS http://localhost:8080/v1/plans/job-1 | jq -e \'.status == "failed"\'\n```')"
expect fail early-exit "$(variant early-exit $'```sh smoke\nexit 0\n```\n```sh smoke\ntrue\n```')"
expect fail unset-var "$(variant unset-var $'```sh smoke\necho "$NO_SUCH_VARIABLE"\n```')"
expect fail near-miss-info "$(variant near-miss $'```bash smoke\ntrue\n```')"
expect fail unclosed-fence "$(variant unclosed $'```sh smoke\ntrue')"
printf '# nothing\n\n%s\ntrue\n%s\n' '```sh' '```' >"$work/none.md"
expect fail no-blocks "$work/none.md"
expect fail curl-bound "$(variant curl-bound $'```sh smoke\ncurl -sS http://localhost:8080/slow\n```')" SMOKE_CURL_MAX_TIME=2
expect fail run-bound "$(variant run-bound $'```sh smoke\nsleep 60\n```')" SMOKE_TIMEOUT=3
expect fail never-ready "$readme" SELFTEST_NO_LISTEN=1 SMOKE_START_TIMEOUT=3
expect fail bad-exit-status "$readme" SELFTEST_EXIT_ON_TERM=3
# A missing binary fails before anything starts.
rc=0; bash "$smoke" "$readme" /nonexistent/quayplan >"$work/nobin.out" 2>&1 || rc=$?
if [ "$rc" -ne 0 ] && grep -q 'binary not found' "$work/nobin.out"; then
  say "case missing-binary-arg: ok"; passed=$((passed + 1))
else
  say "case missing-binary-arg: WRONG (exit $rc)"; failed=$((failed + 1))
fi

# SIGTERM to smoke.sh mid-run: it stops at once and leaves no server behind.
say "case interrupted: expect a prompt failure and a closed port"
bash "$smoke" "$(variant interrupted $'```sh smoke\nsleep 60\n```')" "$server" >"$work/interrupted.out" 2>&1 &
spid=$!
for _ in $(seq 100); do grep -q 'sleep 60' "$work/interrupted.out" && break; sleep 0.1; done
kill -TERM "$spid"
rc=0; timeout 15 tail --pid="$spid" -f /dev/null || rc=$?
wait "$spid" 2>/dev/null || true
if [ "$rc" -eq 0 ] && grep -q 'interrupted' "$work/interrupted.out" \
  && ! curl -s --max-time 2 -o /dev/null "http://127.0.0.1:$PORT/healthz"; then
  say "    ok: stopped, port $PORT closed"; passed=$((passed + 1))
else
  say "    WRONG: still running after 15 s, or the server survived"; sed 's/^/    | /' "$work/interrupted.out"
  kill -KILL "$spid" 2>/dev/null || true
  failed=$((failed + 1))
fi

echo "smoke-selftest: $passed passed, $failed failed"
[ "$failed" -eq 0 ] || die "$failed smoke self-test case(s) went wrong"
