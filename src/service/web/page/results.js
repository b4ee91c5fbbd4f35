// Results and readouts: the metrics, the comparison and the mission tables.

import { showCaptures, showInspections } from "./captures.js";
import { $, MISSION_DEFAULTS, PLOTS, fmt, getDefaultScene, selfUrl, state, withView } from "./page.js";

export function resetResults() {
  $("results").hidden = true;
  $("summary").hidden = true;
  const table = $("metrics");
  table.tBodies[0].textContent = "";
  table.removeAttribute("data-ready");
  for (const kind of PLOTS) {
    const fig = $("plot-" + kind);
    fig.removeAttribute("data-ready");
    fig.querySelectorAll(":scope > :not(figcaption)").forEach((n) => n.remove());
  }
  $("comparison").hidden = true;
  const ctable = $("comparison-table");
  ctable.tBodies[0].textContent = "";
  ctable.removeAttribute("data-ready");
  const cfig = $("plot-comparison");
  cfig.removeAttribute("data-ready");
  cfig.querySelectorAll(":scope > :not(figcaption)").forEach((n) => n.remove());
  if (state.jsonUrl) URL.revokeObjectURL(state.jsonUrl);
  state.jsonUrl = null;
  $("inspections").tBodies[0].textContent = "";
  $("inspections").removeAttribute("data-ready");
  $("captures").tBodies[0].textContent = "";
  $("captures").removeAttribute("data-ready");
  $("captures").hidden = true;
  $("photos-note").textContent = "";
  $("exports").textContent = "";
  $("exports-note").hidden = true;
  $("mission-summary").hidden = true;
  for (const id of ["mission-metrics", "sorties"]) {
    $(id).tBodies[0].textContent = "";
    $(id).removeAttribute("data-ready");
  }
  withView((v) => v.clearPlan());
  delete document.body.dataset.planId;
  delete document.body.dataset.comparisonId;
  delete document.body.dataset.missionId;
}

// The JSON of a result as a download link.
function offerJson(link, result, name) {
  if (state.jsonUrl) URL.revokeObjectURL(state.jsonUrl);
  state.jsonUrl = URL.createObjectURL(new Blob([JSON.stringify(result, null, 2)], { type: "application/json" }));
  link.href = state.jsonUrl;
  link.download = name;
}

// "average (worst)": the worst trial is the maximum, or the minimum for the clearance.
function avgWorst(avg, worst, digits) {
  if (avg === null || avg === undefined) return "none";
  const w = worst === null || worst === undefined ? "" : " (" + fmt(worst, digits) + ")";
  return fmt(avg, digits) + w;
}

function comparisonRows(result) {
  const rows = [];
  const one = result.trials === 1;
  for (const m of result.methods || []) {
    const a = m.average || {};
    const x = m.maximum || {};
    const trials = m.trials || [];
    const ok = trials.filter((t) => t.metrics).length;
    const clear = trials.map((t) => t.metrics && t.metrics.min_clearance_m).filter((c) => typeof c === "number");
    rows.push([
      m.method,
      avgWorst(a.collisions_detected, one ? null : x.collisions_detected, one ? 0 : 1),
      avgWorst(a.mean_deviation_m, one ? null : x.mean_deviation_m, 2),
      avgWorst(a.max_deviation_m, one ? null : x.max_deviation_m, 2),
      avgWorst(a.length_m, one ? null : x.length_m, 1),
      avgWorst(a.duration_s, one ? null : x.duration_s, 1),
      avgWorst(a.min_clearance_m, one || !clear.length ? null : Math.min(...clear), 2),
      a.share_first_bin === undefined ? "n/a" : fmt(100 * a.share_first_bin, 1) + " %",
      ok + " of " + trials.length,
    ]);
  }
  return rows;
}

export function showComparison(id, result) {
  const body = $("comparison-table").tBodies[0];
  for (const cells of comparisonRows(result)) {
    const tr = document.createElement("tr");
    cells.forEach((value, i) => {
      const cell = document.createElement(i === 0 ? "th" : "td");
      if (i === 0) cell.scope = "row";
      cell.textContent = value;
      tr.appendChild(cell);
    });
    body.appendChild(tr);
  }
  $("comparison-caption").textContent =
    result.trials === 1
      ? "Per method: the values of its one trial (seed " + result.seed + "); the paper's Table 3 averages five."
      : "Per method: the average over " + result.trials + " trials, with the worst trial in brackets (the paper's Table 3)";
  $("comparison-table").dataset.ready = "true";
  offerJson($("download-comparison-json"), result, "comparison-" + id + ".json");
  $("comparison").hidden = false;
}

function metricRows(result) {
  const m = result.metrics || {};
  const rows = [
    ["Method", result.method],
    ["Collisions detected (and repaired)", fmt(m.collisions_detected, 0)],
    ["Mean deviation δdF", fmt(m.mean_deviation_m, 3) + " m"],
    ["Mean distance to the route", fmt(m.mean_perpendicular_deviation_m, 3) + " m"],
    ["Max distance to the route", fmt(m.max_deviation_m, 3) + " m"],
    ["Trajectory length", fmt(m.length_m, 1) + " m"],
    ["Route length", fmt(m.route_length_m, 1) + " m"],
    ["Duration", fmt(m.duration_s, 1) + " s"],
    ["Min clearance to obstacles", m.min_clearance_m == null ? "none (no obstacles)" : fmt(m.min_clearance_m, 2) + " m"],
    ["Max speed", fmt(m.max_speed_mps, 2) + " m/s"],
    ["Max acceleration", fmt(m.max_accel_mps2, 2) + " m/s²"],
    ["Segments", fmt(m.segments, 0)],
  ];
  for (const b of m.deviation_histogram || []) {
    const range = b.hi_m === null || b.hi_m === undefined ? "≥ " + fmt(b.lo_m, 2) + " m" : fmt(b.lo_m, 2) + "–" + fmt(b.hi_m, 2) + " m";
    rows.push(["Samples deviating " + range, fmt(100 * b.share, 1) + " %"]);
  }
  if (typeof m.points_inspected === "number") {
    rows.push(["Points inspected", fmt(m.points_inspected, 0) + " of " + fmt(m.points_inspected + (m.points_missed || 0), 0)]);
  }
  if (typeof m.points_missed === "number") rows.push(["Points missed", fmt(m.points_missed, 0)]);
  const s = result.solver;
  if (s && (s.mode || s.status)) {
    const iters = s.iterations ? ", " + s.iterations + " iterations" : "";
    rows.push(["Solver", [s.mode, s.status].filter(Boolean).join(", ") + iters]);
  }
  const t = result.tracking;
  if (t) {
    rows.push(["Tracking: RMS position error", fmt(t.rms_position_error_m, 3) + " m"]);
    rows.push(["Tracking: max position error", fmt(t.max_position_error_m, 3) + " m"]);
    rows.push(["Tracking: max yaw error", fmt(t.max_yaw_error_rad, 3) + " rad"]);
    rows.push(["Tracking: max thrust ratio", fmt(t.max_thrust_ratio, 2)]);
    rows.push(["Tracking: saturated steps", fmt(100 * t.saturated_fraction, 1) + " %"]);
  }
  const timing = result.timing_ms || {};
  const total = Object.values(timing).reduce((a, b) => a + (typeof b === "number" ? b : 0), 0);
  if (total > 0) rows.push(["Planning time", fmt(total, 0) + " ms"]);
  return rows;
}

export function showResult(id, result) {
  const body = $("metrics").tBodies[0];
  for (const [name, value] of metricRows(result)) {
    const tr = document.createElement("tr");
    const th = document.createElement("th");
    th.scope = "row";
    th.textContent = name;
    const td = document.createElement("td");
    td.textContent = value;
    tr.append(th, td);
    body.appendChild(tr);
  }
  $("metrics").dataset.ready = "true";
  showInspections(result);
  showCaptures(result);
  $("histogram-paper").href = selfUrl() + "/plots/histogram.svg?bins=edges";
  offerJson($("download-json"), result, "plan-" + id + ".json");
  const c = $("download-csv");
  c.href = selfUrl() + "/samples.csv";
  c.download = "plan-" + id + ".csv";
  $("plot-tracking").hidden = !result.tracking;
  $("results").hidden = false;
  $("summary").hidden = false;
}

function fillTable(table, rows) {
  const body = table.tBodies[0];
  for (const cells of rows) {
    const tr = document.createElement("tr");
    cells.forEach((value, i) => {
      const cell = document.createElement(i === 0 ? "th" : "td");
      if (i === 0) cell.scope = "row";
      cell.textContent = value;
      tr.appendChild(cell);
    });
    body.appendChild(tr);
  }
  table.dataset.ready = "true";
}

export function showMissionResult(id, result, fleet) {
  const m = result.metrics || {};
  const s = (v) => fmt(v, 1) + " s";
  const flying = new Set((result.sorties || []).map((o) => o.drone));
  const idle = (fleet || []).map((d) => d.id).filter((d) => !flying.has(d));
  const why = m.points_missed > 0 ? "no sortie could be planned for it" : "the other drones covered every point";
  fillTable($("mission-metrics"), [
    ["Drones without a sortie", idle.length ? idle.join(", ") + " (" + why + ")" : "none"],
    ["Order", result.order || "n/a"],
    ["Sorties", fmt(m.sorties, 0)],
    ["First take-off to last landing", s(m.makespan_s)],
    ["No schedule can finish before (proven)", s(m.lower_bound_s)],
    ["These sorties, perfectly balanced", s(m.balanced_bound_s)],
    ["Total airborne time", s(m.total_flight_s)],
    ["Longest sortie", s(m.max_sortie_s)],
    ["Usable endurance (after the reserve)", s(m.usable_endurance_s)],
    ["Least distance between two drones, in the air or parked", m.min_separation_m == null ? "none (one drone)" : fmt(m.min_separation_m, 2) + " m"],
    ["Points inspected", fmt(m.points_inspected, 0) + " of " + fmt(m.points_total, 0)],
    ["Points missed", fmt(m.points_missed, 0)],
  ]);
  fillTable(
    $("sorties"),
    (result.sorties || []).map((o) => [o.drone, String(o.index + 1), s(o.depart_s), s(o.land_s), s(o.duration_s), (o.points || []).join(", ")])
  );
  offerJson($("download-mission-json"), result, "mission-" + id + ".json");
  $("mission-summary").hidden = false;
}

export async function show3dMission(job, result) {
  let scene = job.scene;
  try {
    if (!scene || scene === "default") scene = await getDefaultScene();
  } catch (e) {
    scene = null;
    console.error("3-D view:", e);
  }
  const fleet = (job.fleet || []).map((d) => d.id);
  const swap = typeof job.swap === "number" ? job.swap : Object.assign({}, MISSION_DEFAULTS, (state.defaults && state.defaults.mission) || {}).swap_s;
  withView((v) => v.showMission(typeof scene === "object" ? scene : null, result, { fleet, swap_s: swap }));
}
