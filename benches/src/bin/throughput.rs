//! Samples per second of both pipelines on the 128x128x60 head phantom at 512 x 512, step 0.5
//! (`Preset::HeadPhantom`, the default camera), single-threaded unless `--threads all`: the
//! median of `--frames` frames (default 9) after one warm-up frame. Levoy's pipeline is timed
//! with T1 (building its RGBO volume in every frame) and without (a prebuilt volume reused).
//!
//! The first three rows take every sample along every ray (empty-space skipping off, as in the
//! paper and the reproduction); the last three use the core's default empty-space skipping, where
//! samples/s counts the samples taken (the leapt positions are listed apart).
//!
//! `cargo run --release -p voxcast-benches --bin throughput -- [--frames N] [--threads 1|all]`

use clap::Parser;
use voxcast_benches::measure::median;
use voxcast_benches::report::thousands;
use voxcast_core::{OrbitCamera, Pipeline, Prepared, Preset, RenderSettings, procedural, system_clock};

#[derive(Parser, Debug)]
#[command(about = "Single-thread samples/s of both pipelines, 128x128x60 phantom, 512x512, step 0.5")]
struct Args {
    /// Timed frames per row (the median is reported).
    #[arg(long, default_value_t = 9)]
    frames: usize,
    /// `1` (the default) or `all` (rayon's pool).
    #[arg(long, default_value = "1", value_parser = ["1", "all"])]
    threads: String,
}

/// One pipeline configuration, measured.
struct Row {
    name: &'static str,
    /// Median seconds: the whole frame (T1 included where built), T1, and ray casting alone.
    frame_s: f64,
    t1_s: f64,
    ray_s: f64,
    /// Samples taken per frame, and positions leapt over (empty-space skipping only).
    samples: u64,
    leapt: u64,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    anyhow::ensure!(args.frames >= 1, "--frames must be at least 1");
    let volume = procedural::head_phantom(procedural::HEAD_PHANTOM_DIMS);
    let tf = Preset::HeadPhantom.transfer_function();
    let camera = OrbitCamera::default();
    let parallel = args.threads == "all";

    let mut rows = Vec::new();
    for (name, pipeline, prebuilt, empty_space_skipping) in [
        ("fused (resample first)", Pipeline::Fused, false, false),
        ("Levoy, T1 in every frame", Pipeline::Levoy, false, false),
        ("Levoy, prebuilt RGBO (no T1)", Pipeline::Levoy, true, false),
        ("fused, empty-space skipping", Pipeline::Fused, false, true),
        ("Levoy, T1 in every frame, empty-space skipping", Pipeline::Levoy, false, true),
        ("Levoy, prebuilt RGBO, empty-space skipping", Pipeline::Levoy, true, true),
    ] {
        let settings = RenderSettings {
            width: 512,
            height: 512,
            step: 0.5,
            pipeline,
            parallel,
            empty_space_skipping,
            // The paper's reconstruction, named: the default is now central differences.
            reconstruction: voxcast_core::Reconstruction::TrilinearEq6,
            ..RenderSettings::default()
        };
        let prepared = Prepared::new(&volume, &tf, &camera, &settings)?;
        let rgbo = prebuilt.then(|| prepared.build_rgbo(system_clock));
        let frame = |_| -> anyhow::Result<_> {
            let started = system_clock();
            let f = prepared.render(rgbo.as_ref(), system_clock)?;
            Ok((system_clock() - started, f.stats))
        };
        frame(0)?; // warm-up
        let runs = (0..args.frames).map(frame).collect::<anyhow::Result<Vec<_>>>()?;
        let stats = runs[0].1;
        anyhow::ensure!(runs.iter().all(|r| r.1.samples == stats.samples), "sample counts differ between frames");
        let med = |f: fn(&(f64, voxcast_core::RenderStats)) -> f64| median(&runs.iter().map(f).collect::<Vec<_>>());
        rows.push(Row {
            name,
            frame_s: med(|r| r.0),
            t1_s: med(|r| r.1.rgbo_build_seconds),
            ray_s: med(|r| r.1.render_seconds),
            samples: stats.samples,
            leapt: stats.samples_leapt,
        });
    }

    let threads =
        if parallel { format!("all {} threads", rayon::current_num_threads()) } else { "1 thread".to_owned() };
    println!(
        "128x128x60 head phantom, 512x512, step 0.5, preset head-phantom, default camera, {threads}, median of {} frames\n",
        args.frames
    );
    println!(
        "| pipeline | samples taken/frame | leapt/frame | frame (ms) | T1 (ms) | ray casting (ms) | samples/s (ray casting) \
         | samples/s (whole frame) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {:.1} | {:.1} | {:.1} | {:.2} M | {:.2} M |",
            r.name,
            thousands(r.samples),
            thousands(r.leapt),
            r.frame_s * 1e3,
            r.t1_s * 1e3,
            r.ray_s * 1e3,
            r.samples as f64 / r.ray_s / 1e6,
            r.samples as f64 / r.frame_s / 1e6,
        );
    }
    Ok(())
}
