// A pool of render workers, each with its own wasm instance, and the band scheduler over them.
//
// A frame is split into bands of rows, handed out one band per idle worker and the next band to
// whichever worker finishes first (so a slow band does not hold the others up). A new frame
// supersedes the current one at once: bands already in flight come back stale and are dropped,
// bands not yet handed out are never rendered. Stitched together, a frame's bands are byte for
// byte the frame the core renders whole (`Prepared::render_rows`).

const SUM_FIELDS = [
  'pixels', 'rays', 'rays_terminated', 'samples', 'samples_leapt', 'samples_skipped', 'samples_composited',
  'samples_gradient', 'samples_shaded', 'render_seconds',
];

export class Renderer {
  /** @param {WebAssembly.Module} module compiled once, instantiated by every worker */
  constructor(module, count) {
    this.count = count;
    this.workers = [];
    this.frame = null;
    this.nextId = 1;
    this.droppedBands = 0;
    this.onframe = () => {};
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
      worker.postMessage({ type: 'init', module });
      this.workers.push(slot);
    }
    this.ready = Promise.all(ready);
  }

  /** Sends a volume to every worker (each gets its own copy) and waits until all hold it. */
  async setVolume({ name, dims, spacing, voxelType, bytes, orientation = [] }) {
    this.frame = null; // anything in flight is for the old volume
    const token = this.nextId++;
    await Promise.all(this.workers.map((slot) => new Promise((resolve, reject) => {
      slot.waiters.push({ type: 'volume', resolve, reject });
      const copy = bytes.slice().buffer;
      slot.worker.postMessage({ type: 'volume', token, name, dims, spacing, voxelType, bytes: copy, orientation }, [copy]);
    })));
  }

  /**
   * Starts rendering `params` (the page's view parameters; width and height are the frame's),
   * superseding any frame in flight. Returns the frame id; `onframe` gets the finished frame.
   */
  render(params, meta = {}) {
    if (this.frame) this.droppedFrames = (this.droppedFrames ?? 0) + 1;
    const { width, height } = params;
    const rows = Math.max(1, Math.ceil(height / (this.count * 4)));
    const bands = [];
    for (let y0 = 0; y0 < height; y0 += rows) bands.push([y0, Math.min(height, y0 + rows)]);
    this.frame = {
      id: this.nextId++,
      params,
      json: JSON.stringify(params),
      meta,
      width,
      height,
      queue: bands,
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
      // Workers build their RGBO volumes side by side: the frame waited for the slowest.
      f.rgboSeconds = Math.max(f.rgboSeconds, s.rgbo_build_seconds);
    }
    f.intermediateBytes = Math.max(f.intermediateBytes, s.intermediate_bytes);
    // quality = auto: every band of a frame carries the same pick.
    if (s.auto) f.auto = s.auto;
    f.outstanding--;
    this.#dispatch(slot);
    if (f.outstanding === 0) {
      this.frame = null;
      f.seconds = (performance.now() - f.started) / 1000;
      this.onframe(f);
    }
  }
}
