//! The report's sections: standard scene set, optimisations, empty-space classification cost,
//! scaling with volume size, image size and threads, peak memory, and VTK side by side.

use crate::measure::{self, Run, median, orbit};
use crate::memory;
use crate::report::{Table, mega, ms, pct, saved, sig};
use crate::scenes::Source;
use crate::vtk;
use std::path::PathBuf;
use std::time::Instant;
use voxcast_core::empty_space::{EmptySpace, MinMax};
use voxcast_core::sampling::lerp_counts;
use voxcast_core::{Lut, OrbitCamera, Pipeline, Preset, RenderSettings, TransferFunction, procedural};

/// How much to measure.
#[derive(Clone, Debug)]
pub struct Config {
    pub quick: bool,
    pub out: PathBuf,
    /// `../shared/data`, or `None` for the phantom stand-ins.
    pub data: Option<PathBuf>,
    /// Views per orbit of the standard scene set and the thread scaling.
    pub frames: usize,
    pub sizes: Vec<u32>,
    pub steps: Vec<f32>,
    /// Views per orbit of the optimisation and scaling tables.
    pub short_frames: usize,
    pub volume_sizes: Vec<usize>,
    pub image_sizes: Vec<u32>,
    pub vtk: bool,
    pub vtk_frames: usize,
    pub vtk_rounds: usize,
    /// Only these sections (all when empty).
    pub only: Vec<String>,
    /// The browser benchmark's results (`bench.json` of `scripts/e2e.sh`'s benchmark page in
    /// headless Chromium), for the goal's wasm-over-native row.
    pub chromium: Option<PathBuf>,
}

impl Config {
    #[must_use]
    pub fn full() -> Self {
        Self {
            quick: false,
            out: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/perf")),
            data: None,
            frames: 12,
            sizes: vec![512, 1024],
            steps: vec![0.5, 1.0],
            short_frames: 5,
            volume_sizes: vec![64, 128, 256, 384, 512],
            image_sizes: vec![128, 256, 512, 768, 1024],
            vtk: true,
            vtk_frames: 12,
            vtk_rounds: 2,
            only: Vec::new(),
            chromium: None,
        }
    }

    /// Under a minute: the same sections at small sizes and few views, without VTK.
    #[must_use]
    pub fn quick() -> Self {
        Self {
            quick: true,
            frames: 2,
            sizes: vec![128],
            steps: vec![1.0],
            short_frames: 2,
            volume_sizes: vec![32, 64],
            image_sizes: vec![64, 128],
            vtk: false,
            vtk_frames: 2,
            vtk_rounds: 1,
            ..Self::full()
        }
    }

    #[must_use]
    pub fn wants(&self, section: &str) -> bool {
        self.only.is_empty() || self.only.iter().any(|s| s == section)
    }
}

/// Sections a run can be limited to with `--only`.
pub const SECTIONS: [&str; 11] = [
    "scenes",
    "simd-paths",
    "ceiling",
    "simd",
    "optimisations",
    "classify",
    "volume-size",
    "image-size",
    "threads",
    "memory",
    "vtk",
];

/// The transfer functions the goal compares with VTK.
pub const VTK_PRESETS: [Preset; 3] = [Preset::CtSkin, Preset::CtBone, Preset::CtSkinBone];

/// A figure read off a run.
type Metric = fn(&Run) -> f64;

/// The transfer functions of the scene set.
pub const PRESETS: [Preset; 2] = [Preset::CtSkin, Preset::CtBone];

/// The performance scenes measure the paper's fused pipeline (eq. 6), whatever the default.
fn settings(size: u32, step: f32, pipeline: Pipeline) -> RenderSettings {
    RenderSettings {
        width: size,
        height: size,
        step,
        pipeline,
        reconstruction: voxcast_core::Reconstruction::TrilinearEq6,
        ..RenderSettings::default()
    }
}

/// One point of the scene grid: a volume, an image size, a step and a transfer function.
#[derive(Clone, Copy, Debug)]
pub struct SceneKey<'a> {
    pub src: &'a Source,
    pub size: u32,
    pub step: f32,
    pub preset: Preset,
}

/// The standard scene grid (every volume, size, step and transfer function), in report order,
/// shared by every section that walks it.
#[must_use]
pub fn scene_grid<'a>(cfg: &Config, sources: &'a [Source]) -> Vec<SceneKey<'a>> {
    let mut out = Vec::new();
    for src in sources {
        for &size in &cfg.sizes {
            for &step in &cfg.steps {
                out.extend(PRESETS.map(|preset| SceneKey { src, size, step, preset }));
            }
        }
    }
    out
}

/// One scene of the standard set, measured on all cores and on one.
#[derive(Debug)]
pub struct SceneResult {
    pub volume: String,
    pub key: &'static str,
    pub size: u32,
    pub step: f32,
    pub preset: Preset,
    pub fused_all: Run,
    pub fused_one: Run,
    pub levoy_all: Run,
    pub levoy_one: Run,
}

/// The standard scene set: every volume, size, step and transfer function, both pipelines, all
/// cores and one.
pub fn scenes(cfg: &Config, sources: &[Source]) -> Vec<SceneResult> {
    let cams = orbit(cfg.frames);
    scene_grid(cfg, sources)
        .into_iter()
        .map(|SceneKey { src, size, step, preset }| {
            eprintln!("scenes: {} {size} step {step} {}", src.label, preset.name());
            let tf = preset.transfer_function();
            let fused = settings(size, step, Pipeline::Fused);
            let levoy = settings(size, step, Pipeline::Levoy);
            let one = |s: RenderSettings| RenderSettings { parallel: false, ..s };
            SceneResult {
                volume: src.label.clone(),
                key: src.key,
                size,
                step,
                preset,
                fused_all: measure::run(&src.volume, &tf, &fused, &cams),
                fused_one: measure::run(&src.volume, &tf, &one(fused), &cams),
                levoy_all: measure::run(&src.volume, &tf, &levoy, &cams),
                levoy_one: measure::run(&src.volume, &tf, &one(levoy), &cams),
            }
        })
        .collect()
}

/// The scene-set table.
#[must_use]
pub fn scenes_table(results: &[SceneResult]) -> String {
    let n = rayon::current_num_threads();
    let head = [
        "volume",
        "image",
        "step",
        "TF",
        "pipeline",
        &format!("frame ms, {n} threads"),
        "fps",
        "frame ms, 1 thread",
        "speed-up",
        &format!("T1 ms, {n} / 1 threads"),
        "CPU ms / frame, 1 thread",
        "Msamples / frame",
        "composited",
        "leapt",
        &format!("Msamples/s/core, {n} threads"),
        "Msamples/s, 1 thread",
        "Msamples per CPU-s, 1 thread",
    ];
    let mut t = Table::new(&head);
    for r in results {
        let rows: [(&str, &Run, &Run, Metric, Metric); 3] = [
            ("fused", &r.fused_all, &r.fused_one, Run::frame, Run::cpu),
            ("Levoy, cached RGBO", &r.levoy_all, &r.levoy_one, Run::frame, Run::cpu),
            ("Levoy, T1 every view", &r.levoy_all, &r.levoy_one, Run::frame_with_t1, |r| r.cpu() + r.t1_cpu()),
        ];
        for (name, all, one, frame, cpu) in rows {
            let (fa, fo) = (frame(all), frame(one));
            let samples = all.mean(|s| s.samples);
            let leapt = all.mean(|s| s.samples_leapt);
            t.row(vec![
                r.volume.clone(),
                format!("{0}x{0}", r.size),
                r.step.to_string(),
                r.preset.name().to_owned(),
                name.to_owned(),
                ms(fa),
                sig(1.0 / fa),
                ms(fo),
                format!("{}x", sig(fo / fa)),
                if all.t1() > 0.0 { format!("{} / {}", ms(all.t1()), ms(one.t1())) } else { "-".to_owned() },
                ms(cpu(one)),
                mega(samples),
                pct(all.mean(|s| s.samples_composited), samples),
                pct(leapt, samples + leapt),
                mega(all.samples_per_core()),
                mega(one.samples_per_core()),
                mega(one.samples_per_cpu_second()),
            ]);
        }
    }
    t.markdown()
}

/// The three goals, from the first CT-head scene with the skin transfer function.
#[must_use]
pub fn goals(
    results: &[SceneResult],
    vtk: Option<&[Result<vtk::Comparison, String>]>,
    chromium: Option<&std::path::Path>,
) -> String {
    let Some(r) = results.iter().find(|r| r.key == "ct-head" && r.preset == Preset::CtSkin) else {
        return "Not measured: the scene set was not run.\n".to_owned();
    };
    let fps = 1.0 / r.fused_all.frame();
    let n = r.fused_all.threads;
    let scene = format!("{}, {1}x{1}, step {2}, {3}, shading on", r.volume, r.size, r.step, r.preset.name());
    let goal_scene = r.size == 512 && r.step == 0.5;
    let verdict = |ok: bool| if ok { "met" } else { "missed" };
    let vtk_rows: String = match vtk {
        Some(all) => all
            .iter()
            .zip(VTK_PRESETS)
            .map(|(c, preset)| match c {
                Ok(c) => format!(
                    "| VTK's median frame over ours, {} (same run, alternating) | {}x: VTK {} ms, ours {} ms | 2x | **{}** |\n",
                    preset.name(),
                    sig(c.ratio),
                    ms(c.vtk_frame),
                    ms(c.ours_frame),
                    verdict(c.ratio >= 2.0)
                ),
                Err(e) => format!("| VTK's median frame over ours, {} | not measured: {e} | 2x | |\n", preset.name()),
            })
            .collect(),
        None => "| VTK's median frame over ours | not measured in this run (VTK comparison skipped) | 2x | |\n".to_owned(),
    };
    let big =
        results.iter().find(|b| b.key == "ct-head" && b.preset == Preset::CtSkin && b.size == 1024 && b.step == r.step);
    let big_row = match big {
        Some(b) => {
            let f = 1.0 / b.fused_all.frame();
            format!(
                "| 1024x1024, same scene, {} threads | {} fps ({} ms) | 8 fps | **{}** |\n",
                b.fused_all.threads,
                sig(f),
                ms(b.fused_all.frame()),
                verdict(f >= 8.0)
            )
        }
        None => "| 1024x1024, same scene | not measured in this run | 8 fps | |\n".to_owned(),
    };
    let chromium_row = match chromium.map(chromium_ratio) {
        Some(Ok((wasm, native, ratio))) => format!(
            "| wasm in headless Chromium (one worker) over native (one thread, {}), browser benchmark scene | {}: {} against {} M samples/s | 0.8 | **{}** |\n",
            voxcast_core::SimdPath::detect(),
            sig(ratio),
            mega(wasm),
            mega(native),
            verdict(ratio >= 0.8)
        ),
        Some(Err(e)) => format!("| wasm in headless Chromium over native | not measured: {e} | 0.8 | |\n"),
        None => "| wasm in headless Chromium over native | not measured in this run (give `--chromium bench.json` from `scripts/e2e.sh`) | 0.8 | |\n".to_owned(),
    };
    let one_core = r.fused_one.samples_per_core();
    format!(
        "Scene: {scene}{note}. Fused pipeline (eq. 6). SIMD path: {path}.\n\n\
         | goal | measured | target | |\n| --- | --- | --- | --- |\n\
         | frames per second, {n} threads (median over the orbit) | {fps} fps ({frame} ms) | 30 fps | **{v1}** |\n\
         {vtk_rows}\
         | shaded fused kernel, samples per second per core | {one} M/s on 1 thread; {all} M/s per core on {n} threads; {cpu} M per CPU-second on 1 thread | 100 M/s (milestone 60 M/s) | **{v3}** |\n\
         {big_row}{chromium_row}\n\
         Frames per second and samples per second are wall-clock figures, as the goals are; on this shared \
         machine they fall with the load (see the load averages). The frame's CPU time, all threads, was \
         {cpu_ms} ms ({n} threads), and {cpu_one} ms on 1 thread: a CPU-time frame rate of {cpu_fps} fps if \
         {n} cores were free and scaled perfectly (an estimate, not a measurement).\n",
        note = if goal_scene { "" } else { " (NOT the goal scene 512x512 step 0.5: this is a --quick run)" },
        path = voxcast_core::SimdPath::detect(),
        fps = sig(fps),
        frame = ms(r.fused_all.frame()),
        v1 = verdict(fps >= 30.0),
        one = mega(one_core),
        all = mega(r.fused_all.samples_per_core()),
        v3 = if one_core >= 100e6 {
            "met"
        } else if one_core >= 60e6 {
            "milestone met"
        } else {
            "missed"
        },
        cpu = mega(r.fused_one.samples_per_cpu_second()),
        cpu_ms = ms(r.fused_all.cpu()),
        cpu_one = ms(r.fused_one.cpu()),
        cpu_fps = sig(n as f64 / r.fused_one.cpu()),
    )
}

/// The browser benchmark's one-worker fused samples/s (`bench.json` from the benchmark page),
/// native single-thread samples/s on the same scene (the page's own parameters, best of 5, as
/// `web/examples/native_bench.rs`), and their ratio.
fn chromium_ratio(path: &std::path::Path) -> Result<(f64, f64, f64), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let wasm = v
        .as_array()
        .and_then(|a| a.iter().find(|r| r["pipeline"] == "fused" && r["workers"] == 1))
        .and_then(|r| r["samplesPerSecond"].as_f64())
        .ok_or_else(|| format!("{}: no fused one-worker result", path.display()))?;
    let mut session = voxcast_web::bench::phantom_session();
    let params = voxcast_web::bench::bench_params("fused").map_err(|e| format!("native bench: {e}"))?;
    let mut best = f64::INFINITY;
    let mut samples = 0;
    for _ in 0..5 {
        let stats = session
            .render_rows(&params, 0, params.request.settings.height, voxcast_core::system_clock)
            .map_err(|e| format!("native bench: {e:?}"))?
            .1
            .stats;
        best = best.min(stats.render_seconds);
        samples = stats.samples;
    }
    let native = samples as f64 / best;
    Ok((wasm, native, wasm / native))
}

/// Each optimisation switched off (or on) alone, per scene and pipeline: samples and time saved.
pub fn optimisations(cfg: &Config, sources: &[Source]) -> String {
    let cams = orbit(cfg.short_frames);
    let mut t = Table::new(&[
        "scene",
        "pipeline",
        "frame ms",
        "CPU ms",
        "Msamples",
        "ESS off: Msamples",
        "ESS saves",
        "ERT off (1.0): Msamples",
        "ERT saves",
        "skip 0.02: skipped (0 → 0.02)",
        "skip 0.02 saves",
        "T1 ms (skip 0 → 0.02)",
        "image Δ mean/max: ESS off, ERT off, skip 0.02",
    ]);
    for SceneKey { src, size, step, preset } in scene_grid(cfg, sources) {
        eprintln!("optimisations: {} {size} step {step} {}", src.label, preset.name());
        let tf = preset.transfer_function();
        for pipeline in [Pipeline::Fused, Pipeline::Levoy] {
            let base = settings(size, step, pipeline);
            let run = |s: RenderSettings| measure::run(&src.volume, &tf, &s, &cams);
            let b = run(base);
            let es = run(RenderSettings { empty_space_skipping: false, ..base });
            let et = run(RenderSettings { early_termination: 1.0, ..base });
            let sk = run(RenderSettings { skip_threshold: 0.02, ..base });
            let diff = |r: &Run| {
                let (mean, max) = b.first.difference(&r.first);
                format!("{mean:.2}/{max}")
            };
            let samples = |r: &Run| r.mean(|s| s.samples);
            let skipped = |r: &Run| pct(r.mean(|s| s.samples_skipped), r.mean(|s| s.samples));
            t.row(vec![
                format!("{} {size} step {step} {}", src.key, preset.name()),
                pipeline.name().to_owned(),
                ms(b.frame()),
                ms(b.cpu()),
                mega(samples(&b)),
                mega(samples(&es)),
                saved(es.cpu(), b.cpu()),
                mega(samples(&et)),
                saved(et.cpu(), b.cpu()),
                format!("{} → {}", skipped(&b), skipped(&sk)),
                saved(b.cpu(), sk.cpu()),
                if pipeline == Pipeline::Levoy {
                    format!("{} → {}", ms(b.t1()), ms(sk.t1()))
                } else {
                    "-".to_owned()
                },
                format!("{}, {}, {}", diff(&es), diff(&et), diff(&sk)),
            ]);
        }
    }
    t.markdown()
}

/// Two settings measured in alternation, `rounds` times over the orbit each, so that a change in
/// the machine's load falls on both alike; the frames of all rounds are pooled per setting.
fn interleaved(
    src: &Source,
    tf: &TransferFunction,
    a: &RenderSettings,
    b: &RenderSettings,
    cams: &[OrbitCamera],
    rounds: usize,
) -> (Run, Run) {
    let mut runs = in_turn(src, &[(tf, a), (tf, b)], cams, rounds).into_iter();
    let (ra, rb) = (runs.next(), runs.next());
    (ra.expect("two variants"), rb.expect("two variants"))
}

/// Every variant (transfer function and settings) over `cams`, once per round in turn for
/// `rounds` rounds (at least one), each variant's frames of all rounds in one [`Run`].
fn in_turn(
    src: &Source,
    variants: &[(&TransferFunction, &RenderSettings)],
    cams: &[OrbitCamera],
    rounds: usize,
) -> Vec<Run> {
    let mut runs: Vec<Run> = variants.iter().map(|(tf, s)| measure::run(&src.volume, tf, s, cams)).collect();
    for _ in 1..rounds {
        for (run, (tf, s)) in runs.iter_mut().zip(variants) {
            run.frames.extend(measure::run(&src.volume, tf, s, cams).frames);
        }
    }
    runs
}

/// The SIMD sample path (`simd: true`, on the path detected at run time) against the scalar loop
/// on the first volume, one thread, and the interpolation work per sample of each pipeline (the
/// paper's 15 lerps against 28).
pub fn simd(cfg: &Config, sources: &[Source]) -> String {
    let src = &sources[0];
    let cams = orbit(cfg.short_frames);
    let (size, step) = (cfg.sizes[0], if cfg.quick { 1.0 } else { 0.5 });
    let rounds = if cfg.quick { 1 } else { 3 };
    let mut t = Table::new(&[
        "TF",
        "pipeline",
        "scalar frame ms",
        "SIMD frame ms",
        "scalar CPU ns/sample",
        "SIMD CPU ns/sample",
        "speed-up (CPU)",
        "SIMD Msamples per CPU-s",
        "image and counters",
        "lerps / sample (all samples)",
        "lerps / visible sample",
    ]);
    for preset in PRESETS {
        let tf = preset.transfer_function();
        for pipeline in [Pipeline::Fused, Pipeline::Levoy] {
            eprintln!("simd: {} {} {}", src.label, preset.name(), pipeline.name());
            let base = RenderSettings { parallel: false, ..settings(size, step, pipeline) };
            let (scalar, lanes) = interleaved(
                src,
                &tf,
                &RenderSettings { simd: false, ..base },
                &RenderSettings { simd: true, ..base },
                &cams,
                rounds,
            );
            let cpu_ns = |r: &Run| 1e9 / r.samples_per_cpu_second();
            let same = scalar.first == lanes.first && scalar.frames[0].stats.samples == lanes.frames[0].stats.samples;
            // Lerps as implemented: every sample pays the 7 of its value (Levoy: of its opacity);
            // a visible one adds the fused gradient's 5 (eq. 6) or Levoy's 21 colour lerps.
            let n = lanes.mean(|s| s.samples);
            let (extra, visible, per_visible) = match pipeline {
                Pipeline::Fused => (5.0, lanes.mean(|s| s.samples_gradient), lerp_counts::FUSED_VALUE_GRAD),
                Pipeline::Levoy => (21.0, lanes.mean(|s| s.samples_composited), lerp_counts::RGBO),
            };
            t.row(vec![
                preset.name().to_owned(),
                pipeline.name().to_owned(),
                ms(scalar.frame()),
                ms(lanes.frame()),
                sig(cpu_ns(&scalar)),
                sig(cpu_ns(&lanes)),
                format!("{}x", sig(cpu_ns(&scalar) / cpu_ns(&lanes))),
                mega(lanes.samples_per_cpu_second()),
                if same { "identical".to_owned() } else { "DIFFER".to_owned() },
                sig(7.0 + extra * visible / n.max(1.0)),
                format!("{per_visible} (paper: {})", if pipeline == Pipeline::Fused { 15 } else { 28 }),
            ]);
        }
    }
    let path = voxcast_core::SimdPath::detect();
    format!(
        "{}, {size}x{size}, step {step}, shading on, one thread (`parallel: false`), median of {} views x {rounds} \
         rounds, scalar and SIMD runs alternating. *CPU ns/sample*: CPU time of the frame over its samples \
         (leapt positions excluded). *SIMD*: `RenderSettings::simd` on the path detected at run time, {} ({} \
         lanes: `voxcast_core::wide`'s kernels compiled for it); the scalar loop is `simd: false`. *Lerps*: as implemented, 7 per sample for the value \
         (Levoy: the opacity), plus 5 for the fused gradient (eq. 6) or 21 for Levoy's colour, each only on \
         visible samples (section 3.2 skips the rest); the paper counts 15 and 28 per sample.\n\n{}",
        src.label,
        cfg.short_frames,
        path.name(),
        path.lanes(),
        t.markdown()
    )
}

/// What a transfer-function change costs empty-space skipping: the per-volume min-max pass (once)
/// and the per-change classification.
#[must_use]
pub fn classify_cost(sources: &[Source], step: f32) -> String {
    let mut t = Table::new(&[
        "volume",
        "macrocells",
        "min-max ranges ms (once per volume)",
        "TF",
        "LUT bake ms",
        "classify ms (every frame)",
        "empty macrocells",
    ]);
    let time = |reps: usize, f: &mut dyn FnMut()| {
        median(
            (0..reps)
                .map(|_| {
                    let started = Instant::now();
                    f();
                    started.elapsed().as_secs_f64()
                })
                .collect(),
        )
    };
    for src in sources {
        let v = &src.volume;
        let minmax_s = time(3, &mut || {
            std::hint::black_box(MinMax::new(v));
        });
        let minmax = v.macrocells();
        for preset in PRESETS {
            let tf = preset.transfer_function();
            let mut lut = None;
            let bake_s = time(9, &mut || lut = Some(Lut::bake(&tf, v.value_range(), step, v.min_spacing())));
            let lut = lut.expect("baked");
            let mut es = None;
            let classify_s = time(9, &mut || es = Some(EmptySpace::classify(minmax, &lut, 0.0, false)));
            let [x, y, z] = minmax.grid.cells;
            let size = minmax.grid.size;
            t.row(vec![
                src.label.clone(),
                format!("{x}x{y}x{z} of {size}^3 cells"),
                ms(minmax_s),
                preset.name().to_owned(),
                ms(bake_s),
                ms(classify_s),
                format!("{:.1}%", 100.0 * es.expect("classified").empty_fraction()),
            ]);
        }
    }
    t.markdown()
}

/// Cost against volume size: the head phantom at `n^3`.
pub fn volume_size(cfg: &Config) -> String {
    let size = if cfg.quick { 128 } else { 512 };
    let step = 0.5;
    let cams = orbit(cfg.short_frames);
    let tf = Preset::HeadPhantom.transfer_function();
    let mut t = Table::new(&[
        "volume",
        "Mvoxels",
        "MB",
        "fused frame ms",
        "Msamples / frame",
        "fused ns/sample/core",
        "fused CPU ns/sample",
        "Levoy frame ms (cached)",
        "Levoy ns/sample/core",
        "Levoy CPU ns/sample",
        "T1 ms",
        "T1 CPU ns/voxel",
        "RGBO MB",
    ]);
    for &n in &cfg.volume_sizes {
        eprintln!("volume size: {n}^3");
        let started = Instant::now();
        let volume = procedural::head_phantom([n, n, n]);
        eprintln!("  generated in {:.1} s", started.elapsed().as_secs_f64());
        let fused = measure::run(&volume, &tf, &settings(size, step, Pipeline::Fused), &cams);
        let levoy = measure::run(&volume, &tf, &settings(size, step, Pipeline::Levoy), &cams);
        let voxels = volume.voxel_count() as f64;
        t.row(vec![
            format!("phantom {n}^3 u8"),
            mega(voxels),
            sig(volume.byte_size() as f64 / 1e6),
            ms(fused.frame()),
            mega(fused.mean(|s| s.samples)),
            sig(fused.ns_per_sample()),
            sig(1e9 / fused.samples_per_cpu_second()),
            ms(levoy.frame()),
            sig(levoy.ns_per_sample()),
            sig(1e9 / levoy.samples_per_cpu_second()),
            ms(levoy.t1()),
            sig(levoy.t1_cpu() * 1e9 / voxels),
            sig(levoy.mean(|s| s.intermediate_bytes) / 1e6),
        ]);
    }
    format!(
        "Head phantom (`procedural::head_phantom([n, n, n])`, u8, `Preset::HeadPhantom`), {size}x{size}, step {step}, \
         shading on, all cores, median of {} views. Samples per ray grow with n (the step is in voxels), so \
         ns/sample/core is the figure to compare across sizes.\n\n{}",
        cfg.short_frames,
        t.markdown()
    )
}

/// Cost against image size on the first volume.
pub fn image_size(cfg: &Config, src: &Source) -> String {
    let step = 0.5;
    let cams = orbit(cfg.short_frames);
    let tf = Preset::CtSkin.transfer_function();
    let mut t = Table::new(&[
        "image",
        "rays / frame",
        "fused frame ms",
        "fused ns/ray",
        "Msamples / frame",
        "fused ns/sample/core",
        "fused CPU ns/sample",
        "Levoy frame ms (cached)",
        "Levoy ns/sample/core",
        "Levoy CPU ns/sample",
        "T1 ms",
    ]);
    for &size in &cfg.image_sizes {
        eprintln!("image size: {size}");
        let fused = measure::run(&src.volume, &tf, &settings(size, step, Pipeline::Fused), &cams);
        let levoy = measure::run(&src.volume, &tf, &settings(size, step, Pipeline::Levoy), &cams);
        let rays = fused.mean(|s| s.rays);
        t.row(vec![
            format!("{size}x{size}"),
            mega(rays),
            ms(fused.frame()),
            sig(fused.frame() * 1e9 / rays),
            mega(fused.mean(|s| s.samples)),
            sig(fused.ns_per_sample()),
            sig(1e9 / fused.samples_per_cpu_second()),
            ms(levoy.frame()),
            sig(levoy.ns_per_sample()),
            sig(1e9 / levoy.samples_per_cpu_second()),
            ms(levoy.t1()),
        ]);
    }
    format!(
        "{}, `Preset::CtSkin`, step {step}, shading on, all cores, median of {} views.\n\n{}",
        src.label,
        cfg.short_frames,
        t.markdown()
    )
}

/// Scaling from one thread to all: `parallel: false`, and rayon pools of 1 .. all threads.
pub fn threads(cfg: &Config, src: &Source) -> String {
    let (size, step) = (cfg.sizes[0], if cfg.quick { 1.0 } else { 0.5 });
    let cams = orbit(cfg.frames);
    let tf = Preset::CtSkin.transfer_function();
    let all = std::thread::available_parallelism().map_or(2, usize::from).max(2);
    let pools: Vec<usize> = (1..=all).collect();
    let mut head = vec!["what".to_owned(), "parallel: false".to_owned()];
    head.extend(pools.iter().map(|p| format!("pool of {p}")));
    head.push(format!("speed-up 1 → {all}"));
    head.push("efficiency".to_owned());
    let mut t = Table::new(&head.iter().map(String::as_str).collect::<Vec<_>>());
    for pipeline in [Pipeline::Fused, Pipeline::Levoy] {
        eprintln!("threads: {}", pipeline.name());
        let s = settings(size, step, pipeline);
        let serial = measure::run(&src.volume, &tf, &RenderSettings { parallel: false, ..s }, &cams);
        let runs: Vec<Run> = pools.iter().map(|&p| measure::run_in_pool(p, &src.volume, &tf, &s, &cams)).collect();
        let metrics: Vec<(&str, Metric)> = match pipeline {
            Pipeline::Fused => vec![("fused frame ms", Run::frame), ("fused CPU ms, all threads", Run::cpu)],
            Pipeline::Levoy => vec![
                ("Levoy frame ms (cached)", Run::frame),
                ("Levoy CPU ms (cached), all threads", Run::cpu),
                ("Levoy T1 ms", Run::t1),
                ("Levoy T1 CPU ms, all threads", Run::t1_cpu),
            ],
        };
        for (name, f) in metrics {
            let (first, last) = (f(&runs[0]), f(&runs[runs.len() - 1]));
            let mut row = vec![name.to_owned(), ms(f(&serial))];
            row.extend(runs.iter().map(|r| ms(f(r))));
            if name.contains("CPU") {
                // CPU time is not expected to fall with threads: its growth is the parallel overhead.
                row.push(format!("{}x (CPU)", sig(first / last)));
                row.push("-".to_owned());
            } else {
                row.push(format!("{}x", sig(first / last)));
                row.push(pct(first / last, all as f64));
            }
            t.row(row);
        }
    }
    format!(
        "{}, {size}x{size}, step {step}, `Preset::CtSkin`, shading on, median of {} views. `pool of n`: \
         `parallel: true` inside `rayon::ThreadPoolBuilder::new().num_threads(n)`; `parallel: false` renders \
         the same bands serially without rayon.\n\n{}",
        src.label,
        cfg.frames,
        t.markdown()
    )
}

/// Peak resident memory per pipeline, each in its own child process.
pub fn memory(cfg: &Config, sources: &[Source]) -> String {
    let (size, step) = (cfg.sizes[0], if cfg.quick { 1.0 } else { 0.5 });
    let frames = if cfg.quick { 1 } else { 3 };
    let mut t = Table::new(&[
        "volume",
        "pipeline",
        "peak RSS MB (VmHWM)",
        "above loading the volume, MB",
        "volume MB",
        "intermediate (RGBO) MB",
        "volume caches MB",
    ]);
    for src in sources {
        let mut baseline = None;
        for mode in memory::MODES {
            eprintln!("memory: {} {mode}", src.key);
            match memory::measure(src.key, mode, size, step, frames, cfg.data.as_deref()) {
                Ok(p) => {
                    let mb = |kb: u64| sig(kb as f64 / 1024.0);
                    let base = *baseline.get_or_insert(p.hwm_kb);
                    t.row(vec![
                        src.label.clone(),
                        if mode == "none" { "none (load only)".to_owned() } else { mode.to_owned() },
                        mb(p.hwm_kb),
                        if mode == "none" { "-".to_owned() } else { mb(p.hwm_kb.saturating_sub(base)) },
                        sig(p.volume_bytes as f64 / 1e6),
                        sig(p.intermediate_bytes as f64 / 1e6),
                        sig(p.cached_bytes as f64 / 1e6),
                    ]);
                }
                Err(e) => t.row(vec![
                    src.label.clone(),
                    mode.to_owned(),
                    format!("failed: {e}"),
                    "-".into(),
                    "-".into(),
                    "-".into(),
                    "-".into(),
                ]),
            }
        }
    }
    format!(
        "Each row is a fresh child process of this binary (`perf --mem-child`) that loads the volume, renders \
         {frames} view(s) at {size}x{size}, step {step}, `Preset::CtSkin`, all cores, and reads `VmHWM` from \
         `/proc/self/status` at its end. Loading includes the file's bytes and the parser's buffers. \
         `volume caches`: what the volume keeps after the renders (macrocell ranges; for \
         `fused-bspline-prefiltered` also its B-spline coefficients, 4 bytes a voxel).\n\n{}",
        t.markdown()
    )
}

/// Every SIMD path this CPU runs (and the scalar loop), one thread, on the goal scene with the
/// goal's three transfer functions (fused, eq. 6) and Levoy's pipeline (ct-skin): rounds of
/// one orbit per path, alternating, so load drifts hit every path alike.
pub fn simd_paths(cfg: &Config, sources: &[Source]) -> String {
    use voxcast_core::SimdPath;
    let src = &sources[0];
    let cams = orbit(cfg.short_frames);
    let (size, step) = (cfg.sizes[0], if cfg.quick { 1.0 } else { 0.5 });
    let rounds = if cfg.quick { 1 } else { 3 };
    let paths = SimdPath::available();
    let mut t = Table::new(&[
        "TF",
        "pipeline",
        "path",
        "lanes",
        "frame ms: median [min, max]",
        "CPU ns/sample",
        "Msamples per CPU-s",
        "CPU speed-up over sse2",
        "image and counters",
    ]);
    let cases: Vec<(Preset, Pipeline)> =
        VTK_PRESETS.iter().map(|&p| (p, Pipeline::Fused)).chain([(Preset::CtSkin, Pipeline::Levoy)]).collect();
    for (preset, pipeline) in cases {
        let tf = preset.transfer_function();
        let base = RenderSettings { parallel: false, ..settings(size, step, pipeline) };
        // Index 0: the scalar loop; then one per path.
        let variants: Vec<(String, RenderSettings)> =
            std::iter::once(("scalar loop".to_owned(), RenderSettings { simd: false, ..base }))
                .chain(paths.iter().map(|&p| (p.name().to_owned(), RenderSettings { simd_path: Some(p), ..base })))
                .collect();
        eprintln!("simd-paths: {} {} {}", src.label, preset.name(), pipeline.name());
        let pairs: Vec<(&TransferFunction, &RenderSettings)> = variants.iter().map(|(_, s)| (&tf, s)).collect();
        let runs = in_turn(src, &pairs, &cams, rounds);
        let counters = |r: &Run| {
            let s = &r.frames[0].stats;
            [s.samples, s.samples_leapt, s.samples_skipped, s.samples_composited, s.samples_shaded, s.rays_terminated]
        };
        let cpu_ns = |r: &Run| 1e9 / r.samples_per_cpu_second();
        let sse2 = cpu_ns(&runs[1]);
        for ((name, s), r) in variants.iter().zip(&runs) {
            let frames: Vec<f64> = r.frames.iter().map(|f| f.frame).collect();
            let (lo, hi) = frames.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
            let same = r.first == runs[0].first && counters(r) == counters(&runs[0]);
            t.row(vec![
                preset.name().to_owned(),
                pipeline.name().to_owned(),
                name.clone(),
                if s.simd { s.simd_path.map_or(4, SimdPath::lanes).to_string() } else { "1".to_owned() },
                format!("{} [{}, {}]", ms(r.frame()), ms(lo), ms(hi)),
                sig(cpu_ns(r)),
                mega(r.samples_per_cpu_second()),
                format!("{}x", sig(sse2 / cpu_ns(r))),
                if same { "identical".to_owned() } else { "DIFFER".to_owned() },
            ]);
        }
    }
    format!(
        "{}, {size}x{size}, step {step}, shading on, fused eq. 6 (the goal's) and Levoy (cached RGBO), one thread \
         (`parallel: false`), {} views x {rounds} rounds, every variant once per round in turn. *path*: \
         `RenderSettings::simd_path` forced (`voxcast_simd::dispatch`: the same kernels compiled for SSE2, AVX2 or \
         AVX-512F and called after run-time detection); *scalar loop*: `simd: false`. *CPU ns/sample*: CPU time \
         of the frame over its samples (leapt positions excluded). *image and counters*: the first view's image \
         and counters against the scalar loop's.\n\n{}",
        src.label,
        cfg.short_frames,
        t.markdown()
    )
}

/// The goal frame's cost taken apart on one thread: what a ray costs with no sample taken, what
/// a transparent and a shaded sample cost where rays are long (no leaping, no termination), and
/// what is left per ray in the goal frame once its samples are paid for. The ceilings of the goal
/// rows follow from these measured unit costs.
pub fn ceiling(cfg: &Config, sources: &[Source]) -> String {
    let src = &sources[0];
    let cams = orbit(cfg.short_frames);
    let (size, step) = (cfg.sizes[0], if cfg.quick { 1.0 } else { 0.5 });
    let rounds = if cfg.quick { 1 } else { 3 };
    let flat = TransferFunction::uniform;
    let goal = RenderSettings { parallel: false, ..settings(size, step, Pipeline::Fused) };
    let no_ess = RenderSettings { empty_space_skipping: false, ..goal };
    // A faint, uniform opacity: every sample visible and shaded, no ray reaches 0.99.
    let faint = 1e-4;
    let variants: [(&str, TransferFunction, RenderSettings); 4] = [
        ("goal frame (ct-skin, leaping on)", Preset::CtSkin.transfer_function(), goal),
        ("rays only: opacity 0, every macrocell leapt", flat(0.0), goal),
        ("transparent samples: opacity 0, leaping off", flat(0.0), no_ess),
        ("shaded samples: uniform opacity 1e-4, leaping off", flat(faint), no_ess),
    ];
    eprintln!("ceiling: {}", src.label);
    let pairs: Vec<(&TransferFunction, &RenderSettings)> = variants.iter().map(|(_, tf, s)| (tf, s)).collect();
    let runs = in_turn(src, &pairs, &cams, rounds);
    // Per-frame CPU nanoseconds per unit, median over frames.
    let per = |r: &Run, unit: fn(&voxcast_core::RenderStats) -> u64| {
        median(r.frames.iter().filter(|f| unit(&f.stats) > 0).map(|f| f.cpu * 1e9 / unit(&f.stats) as f64).collect())
    };
    let mut t = Table::new(&[
        "variant",
        "CPU ms / frame",
        "rays",
        "samples taken",
        "shaded",
        "leapt",
        "CPU ns / ray",
        "CPU ns / sample taken",
    ]);
    for ((name, _, _), r) in variants.iter().zip(&runs) {
        t.row(vec![
            (*name).to_owned(),
            ms(r.cpu()),
            sig(r.mean(|s| s.rays)),
            sig(r.mean(|s| s.samples)),
            sig(r.mean(|s| s.samples_shaded)),
            sig(r.mean(|s| s.samples_leapt)),
            sig(per(r, |s| s.rays)),
            sig(per(r, |s| s.samples)),
        ]);
    }
    let t_skip = per(&runs[2], |s| s.samples);
    let t_shade = per(&runs[3], |s| s.samples);
    let t_empty_ray = per(&runs[1], |s| s.rays);
    let g = &runs[0];
    let (cpu, rays, taken, shaded) =
        (g.cpu() * 1e9, g.mean(|s| s.rays), g.mean(|s| s.samples), g.mean(|s| s.samples_shaded));
    let sampling = (taken - shaded) * t_skip + shaded * t_shade;
    let rest = cpu - sampling;
    let two = |ns: f64| 2.0 / (ns * 1e-9);
    format!(
        "{}, {size}x{size}, step {step}, fused eq. 6, shading on, one thread (`parallel: false`), SIMD path {}, {} \
         views x {rounds} rounds, the variants in turn each round. CPU time per frame (the frame's thread), medians \
         per frame. The transfer functions of the last three are uniform: *rays only* leaps every macrocell, so \
         its cost is the footprint, the ray set-up and a macrocell walk over the whole ray; the two dense variants \
         take every sample of long rays (no leaping, no termination), so their cost per sample is the kernel's \
         best case on this path: a sample skipped at the first test (gather, 7 lerps, table), and a sample with \
         gradient, shading and compositing.\n\n{}\n\
         The goal frame costs {} ms. At the unit costs above its samples cost {} ms: {} transparent samples at {} \
         ns and {} shaded ones at {} ns. The remaining {} ms ({} of the frame) is per-ray work: {} ns for each \
         of its {} rays (set-up, the macrocell walk up to the surface, the short runs around it), against {} ns \
         for a ray that leaps the whole volume.\n\n\
         Ceilings on this path, from these unit costs (two cores scaling perfectly, which the scene set measures \
         at 1.8x to 2.2x):\n\n\
         - shaded samples per second per core: at most {} M/s (the dense shaded variant; the goal asks 100 M/s, \
         i.e. 10 ns a sample, {}x less than it costs here);\n\
         - frames per second, if the per-ray work cost nothing: {} fps; if the samples cost nothing: {} fps; the \
         goal frame as measured: {} fps on two cores.\n",
        src.label,
        voxcast_core::SimdPath::detect(),
        cfg.short_frames,
        t.markdown(),
        sig(cpu * 1e-6),
        sig(sampling * 1e-6),
        sig(taken - shaded),
        sig(t_skip),
        sig(shaded),
        sig(t_shade),
        sig(rest * 1e-6),
        pct(rest, cpu),
        sig(rest / rays),
        sig(rays),
        sig(t_empty_ray),
        mega(1e9 / t_shade),
        sig(t_shade / 10.0),
        sig(two(sampling)),
        sig(two(rest)),
        sig(two(cpu)),
    )
}
