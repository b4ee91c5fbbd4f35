#!/usr/bin/env bash
# Fails when a dev-dependency switches on a feature of a crate the normal build also uses: then
# `cargo test --release` would rebuild that crate (and everything above it) instead of reusing the
# build of `cargo build --release` (issue 12, newcomer friction). The fix is to pin the feature in
# Cargo.toml's [dependencies] as well.
set -euo pipefail
cd "$(dirname "$0")/.."

features() {
  # One line per package: "name vX.Y.Z|feat,feat", as the resolver unifies them for these edges.
  cargo tree --locked -e "$1" --prefix none -f '{p}|{f}' |
    sed -e 's/ (\*)$//' -e 's/ (proc-macro)//' | grep '|' | sort -u
}

normal=$(mktemp)
dev=$(mktemp)
trap 'rm -f "$normal" "$dev"' EXIT
features normal >"$normal"
features normal,dev >"$dev"

# Packages in both graphs whose feature sets differ.
diff_lines=$(join -t '|' <(sort -t '|' -k1,1 "$normal") <(sort -t '|' -k1,1 "$dev") |
  awk -F '|' '$2 != $3 { printf "  %s\n    build: %s\n    tests: %s\n", $1, $2, $3 }')
shared=$(join -t '|' <(sort -t '|' -k1,1 "$normal") <(sort -t '|' -k1,1 "$dev") | wc -l)
if [ -n "$diff_lines" ]; then
  echo "feature-pins: dev-dependencies change the features of crates the build shares:"
  echo "$diff_lines"
  echo "pin the missing features in [dependencies] (see the comment there)"
  exit 1
fi
echo "feature-pins: ok ($shared shared crates build with the same features for build and tests)"
