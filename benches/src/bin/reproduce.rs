//! Reproduces the paper's evaluation (Tables 1 and 2, Figures 14 and 15, the analytical model) on
//! this machine and writes `paper-reproduction.md`, `.csv`, `paper-fig14.svg` and
//! `paper-fig15.svg` into `--out` (default `docs`).
//!
//! `cargo run --release -p voxcast-benches --bin reproduce -- [--quick] [--reps N] [--out DIR]`

use anyhow::Context as _;
use clap::Parser;
use std::path::PathBuf;
use voxcast_benches::measure::Plan;
use voxcast_benches::memory::{ChildRole, ChildVolume, run_child};
use voxcast_benches::reproduction::{CSV, FIGURE_14, FIGURE_15, FIGURE_16, REPORT, RunOptions, run, write_atomically};
use voxcast_benches::workload::{VolumeChoice, Workload, default_data_dir};
use voxcast_benches::{charts, report};

#[derive(Parser, Debug)]
#[command(about = "Reproduce Tables 1-2 and Figures 14-15 of Zuffo & Lopes on this machine")]
struct Args {
    /// Six of the sixteen sizes at a fifth of the side, three repetitions: under a minute.
    #[arg(long)]
    quick: bool,
    /// Timed repetitions of every frame (default 5; 3 with --quick).
    #[arg(long)]
    reps: Option<usize>,
    /// Folder for the report, CSV and charts (default `docs`; with --quick, a folder in the
    /// system's temporary directory, so a smoke test never replaces the committed report).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Which head: the MRI head when readable (auto), the MRI head or fail (mri), the phantom.
    #[arg(long, default_value = "auto", value_parser = ["auto", "mri", "phantom"])]
    volume: String,
    /// The shared data folder (default `$VOXCAST_DATA` or `../shared/data`).
    #[arg(long)]
    data: Option<PathBuf>,
    /// No progress bar (a line per repetition instead).
    #[arg(long)]
    no_progress: bool,
    /// Skip the memory measurements (child processes).
    #[arg(long)]
    no_memory: bool,
    /// Internal: run as a memory child with this role (baseline, levoy or fused) and print JSON.
    #[arg(long, hide = true)]
    rss_child: Option<String>,
    #[arg(long, hide = true, default_value = "head")]
    rss_volume: String,
    #[arg(long, hide = true, default_value = "64x64")]
    rss_size: String,
    #[arg(long, hide = true, default_value_t = 0.8)]
    rss_step: f32,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let choice = VolumeChoice::from_name(&args.volume).expect("clap checked the name");
    let data = args.data.clone().unwrap_or_else(default_data_dir);
    let workload = Workload::select(choice, &data)?;

    if let Some(role) = &args.rss_child {
        let role = ChildRole::from_name(role).context("--rss-child: baseline, levoy or fused")?;
        let which = ChildVolume::from_name(&args.rss_volume).context("--rss-volume: head or cube")?;
        let (w, h) = args.rss_size.split_once('x').context("--rss-size: WxH")?;
        let report = run_child(&workload, role, which, (w.parse()?, h.parse()?), args.rss_step)?;
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }

    let out = args.out.clone().unwrap_or_else(|| {
        if args.quick { std::env::temp_dir().join("voxcast-reproduce-quick") } else { PathBuf::from("docs") }
    });
    let plan = if args.quick {
        Plan { reps: args.reps.unwrap_or(3), ..Plan::quick() }
    } else {
        Plan::full(args.reps.unwrap_or(5))
    };
    anyhow::ensure!(plan.reps >= 2, "--reps must be at least 2 (the bootstrap resamples repetitions)");
    eprintln!("volume: {}", workload.description());
    eprintln!(
        "plan: {} sizes x 2 tables x 2 pipelines, run A (paper's setting, 1 thread) and run B (today's default, 1 and \
         all threads), plus an SR sweep; {} repetition(s); outputs to {}",
        plan.rows.len(),
        plan.reps,
        out.display()
    );

    let mut command = "cargo run --release -p voxcast-benches --bin reproduce".to_owned();
    let passed: Vec<String> = std::env::args().skip(1).collect();
    if !passed.is_empty() {
        command.push_str(" -- ");
        command.push_str(&passed.join(" "));
    }
    let mut child_args = vec!["--volume".to_owned(), args.volume.clone(), "--data".to_owned()];
    child_args.push(data.to_string_lossy().into_owned());
    let opts = RunOptions {
        plan,
        quick: args.quick,
        child_args,
        exe: if args.no_memory { None } else { Some(std::env::current_exe()?) },
        command,
        progress: !args.no_progress,
    };
    let results = run(&workload, &opts)?;

    let files = [
        (REPORT, report::markdown(&results).into_bytes()),
        (CSV, report::csv(&results).into_bytes()),
        (FIGURE_14, charts::figure(&results, 0)?.into_bytes()),
        (FIGURE_15, charts::figure(&results, 1)?.into_bytes()),
        (FIGURE_16, results.fig16_png.clone()),
    ];
    write_atomically(&out, &files)?;
    // The figures README and the docs quote; rewritten only when `out` is the committed docs/.
    for f in voxcast_figures::publish(voxcast_figures::Study::Reproduction, &out.join(REPORT))? {
        eprintln!("figures: wrote {}", f.display());
    }

    for (g, u) in results.groups.iter().zip(&results.uncertainty) {
        eprintln!(
            "{} table {} {}: T1 {} ms, T2 {} ns, T3 {} ns -> {}",
            g.run.key(),
            voxcast_benches::paper::TABLES[g.table].number,
            g.threads.label(),
            voxcast_benches::prose::interval(&u.t1, 1e3),
            voxcast_benches::prose::interval(&u.t2, 1e9),
            voxcast_benches::prose::interval(&u.t3, 1e9),
            voxcast_benches::prose::verdict(g.case, u)
        );
    }
    if let Some((worst, _)) = report::worst_error(&results) {
        eprintln!("worst model error: {:+.1} %", worst * 100.0);
    }
    if !results.counter_failures.is_empty() {
        anyhow::bail!("{} counter checks failed (see the report)", results.counter_failures.len());
    }
    eprintln!(
        "wrote {} in {} after {:.0} s",
        [REPORT, CSV, FIGURE_14, FIGURE_15, FIGURE_16].join(", "),
        out.display(),
        results.elapsed_s
    );
    Ok(())
}
