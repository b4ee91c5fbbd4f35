#!/usr/bin/env python3
"""A stand-in for `quayplan serve`, for testing .ci/smoke.sh without the real binary.

Listens on QUAYPLAN_ADDR (host:port) and answers:
  GET  /healthz               200 ok
  POST /v1/plans              202 {"id": "job-1"} with Location: /v1/plans/job-1
  GET  /v1/plans/job-1[?...]  200 {"id": "job-1", "status": "succeeded"}
  GET  /slow                  answers after 30 s (to test curl's time bound)
  anything else               404
SIGTERM stops it with exit status SELFTEST_EXIT_ON_TERM (0). With
SELFTEST_NO_LISTEN=1 it never opens its port (a server that never gets ready).
"""

import json
import os
import signal
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


class Handler(BaseHTTPRequestHandler):
    def reply(self, code, body, headers=()):
        data = body.encode() if isinstance(body, str) else json.dumps(body).encode()
        self.send_response(code)
        for k, v in headers:
            self.send_header(k, v)
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def do_GET(self):
        path = self.path.split("?", 1)[0]
        if path == "/healthz":
            self.reply(200, "ok\n")
        elif path == "/slow":
            time.sleep(30)
            self.reply(200, "late\n")
        elif path == "/v1/plans/job-1":
            self.reply(200, {"id": "job-1", "status": "succeeded"})
        else:
            self.reply(404, {"title": "not found"})

    def do_POST(self):
        self.rfile.read(int(self.headers.get("Content-Length") or 0))
        if self.path == "/v1/plans":
            self.reply(202, {"id": "job-1"}, [("Location", "/v1/plans/job-1")])
        else:
            self.reply(404, {"title": "not found"})

    def log_message(self, fmt, *args):
        sys.stderr.write("selftest-server: " + fmt % args + "\n")


def main():
    if sys.argv[1:2] != ["serve"]:
        sys.exit(f"usage: {sys.argv[0]} serve")
    code = int(os.environ.get("SELFTEST_EXIT_ON_TERM", "0"))
    if os.environ.get("SELFTEST_NO_LISTEN") == "1":
        signal.signal(signal.SIGTERM, lambda *_: sys.exit(code))
        while True:
            time.sleep(1)
    host, port = os.environ["QUAYPLAN_ADDR"].rsplit(":", 1)
    ThreadingHTTPServer.daemon_threads = True  # a pending /slow must not hold up the exit
    server = ThreadingHTTPServer((host, int(port)), Handler)
    signal.signal(signal.SIGTERM, lambda *_: threading.Thread(target=server.shutdown).start())
    print(f"selftest-server: listening on {host}:{port}", file=sys.stderr, flush=True)
    server.serve_forever()
    server.server_close()
    print("selftest-server: stopped", file=sys.stderr, flush=True)
    sys.exit(code)


if __name__ == "__main__":
    main()
