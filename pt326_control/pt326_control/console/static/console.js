// PT326 console page: live plots (uPlot), readouts, controls, health. No other library.
"use strict";

const SPAN_S = 900;              // the longest window kept (15 min)
const REGION_FILL = {1: "#dbe9f6", 2: "#fde7c8", 3: "#f6d5d5"};
const REGION_NAME = {1: "I", 2: "II", 3: "III"};
const $ = (id) => document.getElementById(id);

const page = {
  ws: null, bench: null, benches: [], tokenRequired: false, windowS: 300,
  data: {t: [], T: [], r: [], u: [], reg: [], rx: [], ua: []},
  controller: null, edited: false, renderQueued: false, lastState: null,
  setpointEdited: false,  // the setpoint input follows the bench's until the user types
};
page.bench = new URLSearchParams(location.search).get("bench");  // from the fleet page
// sample-to-screen latency (s), measured after each frame that drew a new sample
window.pt326 = {latencies: [], basis: null, frames: 0, lastT: null};

// ---- token ------------------------------------------------------------------------------
(function keepToken() {
  const q = new URLSearchParams(location.search).get("token");
  if (q) sessionStorage.setItem("pt326-token", q);
  $("token-input").value = sessionStorage.getItem("pt326-token") || "";
  $("token-input").addEventListener("change", (e) =>
    sessionStorage.setItem("pt326-token", e.target.value.trim()));
})();

// ---- plots ------------------------------------------------------------------------------
function timeLabel(t) {
  if (t > 1e9) return new Date(t * 1000).toLocaleTimeString([], {hour12: false});
  return t.toFixed(0) + " s";
}

function shadeRegions(u) {
  const d = page.view;
  if (!d || d.t.length < 2) return;
  const ctx = u.ctx, top = u.bbox.top, h = u.bbox.height;
  let a = 0;
  for (let i = 1; i <= d.t.length; i++) {
    if (i < d.t.length && d.reg[i] === d.reg[a]) continue;
    const colour = REGION_FILL[d.reg[a]];
    if (colour) {
      const x0 = u.valToPos(d.t[a], "x", true), x1 = u.valToPos(d.t[Math.min(i, d.t.length - 1)], "x", true);
      ctx.fillStyle = colour;
      ctx.fillRect(x0, top, Math.max(1, x1 - x0), h);
    }
    a = i;
  }
}

function makePlots() {
  const width = $("plots").clientWidth - 10;
  const axisX = {values: (u, vals) => vals.map(timeLabel)};
  const common = {width, scales: {x: {time: false}}, legend: {live: false}, cursor: {show: false}};
  page.plotT = new uPlot({
    ...common, height: 260, title: "temperature and setpoint",
    axes: [axisX, {label: "°C"}],
    series: [{}, {label: "temperature (°C)", stroke: "#c62828", width: 1.5},
             {label: "setpoint (°C)", stroke: "#222", dash: [6, 4], width: 1.2,
              paths: uPlot.paths.stepped({align: 1})}],
  }, [[], [], []], $("plot-temperature"));
  page.plotU = new uPlot({
    ...common, height: 200, title: "actuator command, active region shaded",
    scales: {x: {time: false}, y: {range: [-0.1, 4.3]}},
    axes: [axisX, {label: "V"}],
    hooks: {drawClear: [shadeRegions]},
    series: [{}, {label: "actuator command (V)", stroke: "#1565c0", width: 1.2,
                  paths: uPlot.paths.stepped({align: 1})},
             {label: "applied by the driver (V)", stroke: "#555", width: 1, dash: [3, 3],
              paths: uPlot.paths.stepped({align: -1})}],
  }, [[], [], []], $("plot-actuator"));
}

function firstIndexAtOrAfter(arr, x) {
  let lo = 0, hi = arr.length;
  while (lo < hi) { const m = (lo + hi) >> 1; if (arr[m] < x) lo = m + 1; else hi = m; }
  return lo;
}

function render() {
  page.renderQueued = false;
  const d = page.data, n = d.t.length;
  if (!n) return;
  const tEnd = d.t[n - 1], i0 = firstIndexAtOrAfter(d.t, tEnd - page.windowS);
  const v = page.view = {t: d.t.slice(i0), T: d.T.slice(i0), r: d.r.slice(i0),
                         u: d.u.slice(i0), reg: d.reg.slice(i0), ua: d.ua.slice(i0)};
  const x = {min: Math.max(v.t[0], tEnd - page.windowS), max: Math.max(tEnd, v.t[0] + 1)};
  page.plotT.batch(() => { page.plotT.setData([v.t, v.T, v.r]); page.plotT.setScale("x", x); });
  page.plotU.batch(() => { page.plotU.setData([v.t, v.u, v.ua]); page.plotU.setScale("x", x); });
  $("temperature").textContent = d.T[n - 1].toFixed(1) + " °C";
  const t = d.t[n - 1], rx = d.rx[n - 1];
  requestAnimationFrame(() => measure(t, rx));  // the next frame starts after this one painted
}

function measure(t, rx) {
  const now = Date.now() / 1000, wall = Math.abs(now - t) < 600;
  const lat = now - (wall ? t : rx);
  const s = window.pt326;
  s.basis = wall ? "sample stamp" : "console receipt";
  s.frames++;
  s.lastT = t;
  s.latencies.push(lat);
  if (s.latencies.length > 3000) s.latencies.splice(0, 1000);
}

function queueRender() {
  if (!page.renderQueued) { page.renderQueued = true; requestAnimationFrame(render); }
}

function addRows(rows) {
  const d = page.data;
  for (const [t, T, r, u, reg, rx, ua] of rows) {
    if (d.t.length && t < d.t[d.t.length - 1]) clearData();  // the clock went back: new run
    d.t.push(t); d.T.push(T); d.r.push(r); d.u.push(u); d.reg.push(reg); d.rx.push(rx);
    d.ua.push(ua);
  }
  const cut = firstIndexAtOrAfter(d.t, d.t[d.t.length - 1] - SPAN_S);
  if (cut > 2000 || (cut > 0 && d.t.length > 20000)) for (const k in d) d[k].splice(0, cut);
  queueRender();
}

function clearData() { for (const k in page.data) page.data[k] = []; }

// ---- state ------------------------------------------------------------------------------
function fmt(v, digits, unit) { return v === null || v === undefined ? "–" : v.toFixed(digits) + unit; }

function showResult(el, ok, text) {
  el.textContent = text;
  el.className = "result " + (ok === null ? "pending" : ok ? "ok" : "bad");
}

function followSetpoint(s) {
  const r = s.readouts, req = s.setpoint_request;
  if (page.setpointEdited && req && req.state !== "sent" &&
      req.value === Number($("setpoint-input").value)) page.setpointEdited = false;  // settled
  if (!page.setpointEdited && r.setpoint !== null && r.setpoint !== undefined &&
      document.activeElement !== $("setpoint-input")) $("setpoint-input").value = r.setpoint;
}

function showReadouts(s) {
  const r = s.readouts;
  if (!page.data.t.length) $("temperature").textContent = fmt(r.temperature, 1, " °C");
  $("setpoint-readout").textContent = fmt(r.setpoint, 1, " °C");
  $("command-readout").textContent = fmt(r.command, 2, " V") + " / " + fmt(r.applied, 2, " V");
  $("region-readout").textContent = r.region ? REGION_NAME[r.region] || r.region : "–";
  const m = s.metrics;
  $("metrics").textContent = !m ? "–" :
    `${m.from_degC.toFixed(1)} → ${m.to_degC.toFixed(1)} °C (${m.elapsed_s} s): ` +
    `rise ${fmt(m.rise_time_s, 1, " s")}, overshoot ${fmt(m.overshoot_pct, 2, " %")}, ` +
    `settling ${fmt(m.settling_time_s, 1, " s")}, ss error ${fmt(m.steady_state_error_degC, 3, " °C")}, ` +
    `IAE ${fmt(m.iae_degC_s, 1, " °C·s")}`;
}

function showHealth(s) {
  $("banners").replaceChildren(...s.banners.map((b) => {
    const div = document.createElement("div");
    div.className = "level-" + b.level; div.textContent = b.text; return div;
  }));
  $("health").tBodies[0].replaceChildren(...s.health.map((h) => {
    const tr = document.createElement("tr");
    tr.className = "level-" + h.level;
    for (const v of [h.node, h.name, h.level_name, h.message, h.age_s + " s"]) {
      const td = document.createElement("td"); td.textContent = v; tr.appendChild(td);
    }
    return tr;
  }));
  const trip = s.trip, el = $("trip-state");
  el.textContent = !trip.known ? trip.reason : trip.tripped ? "TRIPPED: " + trip.reason : "not tripped";
  el.className = trip.tripped ? "tripped" : "";
}

function showController(c) {
  page.controller = c;
  if (!c.known || page.edited) return;
  const sel = $("form-select");
  const choices = c.form_choices && c.form_choices.length ? c.form_choices : [c.form];
  if (sel.options.length !== choices.length || [...sel.options].some((o, i) => o.value !== choices[i]))
    sel.replaceChildren(...choices.map((f) => new Option(f, f)));
  sel.value = c.form;
  buildLawControls(c.schema || []);
  for (const p of c.schema || []) {
    const el = $(p.name + "-input"), v = (c.values || {})[p.name];
    if (p.type === "bool") el.checked = !!v;
    else el.value = v === null || v === undefined ? "" : Array.isArray(v) ? v.join(", ") : String(v);
  }
}

// The active law's parameters, built from its schema (served with the state): one control
// each, typed as declared, its description and constraints as the tooltip.
function buildLawControls(schema) {
  const box = $("law-params"), names = schema.map((p) => p.name).join(",");
  if (box.dataset.names === names) return;
  box.dataset.names = names;
  box.replaceChildren(...schema.map((p) => {
    const label = document.createElement("label");
    label.title = p.description + (p.constraints ? " (" + p.constraints + ")" : "");
    let el;
    if (p.choices) {
      el = document.createElement("select");
      el.replaceChildren(...p.choices.map((v) => new Option(v, v)));
    } else {
      el = document.createElement("input");
      if (p.type === "bool") el.type = "checkbox";
      else el.size = p.type.endsWith("_array") ? 18 : 8;
    }
    el.id = p.name + "-input";
    el.dataset.type = p.type;
    el.addEventListener("input", () => { page.edited = true; });
    label.append(p.name + " ", el);
    return label;
  }));
}

// A control's value in its parameter's type (what the API takes; the node judges it).
function controlValue(p) {
  const el = $(p.name + "-input");
  if (p.type === "bool") return el.checked;
  if (p.type.endsWith("_array")) {
    const parts = el.value.split(/[\s,]+/).filter((s) => s);
    return p.type === "string_array" ? parts : parts.map(Number);
  }
  return p.type === "string" ? el.value : Number(el.value);
}

function showRecording(s) {
  const rec = s.recording || {};
  $("record-button").textContent = rec.active ? "stop recording" : "start recording";
  $("record-button").dataset.on = rec.active ? "1" : "";
  if (rec.dir) showResult($("record-state"), true, (rec.active ? "recording to " : "recorded ") +
    rec.dir + (rec.analysis ? " (analysis: " + rec.analysis + ")" : ""));
  const run = s.last_run, box = $("last-run");
  if (!run) { box.textContent = "no run yet"; return; }
  box.replaceChildren(document.createTextNode("last run " + run.name + ": "),
    ...Object.entries(run.files).map(([name, url]) => {
      const a = document.createElement("a"); a.href = url; a.target = "_blank";
      a.textContent = name + " "; return a;
    }));
}

function showState(s) {
  page.lastState = s;
  updateBenches(s.benches || page.benches);
  showReadouts(s);
  $("replay-badge").hidden = !s.replay;  // a recorded run played back, not a live bench
  followSetpoint(s);
  showHealth(s);
  showController(s.controller || {known: false});
  showRecording(s);
  const req = s.setpoint_request;
  if (req) showResult($("setpoint-result"), req.state === "sent" ? null : req.state === "accepted",
                      req.message);
}

function updateBenches(benches) {
  page.benches = benches;
  const sel = $("bench-select");
  if (sel.options.length !== benches.length || [...sel.options].some((o, i) => o.value !== benches[i])) {
    sel.replaceChildren(...benches.map((b) => new Option(b, b)));
  }
  if (page.bench) sel.value = page.bench;
}

// ---- connection -------------------------------------------------------------------------
function setStatus(level, text) { const el = $("status"); el.className = "level-" + level; el.textContent = text; }

function connect() {
  const q = page.bench ? "?bench=" + encodeURIComponent(page.bench) : "";
  const ws = page.ws = new WebSocket(`ws://${location.host}/ws${q}`);
  ws.onopen = () => setStatus(0, "live");
  ws.onclose = () => { setStatus(2, "disconnected: retrying"); setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "hello") {
      page.tokenRequired = m.token_required;
      $("token-box").hidden = !m.token_required;
      if (m.bench && m.bench !== page.bench) { page.bench = m.bench; clearData(); }
      updateBenches(m.benches);
    } else if (m.type === "rows") {
      if (!page.bench) page.bench = m.bench;
      if (m.bench === page.bench) addRows(m.rows);
    } else if (m.type === "state") {
      if (!page.bench) page.bench = m.bench;
      if (m.bench === page.bench) showState(m);
    }
  };
}

// ---- controls ---------------------------------------------------------------------------
async function control(kind, body, resultEl) {
  const headers = {"Content-Type": "application/json"};
  const token = $("token-input").value.trim();
  if (token) headers.Authorization = "Bearer " + token;
  showResult(resultEl, null, "sending…");
  try {
    const resp = await fetch("/api/" + kind, {method: "POST", headers,
      body: JSON.stringify({bench: page.bench, ...body})});
    const answer = await resp.json();
    showResult(resultEl, !!answer.ok, answer.message || answer.error || resp.statusText);
    return answer;
  } catch (err) {
    showResult(resultEl, false, "no answer from the console: " + err);
    return null;
  }
}

function changedParameters() {
  const c = page.controller || {}, out = {};
  const form = $("form-select").value;
  if (form && form !== c.form) return {form};  // another law: its own parameters follow
  for (const p of c.schema || []) {
    const v = controlValue(p);
    if (JSON.stringify(v) !== JSON.stringify((c.values || {})[p.name])) out[p.name] = v;
  }
  return out;
}

function wireControls() {
  $("setpoint-input").addEventListener("input", () => { page.setpointEdited = true; });
  $("setpoint-button").onclick = () => {
    if ($("setpoint-input").value.trim() === "") {
      showResult($("setpoint-result"), false, "type a setpoint first"); return;
    }
    page.setpointEdited = true;  // until the controller's verdict on this value
    control("setpoint", {value: Number($("setpoint-input").value)}, $("setpoint-result"));
  };
  $("form-select").addEventListener("input", () => { page.edited = true; });
  $("params-button").onclick = async () => {
    const params = changedParameters();
    if (!Object.keys(params).length) { showResult($("params-result"), true, "nothing changed"); return; }
    await control("parameters", {parameters: params}, $("params-result"));
    page.edited = false;
  };
  $("reset-button").onclick = () => control("reset_trip", {}, $("reset-result"));
  $("hold-button").onclick = () => control("heater_off", {hold: true}, $("hold-result"));
  $("release-button").onclick = () => control("heater_off", {hold: false}, $("hold-result"));
  $("record-button").onclick = () =>
    control("record", {on: !$("record-button").dataset.on}, $("record-state"));
  $("window-select").onchange = (e) => { page.windowS = Number(e.target.value); queueRender(); };
  $("bench-select").onchange = (e) => {
    page.bench = e.target.value; clearData(); page.setpointEdited = false;
    history.replaceState(null, "", "?bench=" + encodeURIComponent(page.bench));
    if (page.ws && page.ws.readyState === 1) page.ws.send(JSON.stringify({type: "bench", bench: page.bench}));
  };
  window.addEventListener("resize", () => {
    const w = $("plots").clientWidth - 10;
    page.plotT.setSize({width: w, height: 260}); page.plotU.setSize({width: w, height: 200});
  });
}

makePlots();
wireControls();
connect();
