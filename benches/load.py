#!/usr/bin/env python3
"""Load benchmark for the quayplan HTTP service (issue #4). Standard library only.

Starts the release binary on 127.0.0.1 (or uses --url), then:

1. closed loop, per method: --clients threads each POST /v1/plans?wait=60 with {"method": M}
   back to back for --duration seconds; throughput = succeeded plans per second, latency p50/p99
   of those requests;
2. overload: --overload-clients threads POST {"method": "uqp", "simulate": true} (about 0.15 s of
   work each) without waiting, every --overload-gap-ms, for --overload-duration seconds: the offered
   job rate is many times what the pool finishes; every answer must be 200, 202 or 429 (never 5xx,
   never a dropped connection), and /healthz is probed meanwhile (p50/p99);
   every accepted job is then polled until final (bounded);
3. the server's peak RSS (VmHWM from /proc), SIGTERM, and exit status 0.

Prints one JSON object; exits 1 if any check failed. Every loop is bounded in time and count, and
only 127.0.0.1 is ever contacted.

usage: python3 benches/load.py [--bin target/release/quayplan] [--port 18282] [--workers 2]
                               [--queue 4] [--clients 4] [--duration 15] [--methods uqp,quayplan]
                               [--overload-clients 24] [--overload-duration 10]
"""

import argparse
import http.client
import json
import os
import signal
import subprocess
import sys
import threading
import time
import urllib.parse

MAX_REQUESTS_PER_THREAD = 20_000


def pct(values, p):
    if not values:
        return None
    s = sorted(values)
    return s[min(len(s) - 1, round((len(s) - 1) * p))]


def ms(v):
    return None if v is None else round(v * 1e3, 2)


class Client:
    """One keep-alive connection to 127.0.0.1, reopened after an error."""

    def __init__(self, host, port, timeout=90.0):
        self.host, self.port, self.timeout = host, port, timeout
        self.conn = None

    def request(self, method, path, body=None):
        """(status, parsed JSON or None, seconds); status 0 on a connection error."""
        data = None if body is None else json.dumps(body).encode()
        headers = {"content-type": "application/json"} if data is not None else {}
        t = time.monotonic()
        for attempt in range(2):
            try:
                if self.conn is None:
                    self.conn = http.client.HTTPConnection(self.host, self.port, timeout=self.timeout)
                self.conn.request(method, path, body=data, headers=headers)
                r = self.conn.getresponse()
                raw = r.read()
                try:
                    doc = json.loads(raw) if raw else None
                except ValueError:
                    doc = None
                return r.status, doc, time.monotonic() - t
            except (OSError, http.client.HTTPException):
                if self.conn is not None:
                    self.conn.close()
                self.conn = None
                # A keep-alive connection the server closed: retry once on a fresh one.
                if attempt == 1:
                    return 0, None, time.monotonic() - t
        return 0, None, time.monotonic() - t

    def close(self):
        if self.conn is not None:
            self.conn.close()


def closed_loop(host, port, method, clients, duration):
    """Back-to-back ?wait=60 plans from `clients` threads for `duration` seconds."""
    lock = threading.Lock()
    lat_ok, statuses, job_status, errors = [], {}, {}, []
    stop_at = time.monotonic() + duration

    def run():
        c = Client(host, port)
        for _ in range(MAX_REQUESTS_PER_THREAD):
            if time.monotonic() >= stop_at:
                break
            st, doc, dt = c.request("POST", "/v1/plans?wait=60", {"method": method})
            js = (doc or {}).get("status") if st == 200 else None
            with lock:
                statuses[st] = statuses.get(st, 0) + 1
                if js is not None:
                    job_status[js] = job_status.get(js, 0) + 1
                if js == "succeeded":
                    lat_ok.append(dt)
                elif js == "failed" and len(errors) < 3:
                    errors.append(((doc or {}).get("error") or {}).get("detail"))
        c.close()

    started = time.monotonic()
    threads = [threading.Thread(target=run, daemon=True) for _ in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(duration + 120)
    elapsed = time.monotonic() - started
    ok = job_status.get("succeeded", 0)
    return {
        "method": method,
        "clients": clients,
        "seconds": round(elapsed, 2),
        "answers_by_status": {str(k): v for k, v in sorted(statuses.items())},
        "jobs_by_status": dict(sorted(job_status.items())),
        "plans_per_s": round(ok / elapsed, 2) if elapsed > 0 else None,
        "latency_ms": {"p50": ms(pct(lat_ok, 0.5)), "p99": ms(pct(lat_ok, 0.99)), "max": ms(max(lat_ok, default=None))},
        "works": ok > 0 and job_status.get("failed", 0) == 0,
        "first_errors": errors,
    }


def overload(host, port, clients, duration, gap_s):
    """Open loop: POST without waiting from many threads; probe /healthz meanwhile."""
    lock = threading.Lock()
    statuses, accepted = {}, []
    stop_at = time.monotonic() + duration
    body = {"method": "uqp", "simulate": True}

    def run():
        c = Client(host, port)
        for _ in range(MAX_REQUESTS_PER_THREAD):
            if time.monotonic() >= stop_at:
                break
            st, doc, _ = c.request("POST", "/v1/plans", body)
            with lock:
                statuses[st] = statuses.get(st, 0) + 1
                if st in (200, 202) and doc and "links" in doc:
                    accepted.append(doc["links"]["self"])
            time.sleep(gap_s)
        c.close()

    probes = []

    def probe():
        c = Client(host, port, timeout=10)
        for _ in range(MAX_REQUESTS_PER_THREAD):
            if time.monotonic() >= stop_at:
                break
            st, _, dt = c.request("GET", "/healthz")
            probes.append((st, dt))
            time.sleep(0.02)
        c.close()

    started = time.monotonic()
    threads = [threading.Thread(target=run, daemon=True) for _ in range(clients)]
    threads.append(threading.Thread(target=probe, daemon=True))
    for t in threads:
        t.start()
    for t in threads:
        t.join(duration + 120)
    offered_s = time.monotonic() - started

    # Every accepted job ends (bounded: 120 s in all).
    ends, c = {}, Client(host, port)
    deadline = time.monotonic() + 120
    for url in accepted:
        final = None
        while time.monotonic() < deadline:
            st, doc, _ = c.request("GET", url)
            s = (doc or {}).get("status")
            if st == 200 and s not in ("queued", "running"):
                final = s
                break
            time.sleep(0.05)
        ends[final or "unfinished"] = ends.get(final or "unfinished", 0) + 1
    drained_s = time.monotonic() - started
    c.close()
    lat = [dt for st, dt in probes if st == 200]
    total = sum(statuses.values())
    n_ok = ends.get("succeeded", 0)
    return {
        "clients": clients,
        "gap_ms": round(gap_s * 1e3, 1),
        "seconds": round(offered_s, 2),
        "posts": total,
        "offered_jobs_per_s": round(total / offered_s, 1),
        "finished_jobs_per_s": round(n_ok / drained_s, 1),
        "answers_by_status": {str(k): v for k, v in sorted(statuses.items())},
        "accepted_jobs_ended": dict(sorted(ends.items())),
        "healthz": {
            "probes": len(probes),
            "failed": sum(1 for st, _ in probes if st != 200),
            "p50_ms": ms(pct(lat, 0.5)),
            "p99_ms": ms(pct(lat, 0.99)),
            "max_ms": ms(max(lat, default=None)),
        },
        "only_200_202_429": all(k in (200, 202, 429) for k in statuses),
    }


def wait_healthy(host, port, proc, seconds=30):
    deadline = time.monotonic() + seconds
    c = Client(host, port, timeout=2)
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            return False
        st, _, _ = c.request("GET", "/healthz")
        if st == 200:
            c.close()
            return True
        time.sleep(0.2)
    return False


def vm_hwm_kb(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default="target/release/quayplan")
    ap.add_argument("--url", help="an already running server on 127.0.0.1 (then --bin is not started)")
    ap.add_argument("--port", type=int, default=18282)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--queue", type=int, default=4)
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--duration", type=float, default=15.0)
    ap.add_argument("--methods", default="uqp,quayplan")
    ap.add_argument("--overload-clients", type=int, default=24)
    ap.add_argument("--overload-duration", type=float, default=10.0)
    ap.add_argument("--overload-gap-ms", type=float, default=50.0)
    a = ap.parse_args()
    a.duration = min(a.duration, 300.0)
    a.overload_duration = min(a.overload_duration, 300.0)

    proc = None
    if a.url:
        u = urllib.parse.urlparse(a.url)
        host, port = u.hostname, u.port or 80
        if host not in ("127.0.0.1", "localhost"):
            sys.exit("only loopback targets are allowed")
    else:
        host, port = "127.0.0.1", a.port
        env = dict(
            os.environ,
            QUAYPLAN_ADDR=f"{host}:{port}",
            QUAYPLAN_WORKERS=str(a.workers),
            QUAYPLAN_QUEUE=str(a.queue),
            QUAYPLAN_JOB_TIMEOUT_S="60",
            QUAYPLAN_SHUTDOWN_GRACE_S="10",
            QUAYPLAN_LOG="json",
        )
        probe = Client(host, port, timeout=1)
        if probe.request("GET", "/healthz")[0] != 0:
            sys.exit(f"something already answers on {host}:{port}; pick --port")
        proc = subprocess.Popen([a.bin, "serve"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    out = {"server": {"workers": a.workers, "queue": a.queue, "binary": None if a.url else a.bin}}
    ok = True
    try:
        if not wait_healthy(host, port, proc):
            sys.exit("the server did not answer /healthz within 30 s")
        out["closed_loop"] = [closed_loop(host, port, m, a.clients, a.duration) for m in a.methods.split(",") if m]
        ov = overload(host, port, a.overload_clients, a.overload_duration, a.overload_gap_ms / 1e3)
        out["overload"] = ov
        ok &= ov["only_200_202_429"] and ov["healthz"]["failed"] == 0
        ok &= ov["accepted_jobs_ended"].get("unfinished", 0) == 0
        ok &= all(not any(s.startswith("5") or s == "0" for s in r["answers_by_status"]) for r in out["closed_loop"])
        if proc is not None:
            rss = vm_hwm_kb(proc.pid)
            out["server"]["peak_rss_kb"] = rss
            # The bound the README states: 512 MiB, the deployment's memory limit.
            out["server"]["peak_rss_under_512_mib"] = rss is not None and rss < 512 * 1024
            ok &= out["server"]["peak_rss_under_512_mib"]
    finally:
        if proc is not None:
            proc.send_signal(signal.SIGTERM)
            try:
                rc = proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                rc = "killed after 30 s"
            out["server"]["exit_status_after_sigterm"] = rc
            ok &= rc == 0
    out["ok"] = bool(ok)
    print(json.dumps(out, indent=2))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
