//! The reproduction run: measure every frame of a [`Plan`], fit the model, measure memory, and
//! write the report, CSV and charts atomically.

use crate::comparison::{Comparison, SweepPoint, compare};
use crate::config::{Run, Threads};
use crate::figure16::{Comparison16, figure_16};
use crate::machine::Machine;
use crate::measure::{FrameKey, Plan, Summary, Timing, counters, median, summarise, time_frame};
use crate::mechanism::{KernelCosts, measure_kernels};
use crate::memory::{ChildVolume, MemoryRow, measure_memory};
use crate::model::{GroupFit, fit_group};
use crate::paper::TABLES;
use crate::uncertainty::{GroupUncertainty, bootstrap};
use crate::workload::Workload;
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::HashMap;
use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use voxcast_core::Pipeline;

/// File names written into the output folder.
pub const REPORT: &str = "paper-reproduction.md";
pub const CSV: &str = "paper-reproduction.csv";
pub const FIGURE_14: &str = "paper-fig14.svg";
pub const FIGURE_15: &str = "paper-fig15.svg";
pub const FIGURE_16: &str = "paper-fig16.png";

/// Everything a run measured and fitted.
#[derive(Debug)]
pub struct Results {
    pub machine: Machine,
    pub volume: String,
    pub volume_short: &'static str,
    pub volume_dims: [usize; 3],
    /// Voxel size of the measured volume (world units: mm for the MRI head).
    pub spacing: [f32; 3],
    pub transfer_name: String,
    pub gradient_reference: f32,
    pub plan: Plan,
    pub quick: bool,
    /// The command line to quote in the report.
    pub command: String,
    pub summaries: Vec<Summary>,
    /// One per run, table and thread mode, with its bootstrap (same order).
    pub groups: Vec<GroupFit>,
    pub uncertainty: Vec<GroupUncertainty>,
    /// Model comparison per run and thread mode.
    pub comparisons: Vec<Comparison>,
    /// The SR sweep (not fitted).
    pub sweep: Vec<SweepPoint>,
    /// Kernel micro-timings at SR 0.2 and 0.8.
    pub kernels: Vec<(f32, KernelCosts)>,
    /// Figure 16's numbers and PNG.
    pub fig16: Vec<Comparison16>,
    pub fig16_png: Vec<u8>,
    /// Memory rows: the head at the largest size of Table 2, and the 256^3 volume.
    pub memory: Vec<MemoryRow>,
    /// Failed counter checks (empty when every check holds).
    pub counter_failures: Vec<String>,
    /// Counter checks made.
    pub counter_checks: usize,
    pub elapsed_s: f64,
    /// Load averages at the end of the run, and after every repetition.
    pub load_end: Option<String>,
    pub load_during: Vec<String>,
}

impl Results {
    /// The fit and bootstrap of one group.
    #[must_use]
    pub fn group(&self, run: Run, table: usize, threads: Threads) -> Option<(&GroupFit, &GroupUncertainty)> {
        self.groups
            .iter()
            .zip(&self.uncertainty)
            .find(|(g, _)| g.run == run && g.table == table && g.threads == threads)
    }
}

/// How to run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub plan: Plan,
    pub quick: bool,
    /// Arguments that make a `--rss-child` select the same head (volume choice, data folder).
    pub child_args: Vec<String>,
    /// This binary, for the memory children; `None` skips the memory section.
    pub exe: Option<PathBuf>,
    pub command: String,
    pub progress: bool,
}

/// The image size and step of the memory frames: the head at Table 2's largest size, and the
/// 256^3 volume at 512 x 512 (both scaled like the plan), SR 0.8.
#[must_use]
pub fn memory_frames(plan: &Plan) -> [(ChildVolume, (u32, u32), f32); 2] {
    let table = &TABLES[1];
    let head = plan.size(table, 15);
    let side = ((512.0 * plan.side_scale).round() as u32).max(1);
    [(ChildVolume::Head, head, table.sr), (ChildVolume::Cube, (side, side), table.sr)]
}

/// The SRs of the sweep: neither table's, one below, between and above.
pub const SWEEP_SRS: [f32; 3] = [0.1, 0.4, 1.6];

/// The 400 x 400 rows of the two tables (Table 1 row 8, Table 2 row 2), as (table, row): the
/// size of the sweep and of Figure 16.
pub const SQUARE_400: [(usize, usize); 2] = [(0, 8), (1, 2)];

/// Runs the plan on `workload`.
#[allow(clippy::too_many_lines)]
pub fn run(workload: &Workload, opts: &RunOptions) -> anyhow::Result<Results> {
    let started = voxcast_core::system_clock();
    let machine = Machine::detect();
    let plan = &opts.plan;
    let frames = plan.frames();
    let sweep_size = plan.size(&TABLES[SQUARE_400[0].0], SQUARE_400[0].1);
    let sweep_keys: Vec<(Run, Pipeline, f32)> = plan
        .runs
        .iter()
        .flat_map(|&run| SWEEP_SRS.iter().flat_map(move |&sr| Pipeline::ALL.map(|p| (run, p, sr))))
        .collect();
    let weight = |k: &FrameKey| plan.weight(&TABLES[k.table], k.row);
    let sweep_weight =
        |sr: f32| (f64::from(sweep_size.0) * f64::from(sweep_size.1) / f64::from(sr) / 1000.0) as u64 + 20;
    let total: u64 = (frames.iter().map(weight).sum::<u64>()
        + sweep_keys.iter().map(|k| sweep_weight(k.2)).sum::<u64>())
        * plan.reps as u64;
    // Without a terminal the bar would draw nothing: print a line per repetition instead.
    let drawn = opts.progress && std::io::stderr().is_terminal();
    let bar = if drawn { ProgressBar::new(total) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{wide_bar}] {percent:>3}% ETA {eta_precise} {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );

    // Warm-up: the smallest frame with rays of each run, pipeline and thread mode, untimed.
    let warm_row = plan.rows.iter().copied().find(|&r| r > 0).unwrap_or(0);
    for &run in &plan.runs {
        for threads in run.threads() {
            for pipeline in Pipeline::ALL {
                bar.set_message(format!("warm-up {} {} {}", run.key(), pipeline.name(), threads.label()));
                time_frame(workload, run, pipeline, threads, TABLES[0].sr, plan.size(&TABLES[0], warm_row))?;
            }
        }
    }

    let mut timings: HashMap<FrameKey, Vec<Timing>> = HashMap::new();
    let mut sweep_timings: HashMap<(Run, Pipeline, u32), Vec<Timing>> = HashMap::new();
    let mut load_during = Vec::new();
    for rep in 0..plan.reps {
        for key in &frames {
            let table = &TABLES[key.table];
            let size = plan.size(table, key.row);
            bar.set_message(format!(
                "rep {}/{} {} table {} {}x{} {} {}",
                rep + 1,
                plan.reps,
                key.run.key(),
                table.number,
                size.0,
                size.1,
                key.pipeline.name(),
                key.threads.label()
            ));
            let t = time_frame(workload, key.run, key.pipeline, key.threads, table.sr, size)?;
            timings.entry(*key).or_default().push(t);
            bar.inc(weight(key));
        }
        for &(run, pipeline, sr) in &sweep_keys {
            bar.set_message(format!("rep {}/{} sweep {} SR {sr} {}", rep + 1, plan.reps, run.key(), pipeline.name()));
            let t = time_frame(workload, run, pipeline, Threads::Single, sr, sweep_size)?;
            sweep_timings.entry((run, pipeline, sr.to_bits())).or_default().push(t);
            bar.inc(sweep_weight(sr));
        }
        let load = crate::machine::load_average().unwrap_or_else(|| "unknown".to_owned());
        if !drawn {
            eprintln!(
                "repetition {}/{} done after {:.0} s (load {load})",
                rep + 1,
                plan.reps,
                voxcast_core::system_clock() - started
            );
        }
        load_during.push(load);
    }
    let summaries = frames
        .iter()
        .map(|k| summarise(*k, plan.size(&TABLES[k.table], k.row), &timings[k]))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let sweep = sweep_keys
        .iter()
        .map(|&(run, pipeline, sr)| {
            let v = &sweep_timings[&(run, pipeline, sr.to_bits())];
            let totals: Vec<f64> = v.iter().map(|t| t.total_s).collect();
            SweepPoint {
                run,
                pipeline,
                sr,
                width: sweep_size.0,
                height: sweep_size.1,
                samples: v[0].stats.samples,
                rays: v[0].stats.rays,
                median_s: median(&totals),
                min_s: totals.iter().copied().fold(f64::INFINITY, f64::min),
                max_s: totals.iter().copied().fold(0.0, f64::max),
                t1_median_s: median(&v.iter().map(|t| t.t1_s).collect::<Vec<_>>()),
            }
        })
        .collect();

    bar.set_message("fits and bootstrap");
    let mut groups = Vec::new();
    for &run in &plan.runs {
        for threads in run.threads() {
            for table in 0..TABLES.len() {
                groups.extend(fit_group(&summaries, run, table, threads));
            }
        }
    }
    let uncertainty = groups.iter().map(|g| bootstrap(&summaries, g)).collect();
    let comparisons = plan
        .runs
        .iter()
        .flat_map(|&run| run.threads().into_iter().map(move |t| (run, t)))
        .filter_map(|(run, t)| compare(&summaries, &groups, run, t))
        .collect();

    bar.set_message("kernel micro-timings");
    let repeats = if opts.quick { 9 } else { 41 };
    let kernels = TABLES.iter().filter_map(|t| measure_kernels(workload, t.sr, repeats).map(|k| (t.sr, k))).collect();

    bar.set_message("figure 16");
    let fig_settings: Vec<(f32, (u32, u32))> =
        SQUARE_400.iter().map(|&(t, row)| (TABLES[t].sr, plan.size(&TABLES[t], row))).collect();
    let (fig16, fig16_png) = figure_16(workload, &fig_settings)?;

    let memory = match &opts.exe {
        Some(exe) => {
            bar.set_message("memory: child processes");
            memory_frames(plan)
                .into_iter()
                .map(|(which, size, step)| measure_memory(exe, &opts.child_args, which, size, step))
                .collect::<anyhow::Result<Vec<_>>>()?
        }
        None => Vec::new(),
    };
    bar.finish_and_clear();

    let (counter_checks, counter_failures) = check_counters(&summaries, workload.volume.voxel_count() as u64);
    let sp = workload.volume.spacing();
    Ok(Results {
        machine,
        volume: workload.description(),
        volume_short: workload.short_name(),
        volume_dims: workload.volume.dims(),
        spacing: [sp.x, sp.y, sp.z],
        transfer_name: workload.transfer_name.clone(),
        gradient_reference: workload.gradient_reference,
        plan: plan.clone(),
        quick: opts.quick,
        command: opts.command.clone(),
        summaries,
        groups,
        uncertainty,
        comparisons,
        sweep,
        kernels,
        fig16,
        fig16_png,
        memory,
        counter_failures,
        counter_checks,
        elapsed_s: voxcast_core::system_clock() - started,
        load_end: crate::machine::load_average(),
        load_during,
    })
}

/// Checks the counters the model uses: for every frame `samples = skipped + composited`, none
/// leapt in the paper's run (empty-space skipping off),
/// `shaded <= composited`, `gradient <= samples`; Levoy builds classify every voxel; the fused
/// pipeline has no intermediate bytes; and every counter is the same with 1 and all threads.
/// Returns how many checks were made and the failures.
#[must_use]
pub fn check_counters(summaries: &[Summary], voxels: u64) -> (usize, Vec<String>) {
    let mut checks = 0;
    let mut failures = Vec::new();
    let mut check = |ok: bool, what: String| {
        checks += 1;
        if !ok {
            failures.push(what);
        }
    };
    for s in summaries {
        let st = &s.stats;
        let at = format!(
            "{} table {} row {} {} {}",
            s.key.run.key(),
            TABLES[s.key.table].number,
            s.key.row,
            s.key.pipeline.name(),
            s.key.threads.key()
        );
        check(
            st.samples == st.samples_skipped + st.samples_composited,
            format!("{at}: samples != skipped + composited"),
        );
        check(st.samples_shaded <= st.samples_composited, format!("{at}: shaded > composited"));
        check(st.samples_gradient <= st.samples, format!("{at}: gradient > samples"));
        check(st.rays <= st.pixels && st.rays_terminated <= st.rays, format!("{at}: ray counts"));
        if s.key.run == Run::Paper {
            check(st.samples_leapt == 0, format!("{at}: samples leapt with empty-space skipping off"));
        }
        match s.key.pipeline {
            Pipeline::Levoy => {
                check(
                    st.voxels_classified == voxels,
                    format!("{at}: RGBO build classified {} of {voxels} voxels", st.voxels_classified),
                );
                check(st.samples_shaded == 0 && st.samples_gradient == 0, format!("{at}: Levoy shades samples"));
            }
            Pipeline::Fused => check(
                st.intermediate_bytes == 0 && st.voxels_classified == 0,
                format!("{at}: fused pipeline used intermediate data"),
            ),
        }
        if s.key.threads == Threads::All {
            let single = FrameKey { threads: Threads::Single, ..s.key };
            if let Some(other) = summaries.iter().find(|o| o.key == single) {
                check(counters(&other.stats) == counters(st), format!("{at}: counters differ from 1 thread"));
            }
        }
    }
    (checks, failures)
}

/// Writes `files` (name, contents) into `dir` atomically: each to a temporary file in `dir`
/// first, then all renamed over their targets, so an interrupted run leaves every earlier output
/// intact. Stale temporaries of an earlier interrupted run are removed.
pub fn write_atomically(dir: &Path, files: &[(&str, Vec<u8>)]) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    remove_stale_temporaries(dir);
    let pid = std::process::id();
    let mut temps = Vec::new();
    for (name, contents) in files {
        let tmp = dir.join(format!(".{name}.tmp-{pid}"));
        std::fs::write(&tmp, contents)?;
        temps.push((tmp, dir.join(name)));
    }
    for (tmp, target) in temps {
        std::fs::rename(&tmp, &target)?;
    }
    Ok(())
}

/// Removes `.<output>.tmp-<pid>` files left by interrupted runs.
pub fn remove_stale_temporaries(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if [REPORT, CSV, FIGURE_14, FIGURE_15, FIGURE_16].iter().any(|n| name.starts_with(&format!(".{n}.tmp-"))) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The 256^3 RGBO bytes the paper quotes (section 6): 4 bytes a voxel.
pub const PAPER_CUBE_RGBO_BYTES: u64 = 256 * 256 * 256 * 4;
