// One render worker: its own wasm instance over the page's one shared memory, attached to the
// volume the page's main thread holds there (one copy of the voxels for every worker); renders
// the bands of rows the page hands out. Messages are handled strictly in order, so a band sent
// after a new volume always renders that volume.
import init, { Engine } from './pkg/voxcast_web.js';

let engine = null;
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
    self.postMessage({ type: 'error', frame: event.data.frame ?? null, message: String(err?.message ?? err) });
  });
};

async function handle(msg) {
  switch (msg.type) {
    case 'init':
      await init({ module_or_path: msg.module, memory: msg.memory });
      if (msg.wanted) wanted = new Int32Array(msg.wanted);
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
    default:
      throw new Error(`unknown message ${msg.type}`);
  }
}
