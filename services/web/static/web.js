// lejON web: the page. One WebSocket brings at most one update per robot per server tick; the map
// is redrawn on the next animation frame after an update. No build step, no library, works offline.
"use strict";

const TRACK_POINTS = 2000;        // as the server's services.web.view.TRACK_POINTS
const EVENTS_SHOWN = 6;
const DRAWN_KEPT = 200000;        // draw records kept for measurements (window.lejonDrawn)
const token = new URLSearchParams(location.search).get("token");

const robots = new Map();         // id -> {id, color, state, pose, truth, track, truthTrack, ...}
const bounds = {x0: -20, y0: -20, x1: 150, y1: 120};
let selected = null;
let dirty = new Map();            // robots updated since the last frame -> their update
const cardsDue = new Map();       // robots whose card is to be refreshed -> what changed
const CARD_PERIOD_MS = 200;       // cards are text: refreshed 5 times a second, not every frame
let frameWanted = false;
window.lejonDrawn = [];           // [robot, command_id, figure_index, time_base, rx_ms, drawn_ms] per update
window.lejonUpdates = 0;

// -- the stream --------------------------------------------------------------------------------

let socket = null;                // the WebSocket: the stream in, the STOP's check-ins out
let stopPressed = false;
let guarding = false;             // opt-in: this page is an e-stop endpoint while it is open
const station = "page-" + [...crypto.getRandomValues(new Uint8Array(8))].map((b) => (b % 36).toString(36)).join("");

function connect() {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  const query = token ? `?token=${encodeURIComponent(token)}` : "";
  const ws = new WebSocket(`${scheme}//${location.host}/ws${query}`);
  socket = ws;
  const status = document.getElementById("connection");
  ws.onopen = () => {
    status.textContent = "web server live (each robot says its own)"; status.className = "up";
    if (stopPressed || guarding) checkIn();
  };
  ws.onclose = () => {
    status.textContent = "web server unreachable: reconnecting… (what is shown is what it last knew)";
    status.className = "down";
    setTimeout(connect, 1000);
  };
  ws.onmessage = (message) => {
    const data = JSON.parse(message.data);
    if (data.type === "hello") { document.getElementById("guard").disabled = !data.control; return; }
    if (guarding && Date.now() - lastCheckIn >= CHECK_IN_MS) checkIn();  // timers of a hidden tab lag
    const keep = selected;
    if (data.type === "snapshot") {
      robots.clear(); document.getElementById("robots").replaceChildren();
      document.getElementById("robot").replaceChildren(); selected = null;
    }
    for (const [id, update] of Object.entries(data.robots)) apply(id, update);
    if (data.type === "snapshot" && robots.has(keep)) select_(keep);
    window.lejonUpdates += 1;
    wantFrame();
  };
}

function colorOf(id) {
  let h = 0;
  for (const c of id) h = (h * 31 + c.charCodeAt(0)) >>> 0;
  return `hsl(${(h * 137) % 360}, 65%, 42%)`;
}

function robotOf(id) {
  let r = robots.get(id);
  if (r === undefined) {
    r = {id, color: colorOf(id), state: "UNKNOWN", pose: null, truth: null, track: [], truthTrack: [],
         events: [], presence: {}, drive: null, report: null, commanded: [], card: null,
         drawn: {track: 0, truth: 0, trackDash: 0}};
    robots.set(id, r);
    r.card = makeCard(r);
    const list = document.getElementById("robots");
    const after = [...list.children].find((el) => el.dataset.robot > id);
    list.insertBefore(r.card.root, after || null);
    const option = new Option(id, id);
    const select = document.getElementById("robot");
    select.add(option);
    if (selected === null) select_(id);
  }
  return r;
}

// The view grows to hold every point, by a quarter of its span at a time, so that a robot that
// wanders to the edge changes the view (and redraws every track) seldom, not at each step.
function fit(points) {
  for (const p of points) {
    if (p === null) continue;
    const mx = Math.max(10, (bounds.x1 - bounds.x0) / 4), my = Math.max(10, (bounds.y1 - bounds.y0) / 4);
    if (p[0] < bounds.x0) bounds.x0 = p[0] - mx;
    if (p[0] > bounds.x1) bounds.x1 = p[0] + mx;
    if (p[1] < bounds.y0) bounds.y0 = p[1] - my;
    if (p[1] > bounds.y1) bounds.y1 = p[1] + my;
  }
}

// Append in place; past the bound, drop the oldest points in chunks (amortised) and return how
// many were dropped, so that the index of what is already drawn can follow.
function extend(points, fresh) {
  fit(fresh);
  for (const p of fresh) points.push(p);
  const over = points.length - TRACK_POINTS;
  if (over < TRACK_POINTS / 10) return 0;
  points.splice(0, over);
  return over;
}

function apply(id, u) {
  const r = robotOf(id);
  r.state = u.state;
  r.gone = u.gone || [];
  if (u.pose) r.pose = u.pose;
  if (u.truth) r.truth = u.truth;
  if (u.report) r.report = u.report;
  if (u.presence) r.presence = u.presence;
  if ("drive" in u) {
    const before = JSON.stringify(r.drive && r.drive.commanded);
    r.drive = u.drive;
    if (JSON.stringify(u.drive && u.drive.commanded) !== before) {
      r.commanded = commandedTrack(u.drive && u.drive.commanded);
      commandedStale = true;
    }
  }
  if (u.full) { layerStale = true; commandedStale = true; }
  if (u.full) { r.track = []; r.truthTrack = []; }
  r.drawn.track = Math.max(0, r.drawn.track - extend(r.track, u.track || []));
  r.drawn.truth = Math.max(0, r.drawn.truth - extend(r.truthTrack, u.truth_track || []));
  r.events = (u.full ? [] : r.events).concat(u.events || []).slice(-EVENTS_SHOWN);
  dirty.set(id, u);
  // What the card must show is gathered here, at every update, not at the next frame: a
  // background tab gets no frames, and the timer that refreshes the cards still runs there.
  const card = cardsDue.get(id) || {};
  cardsDue.set(id, {presence: card.presence || "presence" in u, drive: card.drive || "drive" in u,
                    events: card.events || u.full || (u.events && u.events.length > 0)});
}

// -- geometry: the commanded figures as a polyline (as lejon_bus.figures.target_pose) -----------

function compose(base, local) {
  const t = base[2] * Math.PI / 180, c = Math.cos(t), s = Math.sin(t);
  return [base[0] + c * local[0] - s * local[1], base[1] + s * local[0] + c * local[1], base[2] + local[2]];
}

function targetPose(f, part) {
  if (f.type === "translate") return [f.distance_cm * part, 0, 0];
  if (f.type === "rotate") return [0, 0, f.angle_deg * part];
  const theta = f.angle_deg * part * Math.PI / 180, side = Math.sign(theta);
  return [f.radius_cm * Math.sin(Math.abs(theta)), side * f.radius_cm * (1 - Math.cos(theta)), f.angle_deg * part];
}

function commandedTrack(commanded) {
  if (!commanded) return [];
  let start = commanded.start;
  const points = [start];
  points.ends = [start];
  points.done = commanded.done;
  for (const f of commanded.figures) {
    const steps = f.type === "curve" ? Math.min(720, Math.max(8, Math.ceil(Math.abs(f.angle_deg) / 5))) : 1;
    let end = start;
    for (let k = 1; k <= steps; k++) { end = compose(start, targetPose(f, k / steps)); points.push(end); }
    start = end;
    points.ends.push(end);
  }
  fit(points);
  return points;
}

// -- drawing: a track layer drawn incrementally, and an overlay redrawn each frame ----------------
// Three stacked canvases: the grid and the commanded paths (redrawn when one changes), the tracks
// (only the segments added since the last frame; whole when the view's size or bounds change), and
// the overlay of what moves, the robots' markers and names (every frame).

let layerKey = "";
let layerStale = true;      // the tracks' layer is redrawn whole on the next frame
let commandedStale = true;  // the bottom layer (grid, commanded paths) too
window.lejonFrames = {count: 0, ms: 0, max: 0, redraws: 0};  // frames, time drawing, whole redraws

function wantFrame() {
  if (!frameWanted) { frameWanted = true; requestAnimationFrame(draw); }
}

function sized(canvas, v) {
  if (canvas.width !== Math.round(v.w * v.ratio) || canvas.height !== Math.round(v.h * v.ratio)) {
    canvas.width = Math.round(v.w * v.ratio); canvas.height = Math.round(v.h * v.ratio);
  }
  const g = canvas.getContext("2d");
  g.setTransform(v.ratio, 0, 0, v.ratio, 0, 0);
  return g;
}

function viewOf(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  const scale = Math.min((w - 40) / (bounds.x1 - bounds.x0), (h - 40) / (bounds.y1 - bounds.y0));
  const ox = 20 + ((w - 40) - scale * (bounds.x1 - bounds.x0)) / 2 - scale * bounds.x0;
  const oy = h - 20 - ((h - 40) - scale * (bounds.y1 - bounds.y0)) / 2 + scale * bounds.y0;
  return {w, h, ratio, scale, X: (x) => ox + scale * x, Y: (y) => oy - scale * y,
          key: `${w}x${h}x${ratio}/${scale.toFixed(6)}/${ox.toFixed(2)}/${oy.toFixed(2)}`};
}

function draw() {
  frameWanted = false;
  const began = performance.now();
  const overlay = document.getElementById("map"), layer = document.getElementById("tracks");
  const base = document.getElementById("commanded");
  const v = viewOf(overlay);
  const viewChanged = v.key !== layerKey;
  const b = sized(base, v);
  if (commandedStale || viewChanged) {
    b.clearRect(0, 0, v.w, v.h);
    grid(b, v);
    for (const r of robots.values()) commanded(b, r, v);
    commandedStale = false;
  }
  const g = sized(layer, v);
  if (layerStale || viewChanged) {
    g.clearRect(0, 0, v.w, v.h);
    for (const r of robots.values()) r.drawn = {track: 0, truth: 0, trackDash: 0};
    layerKey = v.key; layerStale = false;
    window.lejonFrames.redraws += 1;
  }
  for (const r of robots.values()) {
    r.drawn.truth = segments(g, r.truthTrack, r.drawn.truth, v, r.color, 2, null);
    r.drawn.track = segments(g, r.track, r.drawn.track, v, r.color, 1.5, r.drawn);
  }
  const o = sized(overlay, v);
  o.clearRect(0, 0, v.w, v.h);
  for (const r of robots.values()) {
    if (r.truth) marker(o, r.truth, v, r.color, false);
    if (r.pose) marker(o, r.pose, v, r.color, true);
    if (r.pose && robots.size <= 20) {
      o.fillStyle = r.color; o.font = "12px sans-serif";
      o.fillText(r.id, v.X(r.pose[0]) + 9, v.Y(r.pose[1]) - 9);
    }
  }
  const drawn = performance.timeOrigin + performance.now();
  for (const [id, u] of dirty) {
    const r = u.report;
    if (r && !u.full) window.lejonDrawn.push([id, r.command_id, r.figure_index, r.time_base, u.rx_ms, drawn]);
  }
  if (window.lejonDrawn.length > DRAWN_KEPT) window.lejonDrawn.splice(0, window.lejonDrawn.length - DRAWN_KEPT);
  dirty = new Map();
  const stats = window.lejonFrames, spent = performance.now() - began;
  stats.count += 1; stats.ms += spent; stats.max = Math.max(stats.max, spent);
}

function commanded(g, r, v) {
  if (r.commanded.length === 0) return;
  g.strokeStyle = r.commanded.done ? "rgba(0,0,0,0.08)" : "rgba(0,0,0,0.16)";
  g.lineWidth = 6; g.lineJoin = "round";
  g.beginPath();
  r.commanded.forEach((p, i) => (i ? g.lineTo(v.X(p[0]), v.Y(p[1])) : g.moveTo(v.X(p[0]), v.Y(p[1]))));
  g.stroke();
  g.fillStyle = "rgba(0,0,0,0.3)";
  for (const p of r.commanded.ends) { g.beginPath(); g.arc(v.X(p[0]), v.Y(p[1]), 3, 0, 2 * Math.PI); g.fill(); }
}

// The points from index `from - 1` on (the last one drawn, to join it); returns the new `from`.
// A dashed track keeps its dash phase in `dash.trackDash`, so that short pieces still look dashed.
function segments(g, points, from, v, color, width, dash) {
  if (points.length - from < 1 || points.length < 2) return points.length;
  g.strokeStyle = color; g.lineWidth = width; g.lineJoin = "round"; g.lineCap = "butt";
  g.setLineDash(dash ? [5, 4] : []);
  if (dash) g.lineDashOffset = -dash.trackDash;
  g.beginPath();
  let last = null, length = 0;
  for (let i = Math.max(0, from - 1); i < points.length; i++) {
    const p = points[i];
    if (p === null) { last = null; continue; }
    const x = v.X(p[0]), y = v.Y(p[1]);
    if (last) { g.lineTo(x, y); length += Math.hypot(x - last[0], y - last[1]); } else g.moveTo(x, y);
    last = [x, y];
  }
  g.stroke(); g.setLineDash([]);
  if (dash) dash.trackDash += length;
  return points.length;
}

function grid(g, v) {
  const {w, h, scale, X, Y} = v;
  const step = [10, 20, 50, 100, 200, 500, 1000].find((s) => s * scale >= 40) || 2000;
  const xs = [], ys = [];
  for (let x = Math.floor(-X(0) / scale / step) * step; x <= (w - X(0)) / scale; x += step) xs.push(x);
  for (let y = Math.floor((Y(0) - h) / scale / step) * step; y <= Y(0) / scale; y += step) ys.push(y);
  g.lineWidth = 1; g.strokeStyle = "#eee";
  g.beginPath();
  for (const x of xs) { g.moveTo(X(x), 0); g.lineTo(X(x), h); }
  for (const y of ys) { g.moveTo(0, Y(y)); g.lineTo(w, Y(y)); }
  g.stroke();
  g.font = "10px sans-serif"; g.fillStyle = "#999";
  // Each label where it overlaps none drawn before: the unit first, at the bottom right, then
  // the x labels along the bottom, then the y labels along the left (window.lejonAxis: the boxes).
  const boxes = [];
  const label = (text, x, y) => {
    const box = [x, y - 10, x + g.measureText(text).width, y];
    if (boxes.some((b) => box[0] < b[2] + 2 && b[0] < box[2] + 2 && box[1] < b[3] && b[1] < box[3])) return;
    if (box[0] < 0 || box[2] > w || box[1] < 0 || box[3] > h) return;
    boxes.push(box); g.fillText(text, x, y);
  };
  label("cm", w - 18, h - 4);
  for (const x of xs) label(`${x}`, X(x) + 2, h - 4);
  for (const y of ys) label(`${y}`, 2, Y(y) - 2);
  window.lejonAxis = boxes;
}

function marker(g, pose, v, color, filled) {
  const t = pose[2] * Math.PI / 180, x = v.X(pose[0]), y = v.Y(pose[1]);
  g.beginPath();
  g.moveTo(x + 9 * Math.cos(t), y - 9 * Math.sin(t));
  g.lineTo(x + 6 * Math.cos(t + 2.5), y - 6 * Math.sin(t + 2.5));
  g.lineTo(x + 6 * Math.cos(t - 2.5), y - 6 * Math.sin(t - 2.5));
  g.closePath();
  if (filled) { g.fillStyle = color; g.fill(); } else { g.strokeStyle = color; g.lineWidth = 1.5; g.stroke(); }
}

// -- the robot list ------------------------------------------------------------------------------

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}

function makeCard(r) {
  const root = el("div", "robot"); root.dataset.robot = r.id; root.id = `robot-${r.id}`;
  const head = el("div", "head"), swatch = el("span", "swatch");
  swatch.style.background = r.color;
  const state = el("span", "state", r.state);
  head.append(swatch, el("span", "name", r.id), state);
  const presence = el("div", "presence"), pose = el("div", "pose"), queue = el("div", "queue");
  const lease = el("div", "lease"), estop = el("div", "estop");
  const events = el("ol", "events");
  root.append(head, presence, estop, lease, pose, queue, events);
  root.onclick = () => select_(r.id);
  return {root, state, presence, pose, queue, lease, estop, events};
}

const fmt = (v) => v.toFixed(1).padStart(7);
// The heading as a compass reads it, (-180°, 180°]; the unwrapped one counts turns, said beside.
function wrapped(theta) { const w = ((theta + 180) % 360 + 360) % 360 - 180; return w === -180 ? 180 : w; }
function headingText(theta) {
  const turns = Math.trunc(theta / 360);
  return `θ ${fmt(wrapped(theta))}°${turns ? ` (${turns > 0 ? "+" : ""}${turns} turn${Math.abs(turns) > 1 ? "s" : ""})` : ""}`;
}
const poseText = (p) => `x ${fmt(p[0])}  y ${fmt(p[1])}  ${headingText(p[2])}`;
const by = (client) => (client ? ` by ${client}` : "");

function refreshCards() {
  for (const [id, what] of cardsDue) if (robots.has(id)) cardUpdate(robots.get(id), what);
  cardsDue.clear();
}

function cardUpdate(r, u) {
  const c = r.card, gone = r.gone || [], d = r.drive;
  const driveModelGone = gone.includes("drive-model");
  const stopped = d && d.stopped;
  let state = r.state, cls = r.state;
  if (driveModelGone) { state = "NO DRIVE-MODEL"; cls = "GONE"; }
  else if (stopped) { state = `E-STOP ${r.state}`; cls = "ESTOP"; }
  c.state.textContent = state; c.state.className = `state ${cls}`;
  c.presence.replaceChildren(...["drive-model", "steerer", "rcx-sim"].map(
    (s) => el("span", r.presence[s] ? "up" : "down", r.presence[s] === false ? `${s} gone` : s)));
  const doubt = d && d.pose_uncertain
    ? `; uncertain${d.pose_uncertainty_cm ? ` by up to ${d.pose_uncertainty_cm} cm` : ""} (reset-pose once measured)` : "";
  c.pose.textContent = r.pose ? `odometry ${poseText(r.pose)}${doubt}` : "no pose yet";
  const current = d && d.current;
  let now = current
    ? `running ${current.command_id} #${current.figure_index} ${current.figure.type}${by(current.client)}` : "no figure running";
  const queued = d ? d.queue.map((p) => `${p.command_id} (${p.figures})${by(p.client)}`).join(", ") : "";
  now = queued ? `${now}; queued ${queued}` : now;
  if (driveModelGone) now = `services gone (${gone.join(", ")}): it may be doing anything. Last known: ${r.state}, ${now}`;
  else if (gone.length) now = `${gone.join(", ")} gone: no figure can run. ${now}`;
  c.queue.textContent = now;
  const lease = d && d.lease;
  c.lease.textContent = lease ? `leased by ${lease.holder || "an anonymous client"} until ${lease.until.slice(11, 19)} UTC` : "";
  c.estop.textContent = stopped
    ? (d.estop.length ? `E-STOP held by ${d.estop.join(", ")}: release there, then resume`
                      : "E-STOP released: Resume moves it again")
    : "";
  if (u.events) {
    c.events.replaceChildren(...r.events.slice().reverse().map((e) => {
      const reason = e.reason ? ` (${e.reason})` : "";
      return el("li", e.kind, `${e.kind} ${e.command_id} #${e.figure_index}${by(e.client)}${reason}`);
    }));
  }
}

function select_(id) {
  selected = id;
  document.getElementById("robot").value = id;
  for (const r of robots.values()) r.card.root.classList.toggle("selected", r.id === id);
  const r = robots.get(id);
  if (r) document.getElementById("legend").style.setProperty("--robot", r.color);
}

// -- controls: the documented queries, through the server ---------------------------------------

async function send(route, body) {
  const result = document.getElementById("result");
  if (selected === null) { show(result, "refused", "refused robot: no robot to drive yet"); return; }
  const headers = {"Content-Type": "application/json"};
  if (token) headers["X-Lejon-Token"] = token;
  let reply, response;
  try {
    response = await fetch(`/api/robots/${encodeURIComponent(selected)}/${route}`,
                           {method: "POST", headers, body: JSON.stringify(body)});
  } catch (error) {
    show(result, "refused", "The web server does not answer: is `lejon web` still running? Nothing was sent to the robot.");
    return;
  }
  try { reply = await response.json(); } catch (error) {
    const why = response.status === 413 ? "the path is too large (at most 1 MiB of JSON)" : `HTTP ${response.status}`;
    show(result, "refused", `The web server refused it: ${why}. Nothing changed.`); return;
  }
  if (reply.type === "rejected") show(result, "refused", sentence(reply.field, reply.rule));
  else if (reply.type === "accepted") {
    show(result, "accepted", `accepted ${reply.command_id}: ${reply.figure_count} figure(s), queue position ${reply.queue_position}`);
  } else show(result, "accepted", `${body.type} done, state ${reply.state}${reply.affected.length ? ": " + reply.affected.join(", ") : ""}`);
}

function show(element, kind, text) { element.className = kind; element.textContent = text; }

// A refusal as a sentence that names the field as the page shows it, and the rule without the
// code's words (msgspec's types, the state machine's internal transitions).
const FIELDS = {distance_cm: "distance", radius_cm: "radius", angle_deg: "angle", power: "power",
                command_id: "path id", state: "state", lease: "lease", estop: "e-stop", client: "client",
                robot: "robot", token: "token", figures: "path"};
function fieldText(field) {
  const m = /^figures\[(\d+)\]\.?(.*)$/.exec(field);
  if (m) return `figure ${Number(m[1]) + 1}${m[2] ? ", " + (FIELDS[m[2]] || m[2]) : ""}`;
  return FIELDS[field] || field;
}
function ruleText(rule) {
  let m = /^cannot (\w[\w-]*) in state (\w+)/.exec(rule);
  if (m) return `cannot ${m[1]} now: the robot is ${m[2].toLowerCase()}${m[2] === "IDLE" ? " (no figure runs)" : ""}`;
  m = /^Expected `(\w+)`, got `(\w+)`/.exec(rule);
  if (m) return `must be ${m[1] === "float" || m[1] === "int" ? "a number" : "a " + m[1]}${m[2] === "null" ? ", it is empty or not a number" : ", got " + m[2]}`;
  return rule.replace(/ - at `\$[^`]*`/, "");
}
function sentence(field, rule) {
  const f = fieldText(field);
  return `Refused (${f}): ${ruleText(rule)}. Nothing changed.`;
}

function number(id) {
  const text = document.getElementById(id).value.trim();
  if (text === "") return null;
  const value = Number(text);
  if (!Number.isFinite(value)) throw new RangeError(`${FIELDS[id] || id}: "${text}" is not a number`);
  return value;
}

function figureOfForm() {
  const type = document.getElementById("figure-type").value;
  const figure = {type};
  if (type === "translate") figure.distance_cm = number("distance_cm");
  if (type === "curve") figure.radius_cm = number("radius_cm");
  if (type !== "translate") figure.angle_deg = number("angle_deg");
  const power = number("power");
  if (power !== null) figure.power = power;
  return figure;
}

function setup() {
  const form = document.getElementById("figure-form");
  const type = document.getElementById("figure-type");
  form.dataset.type = type.value;
  type.onchange = () => { form.dataset.type = type.value; };
  form.onsubmit = (e) => {
    e.preventDefault();
    let figure;
    try { figure = figureOfForm(); } catch (error) {
      const [f, ...rest] = error.message.split(": ");
      show(document.getElementById("result"), "refused", `Refused (${f}): ${rest.join(": ")}. Nothing was sent.`);
      return;
    }
    send("submit", {figures: [figure]});
  };
  document.getElementById("stop").onclick = toggleStop;
  document.getElementById("guard").onchange = (e) => setGuard(e.target.checked);
  document.getElementById("robot").onchange = (e) => select_(e.target.value);
  document.getElementById("submit-path").onclick = () => {
    let parsed;
    try { parsed = JSON.parse(document.getElementById("path-json").value); } catch (error) {
      show(document.getElementById("result"), "refused", `Refused (path): it is not valid JSON (${error.message}). Nothing was sent.`);
      return;
    }
    send("submit", Array.isArray(parsed) ? {figures: parsed} : parsed);
  };
  for (const button of document.querySelectorAll("[data-control]")) {
    button.onclick = () => {
      const name = button.dataset.control;
      if (name === "cancel-all") return send("control", {type: "cancel", all: true});
      if (name === "cancel") {
        const r = robots.get(selected), current = r && r.drive && r.drive.current;
        return send("control", current ? {type: "cancel", command_id: current.command_id} : {type: "cancel", all: true});
      }
      return send("control", {type: name});
    };
  }
  window.addEventListener("resize", wantFrame);
  setInterval(refreshCards, CARD_PERIOD_MS);
  connect();
}

// -- STOP: this page is an e-stop endpoint of every robot it may control while it is pressed, and
// while it guards (opt-in): then closing it, losing its link or its checking in stops the robots --

const CHECK_IN_MS = 500;          // a sixth of the server's PAGE_ESTOP_TIMEOUT_S
let lastCheckIn = 0;

function checkIn() {
  if (socket && socket.readyState === WebSocket.OPEN) {
    socket.send(JSON.stringify({type: "estop", station, pressed: stopPressed, guard: guarding}));
    lastCheckIn = Date.now();
  }
}

function toggleStop() {
  stopPressed = !stopPressed;
  const button = document.getElementById("stop");
  button.classList.toggle("pressed", stopPressed);
  button.textContent = stopPressed ? "STOPPED · tap to release" : "STOP";
  checkIn();
  show(document.getElementById("result"), stopPressed ? "refused" : "accepted", stopPressed
    ? "E-stop pressed: the robots brake now; they move again after a release and a Resume."
    : "E-stop released here (and that of pages that went away guarding): press Resume to move again.");
}

function setGuard(on) {
  guarding = on;
  document.getElementById("guard-label").classList.toggle("on", on);
  checkIn();
  show(document.getElementById("result"), "accepted", on
    ? "Guarding: if this page closes, loses its link or stops checking in, the robots stop."
    : "Not guarding: closing this page stops nothing.");
}
setInterval(() => { if (stopPressed || guarding) checkIn(); }, CHECK_IN_MS);

setup();
