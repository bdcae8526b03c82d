// The console page: live plots (uPlot) of the host's snapshots, instruments, and controls.
// Every control goes to the server, which validates it and says why when it refuses.
"use strict";
const $ = (id) => document.getElementById(id);
const PLOTS = [
  ["Shaft speed (rpm)", [["omega_rpm", "measured", "#1f77b4"], ["omega_ref_rpm", "cycle reference", "#999"],
                         ["manual_rpm", "manual throttle", "#d62728"]]],
  ["Eq. 39 load torque TL (N·m, bench)", [["tl_wanted_Nm", "requested", "#999"], ["tl_sent_Nm", "guarded (sent)", "#ff7f0e"],
                                          ["tl_measured_Nm", "measured", "#2ca02c"]]],
  ["Motor torque (kN·m, full scale)", [["motor_torque_kNm", "motor", "#9467bd"], ["qp_kNm", "Qp", "#8c564b"]]],
  ["Ship speed (kt)", [["vs_kt", "ship", "#17becf"]]],
  ["Thrust Tp and resistance Rt (kN)", [["tp_kN", "Tp", "#1f77b4"], ["rt_kN", "Rt", "#d62728"]]],
  ["Power Pe, Pa (kW, full scale)", [["pe_kW", "Pe = Rt·vs", "#2ca02c"], ["pa_kW", "Pa = ω·Qp", "#ff7f0e"]]],
  ["Currents (A)", [["i_a_A", "DC load Ia", "#2ca02c"], ["iq_main_A", "drive iq main", "#1f77b4"],
                    ["iq_sec_A", "drive iq secondary", "#9467bd"], ["open_mask", "open-phase mask", "#d62728"]]],
  ["Links and timing", [["drive_age", "drive age (ticks)", "#1f77b4"], ["load_age", "load age (ticks)", "#2ca02c"],
                        ["compute_max_us", "tick compute max (µs)", "#ff7f0e"], ["missed", "missed deadlines", "#d62728"]]],
];
const kilo = (v) => (v === null ? null : v / 1e3);
const DERIVED = { motor_torque_kNm: (r) => kilo(r.motor_torque_Nm), qp_kNm: (r) => kilo(r.qp_Nm),
  tp_kN: (r) => kilo(r.tp_N), rt_kN: (r) => kilo(r.rt_N), pe_kW: (r) => kilo(r.pe_W), pa_kW: (r) => kilo(r.pa_W) };
const MODES = ["INIT", "ARMED", "RUN", "STOPPING", "SAFE", "FAULT"];
const state = { estopClicks: [], n: 0, last: null, controller: false, paused: false, events: [], refused: [], acks: [] };
window.hil = state;
let fields = [], dt = 0.001, cols = {}, xs = [], plots = [], dirty = false, ws, estopWs;

function value(row, name) { return name in DERIVED ? DERIVED[name](row) : row[name]; }

function addRow(arr) {
  const r = {};
  fields.forEach((f, i) => { r[f] = arr[i]; });
  xs.push(r.tick * dt);
  for (const [, series] of PLOTS) for (const [name] of series) {
    const v = value(r, name);
    (cols[name] = cols[name] || []).push(Number.isFinite(v) ? v : null);
  }
  const keep = 25 * 300;
  if (xs.length > keep + 500) {
    const cut = xs.length - keep;
    xs.splice(0, cut);
    for (const k in cols) cols[k].splice(0, cut);
  }
  state.n += 1; state.last = r; dirty = true;
}

function markerHook(u) {
  const ctx = u.ctx, top = u.bbox.top, h = u.bbox.height;
  ctx.save(); ctx.strokeStyle = "#c0c"; ctx.setLineDash([4, 3]);
  for (const [tick] of state.events) {
    const x = u.valToPos(tick * dt, "x", true);
    if (x >= u.bbox.left && x <= u.bbox.left + u.bbox.width) {
      ctx.beginPath(); ctx.moveTo(x, top); ctx.lineTo(x, top + h); ctx.stroke();
    }
  }
  ctx.restore();
}

function makePlots() {
  const box = $("plots"), w = Math.max(300, (box.clientWidth - 12) / 2);
  for (const [title, series] of PLOTS) {
    const div = document.createElement("div"); box.appendChild(div);
    const opts = { title, width: w, height: 200, scales: { x: { time: false } },
      series: [{ label: "t (s)" }, ...series.map(([, label, stroke]) => ({ label, stroke, width: 1.5 }))],
      axes: [{ label: "host time (s)" }, {}],
      cursor: { drag: { x: true, y: false } },
      hooks: { draw: [markerHook], setSelect: [() => { setPaused(true); }] } };
    plots.push([series, new uPlot(opts, [[], ...series.map(() => [])], div)]);
  }
}

function redraw() {
  if (dirty && !state.paused && xs.length) {
    const win = Number($("window").value), x1 = xs[xs.length - 1];
    for (const [series, u] of plots) {
      u.setData([xs, ...series.map(([n]) => cols[n])], false);
      u.setScale("x", { min: Math.max(xs[0], x1 - win), max: x1 });
    }
    instruments(state.last);
    dirty = false;
  }
  setTimeout(() => requestAnimationFrame(redraw), 40);     // at most 25 Hz
}

const fmt = (v, d) => (v === null || v === undefined ? "–" : v.toFixed(d));

function instruments(r) {
  $("i-rpm").textContent = fmt(r.omega_rpm, 0);
  $("i-kt").textContent = fmt(r.vs_kt, 2);
  $("i-kw").textContent = fmt(r.pa_W === null ? null : r.pa_W / 1e3, 0);
  $("i-tl").textContent = fmt(r.tl_sent_Nm, 2);
  const mode = MODES[r.mode] || "?";
  $("i-mode").textContent = mode; $("i-mode").className = "mode-" + mode;
  $("i-link").textContent = `drive ${r.drive_age} / load ${r.load_age} ticks, missed ${r.missed}`;
}

function setPaused(p) { state.paused = p; $("pause").textContent = p ? "Resume plots" : "Pause plots"; dirty = true; }

function notice(text, ok) { const n = $("notice"); n.textContent = text; n.className = ok ? "ok" : "refused"; }

function send(msg) { if (ws && ws.readyState === 1) ws.send(JSON.stringify(msg)); }

function onMessage(ev) {
  const m = JSON.parse(ev.data);
  if (m.hello) {
    fields = m.hello.fields; dt = m.hello.dt; state.controller = m.hello.controller;
    state.hello = m.hello;
    $("i-role").textContent = state.controller ? "controlling" : "watching";
    $("thr").min = -m.hello.throttle_max_rpm; $("thr").max = m.hello.throttle_max_rpm;
    buildLive(m.hello.live);
    if (m.hello.estop_port && !estopWs) connectEstop(m.hello.estop_port, m.hello.estop_token);
    for (const row of m.history) addRow(row);
  }
  if (m.s) addRow(m.s);
  if (m.events) { state.events = m.events; $("log").textContent = m.events.map(([k, t]) => `${(k * dt).toFixed(2)} s  ${t}`).join("\n"); dirty = true; }
  if (m.slow && m.slow.mode) {
    state.slow = m.slow;
    $("i-reason").textContent = m.slow.reason || " ";
    $("frames").textContent = Object.entries(m.slow.frames).map(([k, v]) => `${k} ${v}`).join("\n") +
      `\nsnapshots dropped ${m.slow.dropped}`;
  }
  if ("role" in m) { state.controller = m.role; $("i-role").textContent = m.role ? "controlling" : "watching"; }
  if (m.refused) { state.refused.push([m.refused, m.why]); notice(`refused: ${m.why}`, false); }
  if (m.ack) { state.acks.push(m.ack); notice(`sent: ${m.ack}`, true); }
}

function buildLive(live) {
  const box = $("live"); box.innerHTML = "";
  for (const [name, lo, hi, unit] of live) {
    const row = document.createElement("div");
    row.innerHTML = `<label>${name} [${lo}, ${hi}] ${unit} <input type="number" step="any" id="p-${name}" style="width:6em"></label> <button>Set</button>`;
    row.querySelector("button").onclick = () => send({ op: "param", name, value: Number($("p-" + name).value) });
    box.appendChild(row);
  }
}

function controls() {
  // ESTOP's own socket to the ESTOP sender's process; the stream's socket only if it is down
  const estop = () => {
    state.estopClicks.push(performance.timeOrigin + performance.now());
    if (estopWs && estopWs.readyState === 1) { estopWs.send("estop"); notice("sent: ESTOP", true); } else send({ op: "estop" });
  };
  $("estop").onclick = estop;
  document.addEventListener("keydown", (e) => { if (e.key === "Escape") { e.preventDefault(); estop(); } });
  $("stop").onclick = () => send({ op: "stop" });
  $("pause").onclick = () => setPaused(!state.paused);
  $("thr").oninput = () => { $("thr-v").textContent = $("thr").value + " rpm"; };
  $("thr").onchange = () => { if (state.manual) send({ op: "throttle", value: Number($("thr").value) }); };
  $("thr-take").onclick = () => { state.manual = true; send({ op: "throttle", value: Number($("thr").value) }); };
  $("thr-give").onclick = () => { state.manual = false; send({ op: "throttle", value: null }); };
  const ph = $("phases");
  for (let i = 1; i <= 5; i++) {
    const o = document.createElement("button"); o.textContent = `open ${i}`; o.id = `open-${i}`;
    o.onclick = () => send({ op: "phase", name: "open", value: i });
    const c = document.createElement("button"); c.textContent = `close ${i}`; c.id = `close-${i}`;
    c.onclick = () => send({ op: "phase", name: "close", value: i });
    ph.append(o, c, document.createElement("br"));
  }
  $("ftc-on").onclick = () => send({ op: "ftc", value: 1 });
  $("ftc-off").onclick = () => send({ op: "ftc", value: 0 });
  $("mark").onclick = () => send({ op: "mark", text: $("mark-text").value });
}

function connectEstop(port, token) {
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.hostname}:${port}/estop` +
    (token ? `?token=${encodeURIComponent(token)}` : "");
  estopWs = new WebSocket(url);
  estopWs.onopen = () => { state.estopReady = true; };
  estopWs.onclose = () => { state.estopReady = false; setTimeout(() => connectEstop(port, token), 1000); };
}

function connect() {
  ws = new WebSocket(location.origin.replace(/^http/, "ws") + "/ws" + location.search);
  ws.onmessage = onMessage;
  ws.onclose = () => { $("i-link").textContent = "console disconnected"; };
}

makePlots(); controls(); connect(); redraw();
