// The transfer-function editor: opacity control points dragged over the volume's histogram, with
// the colour ramp beneath. Positions are normalised over the value range (0 = minimum, 1 =
// maximum), as the core's transfer functions are. Opacity is per reference step and drawn on a
// square-root scale, because useful opacities are small (the head preset's brain is 0.012).

const PAD = 6;
const RAMP = 12;
const HIT = 8;

export class TfEditor {
  constructor(canvas, onchange) {
    this.canvas = canvas;
    this.onchange = onchange;
    this.tf = { colour: [{ x: 0, rgb: [1, 1, 1] }], opacity: [{ x: 0, alpha: 0 }, { x: 1, alpha: 0.1 }], gradient_opacity: null };
    this.histogram = null;
    this.drag = -1;
    canvas.addEventListener('pointerdown', (e) => this.#down(e));
    canvas.addEventListener('pointermove', (e) => this.#move(e));
    canvas.addEventListener('pointerup', (e) => this.#up(e));
    canvas.addEventListener('pointercancel', (e) => this.#up(e));
    canvas.addEventListener('dblclick', (e) => this.#remove(e));
    canvas.addEventListener('contextmenu', (e) => { e.preventDefault(); this.#remove(e); });
    new ResizeObserver(() => this.draw()).observe(canvas);
  }

  setTf(tf) {
    this.tf = structuredClone(tf);
    this.draw();
  }

  setColours(colour) {
    this.tf.colour = structuredClone(colour);
    this.draw();
  }

  setHistogram(counts) {
    this.histogram = counts;
    this.draw();
  }

  /** The transfer function as the core reads it. */
  value() {
    return structuredClone(this.tf);
  }

  // Geometry in CSS pixels of the canvas.
  #size() {
    const r = this.canvas.getBoundingClientRect();
    return { w: Math.max(1, r.width), h: Math.max(1, r.height), left: r.left, top: r.top };
  }

  #plotHeight(h) {
    return h - RAMP - 2 * PAD;
  }

  /** CSS-pixel position of opacity point `i`, relative to the page (for tests and tooling). */
  pointClient(i) {
    const { w, h, left, top } = this.#size();
    const p = this.tf.opacity[i];
    return { x: left + PAD + p.x * (w - 2 * PAD), y: top + PAD + (1 - Math.sqrt(p.alpha)) * this.#plotHeight(h) };
  }

  #fromEvent(e) {
    const { w, h, left, top } = this.#size();
    const x = (e.clientX - left - PAD) / (w - 2 * PAD);
    const y = (e.clientY - top - PAD) / this.#plotHeight(h);
    const clamp = (v) => Math.min(1, Math.max(0, v));
    return { x: clamp(x), alpha: clamp(1 - y) ** 2, px: e.clientX, py: e.clientY };
  }

  #hit(e) {
    let best = -1;
    let bestD = HIT;
    this.tf.opacity.forEach((_, i) => {
      const c = this.pointClient(i);
      const d = Math.hypot(c.x - e.clientX, c.y - e.clientY);
      if (d <= bestD) { best = i; bestD = d; }
    });
    return best;
  }

  #down(e) {
    if (e.button !== 0) return;
    let i = this.#hit(e);
    if (i < 0) {
      const p = this.#fromEvent(e);
      const pts = this.tf.opacity;
      i = pts.findIndex((q) => q.x > p.x);
      if (i < 0) i = pts.length;
      pts.splice(i, 0, { x: p.x, alpha: p.alpha });
      this.onchange('input');
    }
    this.drag = i;
    this.canvas.setPointerCapture(e.pointerId);
    this.draw();
  }

  #move(e) {
    if (this.drag < 0) return;
    const p = this.#fromEvent(e);
    const pts = this.tf.opacity;
    const i = this.drag;
    // Points stay sorted: a point moves between its neighbours.
    const lo = i > 0 ? pts[i - 1].x : 0;
    const hi = i < pts.length - 1 ? pts[i + 1].x : 1;
    pts[i] = { x: Math.min(hi, Math.max(lo, p.x)), alpha: p.alpha };
    this.draw();
    this.onchange('input');
  }

  #up(e) {
    if (this.drag < 0) return;
    this.drag = -1;
    if (this.canvas.hasPointerCapture(e.pointerId)) this.canvas.releasePointerCapture(e.pointerId);
    this.onchange('change');
  }

  #remove(e) {
    const i = this.#hit(e);
    if (i >= 0 && this.tf.opacity.length > 2) {
      this.tf.opacity.splice(i, 1);
      this.draw();
      this.onchange('change');
    }
  }

  #colourAt(x) {
    const c = this.tf.colour;
    let i = c.findIndex((p) => p.x > x);
    if (i === 0) return c[0].rgb;
    if (i < 0) return c[c.length - 1].rgb;
    const a = c[i - 1];
    const b = c[i];
    const t = (x - a.x) / (b.x - a.x || 1);
    return a.rgb.map((v, k) => v * (1 - t) + b.rgb[k] * t);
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
      g.fillRect(PAD + px, h - PAD - RAMP + 2, 1, RAMP - 2);
    }
    // Opacity polyline and points.
    const pts = this.tf.opacity.map((p, i) => {
      const c = this.pointClient(i);
      const r = this.canvas.getBoundingClientRect();
      return [c.x - r.left, c.y - r.top, p];
    });
    g.strokeStyle = '#f0b35a';
    g.lineWidth = 1.5;
    g.beginPath();
    g.moveTo(PAD, pts[0][1]);
    for (const [x, y] of pts) g.lineTo(x, y);
    g.lineTo(w - PAD, pts[pts.length - 1][1]);
    g.stroke();
    for (const [x, y, p] of pts) {
      const [r, gg, b] = this.#colourAt(p.x);
      g.fillStyle = `rgb(${r * 255},${gg * 255},${b * 255})`;
      g.strokeStyle = '#fff';
      g.beginPath();
      g.arc(x, y, 4.5, 0, 2 * Math.PI);
      g.fill();
      g.stroke();
    }
  }
}
