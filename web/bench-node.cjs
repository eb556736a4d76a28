// Single-thread wasm in Node (V8, the engine of Chromium) on the browser benchmark's scene: the
// samples per second web/static/bench.html reports for one worker, without a browser.
// node web/bench-node.cjs PKG_DIR/voxcast_web.js [repeats] [label] [ceiling]   (see scripts/wasm-bench.sh)
// With `ceiling`: the perf suite's ceiling variants on the same scene (voxcast_web::bench::ceiling_run).
const pkg = require(process.argv[2]);
const repeats = Number(process.argv[3] || 5);
if (process.argv[5] === 'ceiling') {
  for (const r of JSON.parse(pkg.ceiling_run(repeats))) {
    console.log(`wasm ${process.argv[4] || ''} ceiling ${r.name}: ${(r.seconds * 1e3).toFixed(1)} ms (best of ${repeats}), `
      + `${r.rays} rays, ${r.samples} samples, ${r.shaded} shaded: ${(r.seconds * 1e9 / Math.max(1, r.rays)).toFixed(1)} ns a ray, `
      + `${(r.seconds * 1e9 / Math.max(1, r.samples)).toFixed(2)} ns a sample`);
  }
  process.exit(0);
}
const e = pkg.Engine.phantom();
for (const p of ['fused', 'levoy']) {
  const params = pkg.bench_params(p);
  const h = JSON.parse(params).request.height;
  e.render_rows(params, 0, h); // warm-up (Levoy: T1)
  let best = Infinity, samples = 0;
  for (let i = 0; i < repeats; i++) {
    const t0 = performance.now();
    e.render_rows(params, 0, h);
    const st = JSON.parse(e.last_stats());
    // Ray casting alone (T1 excluded, as natively), by the core's clock (performance.now here).
    const dt = st.render_seconds > 0 ? st.render_seconds * 1e3 : performance.now() - t0;
    if (dt < best) best = dt;
    samples = st.samples;
  }
  console.log(`wasm ${process.argv[4] || ''} ${p}: ${samples} samples in ${best.toFixed(1)} ms (best of ${repeats}) = ${(samples / best / 1e3).toFixed(2)} M samples/s`);
}
