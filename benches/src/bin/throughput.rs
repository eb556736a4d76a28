//! Samples per second of both pipelines on the 128x128x60 head phantom at 512 x 512, step 0.5
//! (`Preset::HeadPhantom`, the default camera), single-threaded unless `--threads all`: the
//! median of `--frames` frames (default 9) after one warm-up frame. Levoy's pipeline is timed
//! with T1 (building its RGBO volume in every frame) and without (a prebuilt volume reused).
//!
//! `cargo run --release -p voxcast-benches --bin throughput -- [--frames N] [--threads 1|all]`

use clap::Parser;
use voxcast_benches::measure::median;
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

struct Row {
    name: &'static str,
    /// Median seconds: the frame's total (T1 included where built), and ray casting alone.
    total_s: f64,
    ray_s: f64,
    samples: u64,
    t1_s: f64,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    anyhow::ensure!(args.frames >= 1, "--frames must be at least 1");
    let volume = procedural::head_phantom(procedural::HEAD_PHANTOM_DIMS);
    let tf = Preset::HeadPhantom.transfer_function();
    let camera = OrbitCamera::default();
    let parallel = args.threads == "all";
    let settings =
        |pipeline| RenderSettings { width: 512, height: 512, step: 0.5, pipeline, parallel, ..Default::default() };

    let mut rows = Vec::new();
    for (name, pipeline, prebuilt) in [
        ("fused (resample first)", Pipeline::Fused, false),
        ("Levoy, T1 in every frame", Pipeline::Levoy, false),
        ("Levoy, prebuilt RGBO (no T1)", Pipeline::Levoy, true),
    ] {
        let prepared = Prepared::new(&volume, &tf, &camera, &settings(pipeline))?;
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
        rows.push(Row {
            name,
            total_s: median(&runs.iter().map(|r| r.0).collect::<Vec<_>>()),
            ray_s: median(&runs.iter().map(|r| r.1.render_seconds).collect::<Vec<_>>()),
            samples: stats.samples,
            t1_s: median(&runs.iter().map(|r| r.1.rgbo_build_seconds).collect::<Vec<_>>()),
        });
    }

    let threads =
        if parallel { format!("all {} threads", rayon::current_num_threads()) } else { "1 thread".to_owned() };
    println!(
        "128x128x60 head phantom, 512x512, step 0.5, preset head-phantom, default camera, {threads}, median of {} frames",
        args.frames
    );
    println!();
    println!(
        "| pipeline | samples/frame | frame (ms) | T1 (ms) | ray casting (ms) | samples/s (ray casting) | samples/s (whole frame) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {:.1} | {:.1} | {:.1} | {:.2} M | {:.2} M |",
            r.name,
            voxcast_benches::report::thousands(r.samples),
            r.total_s * 1e3,
            r.t1_s * 1e3,
            r.ray_s * 1e3,
            r.samples as f64 / r.ray_s / 1e6,
            r.samples as f64 / r.total_s / 1e6,
        );
    }
    Ok(())
}
