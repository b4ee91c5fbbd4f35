# openapi-python-client settings for .ci/clients.sh. It has no parser for image/svg+xml; an SVG is
# text, so read it as text/plain. Nor for the KMZ: a zip, read as bytes (a File); it is the exports'
# first media type, so the client returns every export as bytes, which a download is. The fleet's
# zip likewise. Every other media type is generated as is.
content_type_overrides:
  image/svg+xml: text/plain
  application/vnd.google-earth.kmz: application/octet-stream
  application/zip: application/octet-stream
