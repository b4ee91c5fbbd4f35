#!/usr/bin/env python3
"""Check a mission's downloads with independent code (run by .ci/fleet-exports.sh).

usage: check_fleet_exports.py DIR

DIR holds job.json (GET /v1/missions/{id}), scene.json (the scene planned, with geo_origin),
fleet.zip, intents.json, and per sortie k a folder sortie-K/ with the six plan exports of
GET /v1/missions/{id}/sorties/{k}/exports/{name}. Checks, failing on the first violation:
  - every sortie's exports pass check_exports.py's checks of a plan (pymavlink, the QGC plan
    format, WPML, GeoJSON schema, pyproj round trips), with the drone's pad as start and end;
  - fleet.zip holds manifest.json, whose sorties match the mission (drone, index, depart_s,
    land_s, absolute times = start_time + seconds), and every file it lists, byte for byte the
    sortie's own export;
  - intents.json: one operational intent per sortie, every volume in the ASTM F3548-21 shape
    (W84 / M altitudes, RFC3339 times in Z), polygons of >= 3 distinct vertices, the first not
    repeated at the end, no crossing edges, non-zero area; lower < upper and start < end;
  - every trajectory point of every sortie, sampled at 0.1 s of mission time (hovering for the
    dwell at each inspected point), lies with its whole buffer disc (buffer_m across, buffer_m up
    and down) inside one of that sortie's volumes whose time window holds that instant.
Positions go through pyproj (check_exports.Frame), the polynomial through check_exports.Trajectory.
"""
import bisect
import datetime as dt
import json
import math
import os
import sys
import zipfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import check_exports as ce  # noqa: E402
import numpy as np  # noqa: E402


def seg_dist(p, a, b):
    """Distance of one point to the segment a-b."""
    return float(ce.seg_dists(np.asarray([p], float), a, b)[0])


NAMES = ["mission.plan", "mission.waypoints", "wayline.kmz", "route.geojson", "route.kml", "setpoints.csv"]
ZIP_NAMES = ["mission.plan", "mission.waypoints", "wayline.kmz"]
EPOCH = dt.datetime(1970, 1, 1, tzinfo=dt.timezone.utc)
# Edges in degrees are straight in lat/lng, not in the local plane: allowance, metres.
EDGE_TOL_M = 5e-3


def fail(msg):
    print(f"!!! check_fleet_exports: {msg}", file=sys.stderr)
    sys.exit(1)


def rfc3339(v):
    if not isinstance(v, str) or not v.endswith("Z"):
        fail(f"time {v!r} is not RFC 3339 in UTC (Z)")
    try:
        return dt.datetime.fromisoformat(v.replace("Z", "+00:00"))
    except ValueError as e:
        fail(f"time {v!r}: {e}")


def seconds(t):
    return (t - EPOCH).total_seconds()


def check_sortie_files(d, job, scene):
    """Each sortie's six exports, checked as a plan's with the pad as the scene's start and end;
    every check of check_exports.py fails here as it does there."""
    ce.fail = lambda msg: fail(f"check_exports: {msg}")
    for k, s in enumerate(job["result"]["sorties"]):
        sd = os.path.join(d, f"sortie-{k}")
        sc = dict(scene, start=s["base"], end=s["base"])
        json.dump(sc, open(os.path.join(sd, "scene.json"), "w"))
        json.dump({"result": s["plan"]}, open(os.path.join(sd, "job.json"), "w"))
        print(f"  sortie {k} ({s['drone']} #{s['index']}):")
        ce.main(sd)


def check_zip(d, job):
    res = job["result"]
    z = zipfile.ZipFile(os.path.join(d, "fleet.zip"))
    if z.testzip() is not None:
        fail("fleet.zip has a corrupt member")
    m = json.loads(z.read("manifest.json"))
    if m["mission_id"] != job["id"]:
        fail(f"manifest mission_id {m['mission_id']} is not {job['id']}")
    if m.get("start_time") != res.get("start_time"):
        fail(f"manifest start_time {m.get('start_time')} is not the mission's {res.get('start_time')}")
    if len(m["sorties"]) != len(res["sorties"]):
        fail(f"manifest lists {len(m['sorties'])} sorties, the mission has {len(res['sorties'])}")
    start = rfc3339(res["start_time"]) if res.get("start_time") else None
    for k, (e, s) in enumerate(zip(m["sorties"], res["sorties"])):
        for key in ["drone", "index", "depart_s", "land_s"]:
            if e[key] != s[key]:
                fail(f"manifest sortie {k}: {key} {e[key]} is not {s[key]}")
        for key, sec in [("depart_time", s["depart_s"]), ("land_time", s["land_s"])]:
            if start is None:
                if e.get(key) is not None:
                    fail(f"manifest sortie {k}: {key} without a start_time")
            elif abs((rfc3339(e[key]) - start).total_seconds() - sec) > 5e-4:
                fail(f"manifest sortie {k}: {key} {e[key]} is not start_time + {sec} s")
        if sorted(e["files"]) != sorted(ZIP_NAMES):
            fail(f"manifest sortie {k}: files {sorted(e['files'])}")
        for name, path in e["files"].items():
            if ".." in path.split("/") or path.startswith("/"):
                fail(f"unsafe path {path}")
            want = open(os.path.join(d, f"sortie-{k}", name), "rb").read()
            if z.read(path) != want:
                fail(f"{path} in fleet.zip is not sortie {k}'s {name}")
    print(f"  fleet.zip: manifest matches {len(res['sorties'])} sorties, {len(z.namelist())} members")


def segments_cross(a, b, c, d):
    def orient(p, q, r):
        v = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
        return (v > 0) - (v < 0)
    return orient(a, b, c) * orient(a, b, d) < 0 and orient(c, d, a) * orient(c, d, b) < 0


def valid_ring(ring, what):
    n = len(ring)
    if n < 3:
        fail(f"{what}: {n} vertices")
    if len(set(ring)) != n:
        fail(f"{what}: repeated vertices (the ring must not close on a copy of its first)")
    area = sum(ring[i][0] * ring[(i + 1) % n][1] - ring[(i + 1) % n][0] * ring[i][1] for i in range(n)) / 2
    if area <= 0:
        fail(f"{what}: not counter-clockwise or zero area ({area})")
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            if segments_cross(ring[i], ring[(i + 1) % n], ring[j], ring[(j + 1) % n]):
                fail(f"{what}: edges {i} and {j} cross")


def inside_with_margin(ring, p, r):
    """p inside the planar ring (ray casting) and at least r from every edge."""
    x, y = p
    odd = False
    n = len(ring)
    for i in range(n):
        (x1, y1), (x2, y2) = ring[i], ring[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            odd = not odd
        if seg_dist((x, y, 0), (x1, y1, 0), (x2, y2, 0)) < r:
            return False
    return odd


def mission_samples(s):
    """(mission time, local position) every 0.1 s of the sortie's flight, hovering for the dwell
    at each inspected point's closest approach (the sortie's duration less its trajectory)."""
    traj = ce.Trajectory(s["plan"]["trajectory"]["segments"])
    times = {i["id"]: i["time_s"] for i in s["plan"]["inspections"]}
    passages = sorted(times[p] for p in s["points"] if p in times)
    passages += [traj.duration] * (len(s["points"]) - len(passages))
    extra = max(0.0, s["land_s"] - s["depart_s"] - traj.duration)
    dwell = extra / len(passages) if passages else 0.0
    # Mission-time starts and ends of the hovers.
    hover = [(p + k * dwell, p + (k + 1) * dwell, p) for k, p in enumerate(passages)]
    out = []
    n = int(math.floor((s["land_s"] - s["depart_s"]) / 0.1 + 1e-9))
    for k in range(n + 1):
        t = min(k * 0.1, s["land_s"] - s["depart_s"])
        done = bisect.bisect_right([h[1] for h in hover], t)
        if done < len(hover) and t >= hover[done][0]:
            tau = hover[done][2]
        else:
            tau = t - done * dwell
        out.append((s["depart_s"] + t, traj.at(tau)))
    return out


def check_intents(d, job, scene):
    res = job["result"]
    doc = json.load(open(os.path.join(d, "intents.json")))
    f = ce.Frame(scene["geo_origin"])
    relative = res.get("start_time") is None
    if doc["relative"] != relative or doc["start_time"] != res.get("start_time"):
        fail(f"intents: relative {doc['relative']}, start_time {doc['start_time']}")
    start = EPOCH if relative else rfc3339(res["start_time"])
    intents = doc["operational_intents"]
    if len(intents) != len(res["sorties"]):
        fail(f"intents: {len(intents)} intents for {len(res['sorties'])} sorties")
    c, sn = math.cos(f.b), math.sin(f.b)
    # An origin given above mean sea level is put on the ellipsoid by each side's own EGM96: they
    # agree within 0.2 m (check_exports.py), so the heights may differ by that much.
    vtol = 0.2 if scene["geo_origin"].get("alt_ref", "ellipsoid") == "msl" else 1e-6

    def geodetic(p):
        # local -> topocentric ENU (undo the bearing) -> WGS84, through pyproj.
        e, n = p[0] * c + p[1] * sn, -p[0] * sn + p[1] * c
        lon, lat, h = f.t.transform(e, n, p[2], direction="INVERSE")
        return lat, lon, h

    volumes = 0
    points = 0
    for k, (it, s) in enumerate(zip(intents, res["sorties"])):
        if it["sortie"] != k or it["drone"] != s["drone"] or it["index"] != s["index"]:
            fail(f"intent {k} names sortie {it['sortie']} of {it['drone']} #{it['index']}")
        buf = it["buffer_m"]
        if not buf >= 0:
            fail(f"intent {k}: buffer_m {buf}")
        vols = []
        for j, v in enumerate(it["volumes"]):
            what = f"sortie {k} volume {j}"
            vol = v["volume"]
            lo, hi = vol["altitude_lower"], vol["altitude_upper"]
            for a in (lo, hi):
                if a["reference"] != "W84" or a["units"] != "M":
                    fail(f"{what}: altitude {a}")
            if not lo["value"] < hi["value"]:
                fail(f"{what}: lower {lo['value']} not below upper {hi['value']}")
            for key in ("time_start", "time_end"):
                if v[key]["format"] != "RFC3339":
                    fail(f"{what}: {key} format {v[key]['format']}")
            t0, t1 = rfc3339(v["time_start"]["value"]), rfc3339(v["time_end"]["value"])
            if not t0 < t1:
                fail(f"{what}: start {t0} not before end {t1}")
            ring = [(p["lng"], p["lat"]) for p in vol["outline_polygon"]["vertices"]]
            if any(not (-90 <= la <= 90 and -180 <= ln <= 180) for ln, la in ring):
                fail(f"{what}: a vertex out of range")
            # Unwrapped across the antimeridian, around the first vertex.
            ring = [(ln if abs(ln - ring[0][0]) <= 180 else ln - 360 * math.copysign(1, ln - ring[0][0]), la)
                    for ln, la in ring]
            valid_ring(ring, what)
            vols.append(((t0 - start).total_seconds(), (t1 - start).total_seconds(), ring, lo["value"], hi["value"]))
            volumes += 1
        for t, p in mission_samples(s):
            lat, lon, h = geodetic(p)
            ok = False
            for t0, t1, ring, lo, hi in vols:
                if not (t0 <= t + 1e-6 and t - 1e-6 <= t1 and lo <= h - buf + vtol and h + buf - vtol <= hi):
                    continue
                # The ring in local metres at the point's height (pyproj), the point with it.
                lon0 = ring[0][0]
                loc = [f.local(la, ln, h)[:2] for ln, la in ring]
                q = f.local(lat, lon if abs(lon - lon0) <= 180 else lon - 360 * math.copysign(1, lon - lon0), h)[:2]
                if inside_with_margin(loc, q, buf - EDGE_TOL_M):
                    ok = True
                    break
            if not ok:
                fail(f"sortie {k} at mission time {t:.1f} s: {p} (grown by {buf} m) is in none of its volumes")
            points += 1
    print(f"  intents.json: {volumes} volumes valid; {points} points at 0.1 s inside them with their buffer")


def main(d):
    job = json.load(open(os.path.join(d, "job.json")))
    scene = json.load(open(os.path.join(d, "scene.json")))
    if job["status"] != "succeeded":
        fail(f"mission {job['id']} is {job['status']}")
    check_sortie_files(d, job, scene)
    check_zip(d, job)
    check_intents(d, job, scene)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        fail("usage: check_fleet_exports.py DIR")
    main(sys.argv[1])
