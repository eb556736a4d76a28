// The benchmark: the viewer's own renderer (workers, bands) on a fixed scene, one worker and all.
import init, { Engine, bench_params } from './pkg/voxcast_web.js';
import { Renderer } from './renderer.js';

const query = new URLSearchParams(location.search);
const repeats = Math.max(1, Number(query.get('repeats')) || 5);
const all = Math.max(1, Number(query.get('workers')) || navigator.hardwareConcurrency || 2);
document.getElementById('n').textContent = all;
document.getElementById('repeats').textContent = repeats;
const out = document.getElementById('results');

const module = await WebAssembly.compileStreaming(fetch(new URL('./pkg/voxcast_web_bg.wasm', import.meta.url)));
const { memory } = await init({ module_or_path: module });
const phantom = Engine.phantom();
const volume = { token: phantom.share(), name: JSON.parse(phantom.info()).name };

function frame(renderer, params) {
  return new Promise((resolve, reject) => {
    renderer.onframe = resolve;
    renderer.onerror = reject;
    renderer.render(params, { quality: 'bench' });
  });
}

const results = [];
const lines = [];
for (const workers of [...new Set([1, all])]) {
  const renderer = new Renderer(module, memory, workers);
  await renderer.ready;
  await renderer.setVolume(volume);
  for (const pipeline of ['fused', 'levoy']) {
    // The benchmark request (`voxcast_web::bench`) is a page state as it stands.
    const params = JSON.parse(bench_params(pipeline)).request;
    const warm = await frame(renderer, params); // builds Levoy's RGBO volumes (T1)
    let best = null;
    for (let i = 0; i < repeats; i++) {
      const f = await frame(renderer, params);
      if (!best || f.seconds < best.seconds) best = f;
    }
    const r = {
      pipeline,
      workers,
      samples: best.stats.samples,
      ms: best.seconds * 1000,
      samplesPerSecond: best.stats.samples / best.seconds,
      t1Ms: warm.rgboSeconds * 1000,
    };
    results.push(r);
    lines.push(`${pipeline.padEnd(6)} ${String(workers).padStart(2)} worker(s): ${(r.samplesPerSecond / 1e6).toFixed(2)} M samples/s`
      + `  (${r.samples} samples in ${r.ms.toFixed(1)} ms${pipeline === 'levoy' ? `; T1 ${r.t1Ms.toFixed(1)} ms, not included` : ''})`);
    out.textContent = lines.join('\n');
  }
  for (const slot of renderer.workers) slot.worker.terminate();
}
for (const pipeline of ['fused', 'levoy']) {
  const one = results.find((r) => r.pipeline === pipeline && r.workers === 1);
  const many = results.find((r) => r.pipeline === pipeline && r.workers === all);
  if (one && many && all > 1) lines.push(`${pipeline}: ${all} workers = ${(many.samplesPerSecond / one.samplesPerSecond).toFixed(2)}x one worker`);
}
out.textContent = lines.join('\n');
window.benchResults = results;
