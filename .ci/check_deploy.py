"""Cross-file checks for deploy/ and docker-compose.yml that no schema can make.

Schemas (kubernetes-validate, docker-compose config) say each file is well
formed; this says the files agree with each other and with the service's
shutdown and sizing rules. Run by .ci/lint-deploy.sh with the tools venv's
python (PyYAML). Prints each check; exits 1 listing every failed one.

usage: python check_deploy.py REPO_ROOT
"""

import pathlib
import sys

import yaml

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".").resolve()
deploy = root / "deploy"
failures = []


def check(ok, what):
    print(f"    {'ok  ' if ok else 'FAIL'} {what}")
    if not ok:
        failures.append(what)


def load_all(path):
    return [d for d in yaml.safe_load_all(path.read_text()) if d is not None]


def cpu(q):
    q = str(q)
    return int(q[:-1]) / 1000 if q.endswith("m") else float(q)


def mebibytes(q):
    q = str(q)
    units = {"Ki": 1 / 1024, "Mi": 1, "Gi": 1024, "k": 1000 / 2**20, "M": 10**6 / 2**20, "G": 10**9 / 2**20}
    for suffix, mul in units.items():
        if q.endswith(suffix):
            return float(q[: -len(suffix)]) * mul
    return float(q) / 2**20


def seconds(s):
    s = str(s)
    for suffix, mul in (("ms", 0.001), ("s", 1), ("m", 60), ("h", 3600)):
        if s.endswith(suffix) and s[: -len(suffix)].replace(".", "").isdigit():
            return float(s[: -len(suffix)]) * mul
    return float(s)


# The kustomization lists exactly the manifests of the base (deploy/ and its
# base/ folder; the overlays in deploy/overlays/ are checked further down).
def resources(kdir):
    """The manifest files a kustomization pulls in, following folder resources."""
    k = yaml.safe_load((kdir / "kustomization.yaml").read_text())
    check(k.get("kind") == "Kustomization", f"{kdir.relative_to(root)}/kustomization.yaml is a Kustomization")
    out = []
    for r in k.get("resources", []):
        p = (kdir / r).resolve()
        if p.is_dir():
            check((p / "kustomization.yaml").is_file(), f"kustomization resource {r} of {kdir.relative_to(root)} is a kustomization")
            out += resources(p)
        else:
            check(p.is_file(), f"kustomization resource {r} exists")
            out.append(p)
    return out


listed = resources(deploy)
listed_rel = [str(p.relative_to(deploy)) for p in listed]
on_disk = sorted(
    str(p.relative_to(deploy))
    for p in list(deploy.rglob("*.yaml")) + list(deploy.rglob("*.yml"))
    if p.name not in ("kustomization.yaml", "kustomization.yml") and "overlays" not in p.relative_to(deploy).parts
)
for p in on_disk:
    check(p in listed_rel, f"{p} is listed in the kustomization's resources")

objs = {}
for r in listed:
    for d in load_all(r):
        objs[d["kind"]] = d
for kind in ("Deployment", "Service", "HorizontalPodAutoscaler", "PodDisruptionBudget"):
    check(kind in objs, f"a {kind} is in the kustomization")
if failures:
    sys.exit(f"\n{len(failures)} check(s) failed")

dep, svc, hpa, pdb = (objs[k] for k in ("Deployment", "Service", "HorizontalPodAutoscaler", "PodDisruptionBudget"))
pod = dep["spec"]["template"]["spec"]
(ctr,) = [c for c in pod["containers"] if c["name"] == "quayplan"]
env = {e["name"]: e.get("value") for e in ctr.get("env", [])}
res = ctr["resources"]

# Sizing: one worker per CPU, and requests == limits (Guaranteed QoS).
check(env.get("QUAYPLAN_WORKERS") is not None, "QUAYPLAN_WORKERS is set explicitly")
if env.get("QUAYPLAN_WORKERS") is not None:
    check(int(env["QUAYPLAN_WORKERS"]) == cpu(res["limits"]["cpu"]), "QUAYPLAN_WORKERS equals the CPU limit")
check(res["requests"] == res["limits"], "requests equal limits (Guaranteed QoS)")
queue = int(env.get("QUAYPLAN_QUEUE", 64))
body = int(env.get("QUAYPLAN_MAX_BODY_BYTES", 8 << 20))
mem = mebibytes(res["limits"]["memory"])
check(queue * body / 2**20 <= mem / 2,
      f"a full queue of maximal bodies ({queue} x {body / 2**20:g} MiB) fits in half the memory limit ({mem:g} MiB)")

# Shutdown: the kubelet's grace covers preStop sleep + the service's grace.
grace = int(env.get("QUAYPLAN_SHUTDOWN_GRACE_S", 20))
pre = ctr.get("lifecycle", {}).get("preStop", {}).get("sleep", {}).get("seconds", 0)
tgps = pod.get("terminationGracePeriodSeconds", 30)
check(pre > 0, "preStop sleeps so endpoints go before SIGTERM")
check(tgps >= pre + grace + 1, f"terminationGracePeriodSeconds {tgps} >= preStop {pre} + shutdown grace {grace} + 1")
check("replicas" not in dep["spec"], "Deployment leaves replicas to the HPA")

# Probes on the endpoints the service defines.
http_port = next(p for p in ctr["ports"] if p["name"] == "http")["containerPort"]
check(env.get("QUAYPLAN_ADDR", "").endswith(f":{http_port}"), "QUAYPLAN_ADDR listens on the container port")
check(ctr["livenessProbe"]["httpGet"]["path"] == "/healthz", "liveness probes /healthz")
check(ctr["readinessProbe"]["httpGet"]["path"] == "/readyz", "readiness probes /readyz")
ann = dep["spec"]["template"]["metadata"].get("annotations", {})
check(ann.get("prometheus.io/scrape") == "true" and ann.get("prometheus.io/path") == "/metrics"
      and ann.get("prometheus.io/port") == str(http_port), "Prometheus scrape annotations point at /metrics")

# Hardening.
psc, csc = pod.get("securityContext", {}), ctr.get("securityContext", {})
check(psc.get("runAsNonRoot") is True and psc.get("runAsUser") == 65532, "pod runs as non-root 65532")
check(psc.get("seccompProfile", {}).get("type") == "RuntimeDefault", "pod seccomp RuntimeDefault")
check(csc.get("readOnlyRootFilesystem") is True, "read-only root filesystem")
check(csc.get("allowPrivilegeEscalation") is False, "no privilege escalation")
check(csc.get("capabilities", {}).get("drop") == ["ALL"], "all capabilities dropped")

# Routing of the async API: affinity outlives a result.
ttl = int(env.get("QUAYPLAN_RESULT_TTL_S", 900))
check(svc["spec"].get("sessionAffinity") == "ClientIP", "Service uses ClientIP affinity")
aff = svc["spec"].get("sessionAffinityConfig", {}).get("clientIP", {}).get("timeoutSeconds", 10800)
check(aff >= ttl + 60, f"affinity timeout {aff} >= result TTL {ttl} + max wait 60")
sel = dep["spec"]["selector"]["matchLabels"]
check(svc["spec"]["selector"] == sel, "Service selects the Deployment's pods")
check(pdb["spec"]["selector"]["matchLabels"] == sel, "PDB selects the Deployment's pods")

# Autoscaling and disruption agree.
check(hpa["spec"]["scaleTargetRef"]["name"] == dep["metadata"]["name"], "HPA targets the Deployment")
check(hpa["spec"]["minReplicas"] >= 2, "HPA keeps at least 2 replicas")
check(pdb["spec"].get("minAvailable", 0) < hpa["spec"]["minReplicas"], "PDB minAvailable below minReplicas (drains can proceed)")
down = hpa["spec"].get("behavior", {}).get("scaleDown", {}).get("stabilizationWindowSeconds", 300)
check(down >= ttl, f"scale-down stabilization {down} >= result TTL {ttl}")

# docker-compose.yml mirrors the same rules on one host.
compose = yaml.safe_load((root / "docker-compose.yml").read_text())
svc_c = compose["services"]["quayplan"]
cenv = svc_c.get("environment", {})
cgrace = int(cenv.get("QUAYPLAN_SHUTDOWN_GRACE_S", 20))
check(seconds(svc_c.get("stop_grace_period", "10s")) > cgrace, "compose stop_grace_period exceeds the shutdown grace")
check(svc_c.get("read_only") is True, "compose: read_only")
check(svc_c.get("cap_drop") == ["ALL"], "compose: cap_drop ALL")
check(str(svc_c.get("user", "")).split(":")[0] not in ("", "0", "root"), "compose: non-root user")
check("healthcheck" in svc_c and "healthcheck" in svc_c["healthcheck"]["test"], "compose: healthcheck runs quayplan healthcheck")
check(svc_c.get("restart") in ("always", "unless-stopped", "on-failure"), "compose: restart policy")

# The Redis overlay: jobs on Redis, so no affinity, Redis with AOF on a volume.
ov = deploy / "overlays" / "redis"
ok = yaml.safe_load((ov / "kustomization.yaml").read_text())
check("../../base" in ok.get("resources", []), "overlays/redis builds on deploy/base")
ov_files = [p for p in ov.glob("*.y*ml") if not p.name.startswith("kustomization")]
for p in ov_files:
    check(p.name in ok.get("resources", []), f"overlays/redis/{p.name} is listed in its kustomization")
patches = {(p.get("target", {}).get("kind")): yaml.safe_load(p.get("patch", "[]")) for p in ok.get("patches", [])}
svc_ops = patches.get("Service") or []
check({"op": "replace", "path": "/spec/sessionAffinity", "value": "None"} in svc_ops
      and {"op": "remove", "path": "/spec/sessionAffinityConfig"} in svc_ops, "overlays/redis: the Service has no session affinity")
dep_env = [o.get("value", {}) for o in (patches.get("Deployment") or []) if o.get("path", "").endswith("/env/-")]
redis_env = {e.get("name"): e.get("value") for e in dep_env}
check(str(redis_env.get("QUAYPLAN_REDIS_URL", "")).startswith("redis://"), "overlays/redis: the replicas get QUAYPLAN_REDIS_URL")
rdocs = {d["kind"]: d for d in load_all(ov / "redis.yaml")}
sts = rdocs.get("StatefulSet", {})
rargs = " ".join(sts.get("spec", {}).get("template", {}).get("spec", {}).get("containers", [{}])[0].get("args", []))
check("--appendonly yes" in rargs, "overlays/redis: Redis keeps an append-only file")
check("--maxmemory-policy noeviction" in rargs, "overlays/redis: Redis never evicts job keys")
check(bool(sts.get("spec", {}).get("volumeClaimTemplates")), "overlays/redis: Redis data on a persistent volume")
url_host = str(redis_env.get("QUAYPLAN_REDIS_URL", "")).split("//")[-1].split(":")[0]
check(rdocs.get("Service", {}).get("metadata", {}).get("name") == url_host, "overlays/redis: QUAYPLAN_REDIS_URL names the Redis Service")
keda = deploy / "overlays" / "redis-keda"
so = {d["kind"]: d for d in load_all(keda / "scaledobject.yaml")}.get("ScaledObject", {})
trig = (so.get("spec", {}).get("triggers") or [{}])[0]
check(trig.get("type") == "redis-streams" and trig.get("metadata", {}).get("stream") == "quayplan:queue"
      and trig.get("metadata", {}).get("consumerGroup") == "workers", "redis-keda: scales on the job stream's backlog")
check(so.get("spec", {}).get("scaleTargetRef", {}).get("name") == dep["metadata"]["name"], "redis-keda: scales the Deployment")

# docker-compose.redis.yml: Redis with AOF and two replicas on it.
rc = yaml.safe_load((root / "docker-compose.redis.yml").read_text())["services"]
reps = [v for k, v in rc.items() if k.startswith("quayplan")]
check(len(reps) == 2, "compose (redis): two quayplan replicas")
check(all(str(v.get("environment", {}).get("QUAYPLAN_REDIS_URL", "")).startswith("redis://redis:") for v in reps),
      "compose (redis): both replicas use the redis service")
check("--appendonly" in rc.get("redis", {}).get("command", []), "compose (redis): Redis keeps an append-only file")
check(all(v.get("read_only") is True and v.get("cap_drop") == ["ALL"] for v in reps), "compose (redis): replicas hardened like the single one")

if failures:
    sys.exit(f"\n{len(failures)} check(s) failed")
print("    all deploy checks passed")
