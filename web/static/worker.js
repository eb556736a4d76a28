// One worker: its own wasm instance over the page's one shared memory. A render worker attaches
// to the volume the page holds there (one copy of the voxels for every worker) and renders the
// bands of rows the page hands out; the loading worker (`loader.js`) parses volumes there and
// publishes them. Messages are handled strictly in order, so a band sent after a new volume
// always renders that volume.
import init, { Engine } from './pkg/voxcast_web.js';

let engine = null;
/** The loading worker's published volumes, by token, until the page holds them. */
const loaded = new Map();
/** The loading worker's hold flag (`Loader.hold`, a test seam): [0] held, [1] loads waiting. */
let held = null;
let queue = Promise.resolve();
// The page's current frame id, in a SharedArrayBuffer it writes when the page is cross-origin
// isolated (else null: bands then always run to their end). The core asks `voxcastWanted` between
// tiles of 8 columns, so a superseded frame's band stops within a tile. A band of the frame the
// page holds (`Renderer.holdBands`, a test seam) waits at that point until the page supersedes
// the frame or lets it go.
let wanted = null;
self.voxcastWanted = (frame) => {
  if (wanted === null) return true;
  if (Atomics.load(wanted, 1) === frame && Atomics.load(wanted, 0) === frame) {
    Atomics.add(wanted, 2, 1);
    while (Atomics.load(wanted, 1) === frame && Atomics.load(wanted, 0) === frame) Atomics.wait(wanted, 0, frame, 1000);
    Atomics.sub(wanted, 2, 1);
  }
  return Atomics.load(wanted, 0) === frame;
};
/** The core's error for a band its gate stopped (`voxcast_web::session::CANCELLED`). */
const CANCELLED = 'the render was cancelled';

self.onmessage = (event) => {
  queue = queue.then(() => handle(event.data)).catch((err) => {
    self.postMessage({ type: 'error', frame: event.data.frame ?? null, id: event.data.id ?? null, message: String(err?.message ?? err) });
  });
};

async function handle(msg) {
  switch (msg.type) {
    case 'init':
      await init({ module_or_path: msg.module, memory: msg.memory });
      if (msg.wanted) wanted = new Int32Array(msg.wanted);
      if (msg.held) held = new Int32Array(msg.held);
      self.postMessage({ type: 'ready' });
      break;
    case 'volume': {
      if (engine) engine.free();
      engine = null;
      engine = Engine.attach(msg.token, msg.name);
      self.postMessage({ type: 'volume', token: msg.token });
      break;
    }
    case 'band': {
      if (!engine) throw new Error('no volume loaded');
      let rgba;
      try {
        rgba = engine.render_rows_of(msg.params, msg.y0, msg.y1, msg.frame);
      } catch (err) {
        if (String(err?.message ?? err) !== CANCELLED) throw err;
        self.postMessage({ type: 'cancelled', frame: msg.frame, y0: msg.y0, y1: msg.y1 });
        break;
      }
      const stats = JSON.parse(engine.last_stats());
      self.postMessage({ type: 'band', frame: msg.frame, y0: msg.y0, y1: msg.y1, rgba, stats }, [rgba.buffer]);
      break;
    }
    case 'files':
      waitWhileHeld();
      publish(msg, Engine.from_files(msg.names, msg.contents.map((b) => new Uint8Array(b)), msg.series ?? undefined, msg.frame ?? undefined));
      break;
    case 'server': {
      waitWhileHeld();
      const e = Engine.from_server_data(msg.name, new Uint8Array(msg.bytes));
      try {
        e.set_source_facts(msg.modality, msg.preset);
      } catch (err) {
        e.free();
        throw err;
      }
      publish(msg, e);
      break;
    }
    case 'phantom':
      publish(msg, Engine.phantom());
      break;
    case 'zarr':
      waitWhileHeld();
      publish(msg, Engine.from_zarr(msg.url, zarrKeys(msg.url)));
      break;
    case 'release':
      loaded.get(msg.token)?.free();
      loaded.delete(msg.token);
      break;
    default:
      throw new Error(`unknown message ${msg.type}`);
  }
}

/**
 * The keys of the Zarr store at `url`, fetched with synchronous requests (a worker may make them;
 * the parser asks for one key at a time): a key's bytes, or null for a key the store does not
 * hold (404, or 403 as object stores answer for a missing key).
 */
function zarrKeys(url) {
  const root = url.replace(/\/+$/, '');
  return (key) => {
    const xhr = new XMLHttpRequest();
    xhr.open('GET', `${root}/${key}`, false);
    xhr.responseType = 'arraybuffer';
    try {
      xhr.send();
    } catch (err) {
      throw new Error(`${root}/${key}: the request failed (${err.message ?? err}; a store on another site must allow it with CORS)`);
    }
    if (xhr.status === 200) return new Uint8Array(xhr.response);
    if (xhr.status === 404 || xhr.status === 403) return null;
    throw new Error(`${root}/${key}: HTTP ${xhr.status}`);
  };
}

/** Waits while the page holds loads (`Loader.hold`). */
function waitWhileHeld() {
  if (!held || Atomics.load(held, 0) === 0) return;
  Atomics.add(held, 1, 1);
  while (Atomics.load(held, 0) === 1) Atomics.wait(held, 0, 1, 1000);
  Atomics.sub(held, 1, 1);
}

/** The loading worker's answer: the volume published, what the page shows first measured here. */
function publish(msg, e) {
  const histogram = e.histogram(msg.bins);
  e.defaults(); // makes the volume's value histogram, before any other instance may want it
  const token = e.share();
  loaded.set(token, e);
  const name = JSON.parse(e.info()).name;
  self.postMessage({ type: 'loaded', id: msg.id, token, name, histogram }, [histogram.buffer]);
}
