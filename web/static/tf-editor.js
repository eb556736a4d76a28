// The transfer-function editor: opacity points over the volume's histogram, colour points on the
// colour bar beneath, and a value axis in the volume's own units. Positions are normalised over
// the value range (0 = minimum, 1 = maximum), as the core's transfer functions are; the axis
// labels them in the volume's values. Opacity is per reference step and drawn on a square-root
// scale, because useful opacities are small (the head preset's brain is 0.012).
//
// Editing: drag a point to move it; a point is added only deliberately, by a double-click or a
// shift-click (on the colour bar: a colour point, coloured as the bar is there); the selected
// point is removed by Delete, the delete button or a right-click. Keys, with the editor focused:
// [ and ] select the previous and next point, arrows move it (shift: faster), Insert or + adds a
// point after it, Delete removes it.

const PAD = 6;
const RAMP = 14;
const AXIS = 14;
const HIT = 8;

export class TfEditor {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {(kind: 'input' | 'change') => void} onchange
   * @param {{colourInput?: HTMLInputElement, deleteButton?: HTMLButtonElement, selectedLabel?: HTMLElement}} controls
   */
  constructor(canvas, onchange, controls = {}) {
    this.canvas = canvas;
    this.onchange = onchange;
    this.controls = controls;
    this.tf = { colour: [{ x: 0, rgb: [1, 1, 1] }], opacity: [{ x: 0, alpha: 0 }, { x: 1, alpha: 0.1 }], gradient_opacity: null };
    this.histogram = null;
    this.range = [0, 1];
    this.drag = null;
    /** The selected point: `{ list: 'opacity' | 'colour', i }` or null. */
    this.selected = null;
    canvas.addEventListener('pointerdown', (e) => this.#down(e));
    canvas.addEventListener('pointermove', (e) => this.#move(e));
    canvas.addEventListener('pointerup', (e) => this.#up(e));
    canvas.addEventListener('pointercancel', (e) => this.#up(e));
    canvas.addEventListener('dblclick', (e) => this.#add(e));
    canvas.addEventListener('contextmenu', (e) => {
      e.preventDefault();
      const hit = this.#hit(e);
      if (hit) { this.selected = hit; this.removeSelected(); }
    });
    canvas.addEventListener('keydown', (e) => this.#key(e));
    controls.colourInput?.addEventListener('input', () => this.#setSelectedColour(controls.colourInput.value, 'input'));
    controls.colourInput?.addEventListener('change', () => this.#setSelectedColour(controls.colourInput.value, 'change'));
    controls.deleteButton?.addEventListener('click', () => this.removeSelected());
    new ResizeObserver(() => this.draw()).observe(canvas);
  }

  setTf(tf) {
    this.tf = structuredClone(tf);
    this.selected = null;
    this.#showSelection();
    this.draw();
  }

  setColours(colour) {
    this.tf.colour = structuredClone(colour);
    if (this.selected?.list === 'colour') this.selected = null;
    this.#showSelection();
    this.draw();
  }

  setHistogram(counts) {
    this.histogram = counts;
    this.draw();
  }

  /** The volume's value range, for the axis. */
  setRange(lo, hi) {
    this.range = [lo, hi];
    this.#showSelection();
    this.draw();
  }

  /** The transfer function as the core reads it. */
  value() {
    return structuredClone(this.tf);
  }

  /** A normalised position in the volume's values. */
  valueAt(x) {
    const [lo, hi] = this.range;
    return lo + x * (hi - lo);
  }

  // Geometry in CSS pixels of the canvas.
  #size() {
    const r = this.canvas.getBoundingClientRect();
    return { w: Math.max(1, r.width), h: Math.max(1, r.height), left: r.left, top: r.top };
  }

  #plotHeight(h) {
    return h - RAMP - AXIS - 2 * PAD;
  }

  /** CSS-pixel position of opacity point `i`, relative to the page (for tests and tooling). */
  pointClient(i) {
    const { w, h, left, top } = this.#size();
    const p = this.tf.opacity[i];
    return { x: left + PAD + p.x * (w - 2 * PAD), y: top + PAD + (1 - Math.sqrt(p.alpha)) * this.#plotHeight(h) };
  }

  /** CSS-pixel position of colour point `i` (on the colour bar), relative to the page. */
  colourClient(i) {
    const { w, h, left, top } = this.#size();
    return { x: left + PAD + this.tf.colour[i].x * (w - 2 * PAD), y: top + PAD + this.#plotHeight(h) + RAMP / 2 + 2 };
  }

  /** A page position on the colour bar at normalised value `x` (for tests and tooling). */
  rampClient(x) {
    const { w, h, left, top } = this.#size();
    return { x: left + PAD + x * (w - 2 * PAD), y: top + PAD + this.#plotHeight(h) + RAMP / 2 + 2 };
  }

  #fromEvent(e) {
    const { w, h, left, top } = this.#size();
    const x = (e.clientX - left - PAD) / (w - 2 * PAD);
    const y = (e.clientY - top - PAD) / this.#plotHeight(h);
    const clamp = (v) => Math.min(1, Math.max(0, v));
    return { x: clamp(x), alpha: clamp(1 - y) ** 2, onRamp: e.clientY - top > PAD + this.#plotHeight(h) };
  }

  #hit(e) {
    let best = null;
    let bestD = HIT;
    const consider = (list, c, i) => {
      const d = Math.hypot(c.x - e.clientX, c.y - e.clientY);
      if (d <= bestD) { best = { list, i }; bestD = d; }
    };
    this.tf.opacity.forEach((_, i) => consider('opacity', this.pointClient(i), i));
    this.tf.colour.forEach((_, i) => consider('colour', this.colourClient(i), i));
    return best;
  }

  #down(e) {
    if (e.button !== 0) return;
    this.canvas.focus({ preventScroll: true });
    const hit = this.#hit(e);
    if (!hit) {
      if (e.shiftKey) this.#add(e);
      else { this.selected = null; this.#showSelection(); this.draw(); }
      return;
    }
    this.selected = hit;
    this.drag = hit;
    this.canvas.setPointerCapture(e.pointerId);
    this.#showSelection();
    this.draw();
  }

  #move(e) {
    if (!this.drag) return;
    const p = this.#fromEvent(e);
    const { list, i } = this.drag;
    if (list === 'opacity') this.#moveOpacity(i, p.x, p.alpha);
    else this.#moveColour(i, p.x);
    this.draw();
    this.#showSelection();
    this.onchange('input');
  }

  #up(e) {
    if (!this.drag) return;
    this.drag = null;
    if (this.canvas.hasPointerCapture(e.pointerId)) this.canvas.releasePointerCapture(e.pointerId);
    this.onchange('change');
  }

  // Points stay sorted: a point moves between its neighbours.
  #moveOpacity(i, x, alpha) {
    const pts = this.tf.opacity;
    const lo = i > 0 ? pts[i - 1].x : 0;
    const hi = i < pts.length - 1 ? pts[i + 1].x : 1;
    pts[i] = { x: Math.min(hi, Math.max(lo, x)), alpha: Math.min(1, Math.max(0, alpha)) };
  }

  #moveColour(i, x) {
    const pts = this.tf.colour;
    const lo = i > 0 ? pts[i - 1].x : 0;
    const hi = i < pts.length - 1 ? pts[i + 1].x : 1;
    pts[i] = { ...pts[i], x: Math.min(hi, Math.max(lo, x)) };
  }

  /** Adds a point at the event's place: a colour point on the colour bar, else an opacity point. */
  #add(e) {
    if (this.#hit(e)) return;
    const p = this.#fromEvent(e);
    if (p.onRamp) this.addColour(p.x);
    else this.addOpacity(p.x, p.alpha);
  }

  addOpacity(x, alpha) {
    const pts = this.tf.opacity;
    let i = pts.findIndex((q) => q.x > x);
    if (i < 0) i = pts.length;
    pts.splice(i, 0, { x, alpha });
    this.selected = { list: 'opacity', i };
    this.#changed();
  }

  addColour(x) {
    const pts = this.tf.colour;
    const rgb = this.#colourAt(x);
    let i = pts.findIndex((q) => q.x > x);
    if (i < 0) i = pts.length;
    pts.splice(i, 0, { x, rgb });
    this.selected = { list: 'colour', i };
    this.#changed();
  }

  /** Removes the selected point (an opacity function keeps two points, a colour ramp one). */
  removeSelected() {
    const s = this.selected;
    if (!s) return;
    const pts = this.tf[s.list];
    if (pts.length <= (s.list === 'opacity' ? 2 : 1)) return;
    pts.splice(s.i, 1);
    this.selected = null;
    this.#changed();
  }

  #changed() {
    this.#showSelection();
    this.draw();
    this.onchange('change');
  }

  #setSelectedColour(hex, kind) {
    const s = this.selected;
    if (s?.list !== 'colour') return;
    const n = parseInt(hex.slice(1), 16);
    this.tf.colour[s.i].rgb = [(n >> 16) & 255, (n >> 8) & 255, n & 255].map((v) => v / 255);
    this.draw();
    this.onchange(kind);
  }

  /** Every point in order: opacity points, then colour points. */
  #all() {
    return [...this.tf.opacity.map((_, i) => ({ list: 'opacity', i })), ...this.tf.colour.map((_, i) => ({ list: 'colour', i }))];
  }

  #key(e) {
    const all = this.#all();
    const at = this.selected ? all.findIndex((p) => p.list === this.selected.list && p.i === this.selected.i) : -1;
    const big = e.shiftKey ? 1 / 32 : 1 / 256;
    const s = this.selected;
    switch (e.key) {
      case ']':
        this.selected = all[(at + 1) % all.length];
        break;
      case '[':
        this.selected = all[(at - 1 + all.length) % all.length];
        break;
      case 'ArrowLeft':
      case 'ArrowRight': {
        if (!s) return;
        const dx = e.key === 'ArrowLeft' ? -big : big;
        if (s.list === 'opacity') { const p = this.tf.opacity[s.i]; this.#moveOpacity(s.i, p.x + dx, p.alpha); } else this.#moveColour(s.i, this.tf.colour[s.i].x + dx);
        this.onchange('change');
        break;
      }
      case 'ArrowUp':
      case 'ArrowDown': {
        if (s?.list !== 'opacity') return;
        const p = this.tf.opacity[s.i];
        const r = Math.sqrt(p.alpha) + (e.key === 'ArrowUp' ? 1 : -1) * (e.shiftKey ? 0.1 : 0.02);
        this.#moveOpacity(s.i, p.x, Math.min(1, Math.max(0, r)) ** 2);
        this.onchange('change');
        break;
      }
      case 'Delete':
      case 'Backspace':
        this.removeSelected();
        break;
      case 'Insert':
      case '+': {
        const list = s?.list ?? 'opacity';
        const pts = this.tf[list];
        const i = s?.i ?? 0;
        const x = i < pts.length - 1 ? (pts[i].x + pts[i + 1].x) / 2 : Math.min(1, pts[i].x + 1 / 16);
        if (list === 'opacity') this.addOpacity(x, this.#alphaAt(x));
        else this.addColour(x);
        break;
      }
      default:
        return;
    }
    e.preventDefault();
    this.#showSelection();
    this.draw();
  }

  /** Says which point is selected (a live region) and sets the colour control to it. */
  #showSelection() {
    const { selectedLabel, colourInput, deleteButton } = this.controls;
    const s = this.selected;
    if (s && !this.tf[s.list][s.i]) this.selected = null;
    const sel = this.selected;
    if (selectedLabel) {
      if (!sel) selectedLabel.textContent = 'no point selected';
      else {
        const p = this.tf[sel.list][sel.i];
        const value = fmt(this.valueAt(p.x));
        selectedLabel.textContent = sel.list === 'opacity'
          ? `opacity point ${sel.i + 1} of ${this.tf.opacity.length}: value ${value}, opacity ${p.alpha.toFixed(3)}`
          : `colour point ${sel.i + 1} of ${this.tf.colour.length}: value ${value}`;
      }
    }
    if (colourInput) {
      colourInput.disabled = sel?.list !== 'colour';
      if (sel?.list === 'colour') colourInput.value = hex(this.tf.colour[sel.i].rgb);
    }
    if (deleteButton) deleteButton.disabled = !sel;
  }

  #alphaAt(x) {
    return interpolate(this.tf.opacity, x, (p) => p.alpha);
  }

  #colourAt(x) {
    return [0, 1, 2].map((k) => interpolate(this.tf.colour, x, (p) => p.rgb[k]));
  }

  draw() {
    const { w, h } = this.#size();
    const dpr = window.devicePixelRatio || 1;
    const cw = Math.round(w * dpr);
    const ch = Math.round(h * dpr);
    if (this.canvas.width !== cw || this.canvas.height !== ch) {
      this.canvas.width = cw;
      this.canvas.height = ch;
    }
    const g = this.canvas.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    const plotW = w - 2 * PAD;
    const plotH = this.#plotHeight(h);
    const rampTop = PAD + plotH + 2;
    // Histogram, log counts.
    if (this.histogram && this.histogram.length) {
      const logs = Array.from(this.histogram, (c) => Math.log1p(c));
      const max = Math.max(...logs) || 1;
      g.fillStyle = '#3a404a';
      const bw = plotW / logs.length;
      logs.forEach((v, i) => {
        const bh = (v / max) * plotH;
        g.fillRect(PAD + i * bw, PAD + plotH - bh, Math.max(1, bw - 0.5), bh);
      });
    }
    // Colour ramp.
    for (let px = 0; px < plotW; px++) {
      const [r, gg, b] = this.#colourAt(px / plotW);
      g.fillStyle = `rgb(${r * 255},${gg * 255},${b * 255})`;
      g.fillRect(PAD + px, rampTop, 1, RAMP - 2);
    }
    // Value axis in the volume's units.
    g.fillStyle = '#8b93a0';
    g.strokeStyle = '#8b93a0';
    g.font = '10px system-ui, sans-serif';
    g.textBaseline = 'top';
    const [lo, hi] = this.range;
    for (const v of ticks(lo, hi, Math.max(2, Math.floor(plotW / 60)))) {
      const x = PAD + ((v - lo) / (hi - lo || 1)) * plotW;
      g.beginPath();
      g.moveTo(x, rampTop + RAMP - 2);
      g.lineTo(x, rampTop + RAMP + 1);
      g.stroke();
      g.textAlign = x < PAD + 12 ? 'left' : x > w - PAD - 12 ? 'right' : 'center';
      g.fillText(fmt(v), x, rampTop + RAMP + 1);
    }
    // Opacity polyline and points.
    const r = this.canvas.getBoundingClientRect();
    const pts = this.tf.opacity.map((p, i) => {
      const c = this.pointClient(i);
      return [c.x - r.left, c.y - r.top, p];
    });
    g.strokeStyle = '#f0b35a';
    g.lineWidth = 1.5;
    g.beginPath();
    g.moveTo(PAD, pts[0][1]);
    for (const [x, y] of pts) g.lineTo(x, y);
    g.lineTo(w - PAD, pts[pts.length - 1][1]);
    g.stroke();
    const sel = this.selected;
    pts.forEach(([x, y, p], i) => {
      const [cr, cg, cb] = this.#colourAt(p.x);
      g.fillStyle = `rgb(${cr * 255},${cg * 255},${cb * 255})`;
      g.strokeStyle = sel?.list === 'opacity' && sel.i === i ? '#f0b35a' : '#fff';
      g.lineWidth = sel?.list === 'opacity' && sel.i === i ? 3 : 1.5;
      g.beginPath();
      g.arc(x, y, 4.5, 0, 2 * Math.PI);
      g.fill();
      g.stroke();
    });
    // Colour points: diamonds on the colour bar.
    this.tf.colour.forEach((p, i) => {
      const c = this.colourClient(i);
      const [x, y] = [c.x - r.left, c.y - r.top];
      g.fillStyle = `rgb(${p.rgb[0] * 255},${p.rgb[1] * 255},${p.rgb[2] * 255})`;
      g.strokeStyle = sel?.list === 'colour' && sel.i === i ? '#f0b35a' : '#fff';
      g.lineWidth = sel?.list === 'colour' && sel.i === i ? 3 : 1.5;
      g.beginPath();
      g.moveTo(x, y - 6);
      g.lineTo(x + 5, y);
      g.lineTo(x, y + 6);
      g.lineTo(x - 5, y);
      g.closePath();
      g.fill();
      g.stroke();
    });
    g.lineWidth = 1;
  }
}

/** Piecewise-linear interpolation of `get` over sorted points, flat beyond the ends. */
function interpolate(pts, x, get) {
  const i = pts.findIndex((p) => p.x > x);
  if (i === 0) return get(pts[0]);
  if (i < 0) return get(pts[pts.length - 1]);
  const a = pts[i - 1];
  const b = pts[i];
  const t = (x - a.x) / (b.x - a.x || 1);
  return get(a) * (1 - t) + get(b) * t;
}

/** About `n` round values in [lo, hi]. */
export function ticks(lo, hi, n) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / n;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) ?? 10 * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

function fmt(v) {
  const a = Math.abs(v);
  if (a >= 1000 || Number.isInteger(v)) return String(Math.round(v));
  return String(+v.toPrecision(3));
}

function hex(rgb) {
  return `#${rgb.map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255).toString(16).padStart(2, '0')).join('')}`;
}
