// A pool of render workers, each with its own wasm instance over the page's one shared wasm
// memory, and the band scheduler over them. The workers render the volume the page's main
// thread holds in that memory (`voxcast_web::shared`): one copy, whatever the worker count.
//
// A frame is split into bands of rows, handed out one band per idle worker and the next band to
// whichever worker finishes first (so a slow band does not hold the others up). A new frame
// supersedes the current one at once: bands already in flight come back stale and are dropped,
// bands not yet handed out are never rendered. Stitched together, a frame's bands are byte for
// byte the frame the core renders whole (`Prepared::render_rows`).
//
// Cancelling: when the page is cross-origin isolated (the voxcast server sends the headers), the
// current frame's id lives in a SharedArrayBuffer every worker reads between tiles of 8 columns,
// so a superseded frame's bands stop within a tile and come back `cancelled`. Without it a worker
// runs its band to the end; frames predicted slow are therefore also cut into bands predicted to
// take about `BAND_MS` each (`meta.predictedMs`), which bounds the wait to about one band.

import { viewFrame } from './request.js';

/** The time one band should take on one worker when the frame's time is predicted. */
export const BAND_MS = 60;
/** A band in the middle of the image costs about this many times the frame's mean row. */
const PEAK_ROW_FACTOR = 2.5;

const SUM_FIELDS = [
  'pixels', 'rays', 'rays_terminated', 'samples', 'samples_leapt', 'samples_skipped', 'samples_composited',
  'samples_gradient', 'samples_shaded', 'render_seconds',
];

export class Renderer {
  /**
   * @param {WebAssembly.Module} module compiled once, instantiated by every worker
   * @param {WebAssembly.Memory} memory the page's shared memory (its main-thread instance's)
   */
  constructor(module, memory, count) {
    this.count = count;
    this.workers = [];
    this.frame = null;
    this.nextId = 1;
    this.droppedBands = 0;
    this.cancelledBands = 0;
    const shared = typeof SharedArrayBuffer !== 'undefined' && globalThis.crossOriginIsolated ? new SharedArrayBuffer(12) : null;
    /**
     * Shared with the workers (null: not cross-origin isolated): [0] the current frame's id;
     * [1] a frame whose bands wait at their next tile (`holdBands`, a test seam; 0: none);
     * [2] how many workers wait there now.
     */
    this.wanted = shared ? new Int32Array(shared) : null;
    this.onframe = () => {};
    /** Called with `(frame, y0, y1)` as each band of the current frame arrives. */
    this.onband = () => {};
    this.onerror = () => {};
    const ready = [];
    for (let i = 0; i < count; i++) {
      const worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
      const slot = { worker, busy: false, index: i, waiters: [] };
      ready.push(new Promise((resolve, reject) => {
        slot.waiters.push({ type: 'ready', resolve, reject });
      }));
      worker.onmessage = (e) => this.#message(slot, e.data);
      worker.onerror = (e) => this.onerror(new Error(`worker ${i}: ${e.message}`));
      worker.postMessage({ type: 'init', module, memory, wanted: shared });
      this.workers.push(slot);
    }
    this.ready = Promise.all(ready);
  }

  /**
   * Has every worker attach to the volume the page published as `token` (`Engine.share`) and
   * waits until all hold it: no voxel is copied.
   */
  async setVolume({ token, name }) {
    this.frame = null; // anything in flight is for the old volume
    this.#want(this.nextId++);
    await Promise.all(this.workers.map((slot) => new Promise((resolve, reject) => {
      slot.waiters.push({ type: 'volume', resolve, reject });
      slot.worker.postMessage({ type: 'volume', token, name });
    })));
  }

  /**
   * Starts rendering `params` (the page's view parameters; width and height are the frame's),
   * superseding any frame in flight. Returns the frame id; `onframe` gets the finished frame.
   */
  render(params, meta = {}) {
    if (this.frame) this.droppedFrames = (this.droppedFrames ?? 0) + 1;
    const { width, height } = params;
    const rows = bandRows(height, this.count, meta.predictedMs);
    const bands = [];
    for (let y0 = 0; y0 < height; y0 += rows) bands.push([y0, Math.min(height, y0 + rows)]);
    const id = this.nextId++;
    this.#want(id);
    this.frame = {
      id,
      params,
      json: JSON.stringify(viewFrame(params)),
      meta,
      width,
      height,
      queue: bands,
      bands: bands.length,
      outstanding: bands.length,
      rgba: new Uint8ClampedArray(width * height * 4),
      stats: Object.fromEntries(SUM_FIELDS.map((f) => [f, 0])),
      rgboBuilds: 0,
      rgboSeconds: 0,
      intermediateBytes: 0,
      started: performance.now(),
    };
    for (const slot of this.workers) this.#dispatch(slot);
    return this.frame.id;
  }

  /** Publishes the frame the workers should render and wakes any band held for an older one. */
  #want(id) {
    if (!this.wanted) return;
    Atomics.store(this.wanted, 0, id);
    Atomics.notify(this.wanted, 0);
  }

  /**
   * A test seam: the current frame's bands stop at their next tile and wait there until the
   * frame is superseded (they then come back cancelled) or `holdBands(false)` lets them go on.
   * It makes "a band in flight when the next frame starts" certain instead of a matter of
   * timing. Returns false when the page is not cross-origin isolated (no shared memory).
   */
  holdBands(on) {
    if (!this.wanted) return false;
    Atomics.store(this.wanted, 1, on && this.frame ? this.frame.id : 0);
    Atomics.notify(this.wanted, 0);
    return true;
  }

  /** How many workers wait in a held band now (see `holdBands`). */
  get heldBands() {
    return this.wanted ? Atomics.load(this.wanted, 2) : 0;
  }

  /** True while a frame is being rendered. */
  get busy() {
    return this.frame !== null;
  }

  #dispatch(slot) {
    const f = this.frame;
    if (slot.busy || !f || f.queue.length === 0) return;
    const [y0, y1] = f.queue.shift();
    slot.busy = true;
    slot.worker.postMessage({ type: 'band', frame: f.id, params: f.json, y0, y1 });
  }

  #message(slot, msg) {
    if (msg.type === 'ready' || msg.type === 'volume') {
      const i = slot.waiters.findIndex((w) => w.type === msg.type);
      if (i >= 0) slot.waiters.splice(i, 1)[0].resolve();
      return;
    }
    if (msg.type === 'error') {
      const waiter = slot.waiters.shift();
      if (waiter) { waiter.reject(new Error(msg.message)); return; }
      slot.busy = false;
      if (this.frame && msg.frame === this.frame.id) {
        this.frame = null;
        this.onerror(new Error(msg.message));
      }
      this.#dispatch(slot);
      return;
    }
    if (msg.type === 'cancelled') {
      slot.busy = false;
      this.cancelledBands++;
      this.#dispatch(slot);
      return;
    }
    // A band.
    slot.busy = false;
    const f = this.frame;
    if (!f || msg.frame !== f.id) {
      this.droppedBands++;
      this.#dispatch(slot);
      return;
    }
    f.rgba.set(new Uint8Array(msg.rgba.buffer ?? msg.rgba), msg.y0 * f.width * 4);
    const s = msg.stats;
    for (const k of SUM_FIELDS) f.stats[k] += s[k];
    if (s.rgbo_built) {
      f.rgboBuilds++;
      // One worker builds the frame's RGBO volume (the page's workers share it) while the
      // others wait for it.
      f.rgboSeconds = Math.max(f.rgboSeconds, s.rgbo_build_seconds);
    }
    f.intermediateBytes = Math.max(f.intermediateBytes, s.intermediate_bytes);
    // quality = auto: every band of a frame carries the same pick.
    if (s.auto) f.auto = s.auto;
    f.step = s.step;
    f.outstanding--;
    this.#dispatch(slot);
    this.onband(f, msg.y0, msg.y1);
    if (f.outstanding === 0) {
      this.frame = null;
      f.seconds = (performance.now() - f.started) / 1000;
      this.onframe(f);
    }
  }
}

/**
 * Rows per band: a quarter of a worker's share of the frame by default; for a frame predicted to
 * take `predictedMs` (wall time over all workers), few enough rows that a band in the middle of
 * the image takes about `BAND_MS` on one worker.
 */
export function bandRows(height, workers, predictedMs) {
  const even = Math.max(1, Math.ceil(height / (workers * 4)));
  if (!(predictedMs > 0)) return even;
  const rowMs = (predictedMs * workers * PEAK_ROW_FACTOR) / height;
  return Math.max(1, Math.min(even, Math.floor(BAND_MS / rowMs)));
}
