#!/bin/sh
# Create placeholder sources for every build target Cargo.toml names, so that a
# manifest-only copy of the crate (Cargo.toml + Cargo.lock) is a valid package
# and `cargo build` can compile and cache the dependencies in their own image
# layer. The Dockerfile deletes the placeholders before the real sources arrive.
#
# Covers src/lib.rs, src/main.rs and every [[bin]], [[bench]], [[test]] and
# [[example]] table (its `path`, or cargo's default path for its `name`), so a
# new target added to Cargo.toml needs no Dockerfile change.
set -eu
manifest=${1:-Cargo.toml}
[ -f "$manifest" ] || { echo "stub-targets: no $manifest" >&2; exit 1; }

stub() {
  mkdir -p "$(dirname "$1")"
  [ -e "$1" ] || { echo "stub-targets: $1"; printf 'fn main() {}\n' >"$1"; }
}

mkdir -p src
[ -e src/lib.rs ] || { echo "stub-targets: src/lib.rs"; : >src/lib.rs; }
stub src/main.rs

# Print "kind name path" for each target table; path is empty when not given.
awk '
  function flush() { if (kind != "") print kind, (name == "" ? "-" : name), (path == "" ? "-" : path); kind = "" }
  /^[[:space:]]*\[\[(bin|bench|test|example)\]\][[:space:]]*$/ {
    flush(); kind = $0; gsub(/[][[:space:]]/, "", kind); name = ""; path = ""; next
  }
  /^[[:space:]]*\[/ { flush(); next }
  kind != "" && /^[[:space:]]*(name|path)[[:space:]]*=/ {
    key = $0; sub(/=.*/, "", key); gsub(/[[:space:]]/, "", key)
    val = $0; sub(/^[^=]*=[[:space:]]*"/, "", val); sub(/".*$/, "", val)
    if (key == "name") name = val; else path = val
  }
  END { flush() }
' "$manifest" | while read -r kind name path; do
  if [ "$path" = "-" ]; then
    case $kind in
      bin) path="src/bin/$name.rs" ;;
      bench) path="benches/$name.rs" ;;
      test) path="tests/$name.rs" ;;
      example) path="examples/$name.rs" ;;
    esac
  fi
  stub "$path"
done
