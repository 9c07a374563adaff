// The rig's console: polls /status and /history.json, shows /stream.mjpg, the map's
// images and a probe, and sends the actions. With a token configured on the rig every
// request carries it as a bearer header (kept in this browser's localStorage), so the
// images and the stream are fetched, not linked.
"use strict";

const kTokenKey = "omnilux-token";
const kStatusPeriodMs = 1000;
const kHistoryPeriodMs = 2000;

let token = localStorage.getItem(kTokenKey) || "";
let layer = "composite";
let streamAbort = null;
let mapGeneration = null;
let lastStatus = null;

const $ = (id) => document.getElementById(id);

function headers() {
  return token ? { Authorization: "Bearer " + token } : {};
}

// A request that says what went wrong: a 401 asks for the token.
async function request(path, options = {}) {
  const response = await fetch(path, { ...options, headers: { ...headers(), ...(options.headers || {}) } });
  if (response.status === 401) {
    $("token-form").hidden = false;
    throw new Error("refused: this rig needs its control token (401)");
  }
  return response;
}

async function json(path, options) {
  const response = await request(path, options);
  const body = await response.json();
  if (!response.ok) throw new Error(body.error || path + ": HTTP " + response.status);
  return body;
}

function showError(message) {
  const banner = $("error-banner");
  banner.textContent = message;
  banner.hidden = !message;
}

function text(value, digits = 1) {
  if (value === null || value === undefined) return "–";
  return typeof value === "number" ? value.toFixed(digits) : String(value);
}

// ---- status ---------------------------------------------------------------------------

const previousFrames = new Map();  // camera -> [frames, time]

function renderCameras(cameras) {
  const body = $("cameras").querySelector("tbody");
  body.replaceChildren();
  const now = performance.now();
  for (const c of cameras) {
    const before = previousFrames.get(c.name);
    const fps = before ? (1000 * (c.frames - before[0])) / (now - before[1]) : null;
    previousFrames.set(c.name, [c.frames, now]);
    const row = body.insertRow();
    row.dataset.camera = c.name;
    row.insertCell().textContent = c.name;
    row.insertCell().textContent = c.role;
    const link = row.insertCell();
    link.textContent = c.stale ? "stale" : c.link;
    link.className = c.stale || c.link !== "live" ? "bad" : "ok";
    row.insertCell().textContent = text(fps);
    row.insertCell().textContent = String(c.dropped + c.lost);
    row.insertCell().textContent = c.last_error || "";
  }
}

function renderMap(map) {
  const facts = $("map-facts");
  facts.replaceChildren();
  const add = (term, value) => {
    const dt = document.createElement("dt");
    dt.textContent = term;
    const dd = document.createElement("dd");
    dd.textContent = value;
    facts.append(dt, dd);
  };
  const warnings = $("map-warnings");
  warnings.replaceChildren();
  if (!map) {
    add("map", "none yet");
    $("calibration").textContent = "–";
    return;
  }
  add("generation", map.generation);
  add("age", text(map.age_s, 0) + " s");
  add("origin", map.origin + (map.relit ? " (relit)" : ""));
  add("trigger", map.trigger);
  const summary = map.summary || {};
  for (const w of (summary.map && summary.map.warnings) || []) {
    const li = document.createElement("li");
    li.textContent = (w.name ? w.name + ": " : "") + w.message;
    warnings.append(li);
  }
  const calibration = summary.calibration;
  $("calibration").textContent = calibration
    ? calibration.verdict + (calibration.reason ? ": " + calibration.reason : "")
    : "–";
  if (map.generation !== mapGeneration) {
    mapGeneration = map.generation;
    loadMapImages();
  }
}

function renderRebuild(rebuild) {
  const progress = $("rebuild-progress");
  progress.hidden = !rebuild.running;
  progress.value = rebuild.progress || 0;
  $("rebuild-phase").textContent = rebuild.running
    ? "running: " + rebuild.phase + " (" + text(100 * (rebuild.progress || 0), 0) + " %)"
    : "last: " + (rebuild.last ? (rebuild.last.ok ? "ok" : "failed: " + rebuild.last.error) : "none yet");
  const body = $("rebuild-stages").querySelector("tbody");
  body.replaceChildren();
  const stages = rebuild.last && rebuild.last.statistics && rebuild.last.statistics.stage_ms;
  for (const [stage, ms] of Object.entries(stages || {})) {
    const row = body.insertRow();
    row.insertCell().textContent = stage;
    row.insertCell().textContent = text(ms / 1000, 2) + " s";
  }
}

async function pollStatus() {
  try {
    const status = await json("/status");
    lastStatus = status;
    $("rig-state").textContent = status.state;
    $("rig-state").dataset.state = status.state;
    $("rig-version").textContent = "v" + status.version;
    renderCameras(status.cameras);
    renderMap(status.map);
    renderRebuild(status.rebuild);
    showError("");
  } catch (e) {
    $("rig-state").textContent = "unreachable";
    $("rig-state").dataset.state = "unreachable";
    showError(e.message);
  }
}

// ---- charts ---------------------------------------------------------------------------

function drawChart(canvas, series) {
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, canvas.width, canvas.height);
  const values = series.flatMap((s) => s.values).filter((v) => Number.isFinite(v));
  const top = Math.max(1e-9, ...values) * 1.1;
  const n = Math.max(2, ...series.map((s) => s.values.length));
  g.font = "11px sans-serif";
  g.fillStyle = "#9aa0a6";
  g.fillText(top.toFixed(top < 10 ? 2 : 0), 4, 12);
  for (const s of series) {
    g.strokeStyle = s.colour;
    g.beginPath();
    s.values.forEach((v, i) => {
      const x = (i / (n - 1)) * canvas.width;
      const y = canvas.height - (v / top) * canvas.height;
      if (i === 0) g.moveTo(x, y);
      else g.lineTo(x, y);
    });
    g.stroke();
  }
}

async function pollHistory() {
  try {
    const history = await json("/history.json");
    const samples = history.samples || [];
    const pick = (key) => samples.map((s) => s[key]);
    drawChart($("chart-latency"), [
      { values: pick("p50_ms"), colour: "#58a6ff" },
      { values: pick("p99_ms"), colour: "#f85149" },
    ]);
    drawChart($("chart-fps"), [{ values: pick("fps"), colour: "#3fb950" }]);
    drawChart($("chart-drops"), [{ values: pick("dropped_per_s"), colour: "#d29922" }]);
  } catch (e) {
    showError(e.message);
  }
}

// ---- images ---------------------------------------------------------------------------

// An image fetched with the token, shown from a blob URL. Returns the response's
// headers, or null when there is no image (the img's alt then says why).
async function loadImage(img, path) {
  try {
    const response = await request(path);
    if (!response.ok) {
      img.removeAttribute("src");
      img.alt = (await response.json().catch(() => ({}))).error || "HTTP " + response.status;
      return null;
    }
    const url = URL.createObjectURL(await response.blob());
    if (img.src.startsWith("blob:")) URL.revokeObjectURL(img.src);
    img.src = url;
    return response.headers;
  } catch (e) {
    showError(e.message);
    return null;
  }
}

// The probe above the table point the viewport's pixel (x, y) sees.
async function loadProbe(x, y) {
  const caption = $("probe-caption");
  caption.textContent = "probe at pixel " + x + ", " + y + "…";
  const img = $("map-probe");
  const headers = await loadImage(img, "/probe.png?x=" + x + "&y=" + y);
  if (!headers) {
    caption.textContent = "no probe at pixel " + x + ", " + y + ": " + img.alt;
    return;
  }
  img.hidden = false;
  const at = (headers.get("X-Omnilux-Probe-At") || "").split(",").map(Number);
  caption.textContent = "probe at (" + at.map((v) => v.toFixed(3)).join(", ") + ") m, pixel " + x + ", " + y;
}

function loadMapImages() {
  for (const name of ["fev1", "fev2", "features", "matches", "mesh", "calibration"]) {
    loadImage($("map-" + name), "/map/" + name + ".png");
  }
}

// The MJPEG stream read part by part: each part's Content-Length says where its JPEG ends.
async function runStream() {
  if (streamAbort) streamAbort.abort();
  const abort = new AbortController();
  streamAbort = abort;
  const img = $("live-image");
  const shown = layer;
  img.dataset.layerFrames = "0";
  try {
    const response = await fetch("/stream.mjpg?layer=" + shown, { headers: headers(), signal: abort.signal });
    if (response.status === 401) {
      $("token-form").hidden = false;
      throw new Error("refused: the stream needs the rig's control token (401)");
    }
    if (!response.ok) throw new Error("/stream.mjpg: " + ((await response.json()).error || response.status));
    const reader = response.body.getReader();
    let buffer = new Uint8Array(0);
    const decoder = new TextDecoder();
    for (;;) {
      const { done, value } = await reader.read();
      if (done) break;
      if (streamAbort !== abort) return;  // a read that ended as another layer was picked
      const joined = new Uint8Array(buffer.length + value.length);
      joined.set(buffer);
      joined.set(value, buffer.length);
      buffer = joined;
      for (;;) {
        const head = decoder.decode(buffer.subarray(0, Math.min(buffer.length, 256)));
        const end = head.indexOf("\r\n\r\n");
        if (end < 0) break;
        const length = /Content-Length:\s*(\d+)/i.exec(head.slice(0, end));
        if (!length) throw new Error("/stream.mjpg: a part without Content-Length");
        const start = end + 4, stop = start + Number(length[1]);
        if (buffer.length < stop + 2) break;
        const jpeg = new Blob([buffer.slice(start, stop)], { type: "image/jpeg" });
        const url = URL.createObjectURL(jpeg);
        if (img.src.startsWith("blob:")) URL.revokeObjectURL(img.src);
        img.src = url;
        img.dataset.frames = String(Number(img.dataset.frames || 0) + 1);
        img.dataset.layer = shown;
        img.dataset.layerFrames = String(Number(img.dataset.layerFrames) + 1);
        $("live-note").hidden = true;
        buffer = buffer.slice(stop + 2);  // the part's closing CRLF
      }
    }
  } catch (e) {
    if (e.name === "AbortError") return;
    $("live-note").hidden = false;
    $("live-note").textContent = e.message;
    showError(e.message);
  }
  if (streamAbort === abort) setTimeout(runStream, 2000);  // the daemon restarted, or a reload
}

// ---- actions --------------------------------------------------------------------------

async function action(path, describe) {
  const result = $("action-result");
  try {
    const body = await json(path, { method: "POST" });
    result.textContent = describe(body);
    result.className = "banner info";
  } catch (e) {
    result.textContent = e.message;
    result.className = "banner error";
  }
  result.hidden = false;
}

function setup() {
  $("action-rebuild").addEventListener("click", () =>
    action("/rebuild", (b) => "rebuild requested" + (b.pending ? " (one is already pending)" : "")));
  $("action-save").addEventListener("click", () => action("/save", (b) => "saved: " + b.files.join(", ")));
  $("token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    token = $("token-input").value;
    localStorage.setItem(kTokenKey, token);
    $("token-form").hidden = true;
    pollStatus();
    runStream();
    loadMapImages();
  });
  for (const tab of document.querySelectorAll(".tabs button")) {
    tab.addEventListener("click", () => {
      document.querySelectorAll(".tabs button").forEach((b) => b.classList.toggle("active", b === tab));
      layer = tab.dataset.layer;
      runStream();
    });
  }
  $("live-image").addEventListener("click", (event) => {
    const img = event.currentTarget;
    const x = Math.round((event.offsetX / img.clientWidth) * img.naturalWidth);
    const y = Math.round((event.offsetY / img.clientHeight) * img.naturalHeight);
    loadProbe(x, y);
  });
  pollStatus();
  pollHistory();
  runStream();
  setInterval(pollStatus, kStatusPeriodMs);
  setInterval(pollHistory, kHistoryPeriodMs);
}

document.addEventListener("DOMContentLoaded", setup);
