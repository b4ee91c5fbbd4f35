#!/usr/bin/env bash
# Lint and validate the container and deployment files:
#   1. hadolint on the Dockerfile (.hadolint.yaml: fails on warnings and errors);
#   2. shellcheck on the CI and image helper scripts;
#   3. kubernetes-validate --strict on every manifest in deploy/, against the
#      oldest Kubernetes the manifests support (1.30: preStop sleep action) and
#      the newest the tool knows; and on `kubectl kustomize deploy/` output
#      when kubectl is installed;
#      The overlays (deploy/overlays/redis, .../redis-keda) are rendered too;
#      the KEDA ScaledObject is a custom resource the schemas do not know, so
#      it is checked by step 5 only;
#   4. docker-compose.yml and docker-compose.redis.yml: YAML, then
#      `docker-compose config` (Compose v2);
#   5. .ci/check_deploy.py: the files agree with each other (grace periods,
#      workers vs CPU, probes, affinity vs result TTL...).
# Needs .ci/tools.sh to have run. Env: K8S_VERSIONS (default "1.30.0 1.37.0").
set -euo pipefail
# shellcheck source=.ci/lib.sh
. "$(dirname "$0")/lib.sh"
cd "$CI_ROOT"

K8S_VERSIONS=${K8S_VERSIONS:-1.30.0 1.37.0}
HADOLINT=$(tool hadolint)
KV=$(tool kubernetes-validate)
COMPOSE=$(compose_bin)
PY=$(tool python)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

say "1/5 hadolint Dockerfile"
"$HADOLINT" --no-color --config .hadolint.yaml Dockerfile || die "hadolint found problems in Dockerfile (above)"
say "    Dockerfile clean"

say "2/5 shellcheck .ci/*.sh deploy/docker/*.sh"
command -v shellcheck >/dev/null || die "shellcheck not installed: run .ci/tools.sh"
shopt -s nullglob
scripts=(.ci/*.sh deploy/docker/*.sh)
shellcheck -x "${scripts[@]}" || die "shellcheck found problems (above)"
say "    ${#scripts[@]} scripts clean"

say "3/5 kubernetes-validate --strict (Kubernetes ${K8S_VERSIONS// /, })"
manifests=()
while IFS= read -r f; do manifests+=("$f"); done < <(
  find deploy -type f \( -name '*.yaml' -o -name '*.yml' \) ! -name 'kustomization.y*ml' \
    ! -path 'deploy/overlays/redis-keda/*' | sort)
[ ${#manifests[@]} -gt 0 ] || die "no manifests found in deploy/"
if command -v kubectl >/dev/null 2>&1; then
  say "    kubectl kustomize deploy/ > rendered.yaml"
  kubectl kustomize deploy/ >"$tmp/rendered.yaml" || die "kubectl kustomize deploy/ failed"
  manifests+=("$tmp/rendered.yaml")
  say "    kubectl kustomize deploy/overlays/redis/ > rendered-redis.yaml"
  kubectl kustomize deploy/overlays/redis/ >"$tmp/rendered-redis.yaml" || die "kubectl kustomize deploy/overlays/redis/ failed"
  manifests+=("$tmp/rendered-redis.yaml")
  kubectl kustomize deploy/overlays/redis-keda/ >/dev/null || die "kubectl kustomize deploy/overlays/redis-keda/ failed"
else
  say "    kubectl not installed: the kustomization is checked by step 5 only"
fi
for v in $K8S_VERSIONS; do
  "$KV" --strict -k "$v" "${manifests[@]}" || die "kubernetes-validate ($v) rejected a manifest (above)"
done

say "4/5 docker-compose.yml docker-compose.redis.yml"
for f in docker-compose.yml docker-compose.redis.yml; do
  "$PY" -c 'import sys, yaml; yaml.safe_load(open(sys.argv[1]))' "$f" \
    || die "$f is not valid YAML"
  "$COMPOSE" -f "$f" config --quiet || die "docker-compose config rejected $f (above)"
  say "    $f valid (Compose $("$COMPOSE" version --short))"
done

say "5/5 cross-file deploy checks"
"$PY" .ci/check_deploy.py . || die "deploy checks failed (above)"

say "all deploy lint passed"
