#!/usr/bin/env bash
# Acceptance of a mission's downloads by independent code: start the release binary, fly two
# missions (the default crane with a start_time; a crane at 69.65 N, bearing -135, without one, so
# its intents are relative), download every sortie's six exports, fleet.zip and intents.json, and
# check them with .ci/check_fleet_exports.py (each sortie as check_exports.py checks a plan; the
# zip's manifest against the mission; every point at 0.1 s inside its sortie's volumes).
#
# usage: .ci/fleet-exports.sh [BINARY]   (default $QUAYPLAN_BIN, else target/release/quayplan)
# env:   PORT (18082), EXPORTS_VENV (.venv-exports, built by .ci/exports.sh from its pins: run
#        that first, or this builds the same venv).
set -euo pipefail
# shellcheck source=.ci/lib.sh
. "$(dirname "$0")/lib.sh"
cd "$CI_ROOT"

bin=${1:-${QUAYPLAN_BIN:-$CI_ROOT/target/release/quayplan}}
PORT=${PORT:-18082}
BASE="http://127.0.0.1:$PORT"
venv=${EXPORTS_VENV:-$CI_ROOT/.venv-exports}
[ -x "$bin" ] || die "binary not found: $bin (cargo build --release --locked first)"
for cmd in curl jq python3; do command -v "$cmd" >/dev/null || die "$cmd not installed"; done

# 1. The venv of .ci/exports.sh (the same pins and stamp).
exports_venv "$venv"

# 2. The server.
tmp=$(mktemp -d)
log="$tmp/server.log"
pid=
cleanup() {
  local rc=$?
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  fi
  [ "$rc" -eq 0 ] || { [ -s "$log" ] && tail -n 50 "$log" >&2; }
  if [ -n "${KEEP:-}" ]; then echo "kept $tmp" >&2; else rm -rf "$tmp"; fi
  exit "$rc"
}
trap cleanup EXIT
curl -fs --max-time 2 -o /dev/null "$BASE/healthz" 2>/dev/null && die "something already answers on $BASE"
QUAYPLAN_ADDR="127.0.0.1:$PORT" QUAYPLAN_WORKERS=2 QUAYPLAN_LOG=text "$bin" serve >"$log" 2>&1 </dev/null &
pid=$!
for _ in $(seq 150); do
  curl -fs --max-time 2 -o /dev/null "$BASE/healthz" 2>/dev/null && break
  kill -0 "$pid" 2>/dev/null || die "server exited before answering /healthz"
  sleep 0.2
done
curl -fs --max-time 2 -o /dev/null "$BASE/healthz" || die "no answer from $BASE/healthz"

# 3. The missions: "name | geo_origin (or default) | extra request fields".
curl -fsS "$BASE/v1/scenes/default" >"$tmp/default.json"
cases=(
  'yangshan|default|{"start_time": "2026-12-24T09:00:00+01:00", "intent_buffer_m": 1.0, "fleet": [{"id": "uav-1", "base": "start", "endurance_s": 240, "swap_s": 30}, {"id": "uav-2", "base": "end", "endurance_s": 240, "swap_s": 30}]}'
  'tromso|{"lat_deg": 69.65, "lon_deg": 18.96, "alt_m": 25.0, "y_bearing_deg": -135.0}|{"points": ["L1", "L3", "R5", "R7", "R9"], "fleet": [{"id": "drone/A:1", "base": "end", "endurance_s": 200, "swap_s": 20}]}'
)
for c in "${cases[@]}"; do
  IFS='|' read -r name origin extra <<<"$c"
  dir="$tmp/$name"
  mkdir -p "$dir"
  if [ "$origin" = default ]; then
    cp "$tmp/default.json" "$dir/scene.json"
  else
    jq --argjson o "$origin" '.geo_origin = $o' "$tmp/default.json" >"$dir/scene.json"
  fi
  jq -n --slurpfile s "$dir/scene.json" --argjson x "$extra" '{scene: $s[0]} + $x' >"$dir/request.json"
  say "mission $name: origin $(jq -c .geo_origin "$dir/scene.json")"
  acc=$(curl -fsS -X POST "$BASE/v1/missions" -H 'content-type: application/json' \
    --data-binary "@$dir/request.json") || die "POST /v1/missions"
  id=$(jq -er .id <<<"$acc")
  for _ in 1 2 3; do
    curl -fsS "$BASE/v1/missions/$id?wait=60" >"$dir/job.json" || die "GET /v1/missions/$id"
    jq -e '.status == "queued" or .status == "running"' "$dir/job.json" >/dev/null || break
  done
  jq -e '.status == "succeeded"' "$dir/job.json" >/dev/null || die "mission did not succeed: $(head -c 400 "$dir/job.json")"
  n=$(jq '.result.sorties | length' "$dir/job.json")
  for k in $(seq 0 $((n - 1))); do
    mkdir -p "$dir/sortie-$k"
    for f in mission.plan mission.waypoints wayline.kmz route.geojson route.kml setpoints.csv; do
      curl -fsS -o "$dir/sortie-$k/$f" "$BASE/v1/missions/$id/sorties/$k/exports/$f" \
        || die "GET sorties/$k/exports/$f"
    done
  done
  code=$(curl -sS -o /dev/null -w '%{http_code}' "$BASE/v1/missions/$id/sorties/$n/exports/mission.plan")
  [ "$code" = 404 ] || die "sortie $n of $n answered $code, not 404"
  curl -fsS -o "$dir/fleet.zip" "$BASE/v1/missions/$id/exports/fleet.zip" || die "GET fleet.zip"
  curl -fsS -o "$dir/intents.json" "$BASE/v1/missions/$id/exports/intents.json" || die "GET intents.json"
  "$venv/bin/python" .ci/check_fleet_exports.py "$dir" || die "mission $name (above)"
done
! grep -n 'panicked at' "$log" >&2 || die "the server log shows a panic"
say "fleet exports: ${#cases[@]} missions, every sortie's exports, fleet.zip and intents checked"
