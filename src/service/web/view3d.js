// quayplan 3-D view: the crane's obstacles, the straight route, the trajectory coloured by deviation
// or speed, the inspection points labelled (missed ones marked) and the drone played back along the
// trajectory. three.js is vendored and served by the binary (/vendor/three/); nothing else loads.
//
// app.js drives it through window.QuayplanView:
//   showScene(scene)                      obstacles, flight volume, the scene's vulnerable points
//   showPlan(scene, result, samples)      route, trajectory, inspection labels, playback
//   showMission(scene, mission)           every sortie's trajectory in its drone's colour, a marker
//                                         per drone, the timeline of sorties; the time slider is
//                                         mission time
//   clearPlan()                           back to the bare scene
// samples = { t: [s], p: [[x, y, z] m], speed: [m/s], deviation: [m] } (from samples.csv).
//
// For automated browsers: #view3d gets data-ready="true" once a scene is drawn, data-plan="true"
// with a plan, data-time-s and data-marker ("x y z" of the drone marker, metres) as playback moves,
// data-labels (how many labels are in the DOM), data-camera (the camera position, metres) as the
// view turns; QuayplanView.drawnPixels() counts canvas pixels
// that are not the background. With a mission: data-mission="true", data-drone-colours
// ("uav-1=#1f5fd0 uav-2=#c2188b", read from the trajectories' materials), data-markers
// ("uav-1 x y z air|ground;…" at data-time-s) and data-airborne (how many drones fly then);
// QuayplanView.missionTrajectories() lists the scene graph's sortie meshes with their colours;
// #timeline-rows holds one .timeline-bar per sortie (data-drone, data-index, data-depart-s,
// data-land-s).
// This file starts the renderer, wires the controls, runs playback and publishes QuayplanView;
// the parts live in view/ (shared state in view/core.js, which calls back here through hooks).

import * as THREE from "/vendor/three/three.module.min.js";
import { OrbitControls } from "/vendor/three/OrbitControls.js";
import { captureBefore, highlightCapture, showFootprint } from "./view/captures.js";
import { BG, S, hooks, playBtn, readout, requestRender, root, say, slider, speedSel, stop } from "./view/core.js";
import { frameBox } from "./view/framing.js";
import { placeLabels } from "./view/labels.js";
import { missionTrajectories, setMissionTime, showMission } from "./view/mission.js";
import { drawTrajectory, sampleAt, showPlan } from "./view/plan.js";
import { captureFrustums, drawnPixels, structureInView } from "./view/probes.js";
import { clearPlan, showScene } from "./view/scene.js";

hooks.init = init;
hooks.frame = frame;
hooks.seek = setTime;

function webglAvailable() {
  try {
    const c = document.createElement("canvas");
    return !!(window.WebGL2RenderingContext && c.getContext("webgl2"));
  } catch (_) {
    return false;
  }
}

function init() {
  if (!webglAvailable()) {
    say("This browser has no WebGL 2, so the 3-D view is off; the plots below show the flight in three projections.");
    root.dataset.ready = "unsupported";
    return false;
  }
  S.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  S.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  S.renderer.setClearColor(BG, 1);
  S.renderer.domElement.setAttribute("role", "img");
  S.renderer.domElement.setAttribute("aria-label", "3-D view of the crane, the route and the trajectory");
  root.insertBefore(S.renderer.domElement, root.firstChild);
  S.world = new THREE.Scene();
  S.camera = new THREE.PerspectiveCamera(40, 1, 0.5, 20000);
  S.camera.up.set(0, 0, 1); // the scene's z is up
  S.camera.position.set(-150, -160, 110);
  S.world.add(new THREE.HemisphereLight(0xffffff, 0x8a8f80, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(-0.5, -0.8, 1.2);
  S.world.add(sun);
  S.controls = new OrbitControls(S.camera, S.renderer.domElement);
  S.controls.enableDamping = false;
  S.controls.screenSpacePanning = true;
  root.tabIndex = 0;
  S.controls.listenToKeyEvents(root); // arrow keys pan while the view has focus
  S.controls.addEventListener("change", () => {
    root.dataset.camera = S.camera.position.toArray().map((c) => c.toFixed(1)).join(" ");
    requestRender();
  });
  new ResizeObserver(resize).observe(root);
  resize();
  playBtn.addEventListener("click", togglePlay);
  slider.addEventListener("input", () => {
    setTime(Number(slider.value));
  });
  // Keyboard-friendly camera buttons: turn about the vertical, tilt, zoom, reset.
  const turn = (axis, angle) => {
    const off = S.camera.position.clone().sub(S.controls.target);
    if (axis === "z") off.applyAxisAngle(new THREE.Vector3(0, 0, 1), angle);
    else {
      const side = new THREE.Vector3().crossVectors(off, S.camera.up).normalize();
      const next = off.clone().applyAxisAngle(side, angle);
      if (Math.abs(next.clone().normalize().z) < 0.98) off.copy(next);
    }
    S.camera.position.copy(S.controls.target).add(off);
    S.controls.update();
  };
  const zoom = (f) => {
    const off = S.camera.position.clone().sub(S.controls.target).multiplyScalar(f);
    S.camera.position.copy(S.controls.target).add(off);
    S.controls.update();
  };
  const on = (id, fn) => {
    const b = document.getElementById(id);
    if (b) {
      b.disabled = false;
      b.addEventListener("click", fn);
    }
  };
  on("view-left", () => turn("z", -Math.PI / 12));
  on("view-right", () => turn("z", Math.PI / 12));
  on("view-up", () => turn("x", -Math.PI / 18));
  on("view-down", () => turn("x", Math.PI / 18));
  on("view-in", () => zoom(0.8));
  on("view-out", () => zoom(1.25));
  on("view-reset", () => S.framed && frameBox(S.framed));
  document.querySelectorAll('input[name="colour-by"]').forEach((r) =>
    r.addEventListener("change", () => {
      if (S.plan && S.plan.samples) drawTrajectory();
    })
  );
  return true;
}

function resize() {
  if (!S.renderer) return;
  const w = Math.max(1, root.clientWidth);
  const h = Math.max(1, root.clientHeight);
  S.renderer.setSize(w, h, false);
  S.camera.aspect = w / h;
  S.camera.updateProjectionMatrix();
  requestRender();
}

function frame(now) {
  S.pending = false;
  if (S.playing && S.plan) {
    const dt = S.lastFrame ? Math.min(0.25, (now - S.lastFrame) / 1000) : 0;
    S.lastFrame = now;
    let t = Number(slider.value) + dt * Number(speedSel.value || 1);
    if (t >= S.plan.duration) {
      t = S.plan.duration;
      stop();
    }
    setTime(t, true);
    if (S.playing) requestRender();
  }
  S.renderer.render(S.world, S.camera);
  placeLabels();
}

function setTime(t, fromPlayback) {
  if (S.plan && S.plan.mission) {
    setMissionTime(t, fromPlayback);
    return;
  }
  if (!S.plan || !S.marker) return;
  const s = S.plan.samples;
  t = Math.max(0, Math.min(S.plan.duration, isFinite(t) ? t : 0));
  const i = sampleAt(t);
  const j = Math.min(i + 1, s.t.length - 1);
  const f = s.t[j] > s.t[i] ? (t - s.t[i]) / (s.t[j] - s.t[i]) : 0;
  const a = s.p[i];
  const b = s.p[j];
  S.marker.position.set(a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]));
  if (fromPlayback) slider.value = String(t);
  const speed = s.speed[i];
  // No-break spaces keep each number with its unit when the readout wraps.
  readout.textContent = t.toFixed(1) + "\u00a0s of " + S.plan.duration.toFixed(1) + "\u00a0s" + (isFinite(speed) ? ", " + speed.toFixed(1) + "\u00a0m/s" : "");
  if (S.captureMarks.length) {
    const k = captureBefore(t);
    if (k >= 0 && root.dataset.footprint !== S.captureMarks[k].c.id) showFootprint(k);
    else if (k < 0 && S.footprint) showFootprint(-1);
  }
  root.dataset.timeS = t.toFixed(3);
  root.dataset.marker = [S.marker.position.x, S.marker.position.y, S.marker.position.z].map((c) => c.toFixed(3)).join(" ");
  requestRender();
}

function togglePlay() {
  if (S.playing) {
    stop();
    return;
  }
  if (!S.plan) return;
  if (Number(slider.value) >= S.plan.duration) setTime(0, true);
  S.playing = true;
  S.lastFrame = 0;
  playBtn.textContent = "Pause";
  playBtn.setAttribute("aria-pressed", "true");
  requestRender();
}

window.QuayplanView = { showScene, showPlan, showMission, clearPlan, drawnPixels, missionTrajectories, captureFrustums, highlightCapture, structureInView, setTime: (t) => setTime(t, true) };
window.dispatchEvent(new Event("quayplan-view-ready"));
