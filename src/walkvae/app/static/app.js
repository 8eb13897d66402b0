// The slider app: keeps the walk (a list of one-second clips) in the page and asks the server
// (/api/clip) for each clip; draws it with render.js. window.walkvae exposes the state for tests.
"use strict";

const W = {
  info: null, clips: [], playing: true, frame: 0, drawCount: 0, drawnChecksum: 0,
  latencies: [], frameLatencies: [], breakdown: [], errors: 0, ready: false, busy: false,
};
window.walkvae = W;

const $ = (id) => document.getElementById(id);
const canvas = $("scene");
const ctx = canvas.getContext("2d");
const camera = new Render.Camera(50);
let camTarget = null, camYaw = 0;

function status(text) { $("status").textContent = text || ""; }

async function api(path, payload) {
  const res = await fetch(path, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(payload) });
  if (!res.ok) {
    let detail = res.statusText;
    try { detail = (await res.json()).detail; } catch (e) { /* not JSON */ }
    throw new Error(`${path}: ${res.status} ${detail}`);
  }
  return res;
}

// ---- sliders ------------------------------------------------------------------------------------
// show(v): the text of the value v (default: v itself); a calibrated slider shows its factor's unit instead.
function makeSlider(parent, label, { min, max, step = 0.01, digits = 2, show = (v) => v.toFixed(digits) }, onInput) {
  const row = document.createElement("label");
  const name = document.createElement("span");
  name.textContent = label;
  const input = document.createElement("input");
  Object.assign(input, { type: "range", min, max, step, value: 0 });
  const out = document.createElement("output");
  out.textContent = show(0);
  input.addEventListener("input", () => { out.textContent = show(Number(input.value)); onInput(performance.now()); });
  row.append(name, input, out);
  parent.append(row);
  return { input, set(v) { const c = Math.max(min, Math.min(max, v)); input.value = c; out.textContent = show(c); } };
}

// A calibrated factor slider (info.slider_units[i]) reads in its factor's unit: offset + per_unit · value.
const inUnits = (u) => (v) => `${(u.offset + u.per_unit * v).toFixed(1)} ${u.unit}`;

// The two stride-phase sliders of a fitted basis are one dial (info.phase_dial): an angle on the circle
// of the training windows, so that no setting is a clip that hardly steps. mainSliders[k] is null for them.
let mainSliders = [], latentSliders = [], phaseDial = null;
function sliderValues() {
  const values = mainSliders.map((s) => (s ? Number(s.input.value) : 0));
  if (phaseDial) {
    const angle = (Number(phaseDial.control.input.value) * Math.PI) / 180;
    values[phaseDial.sliders[0]] = phaseDial.radius * Math.cos(angle);
    values[phaseDial.sliders[1]] = phaseDial.radius * Math.sin(angle);
  }
  return values;
}

function buildSliders(info) {
  $("sliders").replaceChildren();
  $("latents").replaceChildren();
  const dial = info.phase_dial, range = { min: -info.slider_range, max: info.slider_range };
  const onSliders = (t0) => edit({ sliders: sliderValues() }, t0);
  const units = info.slider_units || [];
  mainSliders = Array.from({ length: info.num_sliders }, (_, i) =>
    dial && dial.sliders.includes(i) ? null
      : makeSlider($("sliders"), (info.slider_labels || [])[i] || `slider ${i + 1}`,
        units[i] ? { ...range, show: inUnits(units[i]) } : range, onSliders));
  mainSliders.forEach((s, i) => { if (s) s.input.id = `slider-${i}`; });
  phaseDial = dial ? { ...dial, control: makeSlider($("sliders"), "stride phase (°)",
    { min: 0, max: 360, step: 1, digits: 0 }, onSliders) } : null;
  if (phaseDial) phaseDial.control.input.id = "phase-dial";
  latentSliders = Array.from({ length: info.latent_dim }, (_, i) =>
    makeSlider($("latents"), `z${i + 1}`, { min: -info.latent_range, max: info.latent_range },
      (t0) => edit({ latents: latentSliders.map((s) => Number(s.input.value)) }, t0)));
  latentSliders.forEach((s, i) => { s.input.id = `latent-${i}`; });
}

function showSpec(resp) {
  resp.requested_sliders.forEach((v, i) => mainSliders[i] && mainSliders[i].set(v));
  if (phaseDial) {
    const [c, s] = phaseDial.sliders.map((k) => resp.requested_sliders[k]);
    phaseDial.control.set((Math.round((Math.atan2(s, c) * 180) / Math.PI) + 360) % 360);  // 0 … 359
  }
  resp.requested_latent.forEach((v, i) => latentSliders[i] && latentSliders[i].set(v));
}

// ---- the walk -----------------------------------------------------------------------------------
const offsets = () => { let n = 0; return W.clips.map((c) => { const o = n; n += c.num_frames; return o; }); };
const totalFrames = () => W.clips.reduce((n, c) => n + c.num_frames, 0);
const lastFrame = (clip) => {
  const J = W.info.joints.length, f = clip.frames, base = (clip.num_frames - 1) * 3 * J;
  return Array.from({ length: J }, (_, j) => [f[base + 3 * j], f[base + 3 * j + 1], f[base + 3 * j + 2]]);
};

// base64 of little-endian float32 -> Float32Array (the server's frames_encoding)
function decodeFrames(text) {
  const bytes = Uint8Array.from(atob(text), (c) => c.charCodeAt(0));
  const view = new DataView(bytes.buffer), out = new Float32Array(bytes.length / 4);
  for (let i = 0; i < out.length; i++) out[i] = view.getFloat32(4 * i, true);
  return out;
}

async function decode(spec, prev) {
  const payload = { ...spec };
  if (prev) { payload.prev_end = lastFrame(prev); payload.prev_swapped = prev.swapped; }
  const res = await api("/api/clip", payload);
  const resp = await res.json();
  const timing = /dur=([0-9.]+)/.exec(res.headers.get("server-timing") || "");
  return { ...resp, spec, frames: decodeFrames(resp.frames), serverMs: timing ? Number(timing[1]) : NaN };
}

// One operation at a time; a newer slider edit replaces a queued one (drags never pile up).
let busy = false, queue = [];
function enqueue(op) {
  if (op.kind === "edit") queue = queue.filter((o) => o.kind !== "edit");
  queue.push(op);
  pump();
}
async function pump() {
  if (busy) return;
  busy = W.busy = true;
  while (queue.length) {
    const op = queue.shift();
    try { await op.run(); status(""); } catch (err) { W.errors += 1; status(err.message); }
  }
  busy = W.busy = false;
}

function edit(spec, t0) {
  enqueue({ kind: "edit", run: async () => {
    const n = W.clips.length, tRequest = performance.now();
    const clip = await decode(spec, n > 1 ? W.clips[n - 2] : null);
    const tResponse = performance.now();
    W.clips[Math.max(n - 1, 0)] = clip;
    showSpec(clip);
    const start = offsets()[W.clips.length - 1];
    if (!W.playing && W.frame < start) W.frame = start + Math.floor(clip.num_frames / 2);
    updateTimeline(clip);
    draw();
    const tDrawn = performance.now();
    W.latencies.push(tDrawn - t0);
    W.breakdown.push({ queued: tRequest - t0, request: tResponse - tRequest, server: clip.serverMs,
      draw: tDrawn - tResponse });
    requestAnimationFrame(() => W.frameLatencies.push(performance.now() - t0));
  } });
}

function addFrames() {
  enqueue({ kind: "add", run: async () => {
    const prev = W.clips[W.clips.length - 1];
    if (W.clips.length >= W.info.max_clips) throw new Error(`at most ${W.info.max_clips} clips`);
    const clip = await decode(prev.spec, prev);
    W.clips.push(clip);
    updateTimeline(clip);
    draw();
  } });
}

function reset() {
  enqueue({ kind: "reset", run: async () => {
    mainSliders.forEach((s) => s && s.set(0));
    if (phaseDial) phaseDial.control.set(0);
    const clip = await decode({ sliders: sliderValues() }, null);
    W.clips = [clip];
    showSpec(clip);
    W.frame = 0;
    camTarget = null;
    updateTimeline(clip);
    draw();
  } });
}

async function downloadBVH() {
  const payload = { clips: W.clips.map((c) => c.spec) };
  try {
    const blob = await (await api("/api/bvh", payload)).blob();
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = "walkvae.bvh";
    document.body.append(a);
    a.click();
    setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
  } catch (err) { W.errors += 1; status(err.message); }
}

function updateTimeline(clip) {
  const frames = totalFrames(), fps = W.info.fps;
  const el = $("timeline");
  el.dataset.frames = frames;
  el.dataset.clips = W.clips.length;
  el.textContent = `timeline: ${frames} frames · ${((frames - 1) / fps).toFixed(2)} s · ${W.clips.length} clip${W.clips.length > 1 ? "s" : ""}` +
    ` · t = ${(W.frame / fps).toFixed(2)} s`;
  if (clip) {
    $("seam").textContent = W.clips.length > 1
      ? `last seam: pose jump ${clip.seam_jump_cm.toFixed(1)} cm${clip.swapped ? " (leading leg swapped)" : ""}` : "";
  }
}

// ---- drawing ------------------------------------------------------------------------------------
function frameAt(index) {
  const offs = offsets();
  let k = W.clips.length - 1;
  while (k > 0 && offs[k] > index) k -= 1;
  const clip = W.clips[k], J = W.info.joints.length, f = Math.min(index - offs[k], clip.num_frames - 1);
  return clip.frames.subarray(f * 3 * J, (f + 1) * 3 * J);
}

function trail() {
  const pts = [], n = totalFrames();
  for (let i = 0; i < n; i += 4) { const f = frameAt(i); pts.push([f[0], 0.002, f[2]]); }
  return pts;
}

function heading(f) {
  const J = (name) => 3 * W.info.joints.indexOf(name);
  const ax = (f[J("LeftArm")] - f[J("RightArm")]) + (f[J("LeftUpLeg")] - f[J("RightUpLeg")]);
  const az = (f[J("LeftArm") + 2] - f[J("RightArm") + 2]) + (f[J("LeftUpLeg") + 2] - f[J("RightUpLeg") + 2]);
  return Math.atan2(-az, ax);
}

let colours = [];
function draw() {
  if (!W.clips.length) return;
  const w = canvas.width, h = canvas.height;
  W.frame = Math.min(W.frame, totalFrames() - 1);
  const f = frameAt(W.frame);
  const root = [f[0], 0, f[2]];
  // follow the walker: target its root, orbit slowly towards a three-quarter view of its heading
  if (!camTarget) { camTarget = root.slice(); camYaw = heading(f) + Math.PI / 3; }
  camTarget = camTarget.map((v, i) => v + 0.15 * (root[i] - v));
  let dy = heading(f) + Math.PI / 3 - camYaw;
  dy = Math.atan2(Math.sin(dy), Math.cos(dy));
  camYaw += 0.02 * dy;
  const dist = 4.2;
  camera.lookAt([camTarget[0] + dist * Math.sin(camYaw), 1.7, camTarget[2] + dist * Math.cos(camYaw)],
    [camTarget[0], 0.85, camTarget[2]]);
  ctx.clearRect(0, 0, w, h);
  Render.drawGrid(ctx, camera, w, h, camTarget, 12);
  Render.drawTrail(ctx, camera, w, h, trail());
  Render.drawSkeleton(ctx, camera, w, h, f, W.info.parents, colours, W.info.joints.indexOf("Head"));
  W.drawCount += 1;
  W.drawnChecksum = f.reduce((s, v, i) => s + v * ((i % 7) + 1), 0);
}

let lastTime = null;
function tick(now) {
  if (W.playing && W.clips.length) {
    if (lastTime !== null) {
      W.frame += Math.max(1, Math.round(((now - lastTime) / 1000) * W.info.fps));
      if (W.frame >= totalFrames()) { W.frame = 0; camTarget = null; }
    }
    lastTime = now;
    updateTimeline();
    draw();
  } else {
    lastTime = null;
  }
  requestAnimationFrame(tick);
}

function fitCanvas() {
  const r = canvas.getBoundingClientRect();
  canvas.width = Math.max(320, Math.round(r.width * devicePixelRatio));
  canvas.height = Math.max(240, Math.round(r.height * devicePixelRatio));
  draw();
}

async function init() {
  try {
    const res = await fetch("/api/info");
    W.info = await res.json();
  } catch (err) { status(`cannot reach the server: ${err.message}`); return; }
  colours = W.info.joints.map((n) => (n.startsWith("Left") ? "#2f6fd6" : n.startsWith("Right") ? "#d5452f" : "#444"));
  buildSliders(W.info);
  $("add").addEventListener("click", addFrames);
  $("reset").addEventListener("click", reset);
  $("download").addEventListener("click", downloadBVH);
  $("play").addEventListener("click", () => { W.playing = !W.playing; $("play").textContent = W.playing ? "pause" : "play"; });
  window.addEventListener("resize", fitCanvas);
  reset();
  await new Promise((resolve) => { const wait = () => (W.clips.length ? resolve() : setTimeout(wait, 20)); wait(); });
  fitCanvas();
  W.ready = true;
  requestAnimationFrame(tick);
}

init();
