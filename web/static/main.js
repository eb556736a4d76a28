// The viewer page: controls, orbit and zoom, adaptive refinement, figures, volume loading and the
// compare-with-server switch. Every pixel comes from the Rust core compiled to wasm, in workers.
import init, { default_params, presets, method_costs } from './pkg/voxcast_web.js';
import { Renderer } from './renderer.js';
import { Loader, EDITOR_BINS } from './loader.js';
import { TfEditor } from './tf-editor.js';
import { COLOUR_MAPS } from './colourmaps.js';
import { GradientCurve } from './gradient-curve.js';
import { attachGestures } from './gestures.js';
import { attachKeyboard } from './keyboard.js';
import { backingSize, watchPixelRatio } from './canvas-size.js';
import { saveScreenshot } from './screenshot.js';
import * as tfFile from './tf-file.js';
import * as urlState from './url-state.js';
import * as api from './api.js';
import { viewFrame } from './request.js';
import { OrientationLabels } from './orientation.js';
import { filesFromDrop, filesFromFolder } from './dicom-drop.js';
import { Slices } from './slices.js';
import { setupModes } from './modes.js';
import { Refinement } from './refine.js';
import { FrameCost } from './frame-cost.js';
import { Progress, SHOW_ABOVE_MS, formatSeconds } from './progress.js';
import { Pacs } from './pacs.js';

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
// The module's memory is shared by the page and its workers (one copy of the volume), which a
// browser allows only on a cross-origin isolated page (the voxcast server sends the headers).
if (!globalThis.crossOriginIsolated) {
  status('this page is not cross-origin isolated: the viewer shares one wasm memory between its workers, '
    + 'which needs the headers Cross-Origin-Opener-Policy: same-origin and Cross-Origin-Embedder-Policy: '
    + 'require-corp (the voxcast server sends them)', true);
  throw new Error('voxcast: not cross-origin isolated');
}
const { memory } = await init({ module_or_path: wasmModule });

const workerCount = Math.max(1, Number(query.get('workers')) || navigator.hardwareConcurrency || 2);
const renderer = new Renderer(wasmModule, memory, workerCount);
const loader = new Loader(wasmModule, memory);
view.loader = loader;
view.renderer = renderer;

const DEFAULTS = JSON.parse(default_params());
const PRESETS = JSON.parse(presets());
// The presets of the current volume, placed for it (HU, percentiles, labels): its defaults.
let volumePresets = PRESETS;
const CAMERA_KEYS = ['azimuth', 'elevation', 'zoom', 'target'];
const params = structuredClone(DEFAULTS);
view.params = params;
view.defaults = DEFAULTS; // the volume's defaults once one is loaded (applyDefaults)
view.paramDefaults = DEFAULTS;

// --- Controls --------------------------------------------------------------------------------

const NUMBER_INPUTS = [
  'step', 'early_termination', 'threshold', 'fov', 'ambient', 'diffuse', 'specular', 'shininess',
  'surface_gradient', 'budget_db',
];
const SELECTS = ['pipeline', 'rgbo', 'reconstruction', 'projection', 'up', 'light', 'quality'];
// quality = auto chooses these; the page greys them out.
const CHOSEN_BY_AUTO = ['pipeline', 'reconstruction', 'step'];
const CHECKBOXES = ['shading', 'jitter', 'empty_space', 'simd'];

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

const editor = new TfEditor($('tf'), (kind) => (kind === 'input' ? interact() : refine()), {
  colourInput: $('tf-colour'), deleteButton: $('tf-delete'), selectedLabel: $('tf-selected'),
});
view.editor = editor;
const gradientCurve = new GradientCurve($('gradient-curve'), (kind) => (kind === 'input' ? interact() : refine()));
view.gradientCurve = gradientCurve;
for (const p of PRESETS) $('preset').add(new Option(p.name, p.name));
$('colourmap').add(new Option('(preset’s own)', ''));
for (const name of Object.keys(COLOUR_MAPS)) $('colourmap').add(new Option(name, name));

function applyPreset(name) {
  const preset = volumePresets.find((p) => p.name === name) ?? volumePresets[0];
  $('preset').value = preset.name;
  editor.setTf(preset.tf);
  const map = $('colourmap').value;
  if (map) editor.setColours(COLOUR_MAPS[map]);
  gradientCurve.setValue(preset.tf.gradient_opacity);
}
applyPreset('head-phantom');
$('preset').addEventListener('change', () => { applyPreset($('preset').value); showLabels(); refine(); });

/**
 * A label map's labels, each with a box that shows or hides it (the `labels` preset with the
 * unticked labels transparent, and the dropped label list's colours), its colour, value, name
 * and voxel count; hidden for other volumes.
 */
function showLabels() {
  const rows = view.engine && view.defaults?.modality === 'label' ? JSON.parse(view.engine.labels(JSON.stringify(editor.value()))) : [];
  view.labelRows = rows;
  $('labels-panel').hidden = rows.length === 0;
  $('labels-rows').replaceChildren(...rows.map((r) => {
    const tr = document.createElement('tr');
    tr.dataset.value = String(r.value);
    const box = Object.assign(document.createElement('input'), { type: 'checkbox', checked: r.shown, title: r.shown ? 'shown: untick to hide' : 'hidden: tick to show' });
    box.addEventListener('change', () => {
      const hidden = [...$('labels-rows').querySelectorAll('tr')]
        .filter((row) => !row.querySelector('input').checked).map((row) => Number(row.dataset.value));
      editor.setTf(JSON.parse(view.engine.label_tf(new Float64Array(hidden))));
      $('preset').value = 'labels';
      showLabels();
      refine();
    });
    const swatch = Object.assign(document.createElement('span'), { className: 'swatch' });
    swatch.style.background = `rgb(${r.rgb.map((c) => Math.round(c * 255)).join(',')})`;
    const cells = [box, swatch, String(r.value), r.name || '–', `${r.voxels} vx`].map((c) => {
      const td = document.createElement('td');
      td.append(c);
      return td;
    });
    tr.append(...cells);
    return tr;
  }));
}
$('colourmap').addEventListener('change', () => {
  const map = $('colourmap').value;
  if (map) editor.setColours(COLOUR_MAPS[map]);
  else editor.setColours(volumePresets.find((p) => p.name === $('preset').value).tf.colour);
  refine();
});

function transferFunction() {
  const tf = editor.value();
  tf.gradient_opacity = gradientCurve.value();
  return tf;
}

const tools = setupModes({ params, interact, refine, canvas, panel: $('panel') });
view.tools = tools;

$('reset').addEventListener('click', () => resetView());

// --- Frames: coarse while interacting, full quality at rest -------------------------------------

const REFINE_MS = 180;
const COARSE_TARGET_MS = 30;
// A full frame predicted to take longer than this is shown progressively: a preview first, then
// the full frame drawn band by band over it.
const PROGRESSIVE_MS = 400;
// The preview aims at this (its resolution divisor follows from the prediction).
const PREVIEW_MS = 120;
// Methods predicted slower than this a frame get a warning beside the controls.
const SLOW_WARNING_MS = 2000;
let refineTimer = 0;
let coarsePending = false;
const frameCost = new FrameCost(JSON.parse(method_costs()));
const progress = new Progress($('progress'));
view.frameCost = frameCost;
view.timeline = {};
// While the user orbits Levoy's pipeline, coarse frames shade as from the view where the
// interaction started (a light fixed in the world meanwhile), so they share one RGBO volume.
let shadeAs = null;
// quality = auto: the last pick of this volume, for predictions (the pick depends on the transfer
// function, the budget and the view) and for coarse frames, which take it instead of probing.
let lastAuto = null;
const autoKey = (p) => JSON.stringify([p.transfer_function, p.budget_db]);

function canvasSize() {
  return { width: Math.max(1, canvas.width), height: Math.max(1, canvas.height) };
}

/** What a frame of `p` renders: pipeline, reconstruction and step after auto and the factor. */
function plan(p) {
  const factor = p.step_factor ?? 1;
  let pipeline = p.pipeline;
  let reconstruction = p.reconstruction;
  let step = p.step;
  if (p.quality === 'auto') {
    const pick = lastAuto && lastAuto.key === autoKey(p) ? lastAuto.pick : null;
    pipeline = 'fused';
    reconstruction = pick?.reconstruction ?? null;
    step = pick?.step ?? null;
  }
  if (step !== null) step = Math.min(4, step * factor);
  const rgboKey = pipeline === 'levoy'
    ? JSON.stringify([p.transfer_function, step, p.rgbo, p.threshold, p.shading, p.ambient, p.diffuse, p.specular,
      p.shininess, p.surface_gradient, p.light, p.shade_as ?? [p.azimuth, p.elevation, p.up]])
    : null;
  return { pipeline, reconstruction, step, rgboKey };
}

/** Predicted wall milliseconds of a frame of `p`, or null when nothing predicts it yet. */
function predictMs(p) {
  const pl = plan(p);
  return pl.step === null ? null : frameCost.predict(p.width * p.height, pl);
}

/** Resolution divisor from a prediction at full resolution: aims at `targetMs`, within [lo, hi]. */
function divisorFor(predicted, targetMs, lo, hi, unknown) {
  if (predicted === null) return unknown;
  return Math.min(hi, Math.max(lo, Math.ceil(Math.sqrt(predicted / targetMs))));
}

function scaled(p, divisor) {
  p.width = Math.max(1, Math.round(p.width / divisor));
  p.height = Math.max(1, Math.round(p.height / divisor));
  return p;
}

function frameParams(quality) {
  const { width, height } = canvasSize();
  const p = { ...params, transfer_function: transferFunction(), width, height };
  if (quality === 'preview') {
    // Levoy's preview keeps the step: its RGBO volume is then the full frame's too.
    const levoy = plan(p).pipeline === 'levoy';
    p.step_factor = levoy ? 1 : 2;
    scaled(p, divisorFor(predictMs(p), PREVIEW_MS, 2, 8, 4));
  } else if (quality === 'coarse') {
    p.step_factor = Number($('coarse_step').value);
    if (plan(p).pipeline === 'levoy' && $('levoy_fixed_light').checked) {
      // The last full frame's view: with step x 1 its RGBO volume is reused as it is.
      const at = view.lastFull?.params ?? params;
      shadeAs ??= [at.azimuth, at.elevation];
      p.shade_as = shadeAs;
    }
    const choice = $('coarse').value;
    scaled(p, choice === 'auto' ? divisorFor(predictMs(p), COARSE_TARGET_MS, 1, 8, 4) : Number(choice));
    reuseAuto(p);
  }
  return p;
}

/**
 * quality = auto while the view moves: a coarse frame takes the last pick for this transfer
 * function and budget (of the view where the interaction started) as explicit settings, instead
 * of probing every view bucket the drag crosses; the full frame at rest probes its own bucket.
 * Before any pick, the coarse frame probes as a full frame does.
 */
function reuseAuto(p) {
  if (p.quality !== 'auto' || !lastAuto || lastAuto.key !== autoKey(p)) return;
  const pick = lastAuto.pick;
  Object.assign(p, { quality: 'manual', pipeline: 'fused', reconstruction: pick.reconstruction, step: pick.step });
  p.reusedAuto = { ...pick, probes: 'reused' };
}

function start(p, meta) {
  meta.plan = plan(p);
  meta.predictedMs = meta.plan.step === null ? null : frameCost.predict(p.width * p.height, meta.plan);
  const id = renderer.render(p, meta);
  progress.start(id, `${meta.quality} ${p.width}×${p.height}`, renderer.frame.bands, meta.predictedMs);
  if (!progress.root.hidden) status(progress.describe());
  return id;
}
progress.onupdate = (text) => status(text);

/**
 * The warning beside the controls when the settings are slow at full resolution: `ms` measured on
 * the full frame just shown, or predicted from frames of this volume after its first (the first
 * pays the volume's set-up, so a prediction from it alone would be a false alarm).
 */
function showCostWarning(p, ms, measured = false) {
  const el = $('cost-warning');
  const slow = ms !== null && ms > SLOW_WARNING_MS && (measured || frameCost.settled);
  el.hidden = !slow;
  if (!slow) return;
  const pl = plan(p);
  const what = pl.pipeline === 'levoy' ? 'Levoy' : $('reconstruction').selectedOptions[0]?.textContent ?? pl.reconstruction;
  const cubic = pl.pipeline === 'fused' && !['eq6', 'central'].includes(pl.reconstruction);
  const advice = [pl.step < 0.5 ? 'a larger sample spacing' : null, cubic ? 'linear smoothing' : null, 'a smaller window'].filter(Boolean);
  const took = measured ? `${formatSeconds(ms / 1000)} for the last frame` : `about ${formatSeconds(ms / 1000)} a frame`;
  el.textContent = `Slow: ${took} at ${p.width}×${p.height} (${what}, spacing ${+pl.step.toFixed(3)}). `
    + `The view shows a preview first and stays responsive; ${advice.join(' or ')} is faster.`;
}

function request(quality) {
  // The slices-only layout shows no 3D view: nothing is rendered until it is back.
  if (!view.ready || view.slices?.layout === 'slices') return;
  refinement.cancel();
  if (quality === 'coarse' && renderer.busy && renderer.frame.meta.quality === 'coarse') {
    // Coalesce: render the latest view when the coarse frame in flight is done.
    coarsePending = true;
    return;
  }
  coarsePending = false;
  if (quality !== 'full') {
    start(frameParams(quality), { quality });
    return;
  }
  shadeAs = null;
  const p = frameParams('full');
  const predicted = predictMs(p);
  showCostWarning(p, predicted);
  // Never freeze: a frame predicted slow (or not predictable yet, as on opening a volume) shows a
  // quick preview first, then renders progressively.
  if (predicted === null || predicted > PROGRESSIVE_MS) {
    start(frameParams('preview'), { quality: 'preview', then: 'full' });
    return;
  }
  start(p, { quality: 'full' });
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

const orientationLabels = new OrientationLabels($('view'), canvas, $('toolbar'));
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

renderer.onband = (f, y0, y1) => {
  progress.band(f.id);
  // A progressive frame is drawn band by band over its preview.
  if (f.meta.progressive && f.width === canvas.width && f.height === canvas.height && f.outstanding > 0) {
    ctx.putImageData(new ImageData(f.rgba.subarray(y0 * f.width * 4, y1 * f.width * 4), f.width, y1 - y0), 0, y0);
  }
};

renderer.onframe = (f) => {
  if (f.meta.quality === 'pass') { refinement.onPass(f); return; }
  progress.stop();
  draw(f);
  view.labels = orientationLabels.update(f.params);
  slices.onFrame(f);
  if (f.meta.plan) frameCost.learn(f, f.meta.plan);
  if (f.params.reusedAuto) f.auto = f.params.reusedAuto;
  else if (f.auto) lastAuto = { key: autoKey(f.params), pick: { ...f.auto, probes: 'probed' } };
  view.timeline[f.meta.quality] ??= performance.now();
  view.frames++;
  view.lastFrame = summary(f);
  view.history.push(view.lastFrame);
  if (view.history.length > 500) view.history.shift();
  if (f.meta.quality === 'full') {
    view.fullFrames++;
    view.lastFull = f;
    showCostWarning(f.params, f.seconds * 1000, true);
    status(`${f.width}×${f.height} in ${(f.seconds * 1000).toFixed(0)} ms, ${renderer.count} workers`);
    if ($('compare').checked) compareWithServer(f);
    urlState.write();
    $('share').href = urlState.link();
  } else {
    status(`${f.meta.quality} ${f.width}×${f.height} in ${(f.seconds * 1000).toFixed(0)} ms`);
  }
  showFigures(f);
  // A frame that was in flight when the slices-only layout came: nothing follows it.
  if (slices.layout === 'slices') return;
  if (f.meta.then === 'full') {
    const p = frameParams('full');
    start(p, { quality: 'full', progressive: true });
    showCostWarning(p, renderer.frame.meta.predictedMs);
  } else if (coarsePending) request('coarse');
  else if (f.meta.quality === 'full') refinement.start(f);
};
renderer.onerror = (err) => {
  progress.stop();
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
    step: f.step ?? (f.auto ? f.auto.step : f.params.step),
    predictedMs: f.meta.predictedMs ?? null,
    shadeAs: f.params.shade_as ?? null,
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
    droppedFrames: renderer.droppedFrames ?? 0,
    cancelledBands: renderer.cancelledBands,
    crossOriginIsolated: renderer.wanted !== null,
    at: performance.now(),
    bands: f.bands,
  };
}

function showFigures(f) {
  const v = summary(f);
  const rows = [
    ['frame', `${v.quality}, ${v.width}×${v.height}, step ${v.step}`],
    ['frame time', `${v.ms.toFixed(1)} ms`],
    ['quality', v.auto
      ? `auto: ${v.auto.reconstruction} at step ${v.auto.step}, ${v.auto.predicted_psnr.toFixed(1)} dB measured on probe frames${v.auto.meets_budget ? '' : ' (budget out of reach: the cheapest within 0.5 dB of the best reachable)'}${v.auto.probes === 'reused' ? ', kept from the view where the interaction started' : ''}`
      : 'manual'],
    ['samples', fmt.int(v.samples)],
    ['samples / s (wall)', fmt.mega(v.samplesPerSecond)],
    ['samples / s per worker', fmt.mega(v.samplesPerWorkerSecond)],
    ['shaded', `${fmt.int(v.samplesShaded)} (${fmt.pct(v.samplesShaded, v.samples)})`],
    ['skipped (transparent)', `${fmt.int(v.samplesSkipped)} (${fmt.pct(v.samplesSkipped, v.samples)})`],
    ['leapt (empty space)', fmt.int(v.samplesLeapt)],
    ['rays terminated early', fmt.int(v.raysTerminated)],
    ['RGBO build (T1)', v.rgboBuilds ? `${v.rgboMs.toFixed(1)} ms, one for all workers` : v.pipeline === 'levoy' ? 'cached' : '–'],
    ['intermediate data', v.intermediateBytes ? `${fmt.bytes(v.intermediateBytes)}, shared by the workers` : 'none'],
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

function orbit(dAzimuth, dElevation) {
  params.azimuth = (((params.azimuth + dAzimuth) % 360) + 360) % 360;
  params.elevation = Math.min(89, Math.max(-89, params.elevation + dElevation));
  interact();
}
function zoomBy(factor) {
  params.zoom = Math.min(20, Math.max(0.1, params.zoom * factor));
  interact();
}
/** Pans by CSS pixels of the view: the picture follows the pointer. */
function pan(dx, dy) {
  if (!view.engine) return;
  const { width, height } = canvasSize();
  const s = width / Math.max(1, canvas.clientWidth);
  const target = view.engine.pan_target(JSON.stringify(viewFrame({ ...params, transfer_function: transferFunction(), width, height })), dx * s, dy * s);
  params.target = Array.from(target);
  interact();
}
function resetView() {
  for (const k of CAMERA_KEYS) params[k] = structuredClone(DEFAULTS[k]);
  // The zoom the volume opened with (its defaults), not the core's.
  if (view.defaults?.zoom !== undefined) params.zoom = view.defaults.zoom;
  refine();
}
/**
 * A click on the 3D view: the point it shows (the core's pick on the frame of the current view)
 * places the three slices there and is reported; a click on the background says so.
 */
function pickAt(cssX, cssY) {
  if (!view.engine) return;
  const { width, height } = canvasSize();
  const [x, y] = [Math.floor(cssX * width / Math.max(1, canvas.clientWidth)), Math.floor(cssY * height / Math.max(1, canvas.clientHeight))];
  const frame = JSON.stringify(viewFrame({ ...params, transfer_function: transferFunction(), width, height }));
  const hit = Array.from(view.engine.pick(frame, x, y));
  if (hit.length === 0) {
    view.pick = null;
    view.picked = [];
    $('pick-readout').textContent = 'nothing shows there: a click on the volume places the slices at the point it shows';
    linkChanged();
    return;
  }
  const [i, j, k, px, py, pz, value] = hit;
  const previous = view.pick;
  view.pick = { voxel: [i, j, k], patient: [px, py, pz], value, pixel: [x, y] };
  // Two picks measure the distance between the points they show (mm, in patient space).
  view.picked = previous ? [previous.patient, view.pick.patient] : [view.pick.patient];
  for (const [axis, n] of [['i', i], ['j', j], ['k', k]]) slices.setIndex(axis, n);
  const units = view.defaults?.units ? ` ${view.defaults.units}` : '';
  $('pick-readout').textContent = `picked (${[px, py, pz].map((v) => v.toFixed(1)).join(', ')}) mm LPS, voxel `
    + `(${[i, j, k].map((v) => Math.round(v)).join(', ')}), value ${+value.toPrecision(4)}${units}: the slices are there`
    + distanceText(view.picked);
  linkChanged();
}

/** `, 23.4 mm from the previous point` for two picked points, else nothing. */
function distanceText(points) {
  if (points?.length !== 2) return '';
  const d = Math.hypot(...points[0].map((c, n) => c - points[1][n]));
  return `; ${d.toFixed(1)} mm from the previous point`;
}

attachGestures(canvas, {
  orbit: (dx, dy) => orbit(-dx * 0.4, dy * 0.4),
  zoom: zoomBy,
  pan,
  end: refine,
  click: pickAt,
});
attachKeyboard(canvas, { orbit: (da, de) => orbit(-da, de), zoom: zoomBy, pan, reset: resetView, end: refine });

function resizeCanvas() {
  orientationLabels.place();
  const { width, height } = backingSize(canvas.clientWidth, canvas.clientHeight, window.devicePixelRatio || 1);
  if (width === canvas.width && height === canvas.height) return;
  canvas.width = width;
  canvas.height = height;
  if (view.lastFrame) interact();
}
new ResizeObserver(resizeCanvas).observe(canvas);
watchPixelRatio(resizeCanvas);
// Whether the canvas's backing store already has the size its layout asks for: after a layout
// change the resize observer runs later, and until it has, the last frame is of the old size.
view.canvasSized = () => {
  const { width, height } = backingSize(canvas.clientWidth, canvas.clientHeight, window.devicePixelRatio || 1);
  return width === canvas.width && height === canvas.height;
};


// --- Volumes: embedded phantom, the server's list, dropped files ------------------------------

let serverVolumes = [];
let current = { key: null, serverId: null };
// Volumes parsed in the page (dropped or opened files): their engines stay, so the menu can
// choose them again. Server volumes are fetched again when chosen.
const kept = new Map();
let loadToken = 0;
// The start-up link is applied once, over the first volume's defaults (useEngine); until then
// nothing writes the URL.
let linkPending = true;
const slices = new Slices({ view, status, onChange: () => linkChanged(), onLayout: layoutChanged });

/** Into the slices-only layout the 3D view stops (refinement and a pending frame cancelled); out of it, it renders. */
function layoutChanged(layout) {
  if (layout === 'slices') {
    clearTimeout(refineTimer);
    coarsePending = false;
    refinement.cancel();
    progress.stop();
    status('slices only: the 3D view is paused');
  } else {
    refine();
  }
}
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
    // A label map renders by Levoy's pipeline: each voxel's label classified before the colours
    // are interpolated, so no colour of a label numbered in between shows at a boundary.
    params.pipeline = defaults.pipeline;
    $('pipeline').value = defaults.pipeline;
  }
}

async function useEngine(engine, key, serverId) {
  const token = ++loadToken;
  const info = JSON.parse(engine.info());
  status(`handing ${info.name} to ${renderer.count} workers…`);
  await renderer.setVolume({ token: engine.share(), name: info.name });
  if (token !== loadToken) {
    // A later choice won while this one was on its way to the workers.
    if (!kept.has(key)) engine.free();
    return;
  }
  if (view.engine && view.engine !== engine && ![...kept.values()].includes(view.engine)) view.engine.free();
  view.engine = engine;
  view.volume = info;
  showSeries(info.series ?? []);
  lastAuto = null;
  frameCost.reset();
  current = { key, serverId };
  showFrames(info);
  editor.setHistogram(engine.editorHistogram ?? engine.histogram(EDITOR_BINS));
  const defaults = JSON.parse(engine.defaults());
  applyDefaults(defaults);
  tools.onVolume(info);
  const [lo, hi] = info.range;
  editor.setRange(lo, hi);
  gradientCurve.setUnits(hi - lo, Math.min(...info.spacing));
  const notes = [...info.notes, ...defaults.notes];
  $('volume-info').textContent = `${info.name}: ${info.dims.join('×')} ${info.voxel_type}, spacing ${info.spacing.map((s) => +s.toFixed(4)).join('×')}, `
    + `values ${+lo.toPrecision(4)}…${+hi.toPrecision(4)}${defaults.units ? ` ${defaults.units}` : ''}, ${fmt.bytes(info.bytes)}, axes ${info.axes} (LPS)`
    + (notes.length ? ` — ${notes.join('; ')}` : '');
  if (![...$('volume').options].some((o) => o.value === key)) $('volume').add(new Option(info.name, key));
  $('volume').value = key;
  slices.setVolume(engine, info, defaults);
  if (linkPending) {
    linkPending = false;
    view.urlErrors = urlState.apply();
    for (const e of view.urlErrors) console.warn(`voxcast: link: ${e}`);
    showQuality();
  }
  // After a link's transfer function: the labels it hides are unticked.
  showLabels();
  view.ready = true;
  refine();
}

async function loadKey(key) {
  try {
    if (key === 'phantom') {
      await useEngine(await loader.phantom(), key, null);
    } else if (key.startsWith('server:')) {
      const id = key.slice('server:'.length);
      status(`loading volume ${id} from the server…`);
      const bytes = await api.fetchVolumeData(id);
      const entry = serverVolumes.find((v) => String(v.id) === id);
      // The server's word on its volume: what its file states, and its default preset.
      const engine = await loader.server(`${entry?.name ?? id} (server)`, bytes,
        entry?.defaults?.modality_source === 'file' ? entry.modality : '', entry?.default_preset ?? '');
      await useEngine(engine, key, id);
    } else if (key.startsWith('zarr:')) {
      const url = key.slice('zarr:'.length);
      status(`reading the OME-Zarr store ${url}…`);
      if (!kept.has(key)) kept.set(key, await loader.zarr(url));
      await useEngine(kept.get(key), key, null);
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

/** The files last dropped or opened, for the series picker to load another series of them. */
let droppedFiles = null;

/**
 * Parses dropped or opened files in wasm: one self-contained file, a header and its data, or a
 * DICOM set (`series`: the UID of the series to load, by default the reader's first).
 */
async function loadFiles(fileList, series = null, frame = 0) {
  const files = [...fileList];
  const label = files.map((f) => f.name).join(' + ');
  try {
    status(`parsing ${label} in wasm…`);
    const contents = await Promise.all(files.map((f) => f.arrayBuffer()));
    const engine = await loader.files(files.map((f) => f.name), contents, series, frame);
    droppedFiles = files;
    const key = `file:${label}:${files.reduce((n, f) => n + f.size, 0)}:${series ?? ''}:${frame}`;
    const old = kept.get(key);
    kept.set(key, engine);
    if (old && old !== engine && old !== view.engine) old.free();
    await useEngine(engine, key, null);
    view.droppedFile = label;
  } catch (err) {
    status(`could not open ${label}: ${err.message ?? err}`, true);
  }
}

/** The series picker: shown when the dropped DICOM set holds several series, the loaded one chosen. */
function showSeries(series) {
  const select = $('series');
  select.replaceChildren(...series.map((s) => new Option(s.label, s.uid, s.loaded, s.loaded)));
  select.title = series.find((s) => s.loaded)?.label ?? ''; // the whole label, which the menu may cut
  $('series-row').hidden = series.length < 2;
}
$('series').addEventListener('change', () => { if (droppedFiles) loadFiles(droppedFiles, $('series').value); });

/** The frame picker: shown when the dropped file holds several volumes (a 4-D NIfTI). */
function showFrames(info) {
  const frames = info.frames ?? 1;
  $('frame-row').hidden = frames < 2 || !current.key?.startsWith('file:');
  $('frame').max = String(frames - 1);
  $('frame').value = String(info.frame ?? 0);
  $('frame-label').textContent = `${(info.frame ?? 0) + 1} of ${frames}`;
}
$('frame').addEventListener('input', () => { $('frame-label').textContent = `${Number($('frame').value) + 1} of ${Number($('frame').max) + 1}`; });
$('frame').addEventListener('change', () => { if (droppedFiles) loadFiles(droppedFiles, null, Number($('frame').value)); });

$('volume').addEventListener('change', () => loadKey($('volume').value));
/** An OME-Zarr store by its URL (relative to the page, or another site that allows CORS). */
function openZarr() {
  const url = $('zarr-url').value.trim();
  if (!url) return;
  loadKey(`zarr:${new URL(url, location.href).href}`);
}
$('zarr-open').addEventListener('click', openZarr);
$('zarr-url').addEventListener('keydown', (e) => { if (e.key === 'Enter') openZarr(); });
$('file').addEventListener('change', () => { if ($('file').files.length) loadFiles($('file').files); });
$('folder').addEventListener('change', () => {
  try {
    const files = filesFromFolder($('folder').files);
    if (files.length) loadFiles(files);
    else status('the folder holds no files (hidden ones are skipped)', true);
  } catch (err) {
    status(`could not read the folder: ${err.message ?? err}`, true);
  }
});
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

// --- Page tools: panel, screenshot, transfer-function files ----------------------------------

$('panel-toggle').addEventListener('click', () => {
  const collapsed = document.body.classList.toggle('panel-collapsed');
  $('panel-toggle').setAttribute('aria-expanded', String(!collapsed));
});
$('screenshot').addEventListener('click', async () => {
  const name = (view.volume?.name ?? 'view').replace(/[^\w.-]+/g, '_');
  try {
    view.screenshot = await saveScreenshot(canvas, `voxcast-${name}.png`);
  } catch (err) {
    status(`screenshot: ${err.message}`, true);
  }
});
$('tf-save').addEventListener('click', () => {
  tfFile.download('transfer-function.json', new Blob([tfFile.serialise(transferFunction())], { type: 'application/json' }));
});
$('tf-load').addEventListener('click', () => $('tf-file').click());
$('tf-file').addEventListener('change', async () => {
  const file = $('tf-file').files[0];
  if (!file) return;
  try {
    const tf = tfFile.parse(await file.text());
    editor.setTf(tf);
    gradientCurve.setValue(tf.gradient_opacity);
    refine();
  } catch (err) {
    status(`could not load ${file.name}: ${err.message}`, true);
  }
  $('tf-file').value = '';
});

// --- The view state in the URL (one line a field; url-state.js) ------------------------------

const num = (v) => {
  const n = Number(v);
  if (v === '' || !Number.isFinite(n)) throw new Error(`${v} is not a number`);
  return n;
};
function setControl(id, v) {
  const el = $(id);
  if (CHECKBOXES.includes(id)) {
    if (v !== 'true' && v !== 'false') throw new Error(`${v}: expected true or false`);
    params[id] = v === 'true';
    el.checked = params[id];
  } else if (NUMBER_INPUTS.includes(id)) {
    params[id] = num(v);
    el.value = params[id];
    showOutput(id);
  } else {
    if (![...el.options].some((o) => o.value === v)) throw new Error(`${v}: not one of the choices`);
    params[id] = v;
    el.value = v;
  }
}
function presetTf() {
  const tf = structuredClone((volumePresets.find((p) => p.name === $('preset').value) ?? volumePresets[0]).tf);
  if ($('colourmap').value) tf.colour = structuredClone(COLOUR_MAPS[$('colourmap').value]);
  return tf;
}
const tfEdited = () => JSON.stringify(transferFunction()) !== JSON.stringify(presetTf());
urlState.field('volume', () => (current.key === 'phantom' || current.key?.startsWith('zarr:') ? current.key : current.serverId), () => {}); // read by the start-up below
urlState.field('camera', () => [params.azimuth, params.elevation, params.zoom].join(','), (v) => {
  const [azimuth, elevation, zoom] = v.split(',').map(num);
  Object.assign(params, { azimuth, elevation, zoom: zoom ?? params.zoom });
}, { always: true }); // the volume's defaults set the zoom
urlState.field('target', () => params.target.join(','), (v) => {
  const t = v.split(',').map(num);
  if (t.length !== 3) throw new Error('expected x,y,z');
  params.target = t;
});
for (const id of ['up', 'projection', 'fov', 'reconstruction', 'step', 'quality', 'budget_db', 'light', 'shading', 'jitter']) {
  urlState.field(id, () => String(params[id]), (v) => setControl(id, v));
}
// The volume's defaults set the pipeline (Levoy's for a label map): a link names it only when it
// differs from the volume's.
urlState.field('pipeline', () => (params.pipeline === (view.defaults?.pipeline ?? 'fused') ? null : params.pipeline),
  (v) => setControl('pipeline', v), { always: true });
// Links from before the viewer took the request's names still open.
urlState.field('rgbo', () => String(params.rgbo), (v) => setControl('rgbo', v), { formerly: ['rgbo_precision'] });
urlState.field('colours', () => $('colourmap').value || null, (v) => {
  if (!COLOUR_MAPS[v]) throw new Error(`unknown colour map ${v}`);
  $('colourmap').value = v;
  editor.setColours(COLOUR_MAPS[v]);
});
urlState.field('preset', () => (tfEdited() ? null : $('preset').value), (v) => {
  if (!volumePresets.some((p) => p.name === v)) throw new Error(`unknown preset ${v}`);
  applyPreset(v);
}, { always: true });
urlState.field('transfer_function', () => (tfEdited() ? JSON.stringify(transferFunction()) : null), (v) => {
  const tf = tfFile.parse(v);
  editor.setTf(tf);
  gradientCurve.setValue(tf.gradient_opacity);
}, { formerly: ['tf'] });
// View tools (modes.js) and slices (slices.js).
const numbers = (v, n) => {
  const a = v.split(',').map(num);
  if (a.length !== n) throw new Error(`expected ${n} numbers`);
  return a;
};
urlState.field('mode', () => params.mode, (v) => tools.setMode(v));
urlState.field('iso', () => (params.mode === 'isosurface' ? String(params.iso) : null), (v) => tools.setIso(num(v)), { always: true });
urlState.field('window', () => (params.window ? String(params.window[1]) : null), (v) => tools.setWindowPart('window', num(v)));
urlState.field('level', () => (params.window ? String(params.window[0]) : null), (v) => tools.setWindowPart('level', num(v)));
urlState.field('crop', () => params.crop.join(','), (v) => tools.setCrop(numbers(v, 6)));
urlState.field('clip', () => (params.clip ? params.clip.join(',') : null), (v) => tools.setClip(numbers(v, 4)));
urlState.field('layout', () => slices.layout, (v) => slices.setLayout(v));
// The points picked on the 3D view (mm, LPS), `x,y,z[;x,y,z]`: a link shows their distance again.
urlState.field('picked', () => (view.picked?.length ? view.picked.map((p) => p.map((c) => +c.toFixed(3)).join(',')).join(';') : null), (v) => {
  const points = v.split(';').map((s) => numbers(s, 3));
  if (points.length > 2) throw new Error('at most two points x,y,z;x,y,z');
  view.picked = points;
  view.pick = { patient: points[points.length - 1] };
  $('pick-readout').textContent = `picked (${points[points.length - 1].map((c) => c.toFixed(1)).join(', ')}) mm LPS`
    + distanceText(points);
});
urlState.field('slice_convention', () => slices.convention, (v) => slices.setConvention(v));
urlState.field('slices', () => (slices.engine ? ['i', 'j', 'k'].map((a) => slices.index[a]).join(',') : null), (v) => {
  const [i, j, k] = numbers(v, 3);
  Object.entries({ i, j, k }).forEach(([a, n]) => slices.setIndex(a, n));
}, { always: true });
urlState.field('measure', () => {
  const m = slices.measurement;
  return m ? [m.kind, m.axis, m.index, ...m.points].join(',') : null;
}, (v) => {
  const [kind, axis, index, ...rest] = v.split(',');
  const points = rest.map(Number);
  if (points.length !== 4 || points.some((x) => !Number.isFinite(x))) throw new Error('expected kind,axis,index and four numbers');
  slices.measure(kind, axis, Number(index), points);
});
urlState.field('slice_window', () => (slices.engine ? `${slices.window.width},${slices.window.level}` : null), (v) => {
  const [width, level] = numbers(v, 2);
  if (!(width > 0)) throw new Error('the width must be above 0');
  const preset = slices.defaults.windows.find((w) => w.width === width && w.level === level);
  slices.setWindow(width, level, preset?.name ?? 'custom');
}, { always: true });
view.urlState = urlState;

/** The layout, a slice or the slice window changed: the link follows (frames write it too). */
function linkChanged() {
  if (linkPending) return;
  urlState.write();
  $('share').href = urlState.link();
}

// --- Start ------------------------------------------------------------------------------------

urlState.freezeDefaults();
showQuality();

status(`starting ${workerCount} workers…`);
await renderer.ready;
serverVolumes = await api.listVolumes();
view.serverVolumes = serverVolumes;
$('volume').add(new Option('head phantom (embedded, generated in wasm)', 'phantom'));
for (const v of serverVolumes) {
  $('volume').add(new Option(`${v.name ?? v.id} (server${v.dims ? `, ${v.dims.join('×')}` : ''})`, `server:${v.id}`));
}
// A series retrieved from a PACS is a server volume from then on.
const pacs = new Pacs({
  status,
  open: async (volume) => {
    const key = `server:${volume.id}`;
    if (!serverVolumes.some((v) => String(v.id) === String(volume.id))) {
      serverVolumes.push(volume);
      $('volume').add(new Option(`${volume.name ?? volume.id} (server, ${volume.dims.join('×')})`, key));
    }
    await loadKey(key);
  },
});
await pacs.start();
const wanted = query.get('volume');
await loadKey(wanted ? (wanted === 'phantom' || wanted.startsWith('zarr:') ? wanted : `server:${wanted}`) : serverVolumes.length ? `server:${serverVolumes[0].id}` : 'phantom');
