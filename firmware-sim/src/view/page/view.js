"use strict";
// The mission view: draws the record the server inlined (map, tracks, threats, events,
// decisions, timeline), replays it with the slider, follows a live mission through
// server-sent events, and with ?check writes what it drew into <pre id=check> for the
// headless-browser test. Nothing is loaded from outside the page.
const cfg = JSON.parse(document.getElementById("config").textContent);
const M = JSON.parse(document.getElementById("mission").textContent);
const map = document.getElementById("map");
const tl = document.getElementById("timeline");
const slider = document.getElementById("slider");
const NS = map.namespaceURI;
const $ = (id) => document.getElementById(id);
const COLOR = { recon: "#1f5fbf", jammer: "#1d8a3a", sam: "#d33", radar: "#e8912d" };

function el(tag, attrs, parent) {
  const e = document.createElementNS(NS, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}

// Map: kilometres, north up (the world group flips y), labels in an unflipped group.
const world = el("g", { transform: `matrix(1 0 0 -1 0 ${M.map_km})` }, map);
const labels = el("g", {}, map);
el("rect", { x: 0, y: 0, width: M.map_km, height: M.map_km, fill: "#fbfbf8", stroke: "#888", "stroke-width": 0.3 }, world);
for (let k = 10; k < M.map_km; k += 10) {
  el("line", { x1: k, y1: 0, x2: k, y2: M.map_km, stroke: "#e4e4de", "stroke-width": 0.15 }, world);
  el("line", { x1: 0, y1: k, x2: M.map_km, y2: k, stroke: "#e4e4de", "stroke-width": 0.15 }, world);
}
el("circle", { id: "ring", cx: M.target[0], cy: M.target[1], r: M.ring_km, fill: "none", stroke: "#7a3ea8", "stroke-width": 0.3, "stroke-dasharray": "1.2 0.8" }, world);
const threatEls = [];
function addThreat(th, i) {
  const c = COLOR[th.kind] || "#a52";
  const eff = el("circle", { id: `threat-${i}`, cx: th.x, cy: th.y, r: th.radius_km, fill: c, "fill-opacity": 0.18, stroke: c, "stroke-width": 0.25 }, world);
  const nom = el("circle", { id: `threat-${i}-nominal`, cx: th.x, cy: th.y, r: th.radius_km, fill: "none", stroke: c, "stroke-width": 0.2, "stroke-dasharray": "0.8 0.6" }, world);
  const dot = el("circle", { id: `threat-${i}-centre`, cx: th.x, cy: th.y, r: 0.6, fill: c }, world);
  const lab = el("text", { x: th.x + 1, y: M.map_km - th.y - 1, "font-size": 2.2, fill: "#333" }, labels);
  lab.textContent = th.name;
  threatEls.push({ eff, nom, dot, lab, th });
}
M.threats.forEach(addThreat);
const track = {}, marker = {}, markerLab = {};
for (const v of ["recon", "jammer"]) {
  track[v] = el("polyline", { id: `track-${v}`, points: "", fill: "none", stroke: COLOR[v], "stroke-width": 0.35 }, world);
}
const eventLayer = el("g", {}, world);
for (const v of ["recon", "jammer"]) {
  marker[v] = el("circle", { id: `vehicle-${v}`, cx: 0, cy: 0, r: 1.1, fill: COLOR[v], stroke: "#fff", "stroke-width": 0.3 }, world);
  markerLab[v] = el("text", { "font-size": 2.2, fill: COLOR[v] }, labels);
  markerLab[v].textContent = v;
}

// Timeline: decisions of each vehicle, events, exposure, on one time axis.
const tlEvents = el("g", {}, tl);
const cursor = el("line", { id: "timeline-cursor", x1: 0, y1: 0, x2: 0, y2: 150, stroke: "#000", "stroke-width": 1.5 }, tl);
const endLine = el("line", { id: "timeline-end", x1: 0, y1: 0, x2: 0, y2: 150, stroke: "#7a3ea8", "stroke-width": 3, visibility: "hidden" }, tl);
for (const [y, name] of [[12, "recon decisions"], [52, "jammer decisions"], [92, "events"], [125, "exposure"]]) {
  const t = el("text", { x: 4, y, "font-size": 10, fill: "#666" }, tl);
  t.textContent = name;
}

const span = () => Math.max(M.end_s ?? M.last_s ?? 0, 1);
const tx = (t) => (t / span()) * 1000;
function kindOf(text) {
  if (text.startsWith("EXPOSED")) return ["#d33", "exposed"];
  if (text.includes("SUPPRESSED")) return ["#1d8a3a", "suppressed"];
  if (text.includes("released")) return ["#999", "released"];
  if (text.startsWith("DWELL")) return ["#7a3ea8", "dwell"];
  if (text.startsWith("MISSION END")) return ["#000", "end"];
  return ["#555", "info"];
}
function drawTimeline() {
  tlEvents.replaceChildren();
  for (const d of M.decisions) {
    const y = d.sys === 1 ? 16 : 56;
    const hue = d.heading_deg ?? 0;
    el("rect", { x: tx(d.t), y, width: 1.2, height: 18, fill: d.heading_deg == null ? "#555" : `hsl(${hue},70%,45%)` }, tlEvents);
  }
  for (const e of M.events) el("rect", { x: tx(e.t) - 1, y: 96, width: 2.5, height: 16, fill: kindOf(e.text)[0] }, tlEvents);
  let from = null;
  const close = (t) => { if (from !== null) el("rect", { x: tx(from), y: 129, width: Math.max(tx(t) - tx(from), 1), height: 14, fill: "#d33" }, tlEvents); from = null; };
  for (const s of M.samples) { if (s.exposed && from === null) from = s.t; if (!s.exposed) close(s.t); }
  if (M.samples.length) close(M.samples[M.samples.length - 1].t);
  if (M.end_s != null) { endLine.setAttribute("x1", tx(M.end_s)); endLine.setAttribute("x2", tx(M.end_s)); endLine.setAttribute("visibility", "visible"); }
  slider.max = span();
}

function sampleAt(t) {
  let lo = 0, hi = M.samples.length - 1;
  if (hi < 0) return -1;
  while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (M.samples[mid].t <= t) lo = mid; else hi = mid - 1; }
  return lo;
}

function draw(t) {
  const i = sampleAt(t);
  $("clock").textContent = `${t.toFixed(1)} s of ${span().toFixed(1)} s`;
  cursor.setAttribute("x1", tx(t)); cursor.setAttribute("x2", tx(t));
  if (i < 0) return;
  const s = M.samples[i];
  for (const v of ["recon", "jammer"]) {
    const pts = [];
    for (let k = 0; k <= i; k++) pts.push(M.samples[k][v].join(","));
    track[v].setAttribute("points", pts.join(" "));
    marker[v].setAttribute("cx", s[v][0]); marker[v].setAttribute("cy", s[v][1]);
    markerLab[v].setAttribute("x", s[v][0] + 1.5); markerLab[v].setAttribute("y", M.map_km - s[v][1] + 0.8);
  }
  marker.recon.setAttribute("stroke", s.exposed ? "#d33" : "#fff");
  const rows = [];
  threatEls.forEach(({ eff, th }, k) => {
    const sup = (s.suppressed >> k) & 1;
    const shown = th.appears_s == null || t >= th.appears_s; // pop-up threats, when a record has them
    eff.setAttribute("r", sup ? th.suppressed_km : th.radius_km);
    eff.setAttribute("visibility", shown ? "visible" : "hidden");
    rows.push(`<tr><td>${th.name}</td><td>${th.radius_km.toFixed(1)} km</td><td>${(sup ? th.suppressed_km : th.radius_km).toFixed(1)} km</td><td class="${sup ? "sup" : "act"}">${sup ? "suppressed" : "active"}</td></tr>`);
  });
  $("threats").innerHTML = "<tr><td>threat</td><td>nominal</td><td>effective</td><td></td></tr>" + rows.join("");
  eventLayer.replaceChildren();
  const shownEvents = M.events.filter((e) => e.t <= t);
  for (const e of shownEvents) {
    const k = sampleAt(e.t);
    if (k < 0) continue;
    const p = M.samples[k][e.sys === 1 ? "recon" : "jammer"];
    const [c] = kindOf(e.text);
    el("rect", { x: p[0] - 0.6, y: p[1] - 0.6, width: 1.2, height: 1.2, fill: c, transform: `rotate(45 ${p[0]} ${p[1]})` }, eventLayer);
  }
  $("events").innerHTML = shownEvents.slice(-14).map((e) => `<li>${e.t.toFixed(1)} s &middot; ${e.sys === 1 ? "recon" : "jammer"}: ${e.text}</li>`).join("");
  const last = (sys) => { let d = null; for (const x of M.decisions) { if (x.t > t) break; if (x.sys === sys) d = x; } return d; };
  const fmt = (d) => d == null ? "-" : d.heading_deg != null ? `course ${d.heading_deg.toFixed(0)} deg, ${d.speed_mps.toFixed(0)} m/s` : d.to ? `to (${d.to[0].toFixed(1)}, ${d.to[1].toFixed(1)}) km` : `speed ${d.speed_mps.toFixed(0)} m/s`;
  $("now").innerHTML = `recon: ${fmt(last(1))}${s.exposed ? ' <b class="act">EXPOSED</b>' : ""}<br>jammer: ${fmt(last(2))}`;
}

$("title").textContent = `${M.scenario}, seed ${M.seed}`;
const status = () => { $("status").textContent = M.end_s != null ? `mission end at ${M.end_s.toFixed(1)} s: ${M.outcome}` : cfg.live ? "live" : "recorded"; };
let following = true, timer = null;
slider.addEventListener("input", () => { following = +slider.value >= +slider.max - 0.2; draw(+slider.value); });
$("play").addEventListener("click", () => {
  if (timer) { clearInterval(timer); timer = null; $("play").textContent = "play"; return; }
  if (+slider.value >= +slider.max) slider.value = 0;
  $("play").textContent = "pause";
  timer = setInterval(() => { slider.value = Math.min(+slider.value + 1, +slider.max); draw(+slider.value); if (+slider.value >= +slider.max) $("play").click(); }, 50);
});

drawTimeline(); status();
slider.value = span(); draw(span());
const firstPaintMs = performance.now();

// A live mission: what was added since this page's copy, every update_ms.
let maxLagMs = 0, updates = 0;
if (cfg.live && M.end_s == null) {
  const src = new EventSource(`/events?from=${M.samples.length},${M.events.length},${M.decisions.length}`);
  src.onmessage = (ev) => {
    const u = JSON.parse(ev.data);
    M.samples.push(...u.samples); M.events.push(...u.events); M.decisions.push(...u.decisions);
    M.end_s = u.end_s; M.outcome = u.outcome; M.last_s = u.last_s;
    updates++;
    if (cfg.wall_start_ms != null) maxLagMs = Math.max(maxLagMs, Date.now() - (cfg.wall_start_ms + u.last_s * 1000));
    drawTimeline(); status();
    if (following) { slider.value = span(); draw(span()); }
    if (location.search.includes("check")) check();
    if (M.end_s != null) src.close();
  };
}

// ?check: what the page drew, read back from the drawing itself (layout forced by
// getBBox), for tools/view-check; written again after each live update.
function check() {
  {
    const centre = (e) => { const b = e.getBBox(); return [b.x + b.width / 2, b.y + b.height / 2]; };
    const onScreen = (e) => { const r = e.getBoundingClientRect(), m = map.getBoundingClientRect(); return r.width > 0 && r.left >= m.left && r.right <= m.right && r.top >= m.top && r.bottom <= m.bottom; };
    const i = sampleAt(+slider.value);
    const out = {
      first_paint_ms: firstPaintMs,
      samples: M.samples.length,
      drawn_t: i < 0 ? null : M.samples[i].t,
      vehicles: Object.fromEntries(["recon", "jammer"].map((v) => [v, { at: centre(marker[v]), visible: onScreen(marker[v]), track_points: track[v].points.numberOfItems }])),
      threats: threatEls.map(({ nom, eff, dot }) => ({ at: centre(dot), nominal_r: nom.getBBox().width / 2, effective_r: eff.getBBox().width / 2, visible: onScreen(dot) })),
      timeline_end_s: endLine.getAttribute("visibility") === "visible" ? (+endLine.getAttribute("x1") / 1000) * span() : null,
      slider_max: +slider.max,
      events: M.events.length,
      decisions: M.decisions.length,
      end_s: M.end_s,
      outcome: M.outcome,
      updates, max_lag_ms: maxLagMs,
    };
    const pre = $("check"); pre.textContent = JSON.stringify(out); pre.hidden = false;
  }
}
if (location.search.includes("check")) check();
