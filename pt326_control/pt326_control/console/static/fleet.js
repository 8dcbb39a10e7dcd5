// PT326 fleet page: a tile per bench, fed by one WebSocket (/ws?view=fleet) that carries each
// bench's thinned temperature points (frames at most 5 a second) and every bench's summary
// (twice a second). Sparklines are drawn on
// small canvases, only for the tiles whose data changed, once per animation frame.
// Instructor actions (select tiles, or all): a setpoint or a profile for the selection, heater
// off (held by the driver until released) for the selection or all, reset trip, record and
// download per bench; each a POST to /api/... with the token when the console asks for one.
"use strict";

const SPARK_S = 300;              // a sparkline shows the last 5 minutes
const REGION_NAME = {1: "I", 2: "II", 3: "III"};
const LEVEL_NAME = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"};
const $ = (id) => document.getElementById(id);

const fleet = {tiles: new Map(), dirty: new Set(), frameQueued: false, selected: new Set(),
               benches: []};
// for tests and benchmarks: frames had, and sample-to-tile latency (s: the newest point's
// stamp, wall time on a real-time bench, to the animation frame after the one that drew it)
window.pt326fleet = {frames: 0, lastFrameAt: null, latencies: []};

function fmt(v, digits, unit) {
  return v === null || v === undefined ? "–" : v.toFixed(digits) + unit;
}

function tileFor(ns) {
  let tile = fleet.tiles.get(ns);
  if (tile) return tile;
  const el = $("tile-template").content.firstElementChild.cloneNode(true);
  el.dataset.namespace = ns;
  const link = el.querySelector(".ns");
  link.href = "/bench?bench=" + encodeURIComponent(ns);
  link.textContent = ns;
  el.querySelector(".select").addEventListener("change", (e) => select(ns, e.target.checked));
  el.querySelector(".record").addEventListener("click", (e) =>
    control("record", {bench: ns, on: !e.target.classList.contains("on")}));
  const q = "?bench=" + encodeURIComponent(ns);
  el.querySelector(".mcap").href = "/api/run.mcap" + q;
  el.querySelector(".csv").href = "/api/run.csv" + q;
  tile = {el, t: [], T: [], sp: null, ctx: el.querySelector(".spark").getContext("2d")};
  fleet.tiles.set(ns, tile);
  const tiles = $("tiles");
  const after = [...tiles.children].find((c) => c.dataset.namespace > ns);
  tiles.insertBefore(el, after || null);
  return tile;
}

// a summary comes twice a second for every tile: touch the DOM only where it changed (an
// unchanged text written again still costs the page a style and layout pass)
function setText(el, text) { if (el.textContent !== text) el.textContent = text; }
function setAttr(el, name, value) { if (el[name] !== value) el[name] = value; }

function showBench(b) {
  const tile = tileFor(b.namespace), el = tile.el, q = (c) => el.querySelector(c);
  el.classList.toggle("lost", b.state !== "live");
  el.classList.toggle("tripped", !!b.tripped);
  setText(q(".state"), b.replay ? b.state + " · replay" : b.state);
  setText(q(".tile-temp"), fmt(b.temperature_degC, 1, " °C"));
  setText(q(".setpoint"), fmt(b.setpoint_degC, 1, " °C"));
  setText(q(".region"), b.region ? String(REGION_NAME[b.region] || b.region) : "–");
  setText(q(".health"), b.health);
  setAttr(q(".health"), "className", "health level-" + b.health_level);
  setAttr(q(".health"), "title", LEVEL_NAME[b.health_level] || "");
  setText(q(".trip"), b.tripped ? "TRIPPED: " + b.trip_reason : "not tripped");
  setText(q(".steering"), b.steering || "nobody");
  setText(q(".host"), b.host || "–");
  el.classList.toggle("held", !!b.held);
  setAttr(q(".held-badge"), "hidden", !b.held);
  setAttr(q(".held-badge"), "title", b.held_by ? "held by " + b.held_by : "");
  const check = b.check || {};
  setText(q(".check"), check.flagged ? "FLAGGED: " + check.reason
    : (check.commission ? check.reason : "not commissioned"));
  q(".check").classList.toggle("flagged", !!check.flagged);
  q(".record").classList.toggle("on", !!b.recording);
  setText(q(".record"), b.recording ? "stop recording" : "record");
  setAttr(q(".mcap"), "hidden", !b.recorded);
  setAttr(q(".csv"), "hidden", !b.recorded);
  if (tile.sp !== b.setpoint_degC) { tile.sp = b.setpoint_degC; fleet.dirty.add(b.namespace); }
}

function addPoints(ns, points) {
  const tile = tileFor(ns);
  for (const [t, T] of points) {
    if (tile.t.length && t < tile.t[tile.t.length - 1]) { tile.t = []; tile.T = []; }  // new run
    tile.t.push(t); tile.T.push(T);
  }
  const tEnd = tile.t[tile.t.length - 1];
  let cut = 0;
  while (cut < tile.t.length && tile.t[cut] < tEnd - SPARK_S) cut++;
  if (cut) { tile.t.splice(0, cut); tile.T.splice(0, cut); }
  fleet.dirty.add(ns);
}

function drawSpark(tile) {
  const c = tile.ctx, w = c.canvas.width, h = c.canvas.height, n = tile.t.length;
  c.clearRect(0, 0, w, h);
  if (n < 2) return;
  let lo = Infinity, hi = -Infinity;
  for (const v of tile.T) { if (v < lo) lo = v; if (v > hi) hi = v; }
  if (tile.sp !== null) { lo = Math.min(lo, tile.sp); hi = Math.max(hi, tile.sp); }
  if (hi - lo < 1) { const mid = (hi + lo) / 2; lo = mid - 0.5; hi = mid + 0.5; }
  // the last SPARK_S of sample time, or all there is (at least 10 s) while it is shorter
  const span = Math.max(10, Math.min(SPARK_S, tile.t[n - 1] - tile.t[0]));
  const t0 = tile.t[n - 1] - span, x = (t) => (t - t0) / span * w;
  const y = (v) => h - 2 - (v - lo) / (hi - lo) * (h - 4);
  if (tile.sp !== null) {
    c.strokeStyle = "#888"; c.setLineDash([4, 3]); c.lineWidth = 1;
    c.beginPath(); c.moveTo(0, y(tile.sp)); c.lineTo(w, y(tile.sp)); c.stroke();
    c.setLineDash([]);
  }
  c.strokeStyle = "#c62828"; c.lineWidth = 1.5;
  c.beginPath();
  c.moveTo(x(tile.t[0]), y(tile.T[0]));
  for (let i = 1; i < n; i++) c.lineTo(x(tile.t[i]), y(tile.T[i]));
  c.stroke();
}

function drawDirty() {
  fleet.frameQueued = false;
  const drawn = [];
  for (const ns of fleet.dirty) {
    const tile = fleet.tiles.get(ns);
    if (!tile) continue;
    drawSpark(tile);
    const newest = tile.t.length ? tile.t[tile.t.length - 1] : undefined;
    if (newest !== tile.measured) {
      if (tile.measured !== undefined) drawn.push(newest);  // not the history of a new page
      tile.measured = newest;
    }
  }
  fleet.dirty.clear();
  requestAnimationFrame(() => {
    const now = Date.now() / 1000, lat = window.pt326fleet.latencies;
    for (const t of drawn) if (Math.abs(now - t) < 600) lat.push(now - t);  // wall stamps only
    if (lat.length > 5000) lat.splice(0, 2000);
  });
}

function onFleet(m) {
  if (m.benches) {  // the summaries come in every other frame or so; points in every one
    fleet.benches = m.benches.map((b) => b.namespace);
    $("token-box").hidden = !m.token_required;
    for (const b of m.benches) showBench(b);
    const live = m.benches.filter((b) => b.state === "live").length;
    $("fleet-count").textContent = `${m.benches.length} benches, ${live} live`;
  }
  for (const [ns, points] of Object.entries(m.points || {})) addPoints(ns, points);
  window.pt326fleet.frames++;
  window.pt326fleet.lastFrameAt = Date.now();
  if (fleet.dirty.size && !fleet.frameQueued) {
    fleet.frameQueued = true; requestAnimationFrame(drawDirty);
  }
}

// ---- instructor actions ---------------------------------------------------------------------
function select(ns, on) {
  if (on) fleet.selected.add(ns); else fleet.selected.delete(ns);
  const tile = fleet.tiles.get(ns);
  if (tile) {
    tile.el.classList.toggle("selected", on);
    tile.el.querySelector(".select").checked = on;
  }
  $("selected-count").textContent = `${fleet.selected.size} selected`;
}

function chosen() {
  const list = [...fleet.selected].sort();
  if (!list.length) { say(false, "select one or more tiles first"); return null; }
  return list;
}

function say(ok, text) {
  const el = $("action-result");
  el.textContent = text;
  el.classList.toggle("failed", !ok);
}

async function control(kind, body) {
  const headers = {"Content-Type": "application/json"};
  const token = $("token-input").value.trim();
  if (token) headers.Authorization = "Bearer " + token;
  try {
    const r = await fetch("/api/" + kind, {method: "POST", headers, body: JSON.stringify(body)});
    const answer = await r.json();
    say(!!answer.ok, `${kind}: ` + (answer.ok ? answer.message : answer.error || answer.message));
    window.pt326fleet.lastAnswer = answer;
    return answer;
  } catch (err) {
    say(false, `${kind}: ${err}`);
    return null;
  }
}

function profileSteps(text) {
  // "0 35, 120 45": from 0 s 35 °C, from 120 s 45 °C
  return text.split(",").map((pair) => pair.trim()).filter((p) => p).map((pair) => {
    const [t, v] = pair.split(/\s+/).map(Number);
    return {time_s: t, setpoint_degC: v};
  });
}

function wireActions() {
  const q = new URLSearchParams(location.search).get("token");
  if (q) sessionStorage.setItem("pt326-token", q);
  $("token-input").value = sessionStorage.getItem("pt326-token") || "";
  $("token-input").addEventListener("change", (e) =>
    sessionStorage.setItem("pt326-token", e.target.value.trim()));
  $("select-all").onclick = () => fleet.benches.forEach((ns) => select(ns, true));
  $("select-none").onclick = () => [...fleet.selected].forEach((ns) => select(ns, false));
  $("group-setpoint-send").onclick = () => {
    const benches = chosen();
    if (benches) control("setpoint", {benches, value: Number($("group-setpoint").value)});
  };
  $("group-profile-send").onclick = () => {
    const benches = chosen();
    if (benches) control("profile", {benches, steps: profileSteps($("group-profile").value),
                                     end_s: Number($("group-profile-end").value)});
  };
  $("heater-off-selected").onclick = () => {
    const benches = chosen();
    if (benches) control("heater_off", {benches, hold: true});
  };
  $("heater-off-all").onclick = () => control("heater_off", {benches: "all", hold: true});
  $("release-selected").onclick = () => {
    const benches = chosen();
    if (benches) control("heater_off", {benches, hold: false});
  };
  $("release-all").onclick = () => control("heater_off", {benches: "all", hold: false});
  $("reset-selected").onclick = () => {
    const benches = chosen();
    if (benches) control("reset_trip", {benches});
  };
}

function setStatus(level, text) { const el = $("status"); el.className = "level-" + level; el.textContent = text; }

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws?view=fleet`);
  ws.onopen = () => setStatus(0, "live");
  ws.onclose = () => { setStatus(2, "disconnected: retrying"); setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "fleet") onFleet(m);
  };
}

wireActions();
connect();
