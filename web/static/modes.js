// Render modes, cropping and idle refinement controls: a "View tools" section of the panel.
//
// - mode: compositing, maximum / minimum / average intensity projection (grey by window/level,
//   in the volume's units; empty fields mean the whole value range), isosurface (iso value slider
//   over the volume's range);
// - crop box: two sliders per axis (normalised 0..1 of the volume's extent, the server's `crop`);
// - clip plane: the patient direction it removes (L, R, P, A, S, I: its normal, in the
//   renderer's frame of the volume's axes, from the volume's orientation, so "removes the
//   patient's left" does on an RAS file and an oblique one alike) and an offset slider (in
//   bounding radii, the server's `clip`); the crop sliders are named by the patient directions
//   of their ends;
//   Shift + drag on the view moves the plane;
// - refine at rest: off, only jittered frames (the default: an unjittered frame is exactly the
//   image a link or the service gives for the view, a jittered one is noisy until refined), or
//   always; with a pass budget. The pass count shows beside it.
//
// Everything lands in `params` (`mode`, `iso`, `window`, `crop`, `clip`), the view parameters the
// workers and the server read.

const MODES = [
  ['composite', 'compositing (transfer function)'],
  ['mip', 'maximum intensity (MIP)'],
  ['minip', 'minimum intensity (MinIP)', 'the lowest value between the first and the last sample the transfer function shows: the air around the body is left out, the air inside it counts'],
  ['average', 'average intensity'],
  ['isosurface', 'isosurface'],
];
const AXES = ['x', 'y', 'z'];
/** The patient directions, as unit vectors of LPS patient space. */
const PATIENT = { L: [1, 0, 0], R: [-1, 0, 0], P: [0, 1, 0], A: [0, -1, 0], S: [0, 0, 1], I: [0, 0, -1] };
const NAMES = { L: 'left', R: 'right', P: 'back (posterior)', A: 'front (anterior)', S: 'top (superior)', I: 'bottom (inferior)' };
const OPPOSITE = { L: 'R', R: 'L', P: 'A', A: 'P', S: 'I', I: 'S' };

/**
 * The clip normal of each patient direction in the renderer's frame (the volume's voxel axes i,
 * j, k, in mm): the direction's components along the unit LPS directions of the voxel axes
 * (`orientation`'s first nine numbers), rounded to 6 decimals.
 */
function normalsFor(orientation) {
  const axes = [0, 1, 2].map((a) => orientation.slice(3 * a, 3 * a + 3));
  const r = (v) => Math.round(v * 1e6) / 1e6 + 0; // + 0: no -0
  return Object.fromEntries(Object.entries(PATIENT).map(([k, n]) => [k, axes.map((d) => r(d[0] * n[0] + d[1] * n[1] + d[2] * n[2]))]));
}
let NORMALS = normalsFor([1, 0, 0, 0, 1, 0, 0, 0, 1]);

function el(tag, attrs = {}, ...children) {
  const e = Object.assign(document.createElement(tag), attrs);
  e.append(...children);
  return e;
}

function range(id, min, max, step, value, title) {
  return el('input', { id, type: 'range', min, max, step, value, title });
}

/**
 * Builds the controls into the panel (after its first fieldset) and wires them to `params`.
 * `interact()` asks for a coarse frame (a slider moving), `refine()` for the full frame.
 * Returns `{ onVolume(info), refines(p), passBudget(), showPasses(state) }` and the setters a link uses.
 */
export function setupModes({ params, interact, refine, canvas, panel }) {
  params.mode = params.mode ?? 'composite';
  params.crop = params.crop ?? [0, 1, 0, 1, 0, 1];
  params.clip = params.clip ?? null;
  params.window = params.window ?? null;

  const mode = el('select', { id: 'mode' }, ...MODES.map(([v, t, title]) => Object.assign(new Option(t, v), { title: title ?? '' })));
  mode.value = params.mode;
  const iso = range('iso', 0, 1, 'any', params.iso ?? 0, 'the value the surface is drawn at, in the volume’s units');
  const isoOut = el('output', { htmlFor: 'iso' });
  const win = el('input', { id: 'window', type: 'number', step: 'any', placeholder: 'full range', title: 'values from black to white' });
  const level = el('input', { id: 'level', type: 'number', step: 'any', placeholder: 'mid range', title: 'the value shown mid-grey' });
  const isoRow = el('label', { id: 'iso-row' }, 'iso value ', iso, isoOut);
  const wlRow = el('label', { id: 'wl-row' }, 'window ', win, ' level ', level);

  const crops = AXES.flatMap((a, i) => [
    range(`crop_${a}0`, 0, 1, 0.01, params.crop[2 * i], `crop ${a}: low side`),
    range(`crop_${a}1`, 0, 1, 0.01, params.crop[2 * i + 1], `crop ${a}: high side`),
  ]);
  const cropNames = AXES.map((a) => el('span', { className: 'crop-name', textContent: `crop ${a} ` }));
  const cropRows = AXES.map((a, i) => el('label', { className: 'crop' }, cropNames[i], crops[2 * i], crops[2 * i + 1]));
  const resetCrop = el('button', { id: 'crop_reset', type: 'button', textContent: 'uncrop' });

  const clip = el('select', { id: 'clip', title: 'removes the part of the volume towards a patient direction, up to the plane' },
    new Option('off', ''), ...Object.keys(PATIENT).map((k) => new Option(`removes the ${NAMES[k]} (${k})`, k)),
    Object.assign(new Option('another normal (from a link)', 'custom'), { hidden: true }));
  const clipOffset = range('clip_offset', -1, 1, 0.01, 0, 'plane position, in bounding radii from the centre (Shift + drag on the view)');
  const clipOut = el('output', { htmlFor: 'clip_offset' });

  const refineSel = el('select', { id: 'refine', title: 'average jittered passes while the view rests' },
    new Option('off', 'off'), new Option('jittered frames', 'jitter'), new Option('always', 'always'));
  refineSel.value = 'jitter';
  const budget = el('select', { id: 'pass_budget' }, ...[8, 16, 32, 64].map((n) => new Option(String(n), String(n))));
  budget.value = '32';
  const passes = el('output', { id: 'passes', textContent: '–' });

  const section = el('fieldset', { id: 'view-tools' },
    el('legend', { textContent: 'View tools' }),
    el('label', {}, 'mode ', mode), isoRow, wlRow,
    ...cropRows, resetCrop,
    el('label', {}, 'clip plane ', clip), el('label', {}, 'plane at ', clipOffset, clipOut),
    el('label', {}, 'refine at rest ', refineSel, ' up to ', budget, ' passes'),
    el('p', { className: 'small' }, 'passes: ', passes));
  const first = panel.querySelector('fieldset');
  first.after(section);

  let valueRange = [0, 1];
  const showRows = () => {
    isoRow.hidden = params.mode !== 'isosurface';
    wlRow.hidden = !['mip', 'minip', 'average'].includes(params.mode);
    isoOut.textContent = String(+Number(params.iso).toPrecision(4));
    clipOut.textContent = Number(clipOffset.value).toFixed(2);
  };
  const readWindow = () => {
    const w = Number(win.value);
    const l = Number(level.value);
    params.window = win.value !== '' && level.value !== '' && w > 0 && Number.isFinite(l) ? [l, w] : null;
  };
  const readCrop = (moved) => {
    const v = crops.map((c) => Number(c.value));
    for (let i = 0; i < 3; i++) {
      // Keep low below high on every axis: the slider moved pushes the other.
      if (v[2 * i] > v[2 * i + 1] - 0.01) {
        if (moved === crops[2 * i]) v[2 * i + 1] = Math.min(1, v[2 * i] + 0.01);
        else v[2 * i] = Math.max(0, v[2 * i + 1] - 0.01);
        if (v[2 * i] > v[2 * i + 1] - 0.01) v[2 * i] = v[2 * i + 1] - 0.01;
        crops[2 * i].value = v[2 * i];
        crops[2 * i + 1].value = v[2 * i + 1];
      }
    }
    params.crop = v.map((x) => +x.toFixed(4));
  };
  const readClip = () => {
    if (!clip.value) params.clip = null;
    else if (clip.value === 'custom') params.clip = params.clip ? [...params.clip.slice(0, 3), Number(clipOffset.value)] : null;
    else params.clip = [...NORMALS[clip.value], Number(clipOffset.value)];
  };

  mode.addEventListener('change', () => { params.mode = mode.value; showRows(); refine(); });
  iso.addEventListener('input', () => { params.iso = Number(iso.value); showRows(); interact(); });
  iso.addEventListener('change', () => { params.iso = Number(iso.value); refine(); });
  for (const e of [win, level]) e.addEventListener('change', () => { readWindow(); refine(); });
  for (const c of crops) {
    c.addEventListener('input', () => { readCrop(c); interact(); });
    c.addEventListener('change', () => { readCrop(c); refine(); });
  }
  resetCrop.addEventListener('click', () => {
    crops.forEach((c, i) => { c.value = i % 2; });
    readCrop(null);
    refine();
  });
  clip.addEventListener('change', () => { readClip(); refine(); });
  clipOffset.addEventListener('input', () => { readClip(); showRows(); if (params.clip) interact(); });
  clipOffset.addEventListener('change', () => { readClip(); if (params.clip) refine(); });
  budget.addEventListener('change', refine);
  refineSel.addEventListener('change', refine);

  // Shift + drag on the view moves the clip plane (before the orbit handler sees the pointer).
  let planeDrag = null;
  window.addEventListener('pointerdown', (e) => {
    if (e.target !== canvas || !e.shiftKey || !params.clip) return;
    e.stopPropagation();
    planeDrag = { y: e.clientY, offset: Number(clipOffset.value) };
    canvas.setPointerCapture(e.pointerId);
  }, { capture: true });
  window.addEventListener('pointermove', (e) => {
    if (!planeDrag) return;
    e.stopPropagation();
    const offset = Math.min(1, Math.max(-1, planeDrag.offset - (e.clientY - planeDrag.y) / Math.max(1, canvas.clientHeight) * 2));
    clipOffset.value = offset;
    readClip();
    showRows();
    interact();
  }, { capture: true });
  const endPlane = (e) => {
    if (!planeDrag) return;
    e.stopPropagation();
    planeDrag = null;
    if (canvas.hasPointerCapture(e.pointerId)) canvas.releasePointerCapture(e.pointerId);
    refine();
  };
  window.addEventListener('pointerup', endPlane, { capture: true });
  window.addEventListener('pointercancel', endPlane, { capture: true });

  showRows();
  return {
    /** A new volume: the iso slider spans its values and starts a third of the way up. */
    onVolume(info) {
      NORMALS = normalsFor(info.orientation ?? [1, 0, 0, 0, 1, 0, 0, 0, 1]);
      // Each crop row by the patient directions of its low and high ends (the axes' letters).
      const letters = (info.axes ?? 'LPS').split('');
      letters.forEach((to, i) => {
        const from = OPPOSITE[to] ?? '-';
        cropNames[i].textContent = `crop ${from}–${to} `;
        crops[2 * i].title = `crop from the ${NAMES[from] ?? from} side (voxel axis ${'ijk'[i]})`;
        crops[2 * i + 1].title = `crop from the ${NAMES[to] ?? to} side (voxel axis ${'ijk'[i]})`;
      });
      if (params.clip && clip.value in NORMALS) {
        // The same patient direction on the new volume.
        params.clip = [...NORMALS[clip.value], params.clip[3]];
      }
      valueRange = info.range;
      const [lo, hi] = valueRange;
      iso.min = lo;
      iso.max = hi;
      iso.step = (hi - lo) / 1000 || 'any';
      params.iso = lo + (hi - lo) / 3;
      iso.value = params.iso;
      showRows();
    },
    /** Whether a full frame of `p` is refined at rest. */
    refines(p) {
      return refineSel.value === 'always' || (refineSel.value === 'jitter' && p.jitter);
    },
    passBudget() {
      return Number(budget.value);
    },
    // The link's state (main.js registers them with url-state.js); each throws on a value it
    // cannot show, and the link skips that field.
    setMode(v) {
      if (!MODES.some(([m]) => m === v)) throw new Error(`${v}: not a render mode`);
      params.mode = v;
      mode.value = v;
      showRows();
    },
    setIso(v) {
      params.iso = v;
      iso.value = v;
      showRows();
    },
    /** `which`: 'window' or 'level'; the pair becomes `params.window` once both are set. */
    setWindowPart(which, v) {
      (which === 'window' ? win : level).value = v;
      readWindow();
    },
    setCrop(v) {
      if (v.length !== 6 || v.some((x) => !(x >= 0 && x <= 1)) || [0, 2, 4].some((i) => v[i] >= v[i + 1])) {
        throw new Error('expected x0,x1,y0,y1,z0,z1 with 0 <= low < high <= 1');
      }
      v.forEach((x, i) => { crops[i].value = x; });
      params.crop = v;
    },
    setClip(v) {
      if (v.length !== 4 || !v.slice(0, 3).some((c) => c !== 0) || !(Math.abs(v[3]) <= 1)) {
        throw new Error('expected a non-zero normal and an offset in -1..1');
      }
      // A patient direction when the normal is one's on this volume, else kept as given.
      const key = Object.keys(NORMALS).find((n) => NORMALS[n].every((c, i) => Math.abs(c - v[i]) < 1e-5));
      clip.value = key ?? 'custom';
      clipOffset.value = v[3];
      params.clip = key ? [...NORMALS[key], v[3]] : v.slice();
      showRows();
    },
    showPasses(s) {
      passes.textContent = s.cancelled
        ? `${s.passes} (stopped by an interaction)`
        : `${s.passes}${s.done ? (s.converged ? ' (converged)' : ' (budget reached)') : ''}, change ${Number.isFinite(s.change) ? s.change.toFixed(2) : '–'} / 255`;
    },
  };
}
