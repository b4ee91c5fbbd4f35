# hadolint configuration for the Dockerfile (.ci/lint-deploy.sh).
# Fail on errors and warnings; info and style findings are printed only.
failure-threshold: warning
# No rule is ignored. Add one only with the reason beside it, e.g.
# ignored:
#   - DL3008  # <why pinning apt versions is wrong here>
ignored: []
# The OCI labels the image must carry (DL3049 when one is missing).
label-schema:
  org.opencontainers.image.title: text
  org.opencontainers.image.description: text
  org.opencontainers.image.source: text
  org.opencontainers.image.licenses: text
  org.opencontainers.image.version: text
  org.opencontainers.image.revision: text
override:
  error:
    - DL3049  # a missing OCI label is a release defect, not a style note
