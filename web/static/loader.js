// Loads volumes off the page's main thread: one worker of its own parses dropped files, decodes
// the server's volumes and makes the embedded phantom, in the page's shared wasm memory, and
// publishes each (`Engine.share`); the page then attaches to it (`Engine.attach`), so a large
// volume never blocks the page while it parses and is never copied. The loader also measures
// what the page needs of a new volume before publishing it (its value histogram and the
// editor's 256 bins), so the page's thread never makes them.
import { Engine } from './pkg/voxcast_web.js';

/** Bins of the histogram the transfer-function editor draws. */
export const EDITOR_BINS = 256;

export class Loader {
  /**
   * @param {WebAssembly.Module} module the page's compiled module
   * @param {WebAssembly.Memory} memory the page's shared memory
   */
  constructor(module, memory) {
    this.worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
    this.pending = new Map();
    this.nextId = 1;
    this.ready = new Promise((resolve, reject) => this.pending.set('ready', { resolve, reject }));
    this.worker.onmessage = (e) => this.#message(e.data);
    this.worker.onerror = (e) => this.#fail(new Error(`the loading worker failed: ${e.message}`));
    /** [0]: 1 while loads are held (`hold`, a test seam); [1]: loads waiting there now. */
    this.held = new Int32Array(new SharedArrayBuffer(8));
    this.worker.postMessage({ type: 'init', module, memory, wanted: null, held: this.held.buffer });
  }

  /**
   * A test seam: while on, each load waits in the worker before it parses, so the page's
   * behaviour during a long load (it keeps rendering and answering) is certain, not a matter of
   * file size and timing. `heldLoads` counts the loads waiting.
   */
  hold(on) {
    Atomics.store(this.held, 0, on ? 1 : 0);
    Atomics.notify(this.held, 0);
  }

  get heldLoads() {
    return Atomics.load(this.held, 1);
  }

  /**
   * Dropped or opened files (`buffers`: their ArrayBuffers, handed over, not copied); `series`:
   * the DICOM series to load, `frame`: the volume of a 4-D NIfTI file.
   */
  files(names, buffers, series = null, frame = 0) {
    return this.#load({ type: 'files', names, contents: buffers, series, frame }, buffers);
  }

  /** A volume in the server's binary form, with what the server's listing says of it. */
  server(name, bytes, modality = '', preset = '') {
    const buffer = bytes.buffer.byteLength === bytes.byteLength ? bytes.buffer : bytes.slice().buffer;
    return this.#load({ type: 'server', name, bytes: buffer, modality, preset }, [buffer]);
  }

  /** The OME-Zarr image (or Zarr array) at `url`, its keys fetched by the loading worker. */
  zarr(url) {
    return this.#load({ type: 'zarr', url });
  }

  /** The embedded head phantom. */
  phantom() {
    return this.#load({ type: 'phantom' });
  }

  /** Resolves to the page's engine over the loaded volume, its `editorHistogram` set. */
  async #load(msg, transfer = []) {
    await this.ready;
    const id = this.nextId++;
    const loaded = await new Promise((resolve, reject) => {
      this.pending.set(id, { resolve, reject });
      this.worker.postMessage({ ...msg, id, bins: EDITOR_BINS }, transfer);
    });
    try {
      const engine = Engine.attach(loaded.token, loaded.name);
      engine.editorHistogram = loaded.histogram;
      return engine;
    } finally {
      // The page's engine holds the volume now (or the load failed): the worker lets its go.
      this.worker.postMessage({ type: 'release', token: loaded.token });
    }
  }

  #message(msg) {
    const key = msg.type === 'ready' ? 'ready' : msg.id;
    const waiter = this.pending.get(key);
    if (!waiter) return;
    this.pending.delete(key);
    if (msg.type === 'error') waiter.reject(new Error(msg.message));
    else waiter.resolve(msg);
  }

  #fail(err) {
    for (const waiter of this.pending.values()) waiter.reject(err);
    this.pending.clear();
  }
}
