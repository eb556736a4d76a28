// The sign of work during a slow frame: a progress bar over the view with the frame's predicted
// time and the time so far, updated as bands arrive (and by a timer, so it moves between bands).
// A frame predicted to finish quickly shows nothing.

/** Frames predicted to take longer than this show the indicator. */
export const SHOW_ABOVE_MS = 400;

export class Progress {
  /** @param {HTMLElement} root `#progress`, holding a `<progress>` and a `<span>` */
  constructor(root) {
    this.root = root;
    this.bar = root.querySelector('progress');
    this.text = root.querySelector('span');
    this.frame = null;
    this.timer = 0;
  }

  /** A new frame of `bands` bands, predicted to take `predictedMs` (null: unknown). */
  start(id, label, bands, predictedMs) {
    this.frame = { id, label, bands, done: 0, predictedMs, started: performance.now() };
    const show = predictedMs === null || predictedMs > SHOW_ABOVE_MS;
    this.root.hidden = !show;
    clearInterval(this.timer);
    if (show) {
      this.timer = setInterval(() => this.#show(), 250);
      this.#show();
    }
  }

  band(id) {
    if (!this.frame || this.frame.id !== id) return;
    this.frame.done++;
    this.#show();
  }

  /** The frame ended or was superseded. */
  stop() {
    clearInterval(this.timer);
    this.frame = null;
    this.root.hidden = true;
  }

  /** What the indicator says now (the status line shows it too). */
  describe() {
    const f = this.frame;
    if (!f) return '';
    const pct = Math.floor((100 * f.done) / f.bands);
    const elapsed = (performance.now() - f.started) / 1000;
    const predicted = f.predictedMs === null ? 'time unknown' : `predicted ${formatSeconds(f.predictedMs / 1000)}`;
    return `rendering ${f.label}: ${pct} %, ${formatSeconds(elapsed)} of ${predicted}`;
  }

  #show() {
    const f = this.frame;
    if (!f || this.root.hidden) return;
    this.bar.max = f.bands;
    this.bar.value = f.done;
    this.text.textContent = this.describe();
    this.onupdate?.(this.text.textContent);
  }
}

export function formatSeconds(s) {
  return s < 10 ? `${s.toFixed(1)} s` : `${Math.round(s)} s`;
}
