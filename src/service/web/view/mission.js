// A mission: every drone's sorties in its colour, and the markers at a time.

import * as THREE from "/vendor/three/three.module.min.js";
import { S, colourRadios, hex, hooks, legend, playBtn, readout, requestRender, root, slider, sliderLabel, timelineRows, v3 } from "./core.js";
import { addLabel, setLabels } from "./labels.js";
import { clearPlan, showScene } from "./scene.js";
import { drawTimeline, textOn } from "./timeline.js";

// One colour per drone, far from the steel, the background, the route and the green / red marks
// of the inspection points; after 8 drones the hues repeat, lighter.
const DRONE_COLOURS = [0x1f5fd0, 0xc2188b, 0xf08c00, 0x6a3d9a, 0x00838f, 0x8d6e00, 0x3b3b3b, 0xe8507a];
function droneColour(k) {
  const c = new THREE.Color(DRONE_COLOURS[k % DRONE_COLOURS.length]);
  if (k >= DRONE_COLOURS.length) c.lerp(new THREE.Color(0xffffff), 0.35);
  return c;
}

// A trajectory's segments ({ duration_s, coeffs: { x, y, z } }, power basis in local seconds)
// with their start times, for evaluation at any time.
function pieces(traj) {
  const segs = ((traj || {}).segments || []).filter((g) => g && g.coeffs && g.duration_s >= 0);
  let t0 = 0;
  const out = segs.map((g) => {
    const p = { t0, d: g.duration_s, c: [g.coeffs.x || [0], g.coeffs.y || [0], g.coeffs.z || [0]] };
    t0 += g.duration_s;
    return p;
  });
  return { segs: out, duration: t0 };
}

function horner(c, t) {
  let v = 0;
  for (let k = c.length - 1; k >= 0; k--) v = v * t + c[k];
  return v;
}

// The position at trajectory time u (clamped to the trajectory).
function evalAt(tr, u, out) {
  const segs = tr.segs;
  if (!segs.length) return out.set(0, 0, 0);
  u = Math.max(0, Math.min(tr.duration, u));
  let lo = 0;
  let hi = segs.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (segs[mid].t0 <= u) lo = mid;
    else hi = mid - 1;
  }
  const g = segs[lo];
  const tl = Math.min(g.d, u - g.t0);
  return out.set(horner(g.c[0], tl), horner(g.c[1], tl), horner(g.c[2], tl));
}

// A sortie's trajectory time at airborne time tau: the drone hovers the sortie's dwell at each
// inspected point (at its inspection's trajectory time); the trajectory itself does not hold it.
function trajTime(o, tau) {
  let spent = 0;
  for (const h of o.hovers) {
    if (tau - spent <= h) return tau - spent;
    if (tau - spent <= h + o.dwell) return h;
    spent += o.dwell;
  }
  return Math.min(o.traj.duration, tau - spent);
}

// opts: { fleet: [drone ids as posted], swap_s } (the fleet names drones that got no sortie).
export function showMission(scene, mission, opts) {
  if (!S.renderer && !hooks.init()) return;
  if (scene) showScene(scene);
  clearPlan();
  S.planGroup = new THREE.Group();
  S.world.add(S.planGroup);
  opts = opts || {};
  const sorties = (mission.sorties || []).filter((o) => o && o.plan);
  const ids = [];
  for (const id of opts.fleet || []) if (!ids.includes(id)) ids.push(id);
  for (const o of sorties) if (!ids.includes(o.drone)) ids.push(o.drone);
  const flying = new Set(sorties.map((o) => o.drone));
  const m = mission.metrics || {};
  const idleReason = m.points_missed > 0 ? "no sortie could be planned for it" : "the other drones covered every point";
  const colourOf = new Map(ids.map((id, k) => [id, droneColour(k)]));
  const prepared = [];
  const points = [];
  const seen = new Set();
  for (const o of sorties) {
    const traj = pieces(o.plan.trajectory);
    const insp = Array.isArray(o.plan.inspections) ? o.plan.inspections : [];
    const hovers = insp.map((i) => i.time_s).filter((t) => isFinite(t)).sort((a, b) => a - b);
    const extra = Math.max(0, (o.duration_s || traj.duration) - traj.duration);
    const dwell = hovers.length ? extra / hovers.length : 0;
    prepared.push({ drone: o.drone, index: o.index, depart: o.depart_s, land: o.land_s, traj, hovers, dwell, base: o.base });
    for (const i of insp) {
      if (seen.has(i.id) && i.inspected !== false) continue;
      seen.add(i.id);
      points.push({ id: String(i.id), position: i.position, state: i.inspected === false ? "missed" : "inspected" });
    }
    // The trajectory as a tube in the drone's colour (unlit, so the colour reads true).
    if (traj.duration <= 0) continue;
    const n = Math.min(4000, Math.max(16, Math.ceil(traj.duration / 0.25)));
    const pts = [];
    for (let k = 0; k <= n; k++) {
      const q = evalAt(traj, (k / n) * traj.duration, new THREE.Vector3());
      if (!pts.length || q.distanceToSquared(pts[pts.length - 1]) > 1e-8) pts.push(q);
    }
    if (pts.length < 2) continue;
    const curve = new THREE.CatmullRomCurve3(pts, false, "centripetal");
    const geom = new THREE.TubeGeometry(curve, Math.min(6000, pts.length * 2), 0.5, 6, false);
    const tube = new THREE.Mesh(geom, new THREE.MeshBasicMaterial({ color: colourOf.get(o.drone) }));
    tube.name = "sortie:" + o.drone + ":" + o.index;
    tube.userData = { drone: o.drone, index: o.index };
    S.planGroup.add(tube);
  }
  // Bases: a pad in the drone's colour; labels for the points and the drones.
  const baseOf = new Map();
  for (const o of prepared) if (!baseOf.has(o.drone) && Array.isArray(o.base)) baseOf.set(o.drone, v3(o.base));
  const padGeom = new THREE.CylinderGeometry(2.2, 2.2, 0.3, 24);
  for (const [id, b] of baseOf) {
    const pad = new THREE.Mesh(padGeom, new THREE.MeshLambertMaterial({ color: colourOf.get(id) }));
    pad.rotation.x = Math.PI / 2;
    pad.position.copy(b);
    pad.name = "base:" + id;
    S.planGroup.add(pad);
  }
  setLabels(points, true);
  // One marker per flying drone: a white ball ringed in the drone's colour (its trail is a thin
  // tube in that colour), labelled with the drone's name on a badge of its colour.
  const markerGeom = new THREE.SphereGeometry(2.2, 20, 14);
  const ringGeom = new THREE.TorusGeometry(3.1, 0.55, 10, 32);
  S.droneMarkers = ids.filter((id) => flying.has(id)).map((id) => {
    const mesh = new THREE.Mesh(markerGeom, new THREE.MeshLambertMaterial({ color: 0xffffff, emissive: 0x666666 }));
    const ring = new THREE.Mesh(ringGeom, new THREE.MeshBasicMaterial({ color: colourOf.get(id).clone().multiplyScalar(0.7) }));
    mesh.add(ring);
    mesh.name = "drone:" + id;
    S.planGroup.add(mesh);
    const label = addLabel(id, mesh.position, "drone", 10);
    label.el.dataset.id = id;
    label.el.dataset.state = "drone";
    label.el.style.background = hex(colourOf.get(id));
    label.el.style.color = textOn(colourOf.get(id));
    return { id, mesh, base: baseOf.get(id) || new THREE.Vector3() };
  });
  const makespan = Math.max(0, ...prepared.map((o) => o.land));
  S.plan = { mission: { sorties: prepared, ids, colourOf }, duration: makespan };
  // The legend: a swatch per drone; the trajectory colouring does not apply.
  legend.textContent = "";
  const title = document.createElement("div");
  title.textContent = "Drones";
  legend.append(title);
  for (const id of ids) {
    const row = document.createElement("div");
    row.className = "drone" + (flying.has(id) ? "" : " idle");
    row.dataset.drone = id;
    const sw = document.createElement("span");
    sw.className = "swatch";
    sw.style.background = hex(colourOf.get(id));
    const name = document.createElement("span");
    const n = prepared.filter((o) => o.drone === id).length;
    name.textContent = flying.has(id) ? id + " (" + n + (n === 1 ? " sortie)" : " sorties)") : id + ": no sortie (" + idleReason + ")";
    row.append(sw, name);
    legend.append(row);
  }
  const note = document.createElement("div");
  note.className = "note";
  note.textContent = "White ball: the drone now; tube: its path.";
  legend.append(note);
  legend.hidden = false;
  colourRadios().forEach((r) => (r.disabled = true));
  drawTimeline(prepared, ids, colourOf, makespan, { idleReason, swap: opts.swap_s });
  sliderLabel.firstChild.textContent = "Mission time: ";
  slider.min = "0";
  slider.max = String(makespan);
  slider.step = String(Math.max(0.01, makespan / 2000));
  slider.disabled = !(makespan > 0);
  playBtn.disabled = !(makespan > 0);
  root.dataset.mission = "true";
  root.dataset.markerStyle = "white ball, ring and badge in the drone's colour";
  root.dataset.droneColours = missionTrajectories()
    .filter((m, k, all) => all.findIndex((x) => x.drone === m.drone) === k)
    .map((m) => m.drone + "=" + m.colour)
    .join(" ");
  setMissionTime(0, true);
  requestRender();
}

// The sortie meshes of the scene graph: [{ name, drone, index, colour: "#rrggbb" }].
export function missionTrajectories() {
  const out = [];
  if (!S.planGroup) return out;
  S.planGroup.traverse((o) => {
    if (o.isMesh && o.name.startsWith("sortie:")) out.push({ name: o.name, drone: o.userData.drone, index: o.userData.index, colour: hex(o.material.color) });
  });
  return out;
}

const _q = new THREE.Vector3();
export function setMissionTime(t, fromPlayback) {
  const m = S.plan.mission;
  t = Math.max(0, Math.min(S.plan.duration, isFinite(t) ? t : 0));
  const words = [];
  let airborne = 0;
  for (const d of S.droneMarkers) {
    const o = m.sorties.find((x) => x.drone === d.id && x.depart <= t && t <= x.land);
    if (o) {
      evalAt(o.traj, trajTime(o, t - o.depart), _q);
      d.mesh.position.copy(_q);
      d.mesh.scale.setScalar(1);
      airborne += 1;
    } else {
      d.mesh.position.copy(d.base);
      d.mesh.scale.setScalar(0.6);
    }
    const p = d.mesh.position;
    words.push(d.id + " " + [p.x, p.y, p.z].map((c) => c.toFixed(3)).join(" ") + " " + (o ? "air" : "ground"));
  }
  if (fromPlayback) slider.value = String(t);
  const span = S.plan.duration > 0 ? S.plan.duration : 1;
  timelineRows.querySelectorAll(".timeline-cursor").forEach((c) => (c.style.left = (100 * t) / span + "%"));
  // No-break spaces keep each number with its unit when the readout wraps.
  readout.textContent = t.toFixed(1) + "\u00a0s of " + S.plan.duration.toFixed(1) + "\u00a0s, " + airborne + (airborne === 1 ? "\u00a0drone" : "\u00a0drones") + " airborne";
  root.dataset.timeS = t.toFixed(3);
  root.dataset.markers = words.join(";");
  root.dataset.airborne = String(airborne);
  requestRender();
}
