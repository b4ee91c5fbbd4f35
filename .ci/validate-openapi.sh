#!/usr/bin/env bash
# Validate the OpenAPI document against the OpenAPI 3 specification.
# usage: .ci/validate-openapi.sh [SPEC]   (default: openapi/openapi.json)
# Needs .ci/tools.sh to have run.
set -euo pipefail
# shellcheck source=.ci/lib.sh
. "$(dirname "$0")/lib.sh"
cd "$CI_ROOT"

spec=${1:-${OPENAPI_SPEC:-openapi/openapi.json}}
[ -f "$spec" ] || die "no OpenAPI document at $spec"
say "openapi-spec-validator $spec"
"$(tool openapi-spec-validator)" "$spec" || die "$spec is not a valid OpenAPI document (above)"
say "$spec is valid"
