#!/usr/bin/env bash
# Generated clients: build a Python client (openapi-python-client) and a TypeScript one
# (openapi-typescript + openapi-fetch, compiled with `tsc --strict`) from the committed
# openapi/openapi.json, start the release binary on 127.0.0.1 and run a short script through each
# (.ci/clients/smoke.py, .ci/clients/smoke.ts): a plan held with ?wait, a 422 naming its field, the
# event stream, a plot, the export names offered and the KMZ typed as bytes, a parametric crane. Versions are pinned: .ci/clients/requirements.txt (its
# own venv, .venv-clients) and .ci/clients/package.json + package-lock.json (`npm ci`).
#
# usage: .ci/clients.sh [BINARY]   (default $QUAYPLAN_BIN, else target/release/quayplan)
# env:   CLIENTS_PORT  port on 127.0.0.1 (18282)
set -euo pipefail
# shellcheck source=.ci/lib.sh
. "$(dirname "$0")/lib.sh"
cd "$CI_ROOT"

bin=${1:-${QUAYPLAN_BIN:-$CI_ROOT/target/release/quayplan}}
PORT=${CLIENTS_PORT:-18282}
BASE="http://127.0.0.1:$PORT"
export BASE
dir=$CI_ROOT/.ci/clients
gen=$dir/gen
venv=$CI_ROOT/.venv-clients
spec=$CI_ROOT/openapi/openapi.json

[ -x "$bin" ] || die "binary not found: $bin (cargo build --release first)"
for cmd in curl node npm python3; do
  command -v "$cmd" >/dev/null || die "$cmd not installed"
done

# 1. Tools, pinned.
want="$(sha256sum "$dir/requirements.txt" | cut -d' ' -f1) $(python3 --version 2>&1)"
if [ "$(cat "$venv/.stamp" 2>/dev/null)" != "$want" ]; then
  say "creating $venv from .ci/clients/requirements.txt"
  python3 -m venv --clear "$venv" || die "python3 -m venv $venv"
  "$venv/bin/python" -m pip install --disable-pip-version-check --no-input --timeout 60 -q \
    -r "$dir/requirements.txt" || die "pip install -r .ci/clients/requirements.txt"
  printf '%s\n' "$want" >"$venv/.stamp"
fi
lock="$(sha256sum "$dir/package-lock.json" | cut -d' ' -f1) $(node --version)"
if [ ! -x "$dir/node_modules/.bin/tsc" ] || [ "$(cat "$dir/node_modules/.ci-stamp" 2>/dev/null)" != "$lock" ]; then
  say "npm ci in .ci/clients"
  (cd "$dir" && npm ci --no-audit --no-fund --silent) || die "npm ci"
  printf '%s\n' "$lock" >"$dir/node_modules/.ci-stamp"
fi

# 2. Generate and compile. Any warning of the generator about the document fails the step.
rm -rf "$gen"
mkdir -p "$gen"
say "openapi-python-client $("$venv/bin/openapi-python-client" --version | awk '{print $NF}')"
PATH="$venv/bin:$PATH" "$venv/bin/openapi-python-client" generate --path "$spec" --meta none \
  --config "$dir/python-config.yaml" --output-path "$gen/quayplan_client" --overwrite >"$gen/python-gen.log" 2>&1 \
  || { cat "$gen/python-gen.log" >&2; die "openapi-python-client generate"; }
if grep -qE 'Warning|Error|Skipping|Unable|Cannot' "$gen/python-gen.log"; then
  cat "$gen/python-gen.log" >&2
  die "openapi-python-client warned about the document (above)"
fi
# The exports: the Python client reads plan_export's 200 as bytes (a File) and takes `name` as the
# enum of the six file names; smoke.py and smoke.ts download the KMZ as bytes, and smoke.ts only
# compiles when `name` is exactly the union of the six names.
grep -q 'File(payload=BytesIO(response.content))' "$gen/quayplan_client/api/plans/plan_export.py" \
  || die "the Python client does not read the exports as bytes (openapi/openapi.json, plan_export's 200)"
grep -q '"wayline.kmz"' "$gen/quayplan_client/models/plan_export_name.py" \
  || die "the Python client has no enum of the export names"
say "openapi-typescript, tsc --strict"
(cd "$dir" && npx --no-install openapi-typescript "$spec" -o gen/schema.d.ts >/dev/null) \
  || die "openapi-typescript"
(cd "$dir" && npx --no-install tsc -p tsconfig.json) || die "tsc --strict on smoke.ts"
printf '{"type": "module"}\n' >"$gen/out/package.json"

# 3. The server.
tmp=$(mktemp -d)
log="$tmp/server.log"
cleanup() {
  local rc=$?
  server_kill
  [ "$rc" -eq 0 ] || server_log_tail "$log" 50
  rm -rf "$tmp"
  exit "$rc"
}
trap cleanup EXIT
trap 'die "interrupted"' INT TERM
server_start "$bin" "$BASE" "$log" QUAYPLAN_ADDR="127.0.0.1:$PORT" QUAYPLAN_WORKERS=2 \
  QUAYPLAN_QUEUE=16 QUAYPLAN_LOG=text

# 4. The scripts.
say "python client"
(cd "$gen" && PYTHONPATH="$gen" timeout 300 "$venv/bin/python" "$dir/smoke.py") || die "python client script"
say "typescript client"
(cd "$gen" && timeout 300 node "$gen/out/smoke.js") || die "typescript client script"
! grep -n 'panicked at' "$log" >&2 || die "the server log shows a panic (above)"
say "clients: python and typescript passed"
