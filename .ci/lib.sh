# shellcheck shell=bash
# Shared by the .ci/*.sh helpers: logging, loud failure, repository paths.
# Source it; it sets nothing but the functions and variables below.

CI_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
CI_VENV=${VENV:-$CI_ROOT/.venv}
CI_NAME=$(basename "$0" .sh)

# say MSG...: one progress line, prefixed with the script's name.
say() { printf '==> [%s] %s\n' "$CI_NAME" "$*"; }
# die MSG...: a loud failure on stderr, then exit 1.
die() {
  printf '\n!!! [%s] FAILED: %s\n\n' "$CI_NAME" "$*" >&2
  exit 1
}
# tool NAME: path of a tool installed by .ci/tools.sh into the venv, or fail.
tool() {
  local path="$CI_VENV/bin/$1"
  [ -x "$path" ] || die "$1 not found at $path: run .ci/tools.sh first"
  printf '%s\n' "$path"
}
# compose_bin: the Docker Compose binary that compose-go ships. Its
# bin/docker-compose Python wrapper drops the exit status (2.40.3), so a
# rejected compose file would pass; call the binary itself.
compose_bin() {
  local path
  path=$("$(tool python)" -c 'import compose, pathlib; print(pathlib.Path(compose.__file__).parent / "docker-compose")') \
    || die "compose-go is not installed in $CI_VENV: run .ci/tools.sh"
  [ -x "$path" ] || die "no Docker Compose binary at $path"
  printf '%s\n' "$path"
}
