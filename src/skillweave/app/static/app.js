"use strict";
// skillweave app page: plain JS, no dependencies. window.sw exposes state the browser tests read.
const $ = (id) => document.getElementById(id);
const sw = (window.sw = { frames: 0, latencies: [], lastFrame: null, qa: null, label: null, trace: null, errors: [] });

function showError(msg) {
  const e = $("error");
  e.textContent = msg;
  e.hidden = false;
  sw.errors.push(msg);
}
function clearError() { $("error").hidden = true; }

async function api(method, path, body) {
  const opt = { method, headers: {} };
  if (body !== undefined) {
    opt.body = typeof body === "string" ? body : JSON.stringify(body);
    opt.headers["Content-Type"] = "application/json";
  }
  const r = await fetch(path, opt);
  let data;
  try { data = await r.json(); } catch (_) { data = { error: `HTTP ${r.status}` }; }
  if (!r.ok || data.error) {
    showError(data.error || `HTTP ${r.status}`);
    return null;
  }
  clearError();
  return data;
}

// ---------------------------------------------------------------- tabs
let current = "teleop";
function show(page) {
  current = page;
  for (const s of document.querySelectorAll(".page")) s.hidden = s.id !== `page-${page}`;
  for (const b of document.querySelectorAll(".tab")) b.classList.toggle("active", b.dataset.page === page);
  if (page === "qa") qaRefresh();
  if (page === "label") labelRefresh();
  if (page === "compose") traceList();
}
for (const b of document.querySelectorAll(".tab")) b.addEventListener("click", () => show(b.dataset.page));

// ---------------------------------------------------------------- teleoperation
const KEYMAP = { ArrowUp: "up", ArrowDown: "down", ArrowLeft: "left", ArrowRight: "right",
                 w: "up", s: "down", a: "left", d: "right", W: "up", S: "down", A: "left", D: "right",
                 q: "raise", e: "lower", Q: "raise", E: "lower", PageUp: "raise", PageDown: "lower" };
let gripperClosed = false;
const held = new Set();
let ws = null, keySeq = 0;
const pending = new Map(); // key message seq -> performance.now() of the press
const frameTimes = [];

function wsSend(msg) { if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg)); }
sw.wsSendRaw = (text) => ws.send(text);
sw.reset = (seed) => wsSend({ type: "reset", seed });  // a chosen start (tests, reproducible screenshots)
sw.sendStart = (task) => wsSend({ type: "start", task, lfii: $("lfii").checked });

function connect(task) {
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws/teleop`;
  ws = new WebSocket(url);
  ws.onopen = () => sw.sendStart(task);
  ws.onclose = () => { sw.connected = false; };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "frame") onFrame(m);
    else if (m.type === "error") showError(m.message);
    else if (m.type === "loading") { sw.loading = m.task; $("state").textContent = `loading ${m.task}…`; }
    else if (m.type === "started") { sw.connected = true; sw.loading = null; sw.task = m.task; gripperClosed = false; clearError(); }
    else if (m.type === "episode") {
      sw.lastEpisode = m;
      $("episode-log").textContent = (m.stored
        ? `stored ${m.file}: ${m.steps} steps, ${m.pushed} pushed, success ${m.success}`
        : "nothing to store (no steps yet)") + "\n" + $("episode-log").textContent;
    }
  };
}

function onFrame(m) {
  const img = $("frame");
  img.onload = () => {
    // the frame is decoded; the next animation frame is when it is on screen
    requestAnimationFrame(() => {
      const now = performance.now();
      for (const [seq, t0] of pending) {
        if (m.ack >= seq) { sw.latencies.push(now - t0); pending.delete(seq); }
      }
      frameTimes.push(now);
      while (frameTimes.length && now - frameTimes[0] > 2000) frameTimes.shift();
      sw.frames += 1;
      sw.lastFrame = m;
      if (frameTimes.length > 1) {
        sw.fps = (frameTimes.length - 1) / ((now - frameTimes[0]) / 1000);
        $("fps").textContent = sw.fps.toFixed(1);
      }
      const lat = sw.latencies.slice(-50);
      if (lat.length) $("latency").textContent =
        `${(lat.reduce((a, b) => a + b, 0) / lat.length).toFixed(0)} mean, ${Math.max(...lat).toFixed(0)} max`;
    });
  };
  const inspection = m.task.startsWith("inspection");
  img.width = m.task === "gear_assembly" ? 384 : 768;
  // LfII runs on the 2-D task only (the robot tasks' node space is a VAE latent, not offered here)
  for (const el of document.querySelectorAll(".lfii-only")) el.hidden = m.task !== "navigation2d";
  img.src = m.image;
  const where = m.task === "gear_assembly"
    ? `grip x ${m.state.x.toFixed(3)}, y ${m.state.y.toFixed(3)}, z ${m.state.z.toFixed(3)} m, gripper ${m.state.gripper}` +
      (m.state.gear_in_hand ? ", gear in hand" : "")
    : inspection
    ? `camera x ${m.state.x.toFixed(3)}, y ${m.state.y.toFixed(3)}, z ${m.state.z.toFixed(3)} m, inspected ` +
      `${m.state.n_visited}/4` + (m.state.next_part ? `, next: ${m.state.next_part}` : "")
    : `x ${m.state.x.toFixed(2)}, y ${m.state.y.toFixed(2)}, visited ${m.state.n_visited}`;
  $("state").textContent = where +
    (m.done ? (m.success ? " — all targets reached: press Enter to store" : " — time is up: press Enter") : "");
  $("steps").textContent = m.steps;
  $("n-demos").textContent = m.n_demos;
  if (m.task === "navigation2d") $("n-initial").textContent = m.n_initial;
  $("strategy").textContent = m.strategy + (m.lfii_on && !m.lfii_ready ? ` (LfII after ${m.n_initial} demos)` : "");
  $("alignment").textContent = m.alignment === null ? "–" : m.alignment.toFixed(3);
  $("threshold").textContent = m.threshold.toFixed(3);
  $("trigger").textContent = m.trigger_alignment === null ? "–" : m.trigger_alignment.toFixed(4);
  $("push-flag").hidden = !m.pushing;
  $("interventions").textContent = m.interventions;
}

function sendKeys() { keySeq += 1; wsSend({ type: "keys", seq: keySeq, held: [...held] }); return keySeq; }

document.addEventListener("keydown", (e) => {
  if (e.target.tagName === "INPUT" && e.target.type !== "checkbox") return;
  if (current === "teleop") {
    const k = KEYMAP[e.key];
    if (k) {
      e.preventDefault();
      if (e.repeat || held.has(k)) return;
      held.add(k);
      const t0 = performance.now();
      pending.set(sendKeys(), t0);
    } else if (e.key === " " || e.key === "g" || e.key === "G") {
      e.preventDefault();
      if (e.repeat) return;
      gripperClosed = !gripperClosed;
      keySeq += 1;
      pending.set(keySeq, performance.now());
      wsSend({ type: "gripper", closed: gripperClosed, seq: keySeq });
    } else if (e.key === "Enter") { e.preventDefault(); wsSend({ type: "finish" }); }
    else if (e.key === "Backspace") { e.preventDefault(); wsSend({ type: "reset" }); }
  } else if (current === "qa") {
    if (e.key === "y" || e.key === "Y") qaAnswer(true);
    if (e.key === "n" || e.key === "N") qaAnswer(false);
  } else if (current === "label") {
    if (e.key === "v" || e.key === "V") labelAnswer(true);
    if (e.key === "i" || e.key === "I") labelAnswer(false);
  }
});
document.addEventListener("keyup", (e) => {
  const k = KEYMAP[e.key];
  if (k && held.delete(k)) sendKeys();
});
window.addEventListener("blur", () => { if (held.size) { held.clear(); sendKeys(); } });
$("finish").addEventListener("click", () => wsSend({ type: "finish" }));
$("reset").addEventListener("click", () => wsSend({ type: "reset" }));
$("lfii").addEventListener("change", () => wsSend({ type: "lfii", on: $("lfii").checked }));
$("task").addEventListener("change", () => sw.sendStart($("task").value));

// ---------------------------------------------------------------- shared map drawing (2-D navigation)
function mapTransform(canvas, bounds) {
  const [[xl, xh], [yl, yh]] = bounds;
  const s = Math.min(canvas.width / (xh - xl), canvas.height / (yh - yl));
  return { s, x: (x) => (x - xl) * s, y: (y) => (yh - y) * s };
}

// ---------------------------------------------------------------- visual Q&A
async function qaRefresh() { const d = await api("GET", "/api/qa"); if (d) qaDraw(d); }
async function qaAnswer(salient) {
  if (!sw.qa || !sw.qa.question) return;
  const d = await api("POST", "/api/qa/answer", { node: sw.qa.question.node, salient });
  if (d) qaDraw(d);
}
$("qa-build").addEventListener("click", async () => { const d = await api("POST", "/api/qa/build"); if (d) qaDraw(d); });
$("qa-yes").addEventListener("click", () => qaAnswer(true));
$("qa-no").addEventListener("click", () => qaAnswer(false));

function qaDraw(d) {
  sw.qa = d;
  const c = $("qa-canvas"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  if (!d.built) { $("qa-question").textContent = "no node set yet: build it"; return; }
  const T = mapTransform(c, d.bounds);
  g.strokeStyle = "#bbb"; g.lineWidth = 1;
  for (const demo of d.demos) {
    g.beginPath();
    demo.forEach(([x, y], i) => (i ? g.lineTo(T.x(x), T.y(y)) : g.moveTo(T.x(x), T.y(y))));
    g.stroke();
  }
  for (const [tx, ty] of d.targets) {
    g.fillStyle = "rgba(210,60,50,0.7)";
    g.beginPath(); g.arc(T.x(tx), T.y(ty), d.target_radius * T.s, 0, 2 * Math.PI); g.fill();
  }
  g.strokeStyle = "rgba(40,150,60,0.8)"; g.lineWidth = 1.5;
  for (const [a, b] of d.edges) {
    const p = d.nodes[a].center, q = d.nodes[b].center;
    g.beginPath(); g.moveTo(T.x(p[0]), T.y(p[1])); g.lineTo(T.x(q[0]), T.y(q[1])); g.stroke();
  }
  for (const n of d.nodes) {
    const r = Math.max(n.radius * T.s, 2);
    g.beginPath(); g.arc(T.x(n.center[0]), T.y(n.center[1]), r, 0, 2 * Math.PI);
    if (n.candidate) { g.fillStyle = n.answer === true ? "rgba(40,90,200,0.45)" : "rgba(40,90,200,0.18)"; g.fill(); }
    else { g.setLineDash([3, 3]); g.strokeStyle = "#aaa"; g.lineWidth = 1; g.stroke(); g.setLineDash([]); }
  }
  const q = d.question;
  if (q) {
    const n = d.nodes[q.node];
    g.strokeStyle = "#e0b000"; g.lineWidth = 3;
    g.beginPath(); g.arc(T.x(n.center[0]), T.y(n.center[1]), Math.max(n.radius * T.s, 4) + 3, 0, 2 * Math.PI); g.stroke();
    g.fillStyle = "#000";
    for (const [x, y] of q.samples) g.fillRect(T.x(x) - 1.5, T.y(y) - 1.5, 3, 3);
    $("qa-question").textContent = `node ${q.node} (radius ${n.radius.toFixed(3)})`;
  } else $("qa-question").textContent = "every node answered";
  $("qa-candidates").textContent = d.n_candidates;
  $("qa-nodes").textContent = d.n_nodes;
  $("qa-edges").textContent = d.edges.length;
  $("qa-answered").textContent = d.n_answered;
}

// ---------------------------------------------------------------- labelling
let labelTimer = null;
async function labelRefresh() {
  const d = await api("GET", "/api/label");
  if (!d) return;
  if (!d.ready) {
    $("label-status").textContent = "fitting the specification model…";
    clearTimeout(labelTimer);
    labelTimer = setTimeout(labelRefresh, 500);
    return;
  }
  labelDraw(d);
}
async function labelSettings(body) { const d = await api("POST", "/api/label/settings", body); if (d) labelDraw(d); }
async function labelAnswer(valid) {
  if (!sw.label || !sw.label.query) return;
  $("label-status").textContent = "refitting…";
  const d = await api("POST", "/api/label/answer", { query_id: sw.label.query.id, valid });
  if (d) labelDraw(d);
}
$("label-type").addEventListener("change", () => labelSettings({ user_type: $("label-type").value }));
$("label-prev").addEventListener("click", () => sw.label && labelSettings({ scene: (sw.label.scene + sw.label.n_scenes - 1) % sw.label.n_scenes }));
$("label-next").addEventListener("click", () => sw.label && labelSettings({ scene: (sw.label.scene + 1) % sw.label.n_scenes }));
$("label-valid").addEventListener("click", () => labelAnswer(true));
$("label-invalid").addEventListener("click", () => labelAnswer(false));
sw.labelSettings = labelSettings;
// a click bends the path through that point: the person's own path to label
$("label-canvas").addEventListener("click", async (e) => {
  const c = $("label-canvas"), r = c.getBoundingClientRect();
  const z = [(e.clientX - r.left) / r.width, 1 - (e.clientY - r.top) / r.height];
  const d = await api("POST", "/api/label/draw", { z });
  if (d) labelDraw(d);
});

function labelDraw(d) {
  sw.label = d;
  sw.labelDraws = (sw.labelDraws || 0) + 1;
  const sel = $("label-type");
  if (!sel.options.length) for (const t of d.user_types) sel.add(new Option(t, t));
  sel.value = d.user_type;
  $("label-status").textContent = "ready";
  $("label-scene").textContent = `scene ${d.scene + 1} / ${d.n_scenes}`;
  const c = $("label-canvas"), g = c.getContext("2d");
  const img = new Image();
  img.onload = () => {
    g.imageSmoothingEnabled = false;
    g.drawImage(img, 0, 0, c.width, c.height);
    // the validity map: one pixel per grid cell, scaled up smoothly and laid over the scene
    const n = d.map.length, off = document.createElement("canvas");
    off.width = off.height = n;
    const og = off.getContext("2d"), px = og.createImageData(n, n);
    for (let i = 0; i < n; i++) for (let j = 0; j < n; j++) {
      const p = d.map[i][j], k = 4 * (i * n + j);
      px.data[k] = Math.round(230 * (1 - p)); px.data[k + 1] = Math.round(190 * p); px.data[k + 2] = 40; px.data[k + 3] = 255;
    }
    og.putImageData(px, 0, 0);
    g.imageSmoothingEnabled = true;
    g.globalAlpha = 0.33;
    g.drawImage(off, 0, 0, c.width, c.height);
    g.globalAlpha = 1;
    if (d.query) {
      g.strokeStyle = "#000"; g.lineWidth = 3; g.beginPath();
      d.query.path.forEach(([x, y], k) => (k ? g.lineTo(x * c.width, (1 - y) * c.height) : g.moveTo(x * c.width, (1 - y) * c.height)));
      g.stroke();
      g.fillStyle = "#fff"; g.beginPath();
      g.arc(d.query.z[0] * c.width, (1 - d.query.z[1]) * c.height, 4, 0, 2 * Math.PI); g.fill();
    }
    sw.labelPainted = sw.labelDraws;
  };
  img.src = d.image;
  $("label-kind").textContent = d.query ? `${d.query.kind} (query ${d.query.id})` : "no more paths in this scene";
  $("label-p").textContent = d.query ? d.query.p_valid.toFixed(3) : "–";
  $("label-count").textContent = d.n_labels;
  $("label-examples").textContent = d.n_examples;
  $("label-fit").textContent = d.fit_seconds.toFixed(2);
}

// ---------------------------------------------------------------- composition traces
const COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
async function traceList() {
  const d = await api("GET", "/api/traces");
  if (!d) return;
  const sel = $("trace-select");
  const had = sel.value;
  sel.innerHTML = "";
  sel.add(new Option("— choose —", ""));
  for (const t of d.traces) sel.add(new Option(t, t));
  if (had) sel.value = had;
}
async function traceOpen(name) {
  const d = await api("GET", `/api/trace?name=${encodeURIComponent(name)}`);
  if (d) traceShow(d);
}
sw.traceOpen = traceOpen;
$("trace-select").addEventListener("change", () => $("trace-select").value && traceOpen($("trace-select").value));
$("trace-file").addEventListener("change", async () => {
  const f = $("trace-file").files[0];
  if (!f) return;
  const d = await api("POST", `/api/trace?name=${encodeURIComponent(f.name)}`, await f.text());
  if (d) traceShow(d);
});
$("trace-slider").addEventListener("input", () => traceDraw(+$("trace-slider").value));

function traceShow(d) {
  sw.trace = d;
  $("trace-slider").max = d.decisions.length - 1;
  $("trace-slider").value = 0;
  $("trace-count").textContent = d.decisions.length;
  traceDraw(0);
}

function traceDraw(i) {
  const d = sw.trace, dec = d.decisions[i];
  sw.traceIndex = i;
  $("trace-index").textContent = i + 1;
  $("trace-chosen").textContent = dec.chosen ?? "none";
  const c = $("trace-canvas"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  // the frame: the planning state on a strip, each skill's predicted n-step state as a tick
  const [lo, hi] = d.state_range, W = c.width - 80, X = (v) => 40 + ((v - lo) / Math.max(hi - lo, 1e-9)) * W;
  g.fillStyle = "#eee"; g.fillRect(40, 28, W, 14);
  g.font = "12px sans-serif"; g.fillStyle = "#333";
  g.fillText(`state ${dec.state.map((v) => +v.toFixed(3)).join(", ")}`, 40, 18);
  d.skills.forEach((s, j) => {
    const p = dec.predicted[s];
    if (!p || !p.length) return;
    g.fillStyle = COLOURS[j % 10]; g.fillRect(X(p[0]) - 1.5, 44, 3, 12);
  });
  g.fillStyle = "#d62728"; g.beginPath(); g.arc(X(dec.state[0]), 35, 6, 0, 2 * Math.PI); g.fill();
  // the bars: expected goal score of each applicable skill; chosen outlined
  const scores = d.skills.map((s) => dec.scores[s]);
  const vals = scores.filter((v) => v !== null && v !== undefined);
  const smax = Math.max(...vals, 1e-9), smin = Math.min(0, ...vals);
  const top = 80, H = 200, bw = W / d.skills.length;
  const Y = (v) => top + H - ((v - smin) / (smax - smin || 1)) * H;
  g.strokeStyle = "#999"; g.beginPath(); g.moveTo(40, Y(0)); g.lineTo(40 + W, Y(0)); g.stroke();
  d.skills.forEach((s, j) => {
    const v = dec.scores[s], x = 40 + j * bw + bw * 0.15;
    g.fillStyle = "#333"; g.font = "11px sans-serif";
    g.fillText(s, x, top + H + 16);
    if (v === null || v === undefined) {
      g.fillText(dec.applicable[s] === false ? "not applicable" : (dec.errors[s] ? "error" : "–"), x, top + H + 30);
      return;
    }
    g.globalAlpha = s === dec.chosen ? 1 : 0.45;
    g.fillStyle = COLOURS[j % 10];
    g.fillRect(x, Math.min(Y(v), Y(0)), bw * 0.7, Math.abs(Y(0) - Y(v)));
    g.globalAlpha = 1;
    if (s === dec.chosen) { g.strokeStyle = "#000"; g.lineWidth = 2; g.strokeRect(x, Math.min(Y(v), Y(0)), bw * 0.7, Math.abs(Y(0) - Y(v))); g.lineWidth = 1; }
    g.fillStyle = "#333"; g.fillText(v.toFixed(3), x, Math.min(Y(v), Y(0)) - 4);
  });
  const o = dec.outcome;
  const lines = [
    `${d.name}: ${d.success ? "success" : "no success"} in ${d.n_activations} activations (${d.stop_reason})`,
    `decision ${dec.index}: chosen ${dec.chosen ?? "none"}` +
      (o ? ` → ${o.status}, ${o.steps} steps, state after ${o.state_after.map((v) => +v.toFixed(3)).join(", ")}` : " (not executed)"),
  ];
  for (const [s, msg] of Object.entries(dec.errors)) lines.push(`error ${s}: ${msg}`);
  for (const f of dec.faults) lines.push(`FAULT ${JSON.stringify(f)}`);
  if (!dec.faults.length) lines.push(`faults in this run: ${d.faults.length}`);
  $("trace-info").textContent = lines.join("\n");
}

// ---------------------------------------------------------------- start-up
(async () => {
  const cfg = await api("GET", "/api/config");
  if (!cfg) return;
  for (const t of cfg.tasks) $("task").add(new Option(t, t));
  const want = new URLSearchParams(location.search).get("page");
  $("task").value = cfg.task;
  connect(cfg.task);
  show(want && $(`page-${want}`) ? want : "teleop");
})();
