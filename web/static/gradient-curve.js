// Gradient opacity as a curve: the opacity multiplier by edge strength (|gradient|), drawn and
// edited as a curve over the edge strength in the volume's units per mm.
//
// The core supports Levoy's eq. 1 in one form (`TransferFunction::gradient_opacity`, the
// service's `gradient_opacity`): opacity x min(1, |gradient| / reference), a ramp from 0 at no
// edge to 1 at the reference, flat beyond. So the curve has one point to move, its knee; dragged
// to the left edge the curve is 1 everywhere, which is eq. 1 off (`null`). The reference is a
// fraction of the value range per voxel of the smallest spacing, as the core reads it; the axis
// shows it in value per mm.

const PAD = 6;
/** Largest reference the axis shows (fraction of the value range per voxel). */
export const MAX_REFERENCE = 0.3;
/** Below this the knee means "off". */
const OFF_BELOW = 0.002;

export class GradientCurve {
  constructor(canvas, onchange) {
    this.canvas = canvas;
    this.onchange = onchange;
    this.reference = null;
    this.units = { width: 1, minSpacing: 1 };
    this.dragging = false;
    canvas.addEventListener('pointerdown', (e) => {
      if (e.button !== 0) return;
      this.dragging = true;
      canvas.setPointerCapture(e.pointerId);
      this.#fromPointer(e, 'input');
    });
    canvas.addEventListener('pointermove', (e) => { if (this.dragging) this.#fromPointer(e, 'input'); });
    const end = (e) => {
      if (!this.dragging) return;
      this.dragging = false;
      if (canvas.hasPointerCapture(e.pointerId)) canvas.releasePointerCapture(e.pointerId);
      this.onchange('change');
    };
    canvas.addEventListener('pointerup', end);
    canvas.addEventListener('pointercancel', end);
    canvas.addEventListener('keydown', (e) => this.#key(e));
    new ResizeObserver(() => this.draw()).observe(canvas);
  }

  /** The eq. 1 reference, or null for off. */
  value() {
    return this.reference;
  }

  setValue(reference) {
    this.reference = reference != null && reference >= OFF_BELOW ? Math.min(1, reference) : null;
    this.draw();
  }

  /** The volume's value range width and smallest spacing (mm), for the axis. */
  setUnits(width, minSpacing) {
    this.units = { width: width || 1, minSpacing: minSpacing || 1 };
    this.draw();
  }

  /** The reference in value per mm. */
  perMm(g) {
    return (g * this.units.width) / this.units.minSpacing;
  }

  /** Client position of the knee (for tests and tooling). */
  kneeClient() {
    const r = this.canvas.getBoundingClientRect();
    const g = this.reference ?? 0;
    return { x: r.left + PAD + (Math.min(g, MAX_REFERENCE) / MAX_REFERENCE) * (r.width - 2 * PAD), y: r.top + PAD };
  }

  #fromPointer(e, kind) {
    const r = this.canvas.getBoundingClientRect();
    const t = Math.min(1, Math.max(0, (e.clientX - r.left - PAD) / (r.width - 2 * PAD)));
    this.setValue(t * MAX_REFERENCE);
    this.onchange(kind);
  }

  #key(e) {
    const g = this.reference ?? 0;
    const d = e.shiftKey ? 0.02 : 0.005;
    let next;
    if (e.key === 'ArrowRight' || e.key === 'ArrowUp') next = g + d;
    else if (e.key === 'ArrowLeft' || e.key === 'ArrowDown') next = g - d;
    else if (e.key === 'Home') next = 0;
    else if (e.key === 'End') next = MAX_REFERENCE;
    else return;
    e.preventDefault();
    this.setValue(Math.max(0, next));
    this.onchange('change');
  }

  draw() {
    const c = this.canvas;
    const r = c.getBoundingClientRect();
    const w = Math.max(1, r.width);
    const h = Math.max(1, r.height);
    const dpr = window.devicePixelRatio || 1;
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr);
      c.height = Math.round(h * dpr);
    }
    const g = c.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    const plotW = w - 2 * PAD;
    const plotH = h - 2 * PAD - 12;
    const X = (ref) => PAD + (Math.min(ref, MAX_REFERENCE) / MAX_REFERENCE) * plotW;
    const Y = (m) => PAD + (1 - m) * plotH;
    g.strokeStyle = '#2c3139';
    g.strokeRect(PAD, PAD, plotW, plotH);
    g.strokeStyle = '#f0b35a';
    g.lineWidth = 1.5;
    g.beginPath();
    if (this.reference === null) {
      g.moveTo(PAD, Y(1));
    } else {
      g.moveTo(PAD, Y(0));
      g.lineTo(X(this.reference), Y(1));
    }
    g.lineTo(PAD + plotW, Y(1));
    g.stroke();
    const kx = this.reference === null ? PAD : X(this.reference);
    g.fillStyle = '#f0b35a';
    g.beginPath();
    g.arc(kx, Y(1), 4.5, 0, 2 * Math.PI);
    g.fill();
    g.fillStyle = '#8b93a0';
    g.font = '10px system-ui, sans-serif';
    g.textBaseline = 'bottom';
    g.textAlign = 'left';
    g.fillText('0', PAD, h);
    g.textAlign = 'right';
    g.fillText(`${fmt(this.perMm(MAX_REFERENCE))} / mm`, w - PAD, h);
    g.textAlign = 'center';
    g.textBaseline = 'middle';
    const label = this.reference === null ? 'off: every edge at full opacity' : `full opacity from ${fmt(this.perMm(this.reference))} / mm`;
    g.fillText(label, PAD + plotW / 2, PAD + plotH * 0.62);
    c.setAttribute('aria-valuemin', '0');
    c.setAttribute('aria-valuemax', String(MAX_REFERENCE));
    c.setAttribute('aria-valuenow', String(this.reference ?? 0));
    c.setAttribute('aria-valuetext', label);
  }
}

function fmt(v) {
  return Math.abs(v) >= 100 ? String(Math.round(v)) : String(+v.toPrecision(3));
}
