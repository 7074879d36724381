// The ride monitor's page: the state from /ws (live) or /api/state (a recorded run's
// slider), drawn with uPlot. Read-only: nothing here sends anything to the node.
"use strict";

const $ = (id) => document.getElementById(id);
const plots = {};
const STD_CHANNELS = ["body_acc", "bogie1_acc", "wheel1_force", "sleeper1_acc"];
const COLOURS = ["#1565c0", "#2e7d32", "#ef6c00", "#6a1b9a", "#00838f", "#ad1457"];
let state = null;
let chosenChannel = null;

function fmt(v, digits = 4) {
  if (v === null || v === undefined || Number.isNaN(v)) return "–";
  if (digits === 0) return String(v);
  return Number(v).toPrecision(digits);
}

function readout(parent, key, label, value, digits = 4, unit = "") {
  const span = document.createElement("span");
  span.dataset.key = key;
  span.dataset.value = value === null || value === undefined ? "" : String(value);
  span.innerHTML = `<span class="label">${label}</span> <b>${fmt(value, digits)}</b> ${unit}`;
  parent.appendChild(span);
  return span;
}

function plot(id, opts, data) {
  const el = $(id);
  const width = Math.max(300, el.clientWidth || 600);
  const key = id + JSON.stringify(opts.series.map((s) => s.label || ""));
  if (plots[id] && plots[id].key === key) {
    plots[id].chart.setData(data);
    return;
  }
  if (plots[id]) plots[id].chart.destroy();
  const chart = new uPlot({ width, height: opts.height || 200, legend: { live: false }, ...opts }, data, el);
  plots[id] = { chart, key };
}

function limitSeries(label, colour) {
  return { label, stroke: colour, dash: [6, 4], width: 1, points: { show: false } };
}

function drawHeader(s) {
  $("node").textContent = "/" + s.node;
  $("time").textContent = s.time_s === null ? "–" : new Date(s.time_s * 1000).toISOString().slice(11, 19);
  const speed = s.speed ? s.speed[1] : null;
  $("speed").dataset.value = speed === null ? "" : String(speed);
  $("speed").textContent = speed === null ? "–" : (3.6 * speed).toFixed(1);
  const cls = s.track_class ? s.track_class[1] : null;
  $("class-input").dataset.value = cls === null ? "" : String(cls);
  $("class-input").textContent = cls === null ? "none" : cls;
  $("class-estimated").dataset.value = s.estimated_class === null ? "" : String(s.estimated_class);
  $("class-estimated").textContent = s.estimated_class === null ? "–" : s.estimated_class;
  const levels = $("levels");
  levels.innerHTML = "";
  for (const [name, st] of Object.entries(s.statuses)) {
    const badge = document.createElement("span");
    badge.className = "badge " + st.level;
    badge.dataset.status = name;
    badge.dataset.level = st.level;
    badge.textContent = name.replace("ridepsd: ", "") + ": " + st.level;
    levels.appendChild(badge);
  }
}

function drawStd(s) {
  const now = $("std-now");
  now.innerHTML = "";
  const last = s.updates.length ? s.updates[s.updates.length - 1] : {};
  const all = Object.keys(last).filter((k) => k.startsWith("std:")).map((k) => k.slice(4));
  for (const c of all) {
    readout(now, "std:" + c, c, last["std:" + c]).dataset.channel = c;
  }
  const shown = STD_CHANNELS.filter((c) => all.includes(c));
  const channels = shown.length ? shown : all.slice(0, 4);
  const t = s.updates.map((u) => u.t);
  // accelerations on the left (m/s²), forces on the right (N)
  const scale = (c) => (c.endsWith("_force") ? "N" : "acc");
  const data = [t, ...channels.map((c) => s.updates.map((u) => u["std:" + c] ?? null))];
  const series = [{}, ...channels.map((c, i) => ({ label: c, stroke: COLOURS[i], width: 1.5, scale: scale(c) }))];
  if (channels.includes("body_acc")) {
    const [warn, error] = s.limits.body_acc_mps2;
    data.push(t.map(() => warn), t.map(() => error));
    series.push({ ...limitSeries("body WARN", "#f9a825"), scale: "acc" },
      { ...limitSeries("body ERROR", "#c62828"), scale: "acc" });
  }
  const tick = (u, vals) => vals.map((v) => (v == null ? "" : v.toPrecision(2)));
  const axes = [{}, { label: "std, m/s²", scale: "acc", size: 60, values: tick }];
  if (channels.some((c) => scale(c) === "N")) axes.push({ label: "std, N", scale: "N", side: 1, size: 70, grid: { show: false }, values: tick });
  plot("plot-std", { series, scales: { x: { time: true }, acc: { distr: 3 }, N: { distr: 3 } }, axes }, data);
}

function drawComfort(s) {
  const now = $("comfort-now");
  now.innerHTML = "";
  const last = s.updates.length ? s.updates[s.updates.length - 1] : {};
  readout(now, "wb_rms", "Wb rms", last.wb_rms, 4, "m/s²");
  readout(now, "n_mv_vertical", "N_MV vertical", last.n_mv_vertical);
  readout(now, "sperling_wz", "Sperling Wz", last.sperling_wz);
  readout(now, "unloading_ratio_peak", "peak dP/P0", last.unloading_ratio_peak);
  const t = s.updates.map((u) => u.t);
  for (const [id, key, label] of [
    ["plot-wz", "sperling_wz", "Sperling Wz"],
    ["plot-unloading", "unloading_ratio_peak", "expected peak dP/P0"],
  ]) {
    const [warn, error] = s.limits[key];
    plot(
      id,
      {
        height: 150,
        series: [{}, { label, stroke: COLOURS[0], width: 1.5 },
          limitSeries("WARN", "#f9a825"), limitSeries("ERROR", "#c62828")],
        scales: { x: { time: true } },
        axes: [{}, { label }],
      },
      [t, s.updates.map((u) => u[key] ?? null), t.map(() => warn), t.map(() => error)],
    );
  }
}

function drawPsd(s) {
  const select = $("psd-channel");
  const channels = Object.keys(s.psd);
  if (select.options.length !== channels.length) {
    select.innerHTML = channels.map((c) => `<option>${c}</option>`).join("");
    const preferred = channels.find((c) => s.measured[c]) || (channels.includes("body_acc") ? "body_acc" : channels[0]);
    chosenChannel = chosenChannel && channels.includes(chosenChannel) ? chosenChannel : preferred;
  }
  if (!channels.length || !s.frequencies.length) return;
  select.value = chosenChannel;
  $("psd-unit").textContent = s.psd_units[chosenChannel] || "";
  const predicted = [s.frequencies, s.psd[chosenChannel].map((v) => (v > 0 ? v : null))];
  const tables = [predicted];
  const series = [{ label: "Hz" }, { label: "predicted", stroke: COLOURS[0], width: 1.5 }];
  const bands = s.measured[chosenChannel];
  if (bands) {
    tables.push([bands.centre_hz, bands.measured, bands.measured_low, bands.measured_high]);
    const point = (colour) => ({ show: true, size: 6, fill: colour });
    series.push(
      { label: "measured band", stroke: "#c62828", width: 0, points: point("#c62828") },
      { label: "interval low", stroke: "#ef9a9a", width: 0, points: point("#ef9a9a") },
      { label: "interval high", stroke: "#ef9a9a", width: 0, points: point("#ef9a9a") },
    );
  }
  const data = tables.length > 1 ? uPlot.join(tables) : predicted;
  plot(
    "plot-psd",
    {
      height: 260,
      series,
      scales: { x: { time: false, distr: 3 }, y: { distr: 3 } },
      axes: [{ label: "frequency (Hz)" }, { label: "PSD", size: 70, values: (u, vals) => vals.map((v) => (v == null ? "" : v.toExponential(0))) }],
    },
    data,
  );
}

function drawRoughness(s) {
  const now = $("roughness-now");
  now.innerHTML = "";
  if (!s.sections.length) {
    now.textContent = "no measured section (no measured channels, or none completed yet)";
    $("plot-classes").innerHTML = "";
    return;
  }
  const last = s.sections[s.sections.length - 1];
  readout(now, "section", "section", last.section, 0);
  readout(now, "a_v", "A_v", last.a_v, 4, "cm² rad/m");
  readout(now, "low", "95 % low", last.low);
  readout(now, "high", "95 % high", last.high);
  readout(now, "class", "most probable class", last.class, 1);
  const x = s.sections.map((r) => (0.5 * (r.start_m + r.end_m)) / 1000);
  const bounds = Object.entries(s.class_bounds).filter(([, b]) => b[0] > 0);
  const data = [x, s.sections.map((r) => r.a_v), s.sections.map((r) => r.low), s.sections.map((r) => r.high),
    ...bounds.map(([, b]) => x.map(() => b[0]))];
  const series = [{ label: "km" }, { label: "A_v", stroke: COLOURS[0], width: 2 },
    { label: "95 % low", stroke: "#90caf9", width: 1 }, { label: "95 % high", stroke: "#90caf9", width: 1 },
    ...bounds.map(([c]) => limitSeries(`class ${c}/${Number(c) - 1}`, "#9e9e9e"))];
  plot("plot-roughness", {
    height: 220, series, scales: { x: { time: false }, y: { distr: 3 } },
    axes: [{ label: "route (km)" }, { label: "A_v (cm² rad/m)", size: 70, values: (u, vals) => vals.map((v) => (v == null ? "" : v.toPrecision(2))) }],
  }, data);
  const classes = $("plot-classes");
  classes.innerHTML = "<div class='label'>class probabilities, last section</div>" + last.p.map((p, i) =>
    `<div data-class="${i + 1}" data-value="${p}"><span class="label">class ${i + 1}</span>
     <span style="display:inline-block;width:${Math.round(300 * p)}px;height:10px;background:${COLOURS[0]}"></span>
     ${p.toFixed(3)}</div>`).join("");
}

function drawVehicle(s) {
  const box = $("vehicle");
  const measured = s.statuses["ridepsd: measured ride"];
  const aside = measured ? measured.values["channels set aside"] : undefined;
  if (!s.fault) {
    box.className = "vehicle";
    box.dataset.fault = "";
    box.textContent = measured ? "no section completed yet" : "no measured channels configured";
    return;
  }
  const f = s.fault;
  box.dataset.fault = f.fault ? "1" : "0";
  box.dataset.element = f.element || "";
  box.dataset.factor = f.factor === null ? "" : String(f.factor);
  box.className = "vehicle " + (f.fault ? "fault" : "ok");
  const named = f.element
    ? `${f.element.replace("_", " ")} ${fmt(f.factor, 3)} [${fmt(f.factor_low, 3)}, ${fmt(f.factor_high, 3)}] of reference`
    : f.fault ? "the vehicle does not behave like the model" : "behaves like its reference";
  box.innerHTML = `<b>${f.fault ? "VEHICLE FAULT" : "vehicle OK"}</b> (section ${f.section}, p ${fmt(f.p_value, 3)}):
    ${named}<br><span class="label">channels set aside</span> ${aside ?? f.excluded_channels}`;
}

function drawDiagnostics(s) {
  const out = $("diagnostics");
  out.innerHTML = "";
  for (const [name, st] of Object.entries(s.statuses)) {
    const rows = Object.entries(st.values).map(([k, v]) => `<tr><td>${k}</td><td>${v}</td></tr>`).join("");
    out.insertAdjacentHTML("beforeend",
      `<div data-status="${name}"><span class="badge ${st.level}">${st.level}</span><b>${name}</b>: ${st.message}
       <table>${rows}</table></div>`);
  }
  if (!Object.keys(s.statuses).length) out.textContent = "no /diagnostics received yet";
}

function draw(s) {
  state = s;
  drawHeader(s);
  drawStd(s);
  drawComfort(s);
  drawPsd(s);
  drawRoughness(s);
  drawVehicle(s);
  drawDiagnostics(s);
  document.body.dataset.version = String(s.version);
  document.body.dataset.drawn = "yes";
}

// a live delta: the latest values, the new updates and sections, the spectra if changed
function merge(old, delta) {
  const updates = old.updates.concat(delta.updates);
  const start = updates.length ? updates[updates.length - 1].t - delta.window_s : 0;
  const merged = { ...old, ...delta, full: true };
  merged.updates = updates.filter((u) => u.t >= start);
  merged.sections = old.sections.concat(delta.sections).slice(-2000);
  for (const key of ["frequencies", "psd", "psd_units", "measured"]) {
    if (!(key in delta)) merged[key] = old[key];
  }
  merged.class_bounds = old.class_bounds;
  return merged;
}

function token() {
  return new URLSearchParams(location.search).get("token");
}

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const t = token();
  const ws = new WebSocket(`${scheme}://${location.host}/ws` + (t ? `?token=${encodeURIComponent(t)}` : ""));
  ws.onopen = () => { $("link").textContent = "live"; };
  ws.onmessage = (event) => {
    const s = JSON.parse(event.data);
    if (s.bag) { setupSlider(s.bag); }
    if (s.bag && sliderMoved) return;
    draw(s.full || !state ? s : merge(state, s));
  };
  ws.onclose = () => {
    $("link").textContent = "reconnecting";
    setTimeout(connect, 1000); // the view process restarted, or the network dropped
  };
}

let sliderMoved = false;
function setupSlider(bag) {
  const box = $("slider-box");
  if (!box.hidden) return;
  box.hidden = false;
  $("link").textContent = "recorded run";
  const slider = $("slider");
  const timeAt = () => bag.start_s + (slider.value / 1000) * (bag.end_s - bag.start_s);
  const show = () => { $("slider-time").textContent = `${(timeAt() - bag.start_s).toFixed(1)} s of ${(bag.end_s - bag.start_s).toFixed(1)} s`; };
  show();
  let pending = null;
  slider.oninput = () => {
    sliderMoved = true;
    show();
    clearTimeout(pending);
    pending = setTimeout(async () => {
      const t = token();
      const url = `/api/state?t=${timeAt()}` + (t ? `&token=${encodeURIComponent(t)}` : "");
      draw(await (await fetch(url)).json());
    }, 150);
  };
}

$("psd-channel").onchange = (e) => { chosenChannel = e.target.value; if (state) drawPsd(state); };
connect();
