// The uav-oran dashboard: plain JavaScript over the rApp's REST API, no build step.
// Live: GET /v1/telemetry/stream (server-sent events: telemetry, status, result).
// Polled: /v1/uavs, /v1/missions, /v1/models (+ /v1/models/{id}, and for a fine-tune
// /v1/models/{id}/scratch-reference), /v1/trainings, and the shown scenario's twin
// (/v1/scenarios/{name}/twin and its three pictures).
"use strict";

const POLL_MISSIONS_MS = 3000;
const POLL_UAVS_MS = 5000;
const POLL_REGISTRY_MS = 10000;
const POLL_TRAININGS_MS = 3000; // a running job's progress
const POLL_TWIN_MS = 5000;
const COMPARED_FINETUNES = 6; // the newest fine-tunes beside their from-scratch reference
const PALETTE = ["#111827", "#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf"];
const SVG_NS = "http://www.w3.org/2000/svg";

const state = {
  scenarios: new Map(), // name -> GET /v1/scenarios/{name}
  shown: null, // scenario on the map
  image: null, // its outage.png
  uavs: new Map(), // uav_id -> {id, alive, color, missionId, last, trail: Map(step -> [x, y])}
  missions: [], // GET /v1/missions, newest first
  models: [], // GET /v1/models, newest first
  details: new Map(), // model id -> GET /v1/models/{id} (models never change)
  comparisons: new Map(), // fine-tune id -> GET /v1/models/{id}/scratch-reference
  trainings: [], // GET /v1/trainings, newest first
  curvesShown: null, // "job id:status:stages" of the curves drawn (stages are stored as it runs)
  twinShown: null, // "scenario:samples:version" of the twin drawn
};

// ------------------------------------------------------------------ helpers
const $ = (selector) => document.querySelector(selector);

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attrs)) node.setAttribute(name, value);
  node.append(...children);
  return node;
}

function svgEl(tag, attrs = {}, text) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [name, value] of Object.entries(attrs)) node.setAttribute(name, value);
  if (text !== undefined) node.textContent = text;
  return node;
}

const TOKEN_KEY = "uavoran.api_token";

async function api(path, options = {}) {
  const {token, ...rest} = options;
  const headers = {"Content-Type": "application/json"};
  if (token) headers.Authorization = `Bearer ${token}`;
  const response = await fetch(path, {headers, ...rest});
  const body = await response.json().catch(() => ({}));
  if (!response.ok) {
    const detail = Array.isArray(body.detail)
      ? body.detail.map((d) => `${d.loc.slice(1).join(".")}: ${d.msg}`).join("; ")
      : body.detail || response.statusText;
    throw new Error(`${response.status}: ${detail}`);
  }
  return body;
}

const fmt = (value, digits = 1) => (value === null || value === undefined ? "—" : Number(value).toFixed(digits));
const short = (id) => (id && id.length > 22 ? `${id.slice(0, 21)}…` : id || "—");
const shortId = (id) => (id && id.length > 14 ? `${id.slice(0, 13)}…` : id || "—"); // in narrow cells
const when = (ms) => new Date(Number(ms)).toLocaleTimeString();

function schedule(fn, delayMs = 0) {
  let timer = null;
  return () => {
    if (timer === null) timer = setTimeout(() => { timer = null; fn(); }, delayMs);
  };
}

function changed(node, key) { // whether what node shows is stale; re-rendering only then keeps
  if (node.dataset.key === key) return false; // an open drop-down or a selection as it is
  node.dataset.key = key;
  return true;
}

function uav(id) {
  if (!state.uavs.has(id)) {
    const color = PALETTE[state.uavs.size % PALETTE.length];
    state.uavs.set(id, {id, alive: false, color, missionId: null, last: null, trail: new Map()});
  }
  return state.uavs.get(id);
}

// ------------------------------------------------------------------ the map
async function showScenario(name) {
  if (!state.scenarios.has(name) || state.shown === name) return;
  state.shown = name;
  $("#map-scenario").value = name;
  const [x0, x1, y0, y1] = state.scenarios.get(name).extent_m;
  const canvas = $("#map");
  canvas.height = Math.round(canvas.width * (y1 - y0) / (x1 - x0));
  const image = new Image();
  image.onload = () => { if (state.shown === name) { state.image = image; redraw(); } };
  image.src = `/v1/scenarios/${encodeURIComponent(name)}/outage.png`;
  state.image = null;
  redraw();
  refreshTwin().catch(report);
}

// ------------------------------------------------------------------ the twin
async function showPicture(image, path) { // fetched each time: the same URL, new content
  const response = await fetch(path, {cache: "no-store"});
  if (!response.ok) throw new Error(`${path}: ${response.status}`);
  const previous = image.src;
  image.src = URL.createObjectURL(await response.blob());
  if (previous.startsWith("blob:")) URL.revokeObjectURL(previous);
}

async function refreshTwin() {
  const name = state.shown;
  if (name === null) return;
  const twin = await api(`/v1/scenarios/${encodeURIComponent(name)}/twin`);
  if (name !== state.shown) return;
  const key = `${name}:${twin.samples}:${twin.map_version}:${twin.missions.length}`;
  if (state.twinShown === key) return;
  state.twinShown = key;
  const base = `/v1/scenarios/${encodeURIComponent(name)}/twin`;
  $("#twin-scenario").textContent = name;
  $("#twin-prediction").src = `${base}/prediction.png`;
  await showPicture($("#twin-measured"), `${base}/measured.png`);
  const fused = $("#twin-fused");
  fused.style.visibility = twin.map_version > 0 ? "visible" : "hidden";
  if (twin.map_version > 0) await showPicture(fused, `${base}/fused.png`);
  $("#twin-fused-caption").textContent = twin.map_version > 0
    ? `fused v${twin.map_version} (SINR, from ${twin.fused_samples} samples)` : "fused: none yet";
  const points = twin.missions.map((m, i) => [i + 1, m.optimality_gap]);
  const flownOn = (fusedMap) => twin.missions
    .map((m, i) => [i + 1, m.optimality_gap, m.map_version > 0])
    .filter((p) => p[2] === fusedMap).map((p) => [p[0], p[1]]);
  lineChart($("#twin-gap"), [
    {label: "every mission", color: "#9ca3af", points},
    {label: "on the prediction", color: "#1f77b4", points: flownOn(false)},
    {label: "on a fused map", color: "#d62728", points: flownOn(true)},
  ], {x: "mission (in the order flown)", y: "optimality gap"}, "no mission flown here yet");
  $("#twin-note").textContent = `${twin.samples} measurements over ${twin.cells_measured} cells; `
    + (twin.map_version > 0
      ? `missions fly fused map v${twin.map_version} (kriging of the map error, prior ${fmt(twin.prior_db)} dB at ${fmt(twin.prior_corr_m, 0)} m)`
      : "missions fly the prediction until flights have measured it");
}

function drawMap() {
  const canvas = $("#map");
  const ctx = canvas.getContext("2d");
  const info = state.scenarios.get(state.shown);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!info) return;
  const [x0, x1, y0, y1] = info.extent_m;
  const px = (x) => ((x - x0) / (x1 - x0)) * canvas.width;
  const py = (y) => canvas.height - ((y - y0) / (y1 - y0)) * canvas.height;
  if (state.image) {
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(state.image, 0, 0, canvas.width, canvas.height);
  }
  const area = (a, color) => {
    ctx.save();
    ctx.setLineDash([8, 5]);
    ctx.lineWidth = 2.5;
    ctx.strokeStyle = color;
    ctx.strokeRect(px(a.x_min_m), py(a.y_max_m), px(a.x_max_m) - px(a.x_min_m), py(a.y_min_m) - py(a.y_max_m));
    ctx.restore();
  };
  area(info.launch_area, "#2ca02c");
  area(info.target_area, "#9467bd");
  for (const [x, y] of info.sites_m) marker(ctx, px(x), py(y), "triangle", "#fff");
  const current = new Map(); // uav -> its newest mission in this scenario
  for (const m of state.missions) if (m.scenario === state.shown && !current.has(m.uav_id)) current.set(m.uav_id, m);
  for (const [uavId, mission] of current) {
    marker(ctx, px(mission.target.x_m), py(mission.target.y_m), "star", uav(uavId).color);
  }
  for (const u of state.uavs.values()) {
    const mission = current.get(u.id);
    if (!mission || mission.mission_id !== u.missionId || u.trail.size === 0) continue;
    const points = [...u.trail.entries()].sort((a, b) => a[0] - b[0]).map(([, p]) => p);
    ctx.save();
    ctx.lineJoin = "round";
    ctx.strokeStyle = "#fff";
    ctx.lineWidth = 5;
    ctx.beginPath();
    points.forEach(([x, y], i) => (i ? ctx.lineTo(px(x), py(y)) : ctx.moveTo(px(x), py(y))));
    ctx.stroke();
    ctx.strokeStyle = u.color;
    ctx.lineWidth = 2.5;
    ctx.stroke();
    const [hx, hy] = points[points.length - 1];
    marker(ctx, px(hx), py(hy), "circle", u.color);
    ctx.font = "bold 13px system-ui, sans-serif";
    ctx.lineWidth = 3;
    ctx.strokeStyle = "#fff";
    ctx.strokeText(u.id, px(hx) + 9, py(hy) - 9);
    ctx.fillStyle = u.color;
    ctx.fillText(u.id, px(hx) + 9, py(hy) - 9);
    ctx.restore();
  }
}

function marker(ctx, x, y, shape, fill) {
  ctx.save();
  ctx.fillStyle = fill;
  ctx.strokeStyle = "#000";
  ctx.lineWidth = 1.5;
  ctx.beginPath();
  if (shape === "triangle") {
    ctx.moveTo(x, y - 8); ctx.lineTo(x + 7, y + 5); ctx.lineTo(x - 7, y + 5); ctx.closePath();
  } else if (shape === "star") {
    for (let i = 0; i < 10; i++) {
      const r = i % 2 ? 4.5 : 11;
      const a = -Math.PI / 2 + (i * Math.PI) / 5;
      ctx.lineTo(x + r * Math.cos(a), y + r * Math.sin(a));
    }
    ctx.closePath();
  } else {
    ctx.arc(x, y, 6, 0, 2 * Math.PI);
  }
  ctx.fill();
  ctx.stroke();
  ctx.restore();
}

const STATUS_TEXT = {not_reached: "not reached"}; // a status as people read it
const statusText = (status) => STATUS_TEXT[status] || status;

function missionOf(id) { return state.missions.find((m) => m.mission_id === id); }

function flownSteps(m) { // flight steps so far: the result's, else the most the page has seen
  if (m.result) return m.result.steps;
  const u = state.uavs.get(m.uav_id);
  const live = u && u.missionId === m.mission_id && u.last && u.last.mission_id === m.mission_id
    ? Number(u.last.step) : 0;
  const trail = u && u.missionId === m.mission_id ? u.trail.size : 0;
  return Math.max(live, trail - 1, m.trajectory_xy_m.length - 1, 0);
}

function uavFacts(u) { // the live sample of the UAV's mission, else what its mission record says
  const t = u.last;
  if (t && t.mission_id === u.missionId) {
    const m = missionOf(t.mission_id);
    return ` · ${short(t.mission_id)}${m && m.status !== "flying" ? ` · ${statusText(m.status)}` : ""}`
      + ` · step ${t.step} · (${fmt(t.x_m, 0)}, ${fmt(t.y_m, 0)}) m · `
      + `SINR ${fmt(t.sinr_db)} dB · outage ${fmt(t.outage, 2)} · ${fmt(t.energy_wh, 3)} Wh`
      + (t.model_id ? ` · model ${short(t.model_id)}` : "")
      + (t.reached ? " · reached" : "") + (t.local_fallback ? " · local model" : "");
  }
  const m = u.missionId ? missionOf(u.missionId) : undefined;
  if (!m) return " · no mission yet";
  const points = [...u.trail.entries()].sort((a, b) => a[0] - b[0]);
  const at = points.length ? points[points.length - 1][1] : null;
  return ` · ${short(m.mission_id)} · ${statusText(m.status)} · step ${flownSteps(m)}`
    + (at ? ` · (${fmt(at[0], 0)}, ${fmt(at[1], 0)}) m` : "")
    + (m.result ? ` · ${fmt(m.result.energy_wh, 3)} Wh` : "")
    + (m.model_id ? ` · model ${short(m.model_id)}` : "") + " · from the mission record";
}

function renderUavs() {
  const list = $("#uavs");
  list.replaceChildren();
  for (const u of [...state.uavs.values()].sort((a, b) => a.id.localeCompare(b.id))) {
    const facts = uavFacts(u);
    list.append(el("li", {
      "data-uav": u.id, "data-trail-points": String(u.trail.size), class: u.alive ? "" : "down",
    }, el("span", {class: "swatch", style: `background:${u.color}`}), el("b", {}, u.id),
    u.alive ? "" : " (down)", facts, ` · trail ${u.trail.size} points`));
  }
}

const redraw = schedule(() => { drawMap(); renderUavs(); renderMissions(); });

// ------------------------------------------------------------------ live telemetry
function onTelemetry(t) {
  const u = uav(t.uav_id);
  if (u.missionId !== t.mission_id) { u.missionId = t.mission_id; u.trail = new Map(); }
  u.trail.set(Number(t.step), [t.x_m, t.y_m]);
  u.last = t;
  if (!state.missions.some((m) => m.mission_id === t.mission_id)) refreshMissionsSoon();
  redraw();
}

function onResult(result) {
  const u = uav(result.uav_id);
  if (u.missionId === result.mission_id && result.trajectory.length) {
    u.trail = new Map(result.trajectory.map((p, step) => [step, [p.x_m, p.y_m]]));
  }
  refreshMissionsSoon();
  redraw();
}

function connectStream() {
  const badge = $("#stream-state");
  const stream = new EventSource("/v1/telemetry/stream");
  const on = (kind, handler) => stream.addEventListener(kind, (e) => {
    try { handler(JSON.parse(e.data)); } catch (error) { console.warn(`bad ${kind} event`, error); }
  });
  on("telemetry", onTelemetry);
  on("status", refreshMissionsSoon);
  on("result", onResult);
  stream.onopen = () => { // (again after a broken link: what it missed comes from the rApp)
    badge.dataset.state = "live";
    badge.textContent = "telemetry: live";
    refreshMissionsSoon();
  };
  stream.onerror = () => {
    badge.dataset.state = stream.readyState === EventSource.CLOSED ? "down" : "connecting";
    badge.textContent = "telemetry: reconnecting…";
  };
}

// ------------------------------------------------------------------ UAVs and missions
async function refreshUavs() {
  const {uavs} = await api("/v1/uavs");
  const alive = new Set(uavs);
  for (const id of alive) uav(id);
  for (const u of state.uavs.values()) u.alive = alive.has(u.id);
  const select = $("#mission-uav");
  if (changed(select, uavs.join(" "))) {
    const chosen = select.value;
    select.replaceChildren(...uavs.map((id) => el("option", {value: id}, id)));
    if (!uavs.length) select.append(el("option", {value: "", disabled: ""}, "no UAV is up"));
    if (alive.has(chosen)) select.value = chosen;
  }
  redraw();
}

async function refreshMissions() {
  state.missions = (await api("/v1/missions")).missions;
  for (const m of [...state.missions].reverse()) { // oldest first: the newest wins
    const u = uav(m.uav_id);
    if (u.missionId === m.mission_id && u.trail.size >= m.trajectory_xy_m.length) continue;
    if (u.missionId !== m.mission_id && u.missionId !== null && !newer(m, u.missionId)) continue;
    u.missionId = m.mission_id;
    u.trail = new Map(m.trajectory_xy_m.map((p, step) => [step, p]));
  }
  if (state.shown === null && state.missions.length) showScenario(state.missions[0].scenario);
  renderMissions();
  redraw();
}

function newer(mission, otherId) { // a mission not listed yet is one just seen live: the newest
  const other = state.missions.find((m) => m.mission_id === otherId);
  return other !== undefined && mission.created_unix_ms > other.created_unix_ms;
}

const refreshMissionsSoon = schedule(() => refreshMissions().catch(report), 300);

function renderMissions() {
  const body = $("#missions tbody");
  const steps = state.missions.map(flownSteps);
  if (!changed(body, JSON.stringify([state.missions, steps]))) return;
  const rows = state.missions.map((m, i) => {
    const r = m.result;
    const progress = m.status === "finetuning" && m.finetune
      ? ` ${m.finetune.episodes_done}/${m.finetune.episodes_budget}` : "";
    const flew = !r ? "" : !r.finetuned_model_id ? "base"
      : r.finetune_promoted ? "fine-tune" : "parent";
    return el("tr", {"data-mission-id": m.mission_id, "data-status": m.status, "data-flown": flew,
      "data-uav": m.uav_id, "data-scenario": m.scenario,
      title: [m.mission_id, m.detail, r && r.gate_detail].filter(Boolean).join("\n")},
      el("td", {class: "mission"}, el("span", {class: "id"}, shortId(m.mission_id)),
        el("span", {class: "where"}, `${m.uav_id} in ${m.scenario}`)),
      el("td", {}, el("span", {class: "status", "data-status": m.status}, statusText(m.status) + progress),
        flew ? el("span", {class: "flown"}, `flew the ${flew}`) : ""),
      el("td", {"data-steps": String(steps[i])}, String(steps[i])),
      el("td", {}, r ? `${fmt(r.cost)} / ${fmt(r.optimal_cost)}` : "—"),
      el("td", {class: "energy"}, r ? fmt(r.energy_wh, 3) : "—"));
  });
  body.replaceChildren(...rows);
}

async function startMission(event) {
  event.preventDefault();
  const fields = event.target.elements;
  const message = $("#mission-message");
  const body = {
    uav_id: fields.uav_id.value,
    scenario: fields.scenario.value,
    finetune_episodes: Number(fields.finetune_episodes.value),
    seed: Number(fields.seed.value),
  };
  message.dataset.kind = "info";
  message.textContent = `sending ${body.uav_id} to ${body.scenario}…`;
  try {
    const token = fields.api_token.value.trim();
    const accepted = await api("/v1/missions", {method: "POST", body: JSON.stringify(body), token});
    localStorage.setItem(TOKEN_KEY, token);
    message.textContent = `mission ${accepted.mission_id} published to ${accepted.uav_id}: target p* `
      + `(${fmt(accepted.target.x_m, 0)}, ${fmt(accepted.target.y_m, 0)}) m serves `
      + `${accepted.served_users} users`;
    showScenario(body.scenario);
    await refreshMissions();
  } catch (error) {
    message.dataset.kind = "error";
    message.textContent = `not started: ${error.message}`;
  }
}

// ------------------------------------------------------------------ registry and lineage
async function refreshRegistry() {
  state.models = (await api("/v1/models")).models;
  await Promise.all(state.models.filter((m) => !state.details.has(m.id)).map(async (m) => {
    state.details.set(m.id, await api(`/v1/models/${encodeURIComponent(m.id)}`));
  }));
  const finetunes = state.models.filter((m) => m.parent_id).slice(0, COMPARED_FINETUNES);
  await Promise.all(finetunes.filter((m) => !state.comparisons.has(m.id)).map(async (m) => {
    const path = `/v1/models/${encodeURIComponent(m.id)}/scratch-reference`;
    try { state.comparisons.set(m.id, await api(path)); } catch (error) { report(error); } // asked again
  }));
  renderComparisons();
  const body = $("#models tbody");
  if (!changed(body, state.models.map((m) => m.id).join(" "))) return;
  const rows = state.models.map((m) => {
    const row = el("tr", {"data-model-id": m.id, "data-withheld": String(Boolean(m.withheld))},
      el("td", {}, short(m.id), m.withheld ? el("span", {class: "withheld", title: "failed its promotion "
        + "gate: stored with its lineage, never served as the latest of its scenario"}, " withheld") : ""),
      el("td", {}, m.scenario),
      el("td", {}, m.parent_id ? short(m.parent_id) : "— (from scratch)"), el("td", {}, when(m.created_unix_ms)));
    row.addEventListener("click", () => showLineage(m.id));
    return row;
  });
  body.replaceChildren(...rows);
}

function showLineage(modelId) {
  const detail = state.details.get(modelId);
  for (const row of document.querySelectorAll("#models tbody tr")) {
    row.classList.toggle("selected", row.dataset.modelId === modelId);
  }
  const m = detail.metrics;
  const facts = [
    // a planning model's fine-tune is scored by its last evaluation (final_*)
    ["episodes", m.episodes], ["training CPU [s]", fmt(m.train_cpu_s)],
    [`energy [Wh]${m.energy_measured ? "" : " (estimate)"}`, fmt(m.total_energy_wh, 3)],
    ["energy method", m.energy_method], ["success rate", fmt(m.success_rate ?? m.final_success_rate, 2)],
    ["optimality gap", fmt(m.optimality_gap ?? m.final_optimality_gap, 3)], ["converged", m.converged === undefined ? "—" : String(m.converged)],
  ];
  if (m.gate) facts.push(["promotion gate", m.gate.detail]);
  $("#lineage").replaceChildren(
    el("b", {}, `lineage of ${detail.id}`),
    el("ol", {}, ...detail.lineage.map((a) => el("li", {title: a.id}, `${short(a.id)} (${a.scenario})`))),
    el("dl", {}, ...facts.flatMap(([k, v]) => [el("dt", {}, k), el("dd", {}, v === undefined ? "—" : String(v))])),
  );
}

// ------------------------------------------------------------------ charts
function axes(svg, xs, ys, labels) {
  const box = {left: 70, right: 548, top: 14, bottom: 184};
  const [x0, x1] = [Math.min(...xs), Math.max(...xs, Math.min(...xs) + 1)];
  let [y0, y1] = labels.yRange || [Math.min(...ys), Math.max(...ys)];
  if (y0 === y1) { y0 -= 1; y1 += 1; }
  const sx = (x) => box.left + ((x - x0) / (x1 - x0)) * (box.right - box.left);
  const sy = (y) => box.bottom - ((y - y0) / (y1 - y0)) * (box.bottom - box.top);
  for (let i = 0; i <= 4; i++) {
    const y = y0 + ((y1 - y0) * i) / 4;
    svg.append(svgEl("line", {class: "grid", x1: box.left, x2: box.right, y1: sy(y), y2: sy(y)}));
    svg.append(svgEl("text", {x: box.left - 6, y: sy(y) + 4, "text-anchor": "end"}, Number(y.toPrecision(3))));
    const x = x0 + ((x1 - x0) * i) / 4;
    svg.append(svgEl("text", {x: sx(x), y: box.bottom + 15, "text-anchor": "middle"}, Math.round(x)));
  }
  svg.append(svgEl("line", {class: "axis", x1: box.left, x2: box.right, y1: box.bottom, y2: box.bottom}));
  svg.append(svgEl("line", {class: "axis", x1: box.left, x2: box.left, y1: box.top, y2: box.bottom}));
  svg.append(svgEl("text", {x: (box.left + box.right) / 2, y: 214, "text-anchor": "middle", class: "muted"}, labels.x));
  svg.append(svgEl("text", {x: 12, y: 99, transform: "rotate(-90 12 99)", "text-anchor": "middle", class: "muted"}, labels.y));
  return {sx, sy};
}

function lineChart(svg, series, labels, empty = "no stored stage yet") {
  svg.replaceChildren();
  const all = series.flatMap((s) => s.points);
  if (!all.length) {
    svg.append(svgEl("text", {x: 280, y: 110, "text-anchor": "middle", class: "muted empty"}, empty));
    return;
  }
  const {sx, sy} = axes(svg, all.map((p) => p[0]), all.map((p) => p[1]), labels);
  series.forEach((s, i) => {
    const d = s.points.map(([x, y], j) => `${j ? "L" : "M"}${sx(x).toFixed(1)},${sy(y).toFixed(1)}`).join("");
    svg.append(svgEl("path", {d, fill: "none", stroke: s.color, "stroke-width": 2}));
    svg.append(svgEl("text", {x: 80, y: 28 + 14 * i, fill: s.color}, s.label));
  });
}

function smooth(values, window) {
  const out = [];
  let sum = 0;
  values.forEach((v, i) => {
    sum += Number(v);
    if (i >= window) sum -= Number(values[i - window]);
    out.push([i + 1, sum / Math.min(i + 1, window)]);
  });
  return out;
}

async function refreshTrainings() {
  state.trainings = (await api("/v1/trainings")).trainings;
  const select = $("#training-select");
  if (changed(select, state.trainings.map((t) => `${t.id}:${t.status}`).join(" "))) {
    const chosen = select.value;
    select.replaceChildren(...state.trainings.map((t) => el("option", {value: t.id},
      `${t.id} · ${[t.scenario, ...t.chain].join(" → ")} · ${t.origin} · ${t.status}`)));
    if (state.trainings.some((t) => t.id === chosen)) select.value = chosen;
  }
  const job = state.trainings.find((t) => t.id === select.value);
  if (!job) {
    for (const id of ["#curve-return", "#curve-success"]) lineChart($(id), [], {}, "no training job yet");
    return;
  }
  const key = `${job.id}:${job.status}:${job.stages.length}`;
  const shownFor = (state.curvesShown || "").split(":")[0];
  if (key !== state.curvesShown) await drawCurves(job.id);
  else if (shownFor === job.id && !job.stages.length) showJobState(job);
}

function jobState(job) { // what a job with no stored stage is doing, in words
  const p = job.progress;
  if (job.status === "running" && p) {
    const e = p.latest_evaluation;
    return `${job.origin === "bootstrap" ? "bootstrap " : ""}training ${p.scenario}: stage ${p.stage}/${p.stages}, `
      + `episode ${p.episodes}/${p.max_episodes}, ${fmt(p.train_time_s)} s`
      + (e ? ` · last evaluation: success ${pct(e.success_rate)}, gap ${pct(e.optimality_gap)}` : "")
      + " · the curves appear when the stage is stored";
  }
  if (job.status === "running") return `training ${job.scenario}: starting…`;
  if (job.status === "queued") return `training ${job.scenario}: queued`;
  if (job.status === "failed" || job.status === "interrupted") {
    return `training ${job.scenario} ${job.status}: ${job.error || "no reason given"}`;
  }
  return "no stored stage";
}

function showJobState(job) {
  const text = jobState(job);
  for (const id of ["#curve-return", "#curve-success"]) {
    const note = $(`${id} text.empty`);
    if (note) note.textContent = text; else lineChart($(id), [], {}, text);
  }
  $("#training-note").textContent = text;
  $("#training-panel").dataset.jobStatus = job.status;
}

async function drawCurves(jobId) {
  const curves = await api(`/v1/trainings/${encodeURIComponent(jobId)}/curves`);
  state.curvesShown = `${jobId}:${curves.status}:${curves.stages.length}`;
  const job = state.trainings.find((t) => t.id === jobId);
  if (!curves.stages.length && job) { showJobState({...job, status: curves.status}); return; }
  $("#training-panel").dataset.jobStatus = curves.status;
  const series = (pick, window) => curves.stages.map((s, i) => ({
    label: `stage ${s.stage}: ${s.scenario}${s.parent_model_id ? " (transfer)" : " (from scratch)"}`,
    color: PALETTE[(i + 1) % PALETTE.length],
    points: smooth(pick(s), window(s)),
  }));
  const window = (s) => Math.max(1, Math.round(s.returns.length / 40));
  lineChart($("#curve-return"), series((s) => s.returns, window), {x: "episode", y: "return (moving mean)"});
  lineChart($("#curve-success"), series((s) => s.reached.map(Number), (s) => Math.min(100, s.reached.length)),
    {x: "episode", y: "success rate (last 100)", yRange: [0, 1]});
  $("#training-note").textContent = curves.stages.map((s) =>
    `stage ${s.stage} (${s.scenario}): ${s.returns.length} episodes, ${fmt(s.wall_time_s.at(-1))} s, `
    + `${fmt(s.energy_wh.at(-1), 3)} Wh ${s.energy_measured ? "measured" : `estimated (${s.energy_method})`}`).join(" · ");
}

// A fine-tune is only ever set beside training from scratch in its own city to the gap it
// reached (the rApp's shipped reference), never beside its parent's training elsewhere.
const pct = (x) => (x === null || x === undefined ? "—" : `${(100 * Number(x)).toFixed(1)} %`);
const spent = (x, estimate) => `${x.episodes ?? "—"} episodes · ${fmt(x.train_cpu_s)} CPU-s · `
  + `${fmt(x.energy_wh, 4)} Wh${estimate ? " (estimate)" : ""}`;

function comparisonItem(m, c) {
  const f = c.finetune;
  const r = c.reference;
  const lines = [el("div", {class: "finetune"},
    `fine-tune ${short(m.id)} (${f.scenario}): ${spent(f, !f.energy_measured)}; reached gap `
    + `${pct(f.optimality_gap)} at ${pct(f.success_rate)} success`)];
  if (!r) {
    lines.push(el("div", {class: "reference", title: c.reason || ""},
      c.note + (c.reason ? ` (${c.reason})` : "")));
  } else if (r.episodes === null) {
    lines.push(el("div", {class: "reference"}, `${r.label}: median not reached within `
      + `${Math.max(...r.budget_episodes)} episodes (${r.reached} of ${r.n} seeds got there)`));
  } else {
    const ratio = [["episodes", "episodes"], ["CPU time", "train_cpu_s"], ["energy", "energy_wh"]]
      .map(([name, key]) => `${name} ${c.ratio[key] === null ? "n/a" : `${fmt(c.ratio[key], 2)}x`}`);
    lines.push(
      el("div", {class: "reference", title: r.commands.join("; ")}, `${r.label}: `
        + `${spent(r, !r.energy_measured)} (${r.reached} of ${r.n} seeds got there)`),
      el("div", {class: "ratio"}, `fine-tune / scratch: ${ratio.join(" · ")}`));
  }
  return el("li", {"data-model-id": m.id, "data-reference": r ? "yes" : "no"}, ...lines);
}

function renderComparisons() {
  const shown = state.models.filter((m) => m.parent_id && state.comparisons.get(m.id))
    .slice(0, COMPARED_FINETUNES);
  const list = $("#comparisons");
  if (!changed(list, shown.map((m) => m.id).join(" "))) return;
  list.replaceChildren(...shown.map((m) => comparisonItem(m, state.comparisons.get(m.id))));
  $("#energy-note").textContent = shown.length
    ? `The newest ${shown.length} fine-tune(s), each beside training from scratch in its own city `
      + "to the same optimality gap (greedy success >= 95 %, the same evaluation set): the reference "
      + "shipped with the rApp, Kaplan-Meier medians over its seeds. A fine-tune is never compared "
      + "with its parent's training in another city."
    : "No fine-tuned model yet.";
}

// ------------------------------------------------------------------ start
function report(error) { console.warn(error); }

function every(ms, fn) { fn().catch(report); setInterval(() => fn().catch(report), ms); }

async function start() {
  const {scenarios} = await api("/v1/scenarios");
  for (const s of scenarios) state.scenarios.set(s.name, s);
  const options = () => scenarios.map((s) => el("option", {value: s.name}, `${s.name} (${s.source})`));
  $("#map-scenario").replaceChildren(...options());
  $("#mission-scenario").replaceChildren(...options());
  $("#map-scenario").addEventListener("change", (e) => showScenario(e.target.value));
  $("#mission-form").addEventListener("submit", startMission);
  $("#mission-token").value = localStorage.getItem(TOKEN_KEY) || "";
  $("#training-select").addEventListener("change", (e) => drawCurves(e.target.value).catch(report));
  connectStream();
  await refreshMissions().catch(report); // the map shows the newest mission's scenario
  if (state.shown === null) showScenario(scenarios[0].name);
  every(POLL_UAVS_MS, refreshUavs);
  setInterval(() => refreshMissions().catch(report), POLL_MISSIONS_MS);
  every(POLL_REGISTRY_MS, refreshRegistry);
  every(POLL_TRAININGS_MS, refreshTrainings);
  setInterval(() => refreshTwin().catch(report), POLL_TWIN_MS);
}

start().catch((error) => { $("#mission-message").textContent = `dashboard failed to start: ${error.message}`; });
