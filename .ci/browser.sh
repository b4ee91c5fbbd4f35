#!/usr/bin/env bash
# The web page in a real headless browser: start the release binary, let Debian's Chromium load
# /?autorun=1 (the page submits the default plan, follows it over SSE and draws the results), and
# require that the DOM ends with the metrics table and the scene plot. Then the same for a one-trial
# comparison (/?autorun=1&compare=1&trials=1): a row per method and the comparison plot. Saves
# screenshots to target/web-page.png and target/web-comparison.png as CI artefacts.
#
# usage: .ci/browser.sh [BINARY]   (default target/release/quayplan); PORT (18280)
set -euo pipefail
# shellcheck source=.ci/lib.sh
. "$(dirname "$0")/lib.sh"

bin=${1:-${QUAYPLAN_BIN:-$CI_ROOT/target/release/quayplan}}
PORT=${PORT:-18280}
[ -x "$bin" ] || die "binary not found: $bin"

browser=
for b in chromium chromium-headless-shell; do
  if command -v "$b" >/dev/null 2>&1; then browser=$(command -v "$b"); break; fi
done
if [ -z "$browser" ]; then
  say "apt-get install chromium-headless-shell"
  [ "$(id -u)" -eq 0 ] || die "need root to install chromium"
  apt-get update -qq || die "apt-get update"
  apt-get install -y -qq --no-install-recommends chromium-headless-shell fonts-dejavu-core >/dev/null \
    || apt-get install -y -qq --no-install-recommends chromium >/dev/null \
    || die "apt-get install chromium"
  for b in chromium-headless-shell chromium; do
    if command -v "$b" >/dev/null 2>&1; then browser=$(command -v "$b"); break; fi
  done
fi
[ -n "$browser" ] || die "no chromium after install"
say "browser: $browser ($("$browser" --version 2>/dev/null | head -n1))"

tmp=$(mktemp -d)
log="$tmp/server.log"
pid=
cleanup() {
  local rc=$?
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  fi
  if [ "$rc" -ne 0 ] && [ -s "$log" ]; then
    printf -- '----- server log -----\n' >&2
    tail -n 100 "$log" >&2
  fi
  rm -rf "$tmp"
  exit "$rc"
}
trap cleanup EXIT

QUAYPLAN_ADDR="127.0.0.1:$PORT" QUAYPLAN_WORKERS=2 QUAYPLAN_SHUTDOWN_GRACE_S=5 "$bin" serve >"$log" 2>&1 &
pid=$!
for _ in $(seq 300); do
  curl -fsS --max-time 2 "http://127.0.0.1:$PORT/healthz" >/dev/null 2>&1 && break
  kill -0 "$pid" 2>/dev/null || die "server exited before answering /healthz"
  sleep 0.1
done
curl -fsS --max-time 2 "http://127.0.0.1:$PORT/healthz" >/dev/null || die "server did not answer /healthz"

flags=(--headless --no-sandbox --disable-gpu --disable-quic --no-first-run --disable-background-networking
  --disable-component-update --disable-sync --user-data-dir="$tmp/profile" "--window-size=1280,2400"
  --virtual-time-budget=120000)
# load URL OUT WHAT: let the page run its job, dump the final DOM to OUT, require data-state=done.
load() {
  say "load $1 and dump the DOM"
  timeout 180 "$browser" "${flags[@]}" --dump-dom "$1" >"$2" 2>"$tmp/browser.log" \
    || { tail -n 30 "$tmp/browser.log" >&2; die "chromium failed"; }
  grep -q 'data-state="done"' "$2" || { grep -o 'data-state="[a-z]*"' "$2" >&2 || true; die "the page did not finish the $3"; }
}
# ready ID FILE: the element with this id carries data-ready="true".
ready() {
  grep -q "id=\"$1\"[^>]*data-ready=\"true\"\|data-ready=\"true\"[^>]*id=\"$1\"" "$2"
}
# has_svg ID FILE: an inline <svg> follows the element with this id.
has_svg() {
  awk -v id="id=\"$1\"" 'index($0, id){found=1} found && /<svg/{print "svg"; exit}' "$2" | grep -q svg
}
# shot URL NAME: a screenshot of the finished page to target/NAME.
shot() {
  say "screenshot to target/$2"
  timeout 180 "$browser" "${flags[@]}" --screenshot="$CI_ROOT/target/$2" "$1" >/dev/null 2>"$tmp/browser.log" \
    || { tail -n 30 "$tmp/browser.log" >&2; die "chromium screenshot failed"; }
  [ -s "$CI_ROOT/target/$2" ] || die "no screenshot written to target/$2"
}

url="http://127.0.0.1:$PORT/?autorun=1"
load "$url" "$tmp/dom.html" plan
ready metrics "$tmp/dom.html" || die "no metrics table"
grep -q 'Mean deviation\|mean_deviation\|mean deviation' "$tmp/dom.html" || die "the metrics table lacks the deviation row"
has_svg plot-scene "$tmp/dom.html" || die "no scene plot"
say "DOM: state done, metrics table and scene plot present"

cmp_url="http://127.0.0.1:$PORT/?autorun=1&compare=1&trials=1"
load "$cmp_url" "$tmp/cmp.html" comparison
grep -q 'data-job-kind="comparison"' "$tmp/cmp.html" || die "the page did not run a comparison"
ready comparison-table "$tmp/cmp.html" || die "no comparison table"
for m in quayplan corridor uqp; do
  grep -q "<th scope=\"row\">$m</th>" "$tmp/cmp.html" || die "the comparison table has no row for $m"
done
has_svg plot-comparison "$tmp/cmp.html" || die "no comparison plot"
say "DOM: comparison done, a row per method and the comparison plot present"

mkdir -p "$CI_ROOT/target"
shot "$url" web-page.png
shot "$cmp_url" web-comparison.png

kill -TERM "$pid"
rc=0
wait "$pid" || rc=$?
pid=
[ "$rc" -eq 0 ] || die "server exited with $rc after SIGTERM"
say "ok"
