//! Renders issue 7's goal scene (CT head, 512x512, step 0.5, ct-skin, shading on) a few times on
//! one thread, for profilers (`valgrind --tool=callgrind`, `perf stat`) and A/B timing:
//!
//! ```text
//! cargo run --release -p voxcast-perf --example goal_frame -- [fused|levoy] [frames] [key=value ...]
//! ```
//!
//! `key=value` overrides: `ess=0|1`, `simd=0|1`, `parallel=0|1`, `size=N`, `step=S`,
//! `path=sse2|avx2|avx512` (SIMD path), `recon=eq6|central|...`, `tf=ct-skin|ct-bone|...`,
//! `mode=composite|mip|minip|average|isosurface`. Prints the median
//! wall time per frame, a hash of the image and the frame's counters.

use std::path::Path;
use std::time::Instant;
use voxcast_core::{OrbitCamera, Pipeline, Prepared, Preset, RenderSettings, system_clock};
use voxcast_formats::detect_and_parse;

fn main() {
    let mut args = std::env::args().skip(1);
    let pipeline = args.next().and_then(|p| Pipeline::from_name(&p)).unwrap_or(Pipeline::Fused);
    let frames: usize = args.next().and_then(|n| n.parse().ok()).unwrap_or(3);
    let mut s = RenderSettings { pipeline, parallel: false, ..RenderSettings::default() };
    let mut preset = Preset::CtSkin;
    for kv in args {
        let (k, v) = kv.split_once('=').expect("key=value");
        match k {
            "ess" => s.empty_space_skipping = v == "1",
            "parallel" => s.parallel = v == "1",
            "simd" => s.simd = v == "1",
            "size" => (s.width, s.height) = (v.parse().expect("size"), v.parse().expect("size")),
            "step" => s.step = v.parse().expect("step"),
            "path" => s.simd_path = Some(voxcast_core::SimdPath::from_name(v).expect("path: sse2, avx2 or avx512")),
            "recon" => s.reconstruction = voxcast_core::Reconstruction::from_name(v).expect("recon"),
            "tf" => preset = Preset::from_name(v).expect("tf: a preset name"),
            "mode" => s.mode = voxcast_core::RenderMode::from_name(v).expect("mode: a render mode"),
            other => panic!("unknown key {other}"),
        }
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ct-head");
    let bytes = std::fs::read(dir.join("CThead.nhdr")).expect("CT head header");
    let volume =
        detect_and_parse("CThead.nhdr", &bytes, |rel: &str| std::fs::read(dir.join(rel))).expect("parse").volume;
    let tf = preset.transfer_function();
    let camera = OrbitCamera::default();
    // The macrocell ranges are computed once per volume: not part of a frame.
    let _ = volume.macrocells();
    let prepared = Prepared::new(&volume, &tf, &camera, &s).expect("valid scene");
    let rgbo = (pipeline == Pipeline::Levoy).then(|| prepared.build_rgbo(system_clock));
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..frames {
        let started = Instant::now();
        let frame = prepared.render(rgbo.as_ref(), system_clock).expect("render");
        times.push(started.elapsed().as_secs_f64());
        last = Some(frame);
    }
    times.sort_by(f64::total_cmp);
    let frame = last.expect("at least one frame");
    let st = frame.stats;
    // FNV-1a of the pixels: equal hashes mean identical images (for A/B of kernel changes).
    let hash = frame
        .image
        .rgba
        .iter()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3));
    println!(
        "{} {} median {:.1} ms over {frames}; image {hash:016x}; samples {} leapt {} composited {} shaded {} rays {}",
        pipeline.name(),
        prepared.simd_path,
        times[times.len() / 2] * 1e3,
        st.samples,
        st.samples_leapt,
        st.samples_composited,
        st.samples_shaded,
        st.rays
    );
}
