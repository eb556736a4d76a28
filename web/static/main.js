// The viewer page: controls, orbit and zoom, adaptive refinement, figures, volume loading and the
// compare-with-server switch. Every pixel comes from the Rust core compiled to wasm, in workers.
import init, { Engine, default_params, presets } from './pkg/voxcast_web.js';
import { Renderer } from './renderer.js';
import { TfEditor } from './tf-editor.js';
import { COLOUR_MAPS } from './colourmaps.js';
import * as api from './api.js';
import { OrientationLabels } from './orientation.js';
import { filesFromDrop } from './dicom-drop.js';
import { Slices } from './slices.js';
import { setupModes } from './modes.js';
import { Refinement } from './refine.js';

const $ = (id) => document.getElementById(id);
const canvas = $('canvas');
const ctx = canvas.getContext('2d');
const scratch = document.createElement('canvas');
const statusEl = $('status');

function status(text, error = false) {
  statusEl.textContent = text;
  statusEl.classList.toggle('error', error);
  if (error) console.warn(`voxcast: ${text}`);
}

// What the end-to-end test and a curious person can read from the console.
const view = {
  frames: 0,
  fullFrames: 0,
  lastFrame: null,
  lastFull: null,
  compare: null,
  errors: [],
  history: [],
  ready: false,
};
window.voxcast = view;

const query = new URLSearchParams(location.search);
const wasmUrl = new URL('./pkg/voxcast_web_bg.wasm', import.meta.url);
const wasmModule = await WebAssembly.compileStreaming(fetch(wasmUrl));
await init({ module_or_path: wasmModule });

const workerCount = Math.max(1, Number(query.get('workers')) || navigator.hardwareConcurrency || 2);
const renderer = new Renderer(wasmModule, workerCount);
view.renderer = renderer;

const DEFAULTS = JSON.parse(default_params());
const PRESETS = JSON.parse(presets());
// The presets of the current volume, placed for it (HU, percentiles, labels): its defaults.
let volumePresets = PRESETS;
const CAMERA_KEYS = ['azimuth', 'elevation', 'zoom'];
const params = structuredClone(DEFAULTS);
view.params = params;

// --- Controls --------------------------------------------------------------------------------

const NUMBER_INPUTS = [
  'step', 'early_termination', 'skip_threshold', 'fov', 'ambient', 'diffuse', 'specular', 'shininess',
  'surface_gradient', 'budget_db',
];
const SELECTS = ['pipeline', 'rgbo_precision', 'reconstruction', 'projection', 'up', 'light', 'quality'];
// quality = auto chooses these; the page greys them out.
const CHOSEN_BY_AUTO = ['pipeline', 'reconstruction', 'step'];
const CHECKBOXES = ['shading', 'jitter', 'empty_space_skipping', 'simd'];

function showOutput(id) {
  const out = document.querySelector(`output[for=${id}]`);
  if (out) out.textContent = String(Number($(id).value));
}

for (const id of NUMBER_INPUTS) {
  const el = $(id);
  el.value = params[id];
  showOutput(id);
  el.addEventListener('input', () => { params[id] = Number(el.value); showOutput(id); interact(); });
  el.addEventListener('change', () => { params[id] = Number(el.value); refine(); });
}
for (const id of SELECTS) {
  const el = $(id);
  el.value = params[id];
  el.addEventListener('change', () => { params[id] = el.value; refine(); });
}
function showQuality() {
  const auto = params.quality === 'auto';
  for (const id of CHOSEN_BY_AUTO) $(id).disabled = auto;
  $('budget_db').disabled = !auto;
}
showQuality();
$('quality').addEventListener('change', showQuality);
for (const id of CHECKBOXES) {
  const el = $(id);
  el.checked = params[id];
  el.addEventListener('change', () => { params[id] = el.checked; refine(); });
}

const editor = new TfEditor($('tf'), (kind) => (kind === 'input' ? interact() : refine()));
view.editor = editor;
for (const p of PRESETS) $('preset').add(new Option(p.name, p.name));
$('colourmap').add(new Option('(preset’s own)', ''));
for (const name of Object.keys(COLOUR_MAPS)) $('colourmap').add(new Option(name, name));

function applyPreset(name) {
  const preset = volumePresets.find((p) => p.name === name) ?? volumePresets[0];
  $('preset').value = preset.name;
  editor.setTf(preset.tf);
  const map = $('colourmap').value;
  if (map) editor.setColours(COLOUR_MAPS[map]);
  $('gradient_opacity_on').checked = preset.tf.gradient_opacity != null;
  if (preset.tf.gradient_opacity != null) $('gradient_opacity').value = preset.tf.gradient_opacity;
}
applyPreset('head-phantom');
$('preset').addEventListener('change', () => { applyPreset($('preset').value); refine(); });
$('colourmap').addEventListener('change', () => {
  const map = $('colourmap').value;
  if (map) editor.setColours(COLOUR_MAPS[map]);
  else editor.setColours(volumePresets.find((p) => p.name === $('preset').value).tf.colour);
  refine();
});
for (const id of ['gradient_opacity_on', 'gradient_opacity']) $(id).addEventListener('change', refine);

function transferFunction() {
  const tf = editor.value();
  const g = Number($('gradient_opacity').value);
  tf.gradient_opacity = $('gradient_opacity_on').checked && g > 0 ? g : null;
  return tf;
}

const tools = setupModes({ params, interact, refine, canvas, panel: $('panel') });
view.tools = tools;

$('reset').addEventListener('click', () => {
  for (const k of CAMERA_KEYS) params[k] = DEFAULTS[k];
  refine();
});

// --- Frames: coarse while interacting, full quality at rest -------------------------------------

const REFINE_MS = 180;
const PREVIEW_ABOVE_S = 0.6;
const COARSE_TARGET_MS = 30;
let refineTimer = 0;
let coarsePending = false;

function canvasSize() {
  return { width: Math.max(1, canvas.width), height: Math.max(1, canvas.height) };
}

/** Resolution divisor while interacting: fixed, or chosen from the last full frame's speed. */
function coarseFactor(stepFactor) {
  const choice = $('coarse').value;
  if (choice !== 'auto') return Number(choice);
  const f = view.lastFull;
  if (!f) return 2;
  const castMs = (f.seconds - f.rgboSeconds) * 1000;
  return Math.min(4, Math.max(1, Math.ceil(Math.sqrt(castMs / (COARSE_TARGET_MS * stepFactor)))));
}

function frameParams(quality) {
  const { width, height } = canvasSize();
  const p = { ...params, tf: transferFunction(), width, height };
  if (quality === 'preview') {
    p.width = Math.max(1, Math.round(width / 2));
    p.height = Math.max(1, Math.round(height / 2));
  } else if (quality === 'coarse') {
    const stepFactor = Number($('coarse_step').value);
    const f = coarseFactor(stepFactor);
    p.width = Math.max(1, Math.round(width / f));
    p.height = Math.max(1, Math.round(height / f));
    p.step = Math.min(4, p.step * stepFactor);
  }
  return p;
}

function request(quality) {
  if (!view.ready) return;
  refinement.cancel();
  if (quality === 'coarse' && renderer.busy && renderer.frame.meta.quality === 'coarse') {
    // Coalesce: render the latest view when the coarse frame in flight is done.
    coarsePending = true;
    return;
  }
  coarsePending = false;
  // Adaptive refinement: when a full frame takes long, show a half-resolution, full-step
  // preview first (a quarter of the work), then the full frame.
  const last = view.lastFull;
  if (quality === 'full' && last && last.seconds > PREVIEW_ABOVE_S) {
    renderer.render(frameParams('preview'), { quality: 'preview', then: 'full' });
    return;
  }
  renderer.render(frameParams(quality), { quality });
}

/** During an interaction: a coarse frame now, the full-quality one once the user pauses. */
function interact() {
  request('coarse');
  clearTimeout(refineTimer);
  refineTimer = setTimeout(() => request('full'), REFINE_MS);
}

/** After a discrete change: the full-quality frame at once. */
function refine() {
  clearTimeout(refineTimer);
  request('full');
}

const orientationLabels = new OrientationLabels($('view'));
const refinement = new Refinement({
  renderer,
  draw: (rgba, width, height) => draw({ rgba, width, height }),
  report: (s) => {
    view.refine = { frame: s.frame, passes: s.passes, change: s.change, done: s.done, converged: !!s.converged, cancelled: !!s.cancelled, params: s.base };
    tools.showPasses(s);
    if (!s.cancelled) status(`${statusEl.textContent.split(' · ')[0]} · ${s.passes} passes${s.done ? '' : '…'}`);
  },
  budget: () => tools.passBudget(),
  enabled: (p) => tools.refines(p),
});
view.refinement = refinement;

renderer.onframe = (f) => {
  if (f.meta.quality === 'pass') { refinement.onPass(f); return; }
  draw(f);
  view.labels = orientationLabels.update(f.params);
  slices.onFrame(f);
  view.frames++;
  view.lastFrame = summary(f);
  view.history.push(view.lastFrame);
  if (view.history.length > 500) view.history.shift();
  if (f.meta.quality === 'full') {
    view.fullFrames++;
    view.lastFull = f;
    status(`${f.width}×${f.height} in ${(f.seconds * 1000).toFixed(0)} ms, ${renderer.count} workers`);
    if ($('compare').checked) compareWithServer(f);
  } else {
    status(`${f.meta.quality} ${f.width}×${f.height} in ${(f.seconds * 1000).toFixed(0)} ms`);
  }
  showFigures(f);
  if (f.meta.then === 'full') renderer.render(frameParams('full'), { quality: 'full' });
  else if (coarsePending) request('coarse');
  else if (f.meta.quality === 'full') refinement.start(f);
};
renderer.onerror = (err) => {
  view.errors.push(String(err.message));
  status(err.message, true);
};

function draw(f) {
  const img = new ImageData(f.rgba, f.width, f.height);
  if (f.width === canvas.width && f.height === canvas.height) {
    ctx.putImageData(img, 0, 0);
    return;
  }
  scratch.width = f.width;
  scratch.height = f.height;
  scratch.getContext('2d').putImageData(img, 0, 0);
  ctx.imageSmoothingEnabled = true;
  ctx.drawImage(scratch, 0, 0, canvas.width, canvas.height);
}

// --- Figures -------------------------------------------------------------------------------------

const fmt = {
  int: (n) => Math.round(n).toLocaleString('en'),
  mega: (n) => `${(n / 1e6).toFixed(2)} M`,
  bytes: (n) => (n >= 1 << 20 ? `${(n / (1 << 20)).toFixed(1)} MiB` : n >= 1024 ? `${(n / 1024).toFixed(1)} KiB` : `${n} B`),
  pct: (a, b) => (b > 0 ? `${((100 * a) / b).toFixed(1)} %` : '–'),
};

/** The frame's figures, as the page shows them and the tests read them. */
function summary(f) {
  const s = f.stats;
  return {
    id: f.id,
    quality: f.meta.quality,
    width: f.width,
    height: f.height,
    pipeline: f.auto ? 'fused' : f.params.pipeline,
    step: f.auto ? f.auto.step : f.params.step,
    auto: f.auto ?? null,
    ms: f.seconds * 1000,
    samples: s.samples,
    samplesPerSecond: f.seconds > 0 ? s.samples / f.seconds : 0,
    samplesPerWorkerSecond: s.render_seconds > 0 ? s.samples / s.render_seconds : 0,
    samplesShaded: s.samples_shaded,
    samplesSkipped: s.samples_skipped,
    samplesLeapt: s.samples_leapt,
    samplesComposited: s.samples_composited,
    raysTerminated: s.rays_terminated,
    rgboBuilds: f.rgboBuilds,
    rgboMs: f.rgboSeconds * 1000,
    intermediateBytes: f.intermediateBytes,
    workers: renderer.count,
    droppedBands: renderer.droppedBands,
  };
}

function showFigures(f) {
  const v = summary(f);
  const rows = [
    ['frame', `${v.quality}, ${v.width}×${v.height}, step ${v.step}`],
    ['frame time', `${v.ms.toFixed(1)} ms`],
    ['quality', v.auto
      ? `auto: ${v.auto.reconstruction} at step ${v.auto.step}, predicted ${v.auto.predicted_psnr.toFixed(1)} dB${v.auto.meets_budget ? '' : ' (budget out of reach)'}`
      : 'manual'],
    ['samples', fmt.int(v.samples)],
    ['samples / s (wall)', fmt.mega(v.samplesPerSecond)],
    ['samples / s per worker', fmt.mega(v.samplesPerWorkerSecond)],
    ['shaded', `${fmt.int(v.samplesShaded)} (${fmt.pct(v.samplesShaded, v.samples)})`],
    ['skipped (transparent)', `${fmt.int(v.samplesSkipped)} (${fmt.pct(v.samplesSkipped, v.samples)})`],
    ['leapt (empty space)', fmt.int(v.samplesLeapt)],
    ['rays terminated early', fmt.int(v.raysTerminated)],
    ['RGBO build (T1)', v.rgboBuilds ? `${v.rgboMs.toFixed(1)} ms × ${v.rgboBuilds} workers` : v.pipeline === 'levoy' ? 'cached' : '–'],
    ['intermediate data', v.intermediateBytes ? `${fmt.bytes(v.intermediateBytes)} per worker` : 'none'],
    ['workers', `${v.workers} (stale bands dropped: ${v.droppedBands})`],
  ];
  const body = $('figures').tBodies[0];
  body.replaceChildren(...rows.map(([k, val]) => {
    const tr = document.createElement('tr');
    tr.dataset.figure = k;
    tr.append(Object.assign(document.createElement('td'), { textContent: k }), Object.assign(document.createElement('td'), { textContent: val }));
    return tr;
  }));
}

// --- Orbit and zoom ---------------------------------------------------------------------------

let drag = null;
canvas.addEventListener('pointerdown', (e) => {
  if (e.button !== 0) return;
  drag = { x: e.clientX, y: e.clientY };
  canvas.setPointerCapture(e.pointerId);
  canvas.classList.add('dragging');
});
canvas.addEventListener('pointermove', (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x;
  const dy = e.clientY - drag.y;
  drag = { x: e.clientX, y: e.clientY };
  params.azimuth = (((params.azimuth - dx * 0.4) % 360) + 360) % 360;
  params.elevation = Math.min(89, Math.max(-89, params.elevation + dy * 0.4));
  interact();
});
const endDrag = (e) => {
  if (!drag) return;
  drag = null;
  canvas.classList.remove('dragging');
  if (canvas.hasPointerCapture(e.pointerId)) canvas.releasePointerCapture(e.pointerId);
  refine();
};
canvas.addEventListener('pointerup', endDrag);
canvas.addEventListener('pointercancel', endDrag);
canvas.addEventListener('wheel', (e) => {
  e.preventDefault();
  params.zoom = Math.min(20, Math.max(0.1, params.zoom * Math.exp(-e.deltaY * 0.0015)));
  interact();
}, { passive: false });

new ResizeObserver(() => {
  const w = Math.max(1, Math.round(canvas.clientWidth));
  const h = Math.max(1, Math.round(canvas.clientHeight));
  if (w === canvas.width && h === canvas.height) return;
  canvas.width = w;
  canvas.height = h;
  if (view.lastFrame) interact();
}).observe(canvas);

// --- Volumes: embedded phantom, the server's list, dropped files ------------------------------

let serverVolumes = [];
let current = { key: null, serverId: null };
// Volumes parsed in the page (dropped or opened files): their engines stay, so the menu can
// choose them again. Server volumes are fetched again when chosen.
const kept = new Map();
let loadToken = 0;
const slices = new Slices({ view, status, onPlanes: () => {} });
view.kept = kept;

/** Per-volume presets and defaults (the core's, as the server lists them) into the controls. */
function applyDefaults(defaults) {
  view.defaults = defaults;
  volumePresets = defaults.presets;
  const keep = $('tf-pin').checked;
  const before = editor.value();
  $('preset').replaceChildren(...volumePresets.map((p) => new Option(p.name, p.name)));
  if (keep) {
    editor.setTf(before);
  } else {
    applyPreset(defaults.preset);
    params.zoom = defaults.zoom;
  }
}

async function useEngine(engine, key, serverId) {
  const token = ++loadToken;
  const info = JSON.parse(engine.info());
  status(`sending ${info.name} to ${renderer.count} workers…`);
  await renderer.setVolume({
    name: info.name, dims: info.dims, spacing: info.spacing, voxelType: info.voxel_type, bytes: engine.voxel_bytes(),
    orientation: info.orientation,
  });
  if (token !== loadToken) {
    // A later choice won while this one was on its way to the workers.
    if (!kept.has(key)) engine.free();
    return;
  }
  if (view.engine && view.engine !== engine && ![...kept.values()].includes(view.engine)) view.engine.free();
  view.engine = engine;
  view.volume = info;
  current = { key, serverId };
  editor.setHistogram(engine.histogram(256));
  const defaults = JSON.parse(engine.defaults());
  applyDefaults(defaults);
  tools.onVolume(info);
  const [lo, hi] = info.range;
  const notes = [...info.notes, ...defaults.notes];
  $('volume-info').textContent = `${info.name}: ${info.dims.join('×')} ${info.voxel_type}, spacing ${info.spacing.map((s) => +s.toFixed(4)).join('×')}, `
    + `values ${+lo.toPrecision(4)}…${+hi.toPrecision(4)}${defaults.units ? ` ${defaults.units}` : ''}, ${fmt.bytes(info.bytes)}, axes ${info.axes} (LPS)`
    + (notes.length ? ` — ${notes.join('; ')}` : '');
  if (![...$('volume').options].some((o) => o.value === key)) $('volume').add(new Option(info.name, key));
  $('volume').value = key;
  slices.setVolume(engine, info, defaults);
  view.ready = true;
  refine();
}

async function loadKey(key) {
  try {
    if (key === 'phantom') {
      await useEngine(Engine.phantom(), key, null);
    } else if (key.startsWith('server:')) {
      const id = key.slice('server:'.length);
      status(`loading volume ${id} from the server…`);
      const bytes = await api.fetchVolumeData(id);
      const entry = serverVolumes.find((v) => String(v.id) === id);
      const engine = Engine.from_server_data(`${entry?.name ?? id} (server)`, bytes);
      // The server's word on its volume: what its file states, and its default preset.
      if (entry) engine.set_source_facts(entry.defaults?.modality_source === 'file' ? entry.modality : '', entry.default_preset ?? '');
      await useEngine(engine, key, id);
    } else if (kept.has(key)) {
      await useEngine(kept.get(key), key, null);
    } else {
      throw new Error('not a volume this page has');
    }
  } catch (err) {
    // The menu shows what is on screen.
    if (current.key) $('volume').value = current.key;
    status(`could not load ${key}: ${err.message ?? err}`, true);
  }
}

/** Parses dropped or opened files in wasm: one self-contained file, or a header and its data. */
async function loadFiles(fileList) {
  const files = [...fileList];
  const label = files.map((f) => f.name).join(' + ');
  try {
    status(`parsing ${label} in wasm…`);
    const contents = await Promise.all(files.map(async (f) => new Uint8Array(await f.arrayBuffer())));
    const engine = Engine.from_files(files.map((f) => f.name), contents);
    const key = `file:${label}:${files.reduce((n, f) => n + f.size, 0)}`;
    const old = kept.get(key);
    kept.set(key, engine);
    if (old && old !== engine && old !== view.engine) old.free();
    await useEngine(engine, key, null);
    view.droppedFile = label;
  } catch (err) {
    status(`could not open ${label}: ${err.message ?? err}`, true);
  }
}

$('volume').addEventListener('change', () => loadKey($('volume').value));
$('file').addEventListener('change', () => { if ($('file').files.length) loadFiles($('file').files); });
const hint = $('drop-hint');
window.addEventListener('dragover', (e) => { e.preventDefault(); hint.hidden = false; });
window.addEventListener('dragleave', (e) => { if (!e.relatedTarget) hint.hidden = true; });
window.addEventListener('drop', (e) => {
  e.preventDefault();
  hint.hidden = true;
  // Folders (a DICOM series) are walked by dicom-drop.js; plain files come back as they are.
  filesFromDrop(e.dataTransfer).then((files) => { if (files.length) loadFiles(files); })
    .catch((err) => status(`could not read the drop: ${err.message ?? err}`, true));
});

// --- Compare with the server ------------------------------------------------------------------

const diffCanvas = $('diff-canvas');
let compareToken = 0;

$('compare').addEventListener('change', () => {
  $('compare-panel').hidden = !$('compare').checked;
  if ($('compare').checked && view.lastFull) compareWithServer(view.lastFull);
});

async function compareWithServer(f) {
  const token = ++compareToken;
  const out = $('compare-figures');
  if (!current.serverId) {
    out.textContent = 'needs a volume the server lists (this one was generated or dropped in the page)';
    view.compare = { error: 'not a server volume' };
    return;
  }
  out.textContent = 'asking the server…';
  try {
    const { bitmap, headers } = await api.serverRender(current.serverId, f.params);
    if (token !== compareToken) return;
    const c = document.createElement('canvas');
    c.width = f.width;
    c.height = f.height;
    const g = c.getContext('2d');
    g.drawImage(bitmap, 0, 0);
    const server = g.getImageData(0, 0, f.width, f.height).data;
    const diff = new ImageData(f.width, f.height);
    let sum = 0;
    let max = 0;
    let differing = 0;
    for (let i = 0; i < server.length; i += 4) {
      let pixelMax = 0;
      for (let k = 0; k < 4; k++) {
        const d = Math.abs(server[i + k] - f.rgba[i + k]);
        sum += d;
        pixelMax = Math.max(pixelMax, d);
        if (k < 3) diff.data[i + k] = Math.min(255, d * 8);
      }
      diff.data[i + 3] = 255;
      max = Math.max(max, pixelMax);
      if (pixelMax > 1) differing++;
    }
    const mean = sum / server.length;
    scratch.width = f.width;
    scratch.height = f.height;
    scratch.getContext('2d').putImageData(diff, 0, 0);
    diffCanvas.height = Math.max(1, Math.round((diffCanvas.width * f.height) / f.width));
    diffCanvas.getContext('2d').drawImage(scratch, 0, 0, diffCanvas.width, diffCanvas.height);
    view.compare = { frame: f.id, mean, max, differingPixels: differing, pixels: f.width * f.height, headers };
    out.textContent = `mean |Δ| ${mean.toFixed(4)} / 255 per channel, max ${max}, `
      + `${differing} of ${f.width * f.height} pixels differ by more than 1 (difference ×8 above)`;
  } catch (err) {
    view.compare = { error: String(err.message ?? err) };
    out.textContent = String(err.message ?? err);
  }
}

// --- Start ------------------------------------------------------------------------------------

status(`starting ${workerCount} workers…`);
await renderer.ready;
serverVolumes = await api.listVolumes();
view.serverVolumes = serverVolumes;
$('volume').add(new Option('head phantom (embedded, generated in wasm)', 'phantom'));
for (const v of serverVolumes) {
  $('volume').add(new Option(`${v.name ?? v.id} (server${v.dims ? `, ${v.dims.join('×')}` : ''})`, `server:${v.id}`));
}
const wanted = query.get('volume');
await loadKey(wanted ? (wanted === 'phantom' ? 'phantom' : `server:${wanted}`) : serverVolumes.length ? `server:${serverVolumes[0].id}` : 'phantom');
