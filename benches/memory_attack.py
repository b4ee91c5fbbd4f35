#!/usr/bin/env python3
"""The combined memory attack of issue 12 against the quayplan release binary. Standard library only.

Starts the server on 127.0.0.1 (only loopback is ever contacted), makes one big result (a plan
sampled at sample_dt_s 0.001, whose samples.csv is about 17 MB), then runs together, for
--duration seconds:

1. methods:   requests whose method is a --method-kb KB token (at most --method-requests of them),
              with a GET /metrics after every 25, whose size is recorded;
2. downloads: --readers threads fetching samples.csv of the big plan back to back;
3. meshes:    --mesh-clients threads posting a valid 200,000-triangle mesh scene (about 7.8 MB);
4. parse:     --parse-clients threads posting 8 MiB bodies of numbers (waypoints, and a mesh
              obstacle of numbers only);
5. a normal planning load: --plan-clients threads posting the default plan and polling it;

while /healthz is probed every 50 ms on a fresh connection and VmRSS sampled every 100 ms. After
the attack the server must still plan the default scene. The peak is the kernel's VmHWM from
/proc/PID/status.

Fails (exit 1) if VmHWM exceeds --bound-mib, /healthz p99 is 100 ms or more, any answer is a 5xx
other than 503, or the final plan does not succeed. Prints one JSON object.

usage: python3 benches/memory_attack.py [--bin target/release/quayplan] [--duration 40]
       [--bound-mib 512] [--short]
"""

import argparse
import http.client
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

HOST = "127.0.0.1"


def pct(values, p):
    if not values:
        return None
    s = sorted(values)
    return s[min(len(s) - 1, round((len(s) - 1) * p))]


def status_of(pid, key):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def thread_times(pid):
    """Per thread kind, seconds on a CPU and seconds runnable but waiting for one (schedstat).

    The async runtime threads are the nice-0 `tokio-rt-worker`s; blocking-pool threads share the
    name but run at nice 10 once they have parsed or formatted anything."""
    out = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            with open(f"/proc/{pid}/task/{tid}/comm") as f:
                comm = f.read().strip()
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                nice = int(f.read().rsplit(")", 1)[1].split()[16])
            with open(f"/proc/{pid}/task/{tid}/schedstat") as f:
                run_ns, wait_ns = (int(v) for v in f.read().split()[:2])
        except (OSError, ValueError, IndexError):
            continue
        kind = "runtime" if comm == "tokio-rt-worker" and nice == 0 else (
            "blocking" if comm == "tokio-rt-worker" else comm)
        k = out.setdefault(kind, {"threads": 0, "cpu_s": 0.0, "runqueue_wait_s": 0.0})
        k["threads"] += 1
        k["cpu_s"] = round(k["cpu_s"] + run_ns / 1e9, 2)
        k["runqueue_wait_s"] = round(k["runqueue_wait_s"] + wait_ns / 1e9, 2)
    return out


def request(port, method, path, body=None, timeout=60.0, read=True):
    """(status, body bytes or None); status 0 on a connection error."""
    conn = http.client.HTTPConnection(HOST, port, timeout=timeout)
    try:
        headers = {}
        if body is not None:
            headers["content-type"] = "application/json"
        conn.request(method, path, body=body, headers=headers)
        r = conn.getresponse()
        data = r.read() if read else None
        return r.status, data
    except (OSError, http.client.HTTPException):
        return 0, None
    finally:
        conn.close()


class Tally:
    def __init__(self):
        self.lock = threading.Lock()
        self.counts = {}

    def add(self, name, status):
        with self.lock:
            d = self.counts.setdefault(name, {})
            d[str(status)] = d.get(str(status), 0) + 1


def mesh_scene(default_scene, n):
    """The default scene plus an n x n-cell plate (2 n^2 triangles) lying on the ground in a corner
    of the volume, clear of the crane and of the route."""
    lo, hi = default_scene["volume"]["min"], default_scene["volume"]["max"]
    x0, y0, z = lo[0] + 1.0, lo[1] + 1.0, lo[2] + 0.3
    size = 4.0
    step = size / n
    verts = [
        [round(x0 + i * step, 6), round(y0 + j * step, 6), z] for j in range(n + 1) for i in range(n + 1)
    ]
    tris = []
    w = n + 1
    for j in range(n):
        for i in range(n):
            a = j * w + i
            tris.append([a, a + 1, a + w])
            tris.append([a + 1, a + w + 1, a + w])
    scene = dict(default_scene)
    scene["obstacles"] = list(default_scene["obstacles"]) + [
        {"type": "mesh", "name": "plate", "vertices": verts, "triangles": tris}
    ]
    return scene


def numbers_body(target_bytes):
    """8 MiB of numbers two ways: too many waypoints, and a mesh of numbers only."""
    k = target_bytes // 30
    wps = ",".join("[1.234567,2.345678,3.456789]" for _ in range(k))
    a = ('{"waypoints": [' + wps + "]}").encode()
    k = target_bytes // 10
    nums = ",".join("1.2345678" for _ in range(k))
    b = ('{"scene": {"obstacles": [{"type": "mesh", "vertices": [' + nums + '], "triangles": []}],'
         ' "vulnerable_points": [], "volume": {"min": [0,0,0], "max": [1,1,1]},'
         ' "safety_margin_m": 1.0}}').encode()
    return [a, b]


def probe_only(port, seconds):
    """`--probe PORT SECONDS`: GET /healthz every 50 ms on a fresh connection; print code,seconds."""
    until = time.monotonic() + seconds
    lines = []
    while time.monotonic() < until and len(lines) < 10_000:
        t = time.monotonic()
        code, _ = request(port, "GET", "/healthz", timeout=5)
        lines.append(f"{code},{time.monotonic() - t:.6f}")
        time.sleep(0.05)
    print("\n".join(lines))


def main():
    if len(sys.argv) == 4 and sys.argv[1] == "--probe":
        probe_only(int(sys.argv[2]), float(sys.argv[3]))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/quayplan")
    ap.add_argument("--port", type=int, default=18383)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--bound-mib", type=float, default=512.0)
    ap.add_argument("--method-kb", type=int, default=60)
    ap.add_argument("--method-requests", type=int, default=8000)
    ap.add_argument("--readers", type=int, default=32)
    ap.add_argument("--mesh-clients", type=int, default=5)
    ap.add_argument("--mesh-cells", type=int, default=316)
    ap.add_argument("--parse-clients", type=int, default=4)
    ap.add_argument("--plan-clients", type=int, default=2)
    ap.add_argument("--short", action="store_true", help="a CI-sized run (about a minute)")
    a = ap.parse_args()
    if a.short:
        a.duration = min(a.duration, 20.0)
        a.method_requests = min(a.method_requests, 2000)
        a.readers = min(a.readers, 16)
    port = a.port
    log = open(os.environ.get("QUAYPLAN_ATTACK_LOG", "/tmp/quayplan-memory-attack.log"), "w")
    env = dict(os.environ, QUAYPLAN_ADDR=f"{HOST}:{port}", QUAYPLAN_WORKERS=str(a.workers))
    server = subprocess.Popen([a.bin, "serve"], env=env, stdout=log, stderr=log)
    failures = []
    out = {"bound_mib": a.bound_mib, "duration_s": a.duration}
    try:
        for _ in range(200):
            if request(port, "GET", "/healthz", timeout=2)[0] == 200:
                break
            time.sleep(0.05)
        else:
            raise SystemExit("the server did not come up")
        out["idle_rss_mib"] = round(status_of(server.pid, "VmRSS") / 2**20, 1)

        # The big result: samples.csv at 1 ms.
        st, data = request(port, "POST", "/v1/plans?wait=60",
                           json.dumps({"method": "uqp", "params": {"sample_dt_s": 0.001}}))
        big = json.loads(data)
        assert big["status"] == "succeeded", big
        csv_path = big["links"]["self"] + "/samples.csv"
        st, data = request(port, "GET", csv_path)
        out["samples_csv_mb"] = round(len(data) / 1e6, 1)
        st, data = request(port, "GET", "/v1/scenes/default")
        scene = json.loads(data)
        mesh_body = json.dumps({"method": "uqp", "scene": mesh_scene(scene, a.mesh_cells)}).encode()
        out["mesh_body_mb"] = round(len(mesh_body) / 1e6, 2)
        out["mesh_triangles"] = 2 * a.mesh_cells ** 2
        parse_bodies = numbers_body(8 * 2**20 - 4096)
        out["warm_rss_mib"] = round(status_of(server.pid, "VmRSS") / 2**20, 1)

        tally = Tally()
        stop_at = time.monotonic() + a.duration
        done = threading.Event()
        health, rss, metrics_sizes, plans_ok = [], [], [], [0]

        # The prober is its own process: in a thread it would wait for the attackers' GIL and
        # measure Python rather than the server.
        prober = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--probe", str(port),
                                   str(a.duration + 5)], stdout=subprocess.PIPE)

        def probe():
            out_text = prober.communicate(timeout=a.duration + 200)[0]
            for line in out_text.decode().split():
                code, secs = line.split(",")
                health.append(float(secs))
                tally.add("healthz", int(code))

        def sampler():
            while not done.is_set():
                v = status_of(server.pid, "VmRSS")
                if v:
                    rss.append(v)
                time.sleep(0.1)

        method_lock = threading.Lock()
        method_sent = [0]
        token = "X" * (a.method_kb * 1000)

        def methods(k):
            while time.monotonic() < stop_at:
                with method_lock:
                    if method_sent[0] >= a.method_requests:
                        return
                    method_sent[0] += 1
                    n = method_sent[0]
                try:
                    with socket.create_connection((HOST, port), timeout=10) as s:
                        s.sendall(f"{token}{k}{n} /v1/plans/x HTTP/1.1\r\nHost: x\r\n"
                                  "Connection: close\r\n\r\n".encode())
                        head = s.recv(64)
                        code = int(head.split()[1]) if head.startswith(b"HTTP/1.1 ") else 0
                except (OSError, ValueError, IndexError):
                    code = 0
                tally.add("methods", code)
                if n % 25 == 0:
                    st, body = request(port, "GET", "/metrics")
                    tally.add("metrics", st)
                    if body is not None:
                        metrics_sizes.append(len(body))

        def reader():
            while time.monotonic() < stop_at:
                s, _ = request(port, "GET", csv_path, timeout=60)
                tally.add("downloads", s)
                if s != 200:
                    time.sleep(0.05)

        def mesher():
            while time.monotonic() < stop_at:
                s, body = request(port, "POST", "/v1/plans", mesh_body, timeout=60)
                tally.add("meshes", s)
                if s == 202:
                    # Cancel the job: the attack is its input, not its planning time.
                    try:
                        request(port, "DELETE", json.loads(body)["links"]["self"])
                    except (ValueError, KeyError, TypeError):
                        pass
                time.sleep(0.05)

        def parser(k):
            body = parse_bodies[k % len(parse_bodies)]
            while time.monotonic() < stop_at:
                s, _ = request(port, "POST", "/v1/plans", body, timeout=60)
                tally.add("parse", s)
                time.sleep(0.02)

        def planner():
            while time.monotonic() < stop_at:
                s, body = request(port, "POST", "/v1/plans?wait=60", json.dumps({"method": "uqp"}))
                tally.add("plans", s)
                if s == 200 and json.loads(body).get("status") == "succeeded":
                    plans_ok[0] += 1
                elif s == 202:
                    time.sleep(0.2)
                else:
                    time.sleep(0.1)

        threads = [threading.Thread(target=probe), threading.Thread(target=sampler)]
        threads += [threading.Thread(target=methods, args=(k,)) for k in range(4)]
        threads += [threading.Thread(target=reader) for _ in range(a.readers)]
        threads += [threading.Thread(target=mesher) for _ in range(a.mesh_clients)]
        threads += [threading.Thread(target=parser, args=(k,)) for k in range(a.parse_clients)]
        threads += [threading.Thread(target=planner) for _ in range(a.plan_clients)]
        started = time.monotonic()
        for t in threads:
            t.daemon = True
            t.start()
        workers = threads[2:]
        for t in workers:
            t.join(timeout=max(1.0, stop_at + 90 - time.monotonic()))
        done.set()
        for t in threads[:2]:
            t.join(timeout=30)
        out["attack_s"] = round(time.monotonic() - started, 1)
        # Where the server's time went: CPU, and time runnable but waiting for a core (a busy
        # machine shows as waiting, a busy server as CPU on the runtime threads).
        out["threads"] = thread_times(server.pid)
        with open("/proc/loadavg") as f:
            out["loadavg"] = f.read().split()[:3]

        # Afterwards: the default scene still plans.
        st, data = request(port, "POST", "/v1/plans?wait=60", json.dumps({"method": "uqp"}))
        after = json.loads(data) if data else {}
        out["plan_after"] = after.get("status")
        if out["plan_after"] != "succeeded":
            failures.append(f"the default plan after the attack: {st} {out['plan_after']}")
        st, data = request(port, "GET", "/metrics")
        text = data.decode() if data else ""
        out["metrics_bytes_after"] = len(text)
        for line in text.splitlines():
            if line.startswith("quayplan_memory_budget_bytes{") or line.startswith(
                    "quayplan_memory_budget_refused_total"):
                k, v = line.rsplit(" ", 1)
                out.setdefault("budget", {})[k] = int(float(v))

        hwm = status_of(server.pid, "VmHWM")
        out["vmhwm_mib"] = round(hwm / 2**20, 1)
        out["rss_after_mib"] = round(status_of(server.pid, "VmRSS") / 2**20, 1)
        out["rss_max_sampled_mib"] = round(max(rss) / 2**20, 1) if rss else None
        out["healthz"] = {
            "n": len(health),
            "p50_ms": round(pct(health, 0.5) * 1e3, 1),
            "p99_ms": round(pct(health, 0.99) * 1e3, 1),
            "max_ms": round(max(health) * 1e3, 1),
        }
        out["metrics_max_bytes"] = max(metrics_sizes) if metrics_sizes else None
        out["plans_succeeded"] = plans_ok[0]
        out["answers"] = tally.counts
        if hwm > a.bound_mib * 2**20:
            failures.append(f"VmHWM {hwm / 2**20:.1f} MiB is above the bound {a.bound_mib} MiB")
        if pct(health, 0.99) >= 0.1:
            failures.append(f"/healthz p99 {pct(health, 0.99) * 1e3:.1f} ms >= 100 ms")
        for name, d in tally.counts.items():
            for code in d:
                c = int(code)
                if c >= 500 and c != 503:
                    failures.append(f"{name}: {d[code]} answers {c}")
        if tally.counts.get("healthz", {}).get("200", 0) != len(health):
            failures.append("a /healthz probe did not answer 200")
        if plans_ok[0] == 0:
            failures.append("no normal plan succeeded during the attack")
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            out["exit_status"] = server.wait(timeout=60)
        except subprocess.TimeoutExpired:
            server.kill()
            out["exit_status"] = "killed"
            failures.append("the server did not stop within 60 s of SIGTERM")
        log.close()
    out["failures"] = failures
    out["ok"] = not failures
    print(json.dumps(out, indent=2))
    sys.exit(0 if not failures else 1)


if __name__ == "__main__":
    main()
