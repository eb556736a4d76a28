//! Native single-thread samples per second on the browser benchmark's scene (head phantom,
//! 512x512, step 0.5), for the ratio the benchmark page reports.
//!
//! With `ceiling`, the variants of the perf suite's ceiling section instead
//! (`voxcast_web::bench::ceiling_run`; `web/bench-node.cjs PKG repeats label ceiling` in wasm).
//!
//! `cargo run --release -p voxcast-web --example native_bench -- [repeats] [ceiling]`

use voxcast_core::system_clock;
use voxcast_web::bench::{bench_params, ceiling_run, phantom_session};

fn main() {
    let repeats: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let mut session = phantom_session();
    if std::env::args().nth(2).as_deref() == Some("ceiling") {
        for r in ceiling_run(&mut session, voxcast_web::bench::BENCH_SIDE, repeats, system_clock) {
            println!(
                "native ceiling {}: {:.1} ms (best of {repeats}), {} rays, {} samples, {} shaded: {:.1} ns a ray, {:.2} ns a sample",
                r.name,
                r.seconds * 1e3,
                r.rays,
                r.samples,
                r.shaded,
                r.ns_per_ray(),
                r.ns_per_sample()
            );
        }
        return;
    }
    for pipeline in ["fused", "levoy"] {
        let params = bench_params(pipeline).unwrap();
        let mut best = f64::INFINITY;
        let mut samples = 0;
        let mut t1 = 0.0;
        for _ in 0..repeats {
            // A new azimuth each time would rebuild Levoy's RGBO; the same view reuses it, so T1
            // is reported apart from ray casting, as in the page.
            let stats = session.render_rows(&params, 0, params.request.settings.height, system_clock).unwrap().1.stats;
            if stats.rgbo_built {
                t1 = stats.rgbo_build_seconds;
            }
            best = best.min(stats.render_seconds);
            samples = stats.samples;
        }
        println!(
            "native single-thread {pipeline}: {samples} samples in {:.1} ms (best of {repeats}) = {:.2} M samples/s; T1 {:.1} ms",
            best * 1e3,
            samples as f64 / best / 1e6,
            t1 * 1e3
        );
    }
}
