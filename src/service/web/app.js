// quayplan web page: submit a plan or a comparison of the methods, follow it over server-sent
// events, show the metrics and the plots. Plain JavaScript, same-origin requests only, no build step.
//
// For automated browsers: <body data-state> moves through
//   idle -> submitting -> running -> loading -> done
// or ends in "failed", "cancelled" or "error"; <body data-job-kind> is "plan" or "comparison",
// and <body data-plan-id> or <body data-comparison-id> holds the job id.
// #metrics, #comparison-table and each #plot-<kind> get data-ready="true" once filled (the plots
// hold inline <svg>).
// ?autorun=1 submits the default plan on load (?method=uqp and ?simulate=1 are honoured too);
// with ?compare=1 it submits a comparison instead (?trials=N sets its trials).
"use strict";

(function () {
  // The two kinds of job the page can run: where they are posted and what they are called.
  const KINDS = {
    plan: { api: "/v1/plans", noun: "Plan", idKey: "planId" },
    comparison: { api: "/v1/comparisons", noun: "Comparison", idKey: "comparisonId" },
  };
  const MAX_TRIALS = 20;
  const PARAMS = [
    ["corridor_width_m", "number"],
    ["preprocess_d_m", "number"],
    ["safety_margin_m", "number"],
    ["vmax_mps", "number"],
    ["amax_mps2", "number"],
    ["sample_dt_s", "number"],
    ["seed", "integer"],
    ["time_allocation", "choice"],
  ];
  const PLOTS = ["scene", "deviation", "histogram", "speed", "tracking"];
  const TERMINAL = ["succeeded", "failed", "cancelled"];

  const $ = (id) => document.getElementById(id);
  let current = null; // { kind, id, links, source, timer, finished }
  let jsonUrl = null;

  function setState(state) {
    document.body.dataset.state = state;
  }

  function setStatus(text) {
    $("status").textContent = text;
  }

  function setProgress(p) {
    const bar = $("progress");
    if (p && typeof p.fraction === "number" && isFinite(p.fraction)) {
      bar.value = Math.max(0, Math.min(1, p.fraction));
    } else {
      bar.removeAttribute("value"); // indeterminate
    }
  }

  // ---- Errors -------------------------------------------------------------------------------

  function clearErrors() {
    const box = $("problem");
    box.hidden = true;
    box.textContent = "";
    document.querySelectorAll(".field-error").forEach((p) => (p.textContent = ""));
    document.querySelectorAll("[aria-invalid]").forEach((el) => el.removeAttribute("aria-invalid"));
  }

  // The form control a JSON pointer such as "/params/vmax_mps" or "/scene/obstacles/3" refers to.
  function controlFor(pointer) {
    if (typeof pointer !== "string") return null;
    const parts = pointer.split("/").filter((s) => s !== "");
    if (parts[0] === "params" && parts[1]) return $("param-" + parts[1]);
    if (parts[0] === "scene") return $("scene-custom").checked ? $("scene-json") : $("scene-default");
    if (parts[0] === "method" || parts[0] === "methods") return $("method");
    if (parts[0] === "simulate") return $("simulate");
    if (parts[0] === "trials") return $("compare-trials");
    return null;
  }

  function labelOf(control) {
    if (!control) return null;
    const label = document.querySelector('label[for="' + control.id + '"]');
    return label ? label.textContent.trim() : control.id;
  }

  function markField(control, message) {
    if (!control) return;
    control.setAttribute("aria-invalid", "true");
    const id = control.id === "scene-default" ? "err-scene-json" : "err-" + control.id;
    const slot = $(id);
    if (slot) slot.textContent = message;
  }

  // Shows an RFC 9457 problem (or anything error-like) in plain words, naming the offending fields.
  function showProblem(problem, fallbackTitle) {
    const box = $("problem");
    box.textContent = "";
    const p = problem && typeof problem === "object" ? problem : { detail: String(problem || "") };
    const title = document.createElement("p");
    title.className = "problem-title";
    title.textContent = p.title || fallbackTitle || "Something went wrong";
    if (p.status) title.textContent += " (HTTP " + p.status + ")";
    box.appendChild(title);
    if (p.detail) {
      const d = document.createElement("p");
      d.textContent = p.detail;
      box.appendChild(d);
    }
    if (Array.isArray(p.errors) && p.errors.length) {
      const list = document.createElement("ul");
      let first = null;
      for (const e of p.errors) {
        const li = document.createElement("li");
        const control = controlFor(e.pointer);
        const where = control ? labelOf(control) : null;
        const pointer = e.pointer ? " (" + e.pointer + ")" : "";
        li.textContent = (where ? where + pointer : (e.pointer || "request")) + ": " + (e.message || "invalid");
        list.appendChild(li);
        markField(control, e.message || "invalid");
        if (control && !first) first = control;
      }
      box.appendChild(list);
      if (first && !first.disabled) first.focus();
    }
    box.hidden = false;
  }

  async function readProblem(res) {
    const text = await res.text();
    try {
      return JSON.parse(text);
    } catch (_) {
      return { title: res.statusText || "Request failed", status: res.status, detail: text.slice(0, 500) };
    }
  }

  // ---- The request --------------------------------------------------------------------------

  // The request body of a plan or a comparison from the form, or null after marking what is wrong.
  // A comparison runs every method, so it takes neither the method nor the simulation.
  function buildRequest(kind) {
    const body = kind === "comparison" ? {} : { method: $("method").value, simulate: $("simulate").checked };
    let ok = true;
    if (kind === "comparison") {
      const el = $("compare-trials");
      const raw = el.value.trim();
      const n = Number(raw);
      if (raw === "" && !(el.validity && el.validity.badInput)) {
        // blank: the server's default
      } else if (!Number.isInteger(n) || n < 1 || n > MAX_TRIALS) {
        markField(el, "Enter a whole number from 1 to " + MAX_TRIALS + ".");
        ok = false;
      } else {
        body.trials = n;
      }
    }
    if ($("scene-custom").checked) {
      const text = $("scene-json").value.trim();
      if (!text) {
        markField($("scene-json"), "Paste a scene as JSON, or choose the default crane.");
        ok = false;
      } else {
        try {
          const scene = JSON.parse(text);
          if (!scene || typeof scene !== "object" || Array.isArray(scene)) throw new Error("a scene is a JSON object");
          body.scene = scene;
        } catch (e) {
          markField($("scene-json"), "Not valid JSON: " + e.message);
          ok = false;
        }
      }
    } else {
      body.scene = "default";
    }
    const params = {};
    for (const [name, kind] of PARAMS) {
      const el = $("param-" + name);
      const raw = el.value.trim();
      if (raw === "") {
        if (kind === "number" && el.validity && el.validity.badInput) {
          markField(el, "Enter a number.");
          ok = false;
        }
        continue;
      }
      if (kind === "choice") {
        params[name] = raw;
        continue;
      }
      const v = Number(raw);
      if (!isFinite(v)) {
        markField(el, "Enter a number.");
        ok = false;
      } else if (kind === "integer" && (!Number.isInteger(v) || v < 0)) {
        markField(el, "Enter a whole number, 0 or more.");
        ok = false;
      } else {
        params[name] = v;
      }
    }
    if (Object.keys(params).length) body.params = params;
    return ok ? body : null;
  }

  function setBusy(busy) {
    $("submit").disabled = busy;
    $("compare").disabled = busy;
    $("cancel").disabled = !busy;
  }

  function noun() {
    return current ? KINDS[current.kind].noun : "Job";
  }

  async function submit(event, kind) {
    if (event) event.preventDefault();
    kind = kind || "plan";
    clearErrors();
    const body = buildRequest(kind);
    if (!body) {
      setStatus("Please correct the marked fields.");
      setState("error");
      return;
    }
    stopWatching();
    resetResults();
    setBusy(true);
    setState("submitting");
    setStatus(kind === "comparison" ? "Submitting the comparison…" : "Submitting the plan…");
    setProgress(null);
    document.body.dataset.jobKind = kind;
    let res;
    try {
      res = await fetch(KINDS[kind].api, {
        method: "POST",
        headers: { "Content-Type": "application/json", Accept: "application/json, application/problem+json" },
        body: JSON.stringify(body),
      });
    } catch (e) {
      fail({ title: "Could not reach the server", detail: String(e) }, "error");
      return;
    }
    if (!res.ok) {
      fail(await readProblem(res), "error", "The " + kind + " was not accepted");
      return;
    }
    let job;
    try {
      job = await res.json();
    } catch (e) {
      fail({ title: "The server answered with something unexpected", detail: String(e) }, "error");
      return;
    }
    if (!job || !job.id) {
      fail({ title: "The server did not return a job id" }, "error");
      return;
    }
    current = { kind, id: job.id, links: job.links || {}, source: null, timer: null, finished: false };
    document.body.dataset[KINDS[kind].idKey] = job.id;
    setState("running");
    setStatus(noun() + " " + job.id + " queued.");
    watch();
  }

  function fail(problem, state, title) {
    stopWatching();
    setBusy(false);
    setProgress({ fraction: 0 });
    setStatus(title || (problem && problem.title) || "Failed.");
    showProblem(problem, title);
    setState(state);
    if (current) current.finished = true;
  }

  // ---- Following a job ----------------------------------------------------------------------

  function selfUrl() {
    return current.links.self || KINDS[current.kind].api + "/" + encodeURIComponent(current.id);
  }

  function eventsUrl() {
    return current.links.events || selfUrl() + "/events";
  }

  function stopWatching() {
    if (!current) return;
    if (current.source) current.source.close();
    if (current.timer) clearTimeout(current.timer);
    current.source = null;
    current.timer = null;
  }

  function onProgress(job) {
    if (!current || current.finished || !job) return;
    const p = job.progress || {};
    setProgress(p);
    const pct = typeof p.fraction === "number" ? " (" + Math.round(p.fraction * 100) + " %)" : "";
    setStatus(noun() + " " + current.id + ": " + (job.status || "running") + (p.stage ? ", " + p.stage : "") + pct + ".");
  }

  function watch() {
    if (typeof EventSource === "undefined") {
      poll(0);
      return;
    }
    const source = new EventSource(eventsUrl());
    current.source = source;
    source.addEventListener("progress", (ev) => {
      try {
        onProgress(JSON.parse(ev.data));
      } catch (_) {
        /* a malformed progress event is not worth failing for */
      }
    });
    source.addEventListener("done", (ev) => {
      source.close();
      let job = null;
      try {
        job = JSON.parse(ev.data);
      } catch (_) {
        job = null;
      }
      if (job && TERMINAL.includes(job.status)) finish(job);
      else poll(0);
    });
    source.onerror = async () => {
      // The stream broke (or the server closed it without "done"): ask once, then listen again;
      // after a few breaks, poll instead.
      if (!current || current.finished || current.source !== source) return;
      source.close();
      current.source = null;
      current.retries = (current.retries || 0) + 1;
      if (current.retries > 3) {
        poll(500);
        return;
      }
      const id = current.id;
      try {
        const res = await fetch(selfUrl(), { headers: { Accept: "application/json" } });
        if (!current || current.id !== id || current.finished) return;
        if (!res.ok) {
          fail(await readProblem(res), "error", "Could not read the " + current.kind);
          return;
        }
        const job = await res.json();
        if (TERMINAL.includes(job.status)) {
          finish(job);
        } else {
          onProgress(job);
          current.timer = setTimeout(() => {
            if (current && current.id === id && !current.finished) {
              current.timer = null;
              watch();
            }
          }, 300 * current.retries);
        }
      } catch (e) {
        poll(1000);
      }
    };
  }

  async function poll(delay) {
    if (!current || current.finished) return;
    const id = current.id;
    current.timer = setTimeout(async () => {
      if (!current || current.id !== id || current.finished) return;
      current.timer = null;
      try {
        const res = await fetch(selfUrl(), { headers: { Accept: "application/json" } });
        if (!res.ok) {
          fail(await readProblem(res), "error", "Could not read the " + current.kind);
          return;
        }
        const job = await res.json();
        if (TERMINAL.includes(job.status)) finish(job);
        else {
          onProgress(job);
          poll(Math.min(2000, (delay || 250) * 1.5));
        }
      } catch (e) {
        fail({ title: "Lost contact with the server", detail: String(e) }, "error");
      }
    }, delay);
  }

  async function finish(job) {
    if (!current || current.finished) return;
    stopWatching();
    if (job.status === "cancelled") {
      current.finished = true;
      setBusy(false);
      setStatus(noun() + " " + current.id + " was cancelled.");
      setState("cancelled");
      return;
    }
    if (job.status === "failed") {
      fail(job.error || { title: "The " + current.kind + " failed" }, "failed", "The " + current.kind + " failed");
      return;
    }
    let result = job.result;
    if (!result) {
      try {
        const res = await fetch(selfUrl(), { headers: { Accept: "application/json" } });
        if (!res.ok) throw new Error("HTTP " + res.status);
        result = (await res.json()).result;
      } catch (e) {
        fail({ title: "Could not load the result", detail: String(e) }, "error");
        return;
      }
    }
    if (!result) {
      fail({ title: "The finished " + current.kind + " holds no result" }, "error");
      return;
    }
    current.finished = true;
    setBusy(false);
    setProgress({ fraction: 1 });
    setState("loading");
    if (current.kind === "comparison") {
      setStatus("Comparison " + current.id + " succeeded; drawing the plot…");
      showComparison(current.id, result);
      await loadPlot("comparison", selfUrl() + "/plots/comparison.svg", "comparison-" + current.id + ".svg");
      const n = (result.methods || []).length;
      const trials = result.trials === 1 ? "1 trial" : result.trials + " trials";
      setStatus("Comparison " + current.id + " succeeded (" + n + (n === 1 ? " method, " : " methods, ") + trials + " each).");
      setState("done");
      return;
    }
    setStatus("Plan " + current.id + " succeeded; drawing the plots…");
    showResult(current.id, result);
    await loadPlots(current.id, result);
    setStatus("Plan " + current.id + " succeeded (" + result.method + ", " + fmt(result.metrics.segments, 0) + " segments).");
    setState("done");
  }

  async function cancel() {
    if (!current || current.finished) return;
    $("cancel").disabled = true;
    setStatus("Cancelling " + current.kind + " " + current.id + "…");
    try {
      const res = await fetch(selfUrl(), { method: "DELETE", headers: { Accept: "application/json" } });
      if (!res.ok && res.status !== 404) {
        showProblem(await readProblem(res), "Could not cancel");
        $("cancel").disabled = false;
        return;
      }
      // The final "done" event (or the next poll) reports the cancelled state. If the stream is
      // already gone, look once.
      if (!current.source && !current.timer) poll(0);
    } catch (e) {
      showProblem({ title: "Could not reach the server", detail: String(e) });
      $("cancel").disabled = false;
    }
  }

  // ---- Results ------------------------------------------------------------------------------

  function fmt(v, digits) {
    if (typeof v !== "number" || !isFinite(v)) return "n/a";
    return v.toLocaleString("en", { maximumFractionDigits: digits, minimumFractionDigits: 0 });
  }

  function resetResults() {
    $("results").hidden = true;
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
    if (jsonUrl) URL.revokeObjectURL(jsonUrl);
    jsonUrl = null;
    delete document.body.dataset.planId;
    delete document.body.dataset.comparisonId;
  }

  // The JSON of a result as a download link.
  function offerJson(link, result, name) {
    if (jsonUrl) URL.revokeObjectURL(jsonUrl);
    jsonUrl = URL.createObjectURL(new Blob([JSON.stringify(result, null, 2)], { type: "application/json" }));
    link.href = jsonUrl;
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
    for (const m of result.methods || []) {
      const a = m.average || {};
      const x = m.maximum || {};
      const trials = m.trials || [];
      const ok = trials.filter((t) => t.metrics).length;
      const clear = trials.map((t) => t.metrics && t.metrics.min_clearance_m).filter((c) => typeof c === "number");
      rows.push([
        m.method,
        avgWorst(a.collisions_detected, x.collisions_detected, 1),
        avgWorst(a.mean_deviation_m, x.mean_deviation_m, 2),
        avgWorst(a.max_deviation_m, x.max_deviation_m, 2),
        avgWorst(a.length_m, x.length_m, 1),
        avgWorst(a.duration_s, x.duration_s, 1),
        avgWorst(a.min_clearance_m, clear.length ? Math.min(...clear) : null, 2),
        a.share_first_bin === undefined ? "n/a" : fmt(100 * a.share_first_bin, 1) + " %",
        ok + " of " + trials.length,
      ]);
    }
    return rows;
  }

  function showComparison(id, result) {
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
      ["Max deviation", fmt(m.max_deviation_m, 3) + " m"],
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

  function showResult(id, result) {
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
    offerJson($("download-json"), result, "plan-" + id + ".json");
    const c = $("download-csv");
    c.href = selfUrl() + "/samples.csv";
    c.download = "plan-" + id + ".csv";
    $("plot-tracking").hidden = !result.tracking;
    $("results").hidden = false;
  }

  // Fetches one plot into #plot-<kind> and inlines it; on failure says why in the figure.
  async function loadPlot(kind, url, downloadName) {
    const fig = $("plot-" + kind);
    try {
      const res = await fetch(url, { headers: { Accept: "image/svg+xml" } });
      if (!res.ok) {
        const p = await readProblem(res);
        throw new Error(p.detail || p.title || "HTTP " + res.status);
      }
      const doc = new DOMParser().parseFromString(await res.text(), "image/svg+xml");
      const svg = doc.documentElement;
      if (!svg || svg.nodeName.toLowerCase() !== "svg" || doc.getElementsByTagName("parsererror").length) {
        throw new Error("the server sent something that is not SVG");
      }
      svg.querySelectorAll("script, foreignObject").forEach((n) => n.remove());
      const node = document.importNode(svg, true);
      node.setAttribute("role", "img");
      node.setAttribute("aria-label", fig.querySelector("figcaption").textContent);
      node.removeAttribute("width");
      node.removeAttribute("height");
      fig.insertBefore(node, fig.querySelector("figcaption"));
      const open = document.createElement("a");
      open.href = url;
      open.className = "plot-link";
      open.textContent = "Open SVG";
      open.setAttribute("download", downloadName);
      fig.appendChild(open);
      fig.dataset.ready = "true";
    } catch (e) {
      const p = document.createElement("p");
      p.className = "plot-missing";
      p.textContent = "This plot is not available: " + e.message;
      fig.insertBefore(p, fig.querySelector("figcaption"));
      fig.dataset.ready = "false";
    }
  }

  async function loadPlots(id, result) {
    const kinds = PLOTS.filter((k) => k !== "tracking" || result.tracking);
    await Promise.all(kinds.map((k) => loadPlot(k, selfUrl() + "/plots/" + k + ".svg", "plan-" + id + "-" + k + ".svg")));
  }

  // ---- Wiring -------------------------------------------------------------------------------

  function syncSceneSource() {
    const custom = $("scene-custom").checked;
    $("scene-json").disabled = !custom;
    if (custom) $("scene-json").focus();
  }

  function init() {
    $("plan-form").addEventListener("submit", submit);
    $("cancel").addEventListener("click", cancel);
    $("compare").addEventListener("click", () => submit(null, "comparison"));
    $("scene-default").addEventListener("change", syncSceneSource);
    $("scene-custom").addEventListener("change", syncSceneSource);
    setState("idle");
    const q = new URLSearchParams(window.location.search);
    const method = q.get("method");
    if (method && [...$("method").options].some((o) => o.value === method)) $("method").value = method;
    if (q.get("simulate") === "1") $("simulate").checked = true;
    if (q.get("trials")) $("compare-trials").value = q.get("trials");
    if (q.get("autorun") === "1") {
      $("scene-default").checked = true;
      syncSceneSource();
      submit(null, q.get("compare") === "1" ? "comparison" : "plan");
    }
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", init);
  else init();
})();
