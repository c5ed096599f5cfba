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
let frameWanted = false;
window.lejonDrawn = [];           // [robot, command_id, figure_index, time_base, rx_ms, drawn_ms] per update
window.lejonUpdates = 0;

// -- the stream --------------------------------------------------------------------------------

function connect() {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(`${scheme}//${location.host}/ws`);
  const status = document.getElementById("connection");
  ws.onopen = () => { status.textContent = "live"; status.className = "up"; };
  ws.onclose = () => {
    status.textContent = "reconnecting…"; status.className = "down";
    setTimeout(connect, 1000);
  };
  ws.onmessage = (message) => {
    const data = JSON.parse(message.data);
    if (data.type === "snapshot") { robots.clear(); document.getElementById("robots").replaceChildren(); }
    for (const [id, update] of Object.entries(data.robots)) apply(id, update);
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
         events: [], presence: {}, drive: null, report: null, commanded: [], card: null};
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

function extend(points, fresh, full) {
  const out = full ? fresh.slice() : points.concat(fresh);
  for (const p of fresh) {
    if (p === null) continue;
    bounds.x0 = Math.min(bounds.x0, p[0] - 10); bounds.x1 = Math.max(bounds.x1, p[0] + 10);
    bounds.y0 = Math.min(bounds.y0, p[1] - 10); bounds.y1 = Math.max(bounds.y1, p[1] + 10);
  }
  return out.length > TRACK_POINTS ? out.slice(out.length - TRACK_POINTS) : out;
}

function apply(id, u) {
  const r = robotOf(id);
  r.state = u.state;
  if (u.pose) r.pose = u.pose;
  if (u.truth) r.truth = u.truth;
  if (u.report) r.report = u.report;
  if (u.presence) r.presence = u.presence;
  if ("drive" in u) { r.drive = u.drive; r.commanded = commandedTrack(u.drive && u.drive.commanded); }
  r.track = extend(r.track, u.track || [], u.full);
  r.truthTrack = extend(r.truthTrack, u.truth_track || [], u.full);
  r.events = (u.full ? [] : r.events).concat(u.events || []).slice(-EVENTS_SHOWN);
  dirty.set(id, u);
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
    const steps = f.type === "curve" ? 24 : 1;
    let end = start;
    for (let k = 1; k <= steps; k++) { end = compose(start, targetPose(f, k / steps)); points.push(end); }
    start = end;
    points.ends.push(end);
  }
  extend([], points, true);
  return points;
}

// -- drawing -------------------------------------------------------------------------------------

function wantFrame() {
  if (!frameWanted) { frameWanted = true; requestAnimationFrame(draw); }
}

function draw() {
  frameWanted = false;
  const canvas = document.getElementById("map");
  const ratio = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.round(w * ratio)) { canvas.width = Math.round(w * ratio); canvas.height = Math.round(h * ratio); }
  const g = canvas.getContext("2d");
  g.setTransform(ratio, 0, 0, ratio, 0, 0);
  g.clearRect(0, 0, w, h);
  const scale = Math.min((w - 40) / (bounds.x1 - bounds.x0), (h - 40) / (bounds.y1 - bounds.y0));
  const ox = 20 + ((w - 40) - scale * (bounds.x1 - bounds.x0)) / 2 - scale * bounds.x0;
  const oy = h - 20 - ((h - 40) - scale * (bounds.y1 - bounds.y0)) / 2 + scale * bounds.y0;
  const X = (x) => ox + scale * x, Y = (y) => oy - scale * y;
  grid(g, w, h, scale, X, Y);
  for (const r of robots.values()) {
    if (r.commanded.length === 0) continue;
    const shade = r.commanded.done ? "rgba(0,0,0,0.08)" : "rgba(0,0,0,0.16)";
    path(g, r.commanded, X, Y, shade, 6, []);
    g.fillStyle = "rgba(0,0,0,0.3)";
    for (const p of r.commanded.ends) { g.beginPath(); g.arc(X(p[0]), Y(p[1]), 3, 0, 2 * Math.PI); g.fill(); }
  }
  for (const r of robots.values()) {
    path(g, r.truthTrack, X, Y, r.color, 2, []);
    path(g, r.track, X, Y, r.color, 1.5, [5, 4]);
    if (r.truth) marker(g, r.truth, X, Y, r.color, false);
    if (r.pose) marker(g, r.pose, X, Y, r.color, true);
    if (r.pose && robots.size <= 20) {
      g.fillStyle = r.color; g.font = "12px sans-serif";
      g.fillText(r.id, X(r.pose[0]) + 9, Y(r.pose[1]) - 9);
    }
  }
  const drawn = performance.timeOrigin + performance.now();
  for (const [id, u] of dirty) {
    cardUpdate(robots.get(id), u);
    const r = u.report;
    if (r && !u.full) window.lejonDrawn.push([id, r.command_id, r.figure_index, r.time_base, u.rx_ms, drawn]);
  }
  if (window.lejonDrawn.length > DRAWN_KEPT) window.lejonDrawn.splice(0, window.lejonDrawn.length - DRAWN_KEPT);
  dirty = new Map();
}

function grid(g, w, h, scale, X, Y) {
  const step = [10, 20, 50, 100, 200, 500, 1000].find((s) => s * scale >= 40) || 2000;
  g.lineWidth = 1; g.strokeStyle = "#eee"; g.fillStyle = "#999"; g.font = "10px sans-serif";
  const x0 = Math.floor((0 - X(0)) / scale / step) * step, x1 = (w - X(0)) / scale;
  for (let x = x0; x <= x1; x += step) {
    g.beginPath(); g.moveTo(X(x), 0); g.lineTo(X(x), h); g.stroke(); g.fillText(`${x}`, X(x) + 2, h - 4);
  }
  const y0 = Math.floor((Y(0) - h) / scale / step) * step, y1 = Y(0) / scale;
  for (let y = y0; y <= y1; y += step) {
    g.beginPath(); g.moveTo(0, Y(y)); g.lineTo(w, Y(y)); g.stroke(); g.fillText(`${y}`, 2, Y(y) - 2);
  }
  g.fillText("cm", w - 18, h - 4);
}

function path(g, points, X, Y, color, width, dash) {
  if (points.length < 2) return;
  g.strokeStyle = color; g.lineWidth = width; g.setLineDash(dash); g.lineJoin = "round";
  g.beginPath();
  let pen = false;
  for (const p of points) {
    if (p === null) { pen = false; continue; }
    if (pen) g.lineTo(X(p[0]), Y(p[1])); else { g.moveTo(X(p[0]), Y(p[1])); pen = true; }
  }
  g.stroke(); g.setLineDash([]);
}

function marker(g, pose, X, Y, color, filled) {
  const t = pose[2] * Math.PI / 180, x = X(pose[0]), y = Y(pose[1]);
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
  const events = el("ol", "events");
  root.append(head, presence, pose, queue, events);
  root.onclick = () => select_(r.id);
  return {root, state, presence, pose, queue, events};
}

const fmt = (v) => v.toFixed(1).padStart(7);
const poseText = (p) => `x ${fmt(p[0])}  y ${fmt(p[1])}  θ ${fmt(p[2])}°`;

function cardUpdate(r, u) {
  const c = r.card;
  c.state.textContent = r.state; c.state.className = `state ${r.state}`;
  if (u.presence) {
    c.presence.replaceChildren(...["drive-model", "steerer", "rcx-sim"].map(
      (s) => el("span", r.presence[s] ? "up" : "down", s)));
  }
  c.pose.textContent = r.pose ? `odometry ${poseText(r.pose)}` : "no pose yet";
  if ("drive" in u) {
    const d = r.drive, current = d && d.current;
    const now = current ? `running ${current.command_id} #${current.figure_index} ${current.figure.type}` : "no figure running";
    const queued = d ? d.queue.map((p) => `${p.command_id} (${p.figures})`).join(", ") : "";
    c.queue.textContent = queued ? `${now}; queued ${queued}` : now;
  }
  if (u.full || (u.events && u.events.length)) {
    c.events.replaceChildren(...r.events.slice().reverse().map((e) => {
      const reason = e.reason ? ` (${e.reason})` : "";
      return el("li", e.kind, `${e.kind} ${e.command_id} #${e.figure_index}${reason}`);
    }));
  }
}

function select_(id) {
  selected = id;
  document.getElementById("robot").value = id;
  for (const r of robots.values()) r.card.root.classList.toggle("selected", r.id === id);
}

// -- controls: the documented queries, through the server ---------------------------------------

async function send(route, body) {
  const result = document.getElementById("result");
  if (selected === null) { show(result, "refused", "refused robot: no robot to drive yet"); return; }
  const headers = {"Content-Type": "application/json"};
  if (token) headers["X-Lejon-Token"] = token;
  let reply;
  try {
    const response = await fetch(`/api/robots/${encodeURIComponent(selected)}/${route}`,
                                 {method: "POST", headers, body: JSON.stringify(body)});
    reply = await response.json();
  } catch (error) {
    show(result, "refused", `refused server: ${error}`); return;
  }
  if (reply.type === "rejected") show(result, "refused", `refused ${reply.field}: ${reply.rule}`);
  else if (reply.type === "accepted") {
    show(result, "accepted", `accepted ${reply.command_id}: ${reply.figure_count} figure(s), queue position ${reply.queue_position}`);
  } else show(result, "accepted", `${body.type} done, state ${reply.state}${reply.affected.length ? ": " + reply.affected.join(", ") : ""}`);
}

function show(element, kind, text) { element.className = kind; element.textContent = text; }

function number(id) {
  const text = document.getElementById(id).value.trim();
  return text === "" ? null : Number(text);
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
  form.onsubmit = (e) => { e.preventDefault(); send("submit", {figures: [figureOfForm()]}); };
  document.getElementById("robot").onchange = (e) => select_(e.target.value);
  document.getElementById("submit-path").onclick = () => {
    let parsed;
    try { parsed = JSON.parse(document.getElementById("path-json").value); } catch (error) {
      show(document.getElementById("result"), "refused", `refused path: is not valid JSON (${error.message})`);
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
  connect();
}

setup();
