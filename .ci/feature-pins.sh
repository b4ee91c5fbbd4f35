#!/usr/bin/env bash
# Fails when a dev-dependency switches on a feature of a crate the normal build also uses: then
# `cargo test --release` would rebuild that crate (and everything above it) instead of reusing the
# build of `cargo build --release` (issue 12, newcomer friction). The fix is to pin the feature in
# Cargo.toml's [dependencies] as well.
#
# A package can appear more than once with different features (built for the host, as a
# dependency of a proc macro, and for the target). The build's units are reused when each of its
# feature sets is still there in the test build; a unit only the tests need (a dev-dependency's
# own copy) is new work, not a rebuild, and is allowed.
set -euo pipefail
cd "$(dirname "$0")/.."

features() {
  # One line per package and feature set: "name vX.Y.Z|feat,feat".
  cargo tree --locked -e "$1" --prefix none -f '{p}|{f}' |
    sed -e 's/ (\*)$//' -e 's/ (proc-macro)//' -e 's/ (\/[^)]*)//' | grep '|' | sort -u
}

normal=$(mktemp)
dev=$(mktemp)
trap 'rm -f "$normal" "$dev"' EXIT
features normal >"$normal"
features normal,dev >"$dev"

python3 - "$normal" "$dev" <<'PY'
import sys
def load(path):
    out = {}
    for line in open(path):
        pkg, _, feats = line.rstrip("\n").partition("|")
        out.setdefault(pkg, set()).add(feats)
    return out
build, tests = load(sys.argv[1]), load(sys.argv[2])
shared = sorted(set(build) & set(tests))
bad = [p for p in shared if not build[p] <= tests[p]]
for p in bad:
    print(f"  {p}\n    build: {sorted(build[p])}\n    tests: {sorted(tests[p])}")
if bad:
    print(f"feature-pins: {len(bad)} of {len(shared)} shared crates get other features in the test "
          "build; pin them in [dependencies] (see the comment there)")
    sys.exit(1)
print(f"feature-pins: ok, the {len(shared)} crates the build and the tests share have the same features")
PY
