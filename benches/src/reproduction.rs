//! The reproduction run: measure every frame of a [`Plan`], fit the model, measure memory, and
//! write the report, CSV and charts atomically.

use crate::machine::Machine;
use crate::measure::{FrameKey, Plan, Summary, Threads, Timing, counters, summarise, time_frame};
use crate::memory::{ChildVolume, MemoryRow, measure_memory};
use crate::model::{CpuFit, GroupFit, PooledFit, fit_cpu, fit_group, fit_pooled};
use crate::paper::TABLES;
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
    pub plan: Plan,
    pub quick: bool,
    /// The command line to quote in the report.
    pub command: String,
    pub summaries: Vec<Summary>,
    pub groups: Vec<GroupFit>,
    pub pooled: Vec<PooledFit>,
    /// The single-thread fits on CPU time, per table (empty off Linux).
    pub cpu: Vec<CpuFit>,
    /// Memory rows: the head at the largest size of Table 2, and the 256^3 volume.
    pub memory: Vec<MemoryRow>,
    /// Failed counter checks (empty when every check holds).
    pub counter_failures: Vec<String>,
    /// Counter checks made.
    pub counter_checks: usize,
    pub elapsed_s: f64,
    /// Load averages at the end of the run.
    pub load_end: Option<String>,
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

/// Runs the plan on `workload`.
pub fn run(workload: &Workload, opts: &RunOptions) -> anyhow::Result<Results> {
    let started = voxcast_core::system_clock();
    let machine = Machine::detect();
    let plan = &opts.plan;
    let frames = plan.frames();
    let weight = |k: &FrameKey| plan.weight(&TABLES[k.table], k.row);
    let total: u64 = frames.iter().map(weight).sum::<u64>() * plan.reps as u64;
    // Without a terminal the bar would draw nothing: print a line per repetition instead.
    let drawn = opts.progress && std::io::stderr().is_terminal();
    let bar = if drawn { ProgressBar::new(total) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{wide_bar}] {percent:>3}% ETA {eta_precise} {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );

    // Warm-up: the smallest frame with rays of each pipeline and thread mode, untimed.
    let warm_row = plan.rows.iter().copied().find(|&r| r > 0).unwrap_or(0);
    for threads in Threads::BOTH {
        for pipeline in Pipeline::ALL {
            bar.set_message(format!("warm-up {} {}", pipeline.name(), threads.label()));
            time_frame(workload, pipeline, threads, TABLES[0].sr, plan.size(&TABLES[0], warm_row))?;
        }
    }

    let mut timings: HashMap<FrameKey, Vec<Timing>> = HashMap::new();
    for rep in 0..plan.reps {
        for key in &frames {
            let table = &TABLES[key.table];
            let size = plan.size(table, key.row);
            bar.set_message(format!(
                "rep {}/{} table {} {}x{} {} {}",
                rep + 1,
                plan.reps,
                table.number,
                size.0,
                size.1,
                key.pipeline.name(),
                key.threads.label()
            ));
            let t = time_frame(workload, key.pipeline, key.threads, table.sr, size)?;
            timings.entry(*key).or_default().push(t);
            bar.inc(weight(key));
        }
        if !drawn {
            eprintln!(
                "repetition {}/{} done after {:.0} s",
                rep + 1,
                plan.reps,
                voxcast_core::system_clock() - started
            );
        }
    }
    let summaries = frames
        .iter()
        .map(|k| summarise(*k, plan.size(&TABLES[k.table], k.row), &timings[k]))
        .collect::<anyhow::Result<Vec<_>>>()?;

    let mut groups = Vec::new();
    for table in 0..TABLES.len() {
        for threads in Threads::BOTH {
            groups.extend(fit_group(&summaries, table, threads));
        }
    }
    let pooled = Threads::BOTH.into_iter().filter_map(|t| fit_pooled(&summaries, &groups, t)).collect();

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

    let cpu = (0..TABLES.len()).filter_map(|t| fit_cpu(&summaries, t)).collect();
    let (counter_checks, counter_failures) = check_counters(&summaries, workload.volume.voxel_count() as u64);
    Ok(Results {
        machine,
        volume: workload.description(),
        volume_short: workload.short_name(),
        volume_dims: workload.volume.dims(),
        plan: plan.clone(),
        quick: opts.quick,
        command: opts.command.clone(),
        summaries,
        groups,
        pooled,
        cpu,
        memory,
        counter_failures,
        counter_checks,
        elapsed_s: voxcast_core::system_clock() - started,
        load_end: crate::machine::load_average(),
    })
}

/// Checks the counters the model uses: for every frame `samples = skipped + composited` and none
/// leapt (empty-space skipping is off),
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
            "table {} row {} {} {}",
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

/// The image of the evaluation, like the paper's Figure 16: the workload rendered by the fused
/// pipeline (left) and Levoy's (right) at 384 x 384, SR 0.5, with the measured frames' settings,
/// as PNG bytes.
pub fn figure_16(workload: &Workload) -> anyhow::Result<Vec<u8>> {
    const SIDE: u32 = 384;
    let mut both = vec![0u8; (2 * SIDE * SIDE * 4) as usize];
    for (i, pipeline) in [Pipeline::Fused, Pipeline::Levoy].into_iter().enumerate() {
        let s = crate::measure::settings(pipeline, Threads::All, 0.5, SIDE, SIDE);
        let frame = voxcast_core::Prepared::new(&workload.volume, &workload.transfer, &workload.camera, &s)?
            .render(None, voxcast_core::system_clock)?;
        for (y, row) in frame.image.rgba.chunks_exact((SIDE * 4) as usize).enumerate() {
            let at = ((y as u32 * 2 * SIDE + i as u32 * SIDE) * 4) as usize;
            both[at..at + row.len()].copy_from_slice(row);
        }
    }
    let mut png = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut png),
        &both,
        2 * SIDE,
        SIDE,
        image::ExtendedColorType::Rgba8,
    )?;
    Ok(png)
}

/// The 256^3 RGBO bytes the paper quotes (section 6): 4 bytes a voxel.
pub const PAPER_CUBE_RGBO_BYTES: u64 = 256 * 256 * 256 * 4;
