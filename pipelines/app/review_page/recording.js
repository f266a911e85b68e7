// The recording page: draws the proposal, lets the operator move, add and remove cuts and
// choose each segment's skill, and saves the decision. Plain SVG, no library.
// What comes from the lake (skill names above all) is written as text only, never as HTML:
// a label may be any string.
"use strict";

const recordingId = document.querySelector("main").dataset.recording;
const COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"];
const MIN_GAP_S = 0.5;  // a segment is at least this long
let data = null;        // the proposal, as /api/recording gives it
let cuts = [];          // change points, s
let choices = [];       // per segment: {value: "accept" | "skill:<name>" | "new", name}
let readings = null;    // per segment: the model's reading of the cuts as they are (null: the proposal's)

const svgNS = "http://www.w3.org/2000/svg";
function el(name, attrs, parent) {
  const e = document.createElementNS(svgNS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

// an HTML element holding text (never parsed as markup), with a class name if given
function html(name, text, className) {
  const e = document.createElement(name);
  if (text !== undefined) e.textContent = text;
  if (className) e.className = className;
  return e;
}

function bounds() { return [data.start_s, ...cuts, data.end_s]; }

// the proposal's segment that overlaps [a, b] most: what was recognised there
function predictedOver(a, b) {
  let best = data.segments[0], most = -1;
  for (const s of data.segments) {
    const overlap = Math.min(b, s.end_s) - Math.max(a, s.start_s);
    if (overlap > most) { most = overlap; best = s; }
  }
  return best;
}

// what the segment [a, b] (number i) is recognised as: the model's reading of the cuts
// as they are now, once read by the model; else the proposal's segment that overlaps it most
function readingOf(i, a, b) {
  return readings && readings[i] && readings[i].read_by === "model" ? readings[i] : predictedOver(a, b);
}

// with other segments than the proposal's (a cut added or removed), ask the model to read
// them as they are, again after each move (a cut added beside a motion the library lacks
// makes a segment the proposal never had); an answer for cuts moved since is dropped. As
// many segments as proposed: each keeps the proposal's answer, as `skillbank review move`
async function reread() {
  if (cuts.length === data.change_points_s.length) { if (readings) { readings = null; segmentRows(); } return; }
  const asked = cuts.join(",");
  const answer = await fetch(`/api/read/${encodeURIComponent(recordingId)}?cuts=${encodeURIComponent(asked)}`);
  const out = await answer.json();
  if (asked !== cuts.join(",")) return;
  readings = answer.ok ? out.segments : null;
  if (!answer.ok) say(`The segments could not be read again: ${out.error}`, "error");
  segmentRows();
}

function segmentOf(t) {
  let i = 0;
  while (i < cuts.length && t >= cuts[i]) i++;
  return i;
}

function drawPath(svgId, hIndex, vIndex, flipH) {
  const svg = document.getElementById(svgId);
  svg.replaceChildren();
  const h = data[hIndex], v = data[vIndex];
  const span = Math.max(Math.max(...h) - Math.min(...h), Math.max(...v) - Math.min(...v), 1);
  const cx = (Math.max(...h) + Math.min(...h)) / 2, cy = (Math.max(...v) + Math.min(...v)) / 2;
  const sx = x => 150 + (flipH ? -1 : 1) * (x - cx) / span * 260, sy = y => 150 - (y - cy) / span * 260;
  let current = -1, points = [];
  const flush = () => { if (points.length > 1) el("polyline", {points: points.join(" "), fill: "none", stroke: COLOURS[current % COLOURS.length], "stroke-width": 2}, svg); };
  for (let i = 0; i < data.t.length; i++) {
    const s = segmentOf(data.t[i]);
    const p = `${sx(h[i]).toFixed(1)},${sy(v[i]).toFixed(1)}`;
    if (s !== current) { flush(); points = points.length ? [points[points.length - 1]] : []; current = s; }
    points.push(p);
  }
  flush();
  el("circle", {cx: sx(h[0]), cy: sy(v[0]), r: 4, fill: "crimson"}, svg);
}

function drawChannels() {
  const svg = document.getElementById("channels");
  svg.replaceChildren();
  const W = 900, H = 260, left = 50, right = 880, top = 24, bottom = 230;
  const tx = t => left + (t - data.start_s) / (data.end_s - data.start_s) * (right - left);
  const centred = ["x", "y", "z"].map(c => { const m = data[c].reduce((a, b) => a + b, 0) / data[c].length; return data[c].map(v => v - m); });
  const lo = Math.min(...centred.flat()), hi = Math.max(...centred.flat());
  const ty = v => bottom - (v - lo) / Math.max(hi - lo, 1) * (bottom - top);
  el("line", {x1: left, y1: bottom, x2: right, y2: bottom, stroke: "#999"}, svg);
  ["x", "y", "z"].forEach((c, k) => {
    const pts = data.t.map((t, i) => `${tx(t).toFixed(1)},${ty(centred[k][i]).toFixed(1)}`).join(" ");
    el("polyline", {points: pts, fill: "none", stroke: ["#1f77b4", "#ff7f0e", "#2ca02c"][k], "stroke-width": 1.5}, svg);
    el("text", {x: right - 60 + 20 * k, y: H - 8, fill: ["#1f77b4", "#ff7f0e", "#2ca02c"][k]}, svg).textContent = c;
  });
  for (let s = Math.ceil(data.start_s); s <= data.end_s; s += 2) {
    el("text", {x: tx(s) - 6, y: bottom + 16, fill: "#555"}, svg).textContent = `${s}`;
  }
  el("text", {x: left, y: H - 8, fill: "#555"}, svg).textContent = "time [s]; position minus its mean [mm]";
  const b = bounds();
  for (let i = 0; i + 1 < b.length; i++) {
    el("text", {x: (tx(b[i]) + tx(b[i + 1])) / 2 - 20, y: 14, fill: COLOURS[i % COLOURS.length]}, svg).textContent = `#${i}`;
  }
  cuts.forEach((c, i) => {
    const g = el("g", {class: "marker", "data-index": i, id: `cut-${i}`}, svg);
    el("line", {x1: tx(c), y1: top, x2: tx(c), y2: bottom}, g);
    el("rect", {class: "grip", x: tx(c) - 6, y: top - 4, width: 12, height: bottom - top + 8}, g);  // what the mouse takes
    el("rect", {class: "handle", x: tx(c) - 6, y: top - 10, width: 12, height: 12, rx: 2}, g);
    g.addEventListener("pointerdown", ev => startDrag(ev, i, tx));
    g.addEventListener("dblclick", () => { cuts.splice(i, 1); changedCount(); });
  });
}

function startDrag(ev, i, tx) {
  ev.preventDefault();
  const svg = document.getElementById("channels");
  const rect = svg.getBoundingClientRect();
  const toTime = clientX => data.start_s + (clientX - rect.left - 50) / (880 - 50) * (data.end_s - data.start_s);
  const move = e => {
    const b = bounds();
    const t = Math.min(Math.max(toTime(e.clientX), b[i] + MIN_GAP_S), b[i + 2] - MIN_GAP_S);
    cuts[i] = Math.round(t * 100) / 100;
    redraw(false);
  };
  const up = () => { window.removeEventListener("pointermove", move); window.removeEventListener("pointerup", up); reread(); };
  window.addEventListener("pointermove", move);
  window.addEventListener("pointerup", up);
}

function changedCount() {
  // the segments are new: each starts as the model reads it (``reread``)
  const b = bounds();
  choices = [];
  for (let i = 0; i + 1 < b.length; i++) choices.push({value: "accept", name: ""});
  readings = null;
  redraw(true);
  reread();
}

function segmentRows() {
  const body = document.querySelector("#segments tbody");
  body.replaceChildren();
  const b = bounds();
  for (let i = 0; i + 1 < b.length; i++) {
    const p = readingOf(i, b[i], b[i + 1]);
    const tr = document.createElement("tr");
    tr.id = `segment-${i}`;
    tr.dataset.readBy = p.read_by || "proposal";
    const number = html("td", `#${i}`);
    number.style.color = COLOURS[i % COLOURS.length];
    // how sure in words (sure / unsure / looks new, with the cut-off); the scores are in the JSON
    tr.append(number, html("td", `${b[i].toFixed(2)} s`, "from"), html("td", `${b[i + 1].toFixed(2)} s`, "to"),
              html("td", p.skill), html("td", p.confidence_text, `confidence ${p.confidence.replace(" ", "-")}`), html("td"));
    const select = document.createElement("select");
    select.className = "choice";
    const options = [["accept", `${p.skill} (as recognised)`], ...data.library.map(s => [`skill:${s}`, s]), ["new", "a new skill..."]];
    for (const [value, text] of options) { const o = document.createElement("option"); o.value = value; o.textContent = text; select.appendChild(o); }
    select.value = choices[i].value;
    const name = document.createElement("input");
    name.className = "new-name"; name.placeholder = "name of the new skill"; name.value = choices[i].name;
    name.style.display = choices[i].value === "new" ? "inline" : "none";
    select.addEventListener("change", () => { choices[i].value = select.value; name.style.display = select.value === "new" ? "inline" : "none"; });
    name.addEventListener("input", () => { choices[i].name = name.value.trim(); });
    tr.lastChild.append(select, name);
    body.appendChild(tr);
  }
}

function updateSpans() {
  const b = bounds();
  document.querySelectorAll("#segments tbody tr").forEach((tr, i) => {
    tr.querySelector(".from").textContent = `${b[i].toFixed(2)} s`;
    tr.querySelector(".to").textContent = `${b[i + 1].toFixed(2)} s`;
  });
}

function range(values) { return Math.max(...values) - Math.min(...values); }

function redraw(rows) {
  drawChannels();
  drawPath("top", "y", "x", true);
  // the side view along whichever horizontal axis the motion spans more
  const along = range(data.x) >= range(data.y) ? "x" : "y";
  document.getElementById("side-title").textContent = `Seen from the side (${along} and height z)`;
  drawPath("side", along, "z", along === "y");
  if (rows) segmentRows(); else updateSpans();
}

function decision() {
  const b = bounds();
  const sameCount = cuts.length === data.change_points_s.length;
  const segments = choices.map((c, i) => {
    if (c.value === "new") return {decision: "new", skill: c.name};
    if (c.value.startsWith("skill:")) return {decision: "relabel", skill: c.value.slice(6)};
    return sameCount ? {decision: "accept"} : {decision: "relabel", skill: readingOf(i, b[i], b[i + 1]).skill};
  });
  return {recording_id: recordingId, proposal_id: data.proposal_id, reviewer: "", change_points_s: cuts, segments};
}

async function save(body) {
  body.reviewer = reviewerName();
  if (!body.reviewer) return;  // asked for; the cuts and choices stay as they are
  const answer = await fetch("/api/decision", {method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body)});
  const out = await answer.json();
  if (!answer.ok) { say(`Not saved: ${out.error}`, "error"); return; }
  say(`Saved (${out.written.split("/").pop()}). Waiting for the annotation sensor to take it in...`, "ok");
  follow();
}

async function follow() {
  const progress = document.getElementById("progress");
  const tick = async () => {
    const s = await (await fetch(`/api/status/${encodeURIComponent(recordingId)}`)).json();
    const lines = [];
    if (s.status === "pending") lines.push("The decision waits in the inbox for the annotation sensor.");
    else lines.push(`Taken in by the annotation sensor (decision ${s.kept}): ${s.status}.`);
    if (s.model_now && s.model_now !== data.model_now) lines.push(`The re-trained model is ready (${s.model_now}).`);
    else if (s.status !== "pending") lines.push("The models re-train if the library changed.");
    progress.replaceChildren(...lines.map(l => html("p", l, "progress-line")));
    progress.dataset.status = s.status;
    if (!(s.model_now && s.model_now !== data.model_now)) setTimeout(tick, 2000);
  };
  tick();
}

async function load() {
  const answer = await fetch(`/api/recording/${encodeURIComponent(recordingId)}`);
  data = await answer.json();
  if (!answer.ok) { say(data.error, "error"); return; }
  cuts = data.change_points_s.slice();
  choices = data.segments.map(() => ({value: "accept", name: ""}));
  document.getElementById("summary").textContent =
    `${data.start_s.toFixed(2)} to ${data.end_s.toFixed(2)} s, ${data.segments.length} segment(s) proposed, status: ${data.status}` +
    ` (proposal ${data.proposal_id}, model ${data.model_version})`;
  const templates = document.getElementById("templates");
  for (const [skill, id] of Object.entries(data.templates)) {
    const picture = html("img");
    picture.src = `/template/${encodeURIComponent(id)}.png`;
    picture.alt = skill;
    const f = html("figure");
    f.append(picture, html("figcaption", skill));
    templates.appendChild(f);
  }
  redraw(true);
}

document.getElementById("add-cut").addEventListener("click", () => {
  const b = bounds();
  let longest = 0;
  for (let i = 1; i + 1 < b.length; i++) if (b[i + 1] - b[i] > b[longest + 1] - b[longest]) longest = i;
  cuts.push(Math.round((b[longest] + b[longest + 1]) / 2 * 100) / 100);
  cuts.sort((p, q) => p - q);
  changedCount();
});
document.getElementById("save").addEventListener("click", () => save(decision()));
document.getElementById("confirm").addEventListener("click", () => {
  cuts = data.change_points_s.slice();
  readings = null;
  choices = data.segments.map(() => ({value: "accept", name: ""}));
  redraw(true);
  save(decision());
});
load();
