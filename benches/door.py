#!/usr/bin/env python3
"""What the door costs (issue 12): the same release binary with API keys off and on.

For each configuration (keys off; keys on, requests with a valid bearer key; keys on, requests
without a key, i.e. answered 401 by the gate) it starts `quayplan serve` on 127.0.0.1, then
1. sends --requests sequential keep-alive GETs of /v1/scenes/default (JSON, every layer of the
   door on the way) and reports requests per second and latency p50/p99;
2. (not for the 401 case) runs --plan-clients threads of back-to-back POST /v1/plans?wait=60
   {"method": "uqp"} for --plan-duration seconds and reports succeeded plans per second.
Prints one JSON object. Only 127.0.0.1 is contacted; every loop is bounded.

usage: python3 benches/door.py [--bin target/release/quayplan] [--port 18383] [--requests 2000]
                               [--plan-clients 2] [--plan-duration 10] [--workers 2]
"""

import argparse
import http.client
import json
import os
import subprocess
import sys
import threading
import time

KEY = "bench-5f0c2d9e7b1a4c38a41e"


def pct(values, p):
    if not values:
        return None
    v = sorted(values)
    return v[min(len(v) - 1, int(round(p / 100 * (len(v) - 1))))]


def wait_up(port, deadline_s=30):
    t0 = time.time()
    while time.time() - t0 < deadline_s:
        try:
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
            c.request("GET", "/healthz")
            if c.getresponse().status == 200:
                return True
        except OSError:
            time.sleep(0.1)
    return False


def gets(port, n, headers, expect):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    lat, bad = [], 0
    t0 = time.perf_counter()
    for _ in range(n):
        s = time.perf_counter()
        c.request("GET", "/v1/scenes/default", headers=headers)
        r = c.getresponse()
        r.read()
        lat.append(time.perf_counter() - s)
        bad += r.status != expect
    dt = time.perf_counter() - t0
    return {
        "requests": n,
        "unexpected_status": bad,
        "rps": round(n / dt, 1),
        "p50_ms": round(pct(lat, 50) * 1e3, 3),
        "p99_ms": round(pct(lat, 99) * 1e3, 3),
    }


def plans(port, clients, duration_s, headers):
    done = [0] * clients
    failed = [0] * clients
    stop = time.time() + duration_s

    def loop(i):
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=90)
        body = json.dumps({"method": "uqp"})
        h = dict(headers, **{"Content-Type": "application/json"})
        for _ in range(10_000):
            if time.time() >= stop:
                break
            c.request("POST", "/v1/plans?wait=60", body=body, headers=h)
            r = c.getresponse()
            r.read()
            if r.status == 200:
                done[i] += 1
            else:
                failed[i] += 1

    t0 = time.time()
    ts = [threading.Thread(target=loop, args=(i,)) for i in range(clients)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    dt = time.time() - t0
    return {
        "plans": sum(done),
        "failed": sum(failed),
        "plans_per_s": round(sum(done) / dt, 2),
    }


def run(args, env_keys, headers, expect, with_plans):
    env = dict(os.environ)
    env.pop("QUAYPLAN_API_KEYS", None)
    if env_keys:
        env["QUAYPLAN_API_KEYS"] = env_keys
    env["RUST_LOG"] = "warn"
    p = subprocess.Popen(
        [args.bin, "serve", "--addr", f"127.0.0.1:{args.port}", "--workers", str(args.workers)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        if not wait_up(args.port):
            return {"error": "server did not start"}
        out = {"gets": gets(args.port, args.requests, headers, expect)}
        if with_plans:
            out["plans"] = plans(args.port, args.plan_clients, args.plan_duration, headers)
        return out
    finally:
        p.terminate()
        p.wait(timeout=60)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/quayplan")
    ap.add_argument("--port", type=int, default=18383)
    ap.add_argument("--requests", type=int, default=2000)
    ap.add_argument("--plan-clients", type=int, default=2)
    ap.add_argument("--plan-duration", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    auth = {"Authorization": f"Bearer {KEY}"}
    res = {
        "keys_off": run(args, None, {}, 200, True),
        "keys_on_valid_key": run(args, KEY, auth, 200, True),
        "keys_on_no_key_401": run(args, KEY, {}, 401, False),
    }
    print(json.dumps(res, indent=2))
    ok = all("error" not in v and v["gets"]["unexpected_status"] == 0 for v in res.values())
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
