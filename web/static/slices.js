// Slice views beside the 3D view: three slices across the voxel axes, laid out in patient space in
// the radiological or neurological convention (named sagittal, coronal and axial when the volume
// is axis-aligned; the patient direction at each edge),
// window/level by drag and by presets, wheel or arrow keys through the slices, the value under
// the cursor, a double-click (or Enter) to enlarge one slice to the whole column and back,
// distances (mm) and circle statistics measured on a slice, and the slice planes drawn over the
// 3D view.
// Every slice comes from the core's `render_slice` in wasm, the function the server's
// GET /api/slice calls, so the two give the same bytes.

import { viewFrame } from './request.js';

const AXES = ['i', 'j', 'k'];
const LAYOUTS = ['3d', '3d+slices', 'slices'];
const EDGES = ['left', 'right', 'top', 'bottom'];
const COLOURS = { i: '#ff7070', j: '#70e070', k: '#70a8ff' };
const CONVENTIONS = ['radiological', 'neurological'];
const TOOLS = ['window', 'distance', 'circle'];
const MEASURES = ['distance', 'circle'];

const $ = (id) => document.getElementById(id);

function formatValue(v) {
  return Number.isInteger(v) ? String(v) : (+v.toPrecision(5)).toString();
}

export class Slices {
  /**
   * `onChange()`: the layout, a slice index or the window changed (main.js updates the link);
   * `onLayout(layout)`: the layout changed (main.js pauses the 3D view for `slices`).
   */
  constructor({ view, status, onChange = () => {}, onLayout = () => {} }) {
    this.view = view;
    this.status = status;
    this.onChange = onChange;
    this.onLayout = onLayout;
    this.layout = '3d';
    this.engine = null;
    this.info = null;
    this.defaults = null;
    this.index = { i: 0, j: 0, k: 0 };
    this.shape = {};
    this.window = { width: 1, level: 0.5, preset: '' };
    /** Which side the slices show the patient from (`voxcast_core::slice::Convention`). */
    this.convention = 'radiological';
    /** What a drag on a slice does: `window` (window/level), `distance` or `circle`. */
    this.tool = 'window';
    /**
     * The measurement shown, or null: `{ kind, axis, index, points: [c0, r0, c1, r1], result }`
     * (points in fractional slice pixels; result as `Engine.measure` gives it; a circle's
     * `radius` in mm too).
     */
    this.measurement = null;
    this.last = {};
    this.readout = '';
    this.lastFrame = null;
    this.figures = {};
    this.pending = new Set();
    /** The axis whose slice fills the slice column (double-click or Enter), or null. */
    this.enlarged = null;
    view.slices = this;
    const box = $('slices');
    for (const axis of AXES) {
      const figure = document.createElement('figure');
      const canvas = document.createElement('canvas');
      canvas.tabIndex = 0;
      canvas.dataset.axis = axis;
      const caption = document.createElement('figcaption');
      // The patient direction at each edge (the server's X-Orientation-Labels of the slice).
      const edges = Object.fromEntries(EDGES.map((edge) => {
        const span = document.createElement('span');
        span.className = `edge-label ${edge}`;
        span.setAttribute('aria-hidden', 'true');
        return [edge, span];
      }));
      // The crosshair: where the other two slices cut this one, each in its slice's colour (over
      // the image, not in it: the canvas holds the slice's pixels alone).
      const cross = Object.fromEntries([['column', 'along-rows'], ['row', 'along-columns']].map(([kind, css]) => {
        const line = document.createElement('span');
        line.className = `crosshair ${css}`;
        line.setAttribute('aria-hidden', 'true');
        line.hidden = true;
        return [kind, line];
      }));
      figure.append(canvas, caption, ...Object.values(edges), ...Object.values(cross));
      box.append(figure);
      this.figures[axis] = { figure, canvas, caption, edges, cross, rect: null };
      this.#listen(axis, canvas);
      new ResizeObserver(() => this.#schedule(axis)).observe(canvas);
    }
    $('layout').addEventListener('change', () => this.setLayout($('layout').value));
    $('slice-convention').addEventListener('change', () => this.setConvention($('slice-convention').value));
    $('slice-tool').addEventListener('change', () => { this.tool = $('slice-tool').value; });
    $('window-preset').addEventListener('change', () => {
      const w = this.defaults?.windows.find((x) => x.name === $('window-preset').value);
      if (w) this.setWindow(w.width, w.level, w.name);
    });
    for (const id of ['window-width', 'window-level']) {
      $(id).addEventListener('change', () => {
        const width = Number($('window-width').value);
        const level = Number($('window-level').value);
        if (width > 0 && Number.isFinite(level)) this.setWindow(width, level, 'custom');
      });
    }
    $('show-planes').addEventListener('change', () => this.drawPlanes());
    $('show-crosshair').addEventListener('change', () => this.placeCrosshairs());
  }

  /**
   * Draws on each slice where the other two cut it: a line at the column of the slice across
   * its columns' voxel axis, one at the row of the slice across its rows' axis.
   */
  placeCrosshairs() {
    const on = $('show-crosshair').checked && !!this.engine;
    for (const axis of AXES) {
      const f = this.figures[axis];
      const s = this.shape[axis];
      const show = on && f.rect && s?.columnOf;
      f.cross.column.hidden = f.cross.row.hidden = !show;
      if (!show) continue;
      const { rect } = f;
      const col = s.columnOf(this.index[AXES[s.columns]]);
      const row = s.rowOf(this.index[AXES[s.rows]]);
      // CSS pixels in the figure: the canvas's offset in it, then the image's rectangle.
      const [ox, oy] = [f.canvas.offsetLeft, f.canvas.offsetTop];
      const x = ox + (rect.x + ((col + 0.5) / s.width) * rect.w) / rect.dpr;
      const y = oy + (rect.y + ((row + 0.5) / s.height) * rect.h) / rect.dpr;
      const [x0, y0, w, h] = [ox + rect.x / rect.dpr, oy + rect.y / rect.dpr, rect.w / rect.dpr, rect.h / rect.dpr];
      Object.assign(f.cross.column.style, { left: `${x}px`, top: `${y0}px`, height: `${h}px`, background: COLOURS[AXES[s.columns]] });
      Object.assign(f.cross.row.style, { left: `${x0}px`, top: `${y}px`, width: `${w}px`, background: COLOURS[AXES[s.rows]] });
    }
  }

  get visible() {
    return !$('slices').hidden;
  }

  /** `3d`, `3d+slices` or `slices` (the slices alone, 2 x 2; the 3D view renders nothing meanwhile). */
  setLayout(layout) {
    if (!LAYOUTS.includes(layout)) throw new Error(`${layout}: expected ${LAYOUTS.join(', ')}`);
    $('layout').value = layout;
    const on = layout !== '3d';
    const changed = layout !== this.layout;
    $('slices').hidden = !on;
    $('view').classList.toggle('with-slices', layout === '3d+slices');
    $('view').classList.toggle('slices-only', layout === 'slices');
    $('planes-overlay').hidden = layout !== '3d+slices';
    this.layout = layout;
    if (on) for (const axis of AXES) this.#schedule(axis);
    this.drawPlanes();
    if (changed) this.onLayout(layout);
    this.onChange();
  }

  /** Slice `axis` fills the slice column, the other two hidden; the same axis again restores all three. */
  toggleEnlarged(axis) {
    this.enlarged = this.enlarged === axis ? null : axis;
    $('slices').classList.toggle('enlarged', this.enlarged !== null);
    for (const a of AXES) this.figures[a].figure.classList.toggle('enlarged', a === this.enlarged);
    for (const a of AXES) this.#schedule(a);
  }

  /** A new volume: middle slices, its default window, its window presets, its plane names. */
  setVolume(engine, info, defaults) {
    this.engine = engine;
    this.info = info;
    this.defaults = defaults;
    for (const axis of AXES) this.index[axis] = Math.floor(engine.slice_shape(axis, this.convention)[2] / 2);
    this.measurement = null;
    $('slice-measure').textContent = '';
    this.#layOut();
    const select = $('window-preset');
    select.replaceChildren(...defaults.windows.map((w) => new Option(`${w.name} (W ${+w.width.toPrecision(4)}, L ${+w.level.toPrecision(4)})`, w.name)),
      new Option('custom', 'custom'));
    this.setWindow(defaults.window.width, defaults.window.level, defaults.window.name);
  }

  /** `radiological` or `neurological`: the slices are laid out again and redrawn. */
  setConvention(convention) {
    if (!CONVENTIONS.includes(convention)) throw new Error(`${convention}: expected ${CONVENTIONS.join(' or ')}`);
    $('slice-convention').value = convention;
    if (convention === this.convention) return;
    this.convention = convention;
    // A measurement's points are pixels of the old layout.
    this.clearMeasurement();
    if (this.engine) {
      this.#layOut();
      for (const axis of AXES) this.#schedule(axis);
    }
    this.onChange();
  }

  /** What a drag on a slice does: `window`, `distance` or `circle`. */
  setTool(tool) {
    if (!TOOLS.includes(tool)) throw new Error(`${tool}: expected ${TOOLS.join(', ')}`);
    this.tool = tool;
    $('slice-tool').value = tool;
  }

  /**
   * Shows measurement `kind` (`distance`, or `circle` about the first point through the second)
   * between the points `[c0, r0, c1, r1]` (fractional pixels) of slice `index` across `axis`.
   */
  measure(kind, axis, index, points) {
    if (!MEASURES.includes(kind)) throw new Error(`${kind}: expected ${MEASURES.join(' or ')}`);
    if (!AXES.includes(axis)) throw new Error(`${axis}: expected ${AXES.join(', ')}`);
    const result = Array.from(this.engine.measure(kind, axis, this.convention, index, new Float64Array(points)));
    this.measurement = { kind, axis, index, points: [...points], result };
    const n = AXES.indexOf(axis);
    const where = `${this.defaults.slice_planes[n]} ${index + 1}`;
    const units = this.defaults.units ? ` ${this.defaults.units}` : '';
    let text;
    if (kind === 'distance') {
      text = `distance ${result[0].toFixed(1)} mm (${where})`;
    } else {
      const [count, mean, sd, min, max] = result;
      const radius = this.engine.measure('distance', axis, this.convention, index, new Float64Array(points))[0];
      this.measurement.radius = radius;
      text = count === 0
        ? `circle r ${radius.toFixed(1)} mm (${where}): no voxel inside`
        : `circle r ${radius.toFixed(1)} mm (${where}): ${count} voxels, mean ${formatValue(+mean.toFixed(2))} ± ${formatValue(+sd.toFixed(2))}${units}, `
          + `min ${formatValue(min)}, max ${formatValue(max)}${units}`;
    }
    this.measurement.text = text;
    $('slice-measure').textContent = text;
    this.#schedule(axis);
    this.onChange();
  }

  clearMeasurement() {
    const axis = this.measurement?.axis;
    this.measurement = null;
    $('slice-measure').textContent = '';
    if (axis) this.#schedule(axis);
  }

  /** The measurement's line or circle over slice `axis`, when it is on the slice shown. */
  #drawMeasurement(axis, g, rect) {
    const m = this.measurement;
    if (!m || m.axis !== axis || m.index !== this.index[axis]) return;
    const { width, height } = this.shape[axis];
    const at = (c, r) => [rect.x + (c / width) * rect.w, rect.y + (r / height) * rect.h];
    const [a, b] = [at(m.points[0], m.points[1]), at(m.points[2], m.points[3])];
    g.strokeStyle = '#ffd24a';
    g.lineWidth = Math.max(1, 1.5 * rect.dpr);
    g.beginPath();
    if (m.kind === 'distance') {
      g.moveTo(...a);
      g.lineTo(...b);
    } else {
      // A circle in mm is an ellipse in pixels when the two spacings differ.
      const sp = this.info.spacing;
      const r = m.radius;
      const rx = (r / sp[this.shape[axis].columns]) * (rect.w / width);
      const ry = (r / sp[this.shape[axis].rows]) * (rect.h / height);
      g.ellipse(a[0], a[1], rx, ry, 0, 0, 2 * Math.PI);
    }
    g.stroke();
  }

  /** Each slice's image size, the voxel axes of its columns and rows, and its edge letters. */
  #layOut() {
    const labelsOf = this.defaults.slice_labels[this.convention];
    for (const [n, axis] of AXES.entries()) {
      const [width, height, count, columns, rows] = this.engine.slice_shape(axis, this.convention);
      this.shape[axis] = { width, height, count, columns, rows, ...this.#pixelMaps(axis, width, height, columns, rows) };
      const labels = labelsOf[n];
      EDGES.forEach((edge, e) => { this.figures[axis].edges[edge].textContent = labels[e]; });
      const facing = `${labels[0]} on the left, ${labels[2]} at the top`;
      this.figures[axis].canvas.setAttribute('aria-label', `${this.defaults.slice_planes[n]} slice (${facing}): wheel or arrow keys to move, drag for window and level, double-click or Enter to enlarge`);
    }
  }

  setWindow(width, level, preset) {
    this.window = { width, level, preset };
    $('window-preset').value = preset;
    $('window-width').value = +width.toPrecision(6);
    $('window-level').value = +level.toPrecision(6);
    for (const axis of AXES) this.#schedule(axis);
    this.onChange();
  }

  setIndex(axis, n) {
    const count = this.shape[axis]?.count ?? 1;
    const index = Math.max(0, Math.min(count - 1, Math.round(n)));
    if (index === this.index[axis]) return;
    this.index[axis] = index;
    this.#schedule(axis);
    this.drawPlanes();
    this.placeCrosshairs();
    this.onChange();
  }

  /**
   * How a voxel index along the columns' (rows') axis maps to a column (row) of slice `axis`:
   * read from the voxels at the first and last pixels (a convention or an orientation may run
   * an axis right to left).
   */
  #pixelMaps(axis, width, height, columns, rows) {
    const at = (c, r) => this.engine.value_at(axis, this.convention, this.index[axis] ?? 0, c, r);
    const [a, b] = [at(0, 0), at(Math.max(0, width - 1), Math.max(0, height - 1))];
    if (a.length < 3 || b.length < 3) return {};
    const map = (first, last) => (v) => (last >= first ? v - first : first - v);
    return {
      columnOf: map(a[columns], b[columns]),
      rowOf: map(a[rows], b[rows]),
    };
  }

  onFrame(f) {
    this.lastFrame = f;
    this.drawPlanes();
  }

  #schedule(axis) {
    if (!this.engine || !this.visible) return;
    this.pending.add(axis);
    if (this.pending.size > 1) return;
    requestAnimationFrame(() => {
      const axes = [...this.pending];
      this.pending.clear();
      for (const a of axes) this.draw(a);
    });
  }

  /** Renders slice `axis` in wasm and draws it, scaled by the spacing, centred in its canvas. */
  draw(axis) {
    const { canvas, caption } = this.figures[axis];
    const { width, height } = this.shape[axis];
    const index = this.index[axis];
    const { width: ww, level } = this.window;
    let grey;
    try {
      grey = this.engine.slice(axis, index, ww, level, this.convention);
    } catch (err) {
      this.status(`slice ${axis} ${index}: ${err.message ?? err}`, true);
      return;
    }
    this.last[axis] = { axis, index, width, height, window: ww, level, convention: this.convention, grey };
    const rgba = new Uint8ClampedArray(width * height * 4);
    for (let p = 0; p < grey.length; p++) {
      const g = grey[p];
      rgba[4 * p] = g;
      rgba[4 * p + 1] = g;
      rgba[4 * p + 2] = g;
      rgba[4 * p + 3] = 255;
    }
    const scratch = document.createElement('canvas');
    scratch.width = width;
    scratch.height = height;
    scratch.getContext('2d').putImageData(new ImageData(rgba, width, height), 0, 0);
    const dpr = window.devicePixelRatio || 1;
    const cw = Math.max(1, Math.round(canvas.clientWidth * dpr));
    const ch = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== cw || canvas.height !== ch) {
      canvas.width = cw;
      canvas.height = ch;
    }
    const sp = this.info.spacing;
    const physW = width * sp[this.shape[axis].columns];
    const physH = height * sp[this.shape[axis].rows];
    const scale = Math.min(cw / physW, ch / physH);
    const dw = physW * scale;
    const dh = physH * scale;
    const rect = { x: (cw - dw) / 2, y: (ch - dh) / 2, w: dw, h: dh, dpr };
    this.figures[axis].rect = rect;
    const g = canvas.getContext('2d');
    g.fillStyle = '#000';
    g.fillRect(0, 0, cw, ch);
    g.imageSmoothingEnabled = false;
    g.drawImage(scratch, rect.x, rect.y, rect.w, rect.h);
    g.strokeStyle = COLOURS[axis];
    g.lineWidth = Math.max(1, dpr);
    g.strokeRect(rect.x + 0.5, rect.y + 0.5, rect.w - 1, rect.h - 1);
    this.#drawMeasurement(axis, g, rect);
    const n = AXES.indexOf(axis);
    caption.textContent = `${this.defaults.slice_planes[n]} ${index + 1}/${this.shape[axis].count}`;
    // The edge letters just inside the image (CSS pixels; each label's transform centres it).
    const [x0, y0, x1, y1] = [rect.x / dpr, rect.y / dpr, (rect.x + rect.w) / dpr, (rect.y + rect.h) / dpr];
    const at = { left: [x0 + 4, (y0 + y1) / 2], right: [x1 - 4, (y0 + y1) / 2], top: [(x0 + x1) / 2, y0 + 2], bottom: [(x0 + x1) / 2, y1 - 2] };
    for (const edge of EDGES) Object.assign(this.figures[axis].edges[edge].style, { left: `${at[edge][0]}px`, top: `${at[edge][1]}px` });
    this.placeCrosshairs();
  }

  /** The slice pixel `{ column, row }` under a pointer event, or null. */
  pixelAt(axis, e) {
    const { canvas, rect } = this.figures[axis];
    if (!rect) return null;
    const b = canvas.getBoundingClientRect();
    const x = (e.clientX - b.left) * rect.dpr - rect.x;
    const y = (e.clientY - b.top) * rect.dpr - rect.y;
    const { width, height } = this.shape[axis];
    const column = Math.floor((x / rect.w) * width);
    const row = Math.floor((y / rect.h) * height);
    if (column < 0 || row < 0 || column >= width || row >= height) return null;
    return { column, row };
  }

  /** The fractional slice point `[column, row]` under a pointer event (may lie outside). */
  pointAt(axis, e) {
    const { canvas, rect } = this.figures[axis];
    if (!rect) return null;
    const b = canvas.getBoundingClientRect();
    const { width, height } = this.shape[axis];
    return [((e.clientX - b.left) * rect.dpr - rect.x) / rect.w * width, ((e.clientY - b.top) * rect.dpr - rect.y) / rect.h * height];
  }

  /** Client position of pixel (column, row)'s centre on slice `axis` (for tests and tooling). */
  clientOf(axis, column, row) {
    const { canvas, rect } = this.figures[axis];
    const b = canvas.getBoundingClientRect();
    const { width, height } = this.shape[axis];
    return {
      x: b.left + (rect.x + ((column + 0.5) / width) * rect.w) / rect.dpr,
      y: b.top + (rect.y + ((row + 0.5) / height) * rect.h) / rect.dpr,
    };
  }

  #showValue(axis, e) {
    const p = this.pixelAt(axis, e);
    if (!p || !this.engine) return;
    const [i, j, k, value] = this.engine.value_at(axis, this.convention, this.index[axis], p.column, p.row);
    const n = AXES.indexOf(axis);
    const units = this.defaults.units ? ` ${this.defaults.units}` : '';
    this.readout = `${this.defaults.slice_planes[n]} ${this.index[axis] + 1}: voxel (${i}, ${j}, ${k}) = ${formatValue(value)}${units}`;
    this.hover = { axis, i, j, k, value };
    $('slice-readout').textContent = this.readout;
  }

  #listen(axis, canvas) {
    canvas.addEventListener('wheel', (e) => {
      e.preventDefault();
      this.setIndex(axis, this.index[axis] + (e.deltaY > 0 ? 1 : e.deltaY < 0 ? -1 : 0));
      this.#showValue(axis, e);
    }, { passive: false });
    canvas.addEventListener('keydown', (e) => {
      const count = this.shape[axis]?.count ?? 1;
      const step = { ArrowUp: 1, ArrowRight: 1, ArrowDown: -1, ArrowLeft: -1, PageUp: 10, PageDown: -10 }[e.key];
      if (step !== undefined) this.setIndex(axis, this.index[axis] + step);
      else if (e.key === 'Home') this.setIndex(axis, 0);
      else if (e.key === 'End') this.setIndex(axis, count - 1);
      else if (e.key === 'Enter') this.toggleEnlarged(axis);
      else return;
      e.preventDefault();
    });
    let drag = null;
    canvas.addEventListener('pointerdown', (e) => {
      if (e.button !== 0) return;
      canvas.focus();
      const start = this.tool === 'window' ? null : this.pointAt(axis, e);
      drag = { x: e.clientX, y: e.clientY, width: this.window.width, level: this.window.level, moved: false, start };
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener('pointermove', (e) => {
      if (!drag) {
        this.#showValue(axis, e);
        return;
      }
      if (drag.start) {
        // A measuring drag: from where it began to the pointer.
        const end = this.pointAt(axis, e);
        if (Math.abs(e.clientX - drag.x) + Math.abs(e.clientY - drag.y) > 2) drag.moved = true;
        if (drag.moved && end) this.measure(this.tool, axis, this.index[axis], [...drag.start, ...end]);
        return;
      }
      const dx = e.clientX - drag.x;
      const dy = e.clientY - drag.y;
      if (Math.abs(dx) + Math.abs(dy) > 2) drag.moved = true;
      if (!drag.moved) return;
      // Right widens the window, down raises the level (the image darkens), as in Slicer.
      const width = Math.max(drag.width * 1e-4, drag.width * Math.exp(dx * 0.01));
      this.setWindow(width, drag.level + dy * drag.width * 0.005, 'custom');
    });
    const end = (e) => {
      if (!drag) return;
      if (drag.start && drag.moved) {
        const end = this.pointAt(axis, e);
        if (end) this.measure(this.tool, axis, this.index[axis], [...drag.start, ...end]);
      } else if (!drag.moved) {
        // A click: the other two slices move to the voxel under the cursor.
        const p = this.pixelAt(axis, e);
        if (p && this.engine) {
          const v = this.engine.value_at(axis, this.convention, this.index[axis], p.column, p.row);
          for (const [n, other] of AXES.entries()) if (other !== axis) this.setIndex(other, v[n]);
        }
      }
      drag = null;
      if (canvas.hasPointerCapture(e.pointerId)) canvas.releasePointerCapture(e.pointerId);
    };
    canvas.addEventListener('pointerup', end);
    canvas.addEventListener('pointercancel', end);
    canvas.addEventListener('dblclick', (e) => { e.preventDefault(); this.toggleEnlarged(axis); });
  }

  /** The three slice planes as outlines over the 3D view (projected by the core's camera). */
  drawPlanes() {
    const overlay = $('planes-overlay');
    const main = $('canvas');
    const f = this.lastFrame;
    if (!this.visible || this.layout === 'slices' || !this.engine || !f) return;
    const viewBox = $('view').getBoundingClientRect();
    const b = main.getBoundingClientRect();
    Object.assign(overlay.style, { left: `${b.left - viewBox.left}px`, top: `${b.top - viewBox.top}px`, width: `${b.width}px`, height: `${b.height}px` });
    const dpr = window.devicePixelRatio || 1;
    overlay.width = Math.max(1, Math.round(b.width * dpr));
    overlay.height = Math.max(1, Math.round(b.height * dpr));
    const g = overlay.getContext('2d');
    g.clearRect(0, 0, overlay.width, overlay.height);
    this.planes = {};
    if (!$('show-planes').checked) return;
    const json = JSON.stringify(viewFrame(f.params));
    const sx = overlay.width / f.params.width;
    const sy = overlay.height / f.params.height;
    for (const axis of AXES) {
      const q = this.engine.slice_outline(json, axis, this.index[axis]);
      if (q.length !== 8) continue;
      this.planes[axis] = Array.from(q);
      g.strokeStyle = COLOURS[axis];
      g.lineWidth = 1.5 * dpr;
      g.beginPath();
      for (let n = 0; n < 4; n++) g[n ? 'lineTo' : 'moveTo'](q[2 * n] * sx, q[2 * n + 1] * sy);
      g.closePath();
      g.stroke();
    }
  }
}
