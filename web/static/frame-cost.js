// Predicted frame times: the cost model of `quality = auto` (time per sample of each fused
// reconstruction relative to eq. 6, `voxcast_core::quality::MODEL`) scaled by the counters and the
// wall time of the frames already rendered on this machine.
//
// A frame takes `positions` sample positions (rays x ray length / step: what the step implies,
// `samples + samples_leapt`); methods that leap empty space take only the occupied share of them
// (the last leaping frame's `samples / positions`), Catmull–Rom takes all. Its time is
// `taken x k x cost(method)`, `k` being the wall milliseconds per sample of eq. 6 measured on the
// last frame of that pipeline (Levoy's pipeline has its own `k`, and pays its RGBO build on top when
// its key changes). No frame rendered yet: no prediction (`null`). A new volume starts afresh
// (`reset`); its first frame pays the volume's one-time set-up in the workers, so a prediction is
// `settled` only once a later frame has been learned.

export class FrameCost {
  /** @param {Record<string, {cost: number, leaps: boolean}>} methods the core's model */
  constructor(methods) {
    this.methods = methods;
    this.reset();
  }

  /** Forgets every frame learned (a new volume). */
  reset() {
    this.frames = 0; // frames learned since the last reset
    this.k = new Map(); // pipeline -> wall ms per eq.-6-equivalent sample
    this.last = null; // { positions, pixels, step }
    this.occupied = 1; // taken / positions of the last frame of a leaping method
    this.rgboMs = 0; // the last RGBO build's wall time
    this.rgboKey = null;
  }

  #cost(pipeline, reconstruction) {
    if (pipeline === 'levoy') return { cost: 1, leaps: true };
    return this.methods[reconstruction] ?? { cost: 1, leaps: true };
  }

  /** Learns from a finished frame (the renderer's frame object with the resolved `plan`). */
  learn(f, plan) {
    const s = f.stats;
    const positions = s.samples + s.samples_leapt;
    if (!(s.samples > 0) || !(f.seconds > 0)) return;
    const m = this.#cost(plan.pipeline, plan.reconstruction);
    const castMs = Math.max(0.1, (f.seconds - f.rgboSeconds) * 1000);
    this.k.set(plan.pipeline, castMs / (s.samples * m.cost));
    if (m.leaps && positions > 0) this.occupied = s.samples / positions;
    this.last = { positions, pixels: f.width * f.height, step: plan.step };
    if (f.rgboBuilds > 0) this.rgboMs = f.rgboSeconds * 1000;
    if (plan.pipeline === 'levoy') this.rgboKey = plan.rgboKey;
    this.frames++;
  }

  /** Whether predictions rest on a frame after the volume's first. */
  get settled() {
    return this.frames >= 2;
  }

  /**
   * Predicted wall milliseconds of a frame of `pixels` pixels rendering `plan`
   * (`{pipeline, reconstruction, step, rgboKey}`), or `null` before any frame.
   */
  predict(pixels, plan) {
    if (!this.last || !(plan.step > 0)) return null;
    const m = this.#cost(plan.pipeline, plan.reconstruction);
    const k = this.k.get(plan.pipeline) ?? this.k.get(plan.pipeline === 'levoy' ? 'fused' : 'levoy');
    const positions = this.last.positions * (pixels / this.last.pixels) * (this.last.step / plan.step);
    const taken = positions * (m.leaps ? this.occupied : 1);
    const rgbo = plan.pipeline === 'levoy' && plan.rgboKey !== this.rgboKey ? this.rgboMs : 0;
    return taken * k * m.cost + rgbo;
  }
}
