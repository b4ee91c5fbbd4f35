# openapi-python-client settings for .ci/clients.sh. It has no parser for image/svg+xml; an SVG is
# text, so read it as text/plain (the only override; every other media type is generated as is).
content_type_overrides:
  image/svg+xml: text/plain
