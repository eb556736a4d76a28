// Idle refinement: after a full frame, while the view rests, render passes 1, 2, ... of the same
// view (each with every ray's first sample offset by another fraction of a step, the core's fixed
// golden-ratio sequence, `voxcast_core::passes`) and show their running mean, until the mean
// changes by less than half a level per pass or the pass budget ends. Any interaction cancels.
//
// The running mean is the core's `Accumulator` arithmetic in integers (sum, then
// floor((sum + floor(n / 2)) / n)), so N passes here equal the server's `passes=N` pixel for pixel.

/** Mean change per pass below which refinement stops, in 8-bit levels (`CONVERGED_LEVELS`). */
export const CONVERGED_LEVELS = 0.5;

export class Accumulator {
  constructor(width, height) {
    this.width = width;
    this.height = height;
    this.sum = new Uint32Array(width * height * 4);
    this.passes = 0;
  }

  /** Adds a pass; returns the mean absolute change of the running mean per channel (levels). */
  add(rgba) {
    const n = this.passes;
    let change = 0;
    const sum = this.sum;
    for (let i = 0; i < sum.length; i++) {
      if (n > 0) change += Math.abs(rgba[i] - sum[i] / n) / (n + 1);
      sum[i] += rgba[i];
    }
    this.passes++;
    return n === 0 ? Infinity : change / sum.length;
  }

  /** The running mean, rounded halves up, as RGBA8. */
  image() {
    const n = Math.max(1, this.passes);
    const half = Math.floor(n / 2);
    const out = new Uint8ClampedArray(this.sum.length);
    for (let i = 0; i < out.length; i++) out[i] = Math.floor((this.sum[i] + half) / n);
    return out;
  }
}

/**
 * Refinement over `renderer` (the band scheduler): `start(fullFrame)` after a full frame,
 * `onPass(frame)` for every pass frame it asked for, `cancel()` on any interaction. `draw(rgba,
 * width, height)` shows the running mean; `report(state)` is told the pass count and change.
 */
export class Refinement {
  constructor({ renderer, draw, report, budget, enabled }) {
    this.renderer = renderer;
    this.draw = draw;
    this.report = report;
    this.budget = budget;
    this.enabled = enabled;
    this.state = null;
  }

  start(f) {
    this.cancel();
    const budget = this.budget();
    if (!this.enabled(f.params) || budget <= 1) return;
    const acc = new Accumulator(f.width, f.height);
    acc.add(f.rgba);
    this.state = { acc, base: f.params, frame: f.id, passes: 1, change: Infinity, done: false, budget, token: {} };
    this.#next();
  }

  cancel() {
    if (this.state && !this.state.done) {
      this.state.done = true;
      this.state.cancelled = true;
      this.report(this.state);
    }
    this.state = null;
  }

  #next() {
    const s = this.state;
    this.renderer.render({ ...s.base, pass: s.passes }, { quality: 'pass', pass: s.passes, token: s.token });
  }

  /** A pass frame came back; stale ones (of a cancelled refinement) are ignored. */
  onPass(f) {
    const s = this.state;
    if (!s || f.meta.token !== s.token) return;
    s.change = s.acc.add(f.rgba);
    s.passes = s.acc.passes;
    this.draw(s.acc.image(), f.width, f.height);
    s.done = s.change < CONVERGED_LEVELS || s.passes >= s.budget;
    s.converged = s.change < CONVERGED_LEVELS;
    this.report(s);
    if (!s.done) this.#next();
  }
}
