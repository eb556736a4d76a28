//! Timing frames of both pipelines over the paper's image sizes, with repetitions and medians.

use crate::config::{Run, Threads};
use crate::paper::{PaperTable, TABLES};
use crate::workload::Workload;
use voxcast_core::{Pipeline, Prepared, RenderStats, system_clock};

/// What to measure.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// Indices into the paper's 16 rows.
    pub rows: Vec<usize>,
    /// Each image side is the paper's times this (1 for the real run), rounded.
    pub side_scale: f64,
    /// Timed repetitions of every frame (each after one untimed warm-up pass over the plan's
    /// smallest frames).
    pub reps: usize,
    /// The configurations measured (each with its own thread modes, [`Run::threads`]).
    pub runs: Vec<Run>,
    /// The rows run A measures (a subset of `rows`: without early termination or the SIMD
    /// path its frames cost about ten times run B's, and the full run must fit in ~20 minutes on
    /// a loaded 2-core machine).
    pub paper_rows: Vec<usize>,
}

impl Plan {
    /// The paper's 16 sizes, `reps` repetitions.
    #[must_use]
    pub fn full(reps: usize) -> Self {
        Self {
            rows: (0..16).collect(),
            side_scale: 1.0,
            reps,
            runs: Run::ALL.to_vec(),
            paper_rows: vec![0, 2, 4, 6, 8, 10, 12, 14, 15],
        }
    }

    /// Six of the sizes (with both tables' 400 x 400 rows, which the SR sweep and Figure 16 use)
    /// at a fifth of the side (a 25th of the work), three repetitions
    /// (enough for the bootstrap to run; not enough to quote).
    #[must_use]
    pub fn quick() -> Self {
        let rows = vec![0, 2, 5, 8, 12, 15];
        Self { paper_rows: rows.clone(), rows, side_scale: 0.2, reps: 3, runs: Run::ALL.to_vec() }
    }

    /// The image size of `row` of `table` under this plan (0 x 0 stays 0 x 0).
    #[must_use]
    pub fn size(&self, table: &PaperTable, row: usize) -> (u32, u32) {
        let r = &table.rows[row];
        let scale = |v: u32| if v == 0 { 0 } else { ((f64::from(v) * self.side_scale).round() as u32).max(1) };
        (scale(r.x), scale(r.y))
    }

    /// Relative cost of one frame, for the progress bar's estimate: proportional to the samples
    /// (`X*Y/SR`) plus a constant for set-up and T1.
    #[must_use]
    pub fn weight(&self, table: &PaperTable, row: usize) -> u64 {
        let (x, y) = self.size(table, row);
        (f64::from(x) * f64::from(y) / f64::from(table.sr) / 1000.0) as u64 + 20
    }

    /// Every frame of one repetition, in the order measured: tables, then thread modes, then
    /// sizes, then runs, both pipelines back to back, so that the two pipelines and the two runs
    /// of one size see the same machine load.
    #[must_use]
    pub fn frames(&self) -> Vec<FrameKey> {
        let mut out = Vec::new();
        for table in 0..TABLES.len() {
            for threads in Threads::BOTH {
                for &row in &self.rows {
                    for &run in self.runs.iter().filter(|r| r.threads().contains(&threads)) {
                        if run == Run::Paper && !self.paper_rows.contains(&row) {
                            continue;
                        }
                        for pipeline in Pipeline::ALL {
                            out.push(FrameKey { run, table, row, threads, pipeline });
                        }
                    }
                }
            }
        }
        out
    }
}

/// One frame of the plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FrameKey {
    pub run: Run,
    /// Index into [`TABLES`].
    pub table: usize,
    /// Index into the table's rows.
    pub row: usize,
    pub threads: Threads,
    pub pipeline: Pipeline,
}

/// One timed frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// Wall time of set-up (camera, lookup table, shader), T1 (Levoy) and ray casting.
    pub total_s: f64,
    /// T1: the RGBO build inside this frame (Levoy; 0 for the fused pipeline).
    pub t1_s: f64,
    /// Ray casting alone.
    pub ray_s: f64,
    /// Seconds this process's threads spent runnable but waiting for a CPU during the frame
    /// (`/proc/self/task/*/schedstat`): time taken by other load on the machine. `None` off Linux.
    pub wait_s: Option<f64>,
    /// Seconds this process's threads ran on a CPU during the frame (`schedstat`, first field):
    /// for a single-threaded frame, its time on an otherwise idle machine. `None` off Linux.
    pub cpu_s: Option<f64>,
    pub stats: RenderStats,
}

/// Time on a CPU and run-queue wait of every thread of this process so far, nanoseconds (Linux
/// `/proc/self/task/*/schedstat`, first and second fields), or `None` where unavailable.
#[must_use]
pub fn schedstat_ns() -> Option<(u64, u64)> {
    let (mut cpu, mut wait) = (0, 0);
    for task in std::fs::read_dir("/proc/self/task").ok()?.flatten() {
        let stat = std::fs::read_to_string(task.path().join("schedstat")).ok()?;
        let mut fields = stat.split_whitespace().map(str::parse::<u64>);
        cpu += fields.next()?.ok()?;
        wait += fields.next()?.ok()?;
    }
    Some((cpu, wait))
}

/// Renders and times one frame. A 0 x 0 size casts no rays: it times the set-up and, for Levoy's
/// pipeline, the RGBO build (T1) alone.
pub fn time_frame(
    workload: &Workload,
    run: Run,
    pipeline: Pipeline,
    threads: Threads,
    step: f32,
    (width, height): (u32, u32),
) -> anyhow::Result<Timing> {
    let cast = width > 0 && height > 0;
    let s = run.settings(pipeline, threads, step, width.max(1), height.max(1));
    let tf = workload.transfer_for(run);
    let sched = schedstat_ns();
    let started = system_clock();
    let prepared = Prepared::new(&workload.volume, &tf, &workload.camera, &s)?;
    let stats = if cast {
        prepared.render(None, system_clock)?.stats
    } else if pipeline == Pipeline::Levoy {
        let rgbo = prepared.build_rgbo(system_clock);
        RenderStats {
            rgbo_built: true,
            rgbo_build_seconds: rgbo.build_seconds,
            voxels_classified: rgbo.voxels_classified,
            voxels_shaded: rgbo.voxels_shaded,
            intermediate_bytes: rgbo.byte_size() as u64,
            ..RenderStats::default()
        }
    } else {
        RenderStats::default()
    };
    let total_s = system_clock() - started;
    let delta = sched.zip(schedstat_ns()).map(|(a, b)| (b.0.saturating_sub(a.0), b.1.saturating_sub(a.1)));
    Ok(Timing {
        total_s,
        t1_s: stats.rgbo_build_seconds,
        ray_s: stats.render_seconds,
        wait_s: delta.map(|d| d.1 as f64 * 1e-9),
        cpu_s: delta.map(|d| d.0 as f64 * 1e-9),
        stats,
    })
}

/// The repetitions of one frame reduced to medians (the repetitions kept for the bootstrap).
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub key: FrameKey,
    pub width: u32,
    pub height: u32,
    /// `X * Y / SR` of the size actually rendered.
    pub units: f64,
    pub reps: usize,
    pub median_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    pub t1_median_s: f64,
    pub ray_median_s: f64,
    /// Median over repetitions of run-queue wait per second of wall time (0 on an idle machine;
    /// up to the thread count), or NaN where unknown.
    pub wait_ratio_median: f64,
    /// Median on-CPU seconds (all threads summed), or NaN where unknown.
    pub cpu_median_s: f64,
    /// Counters: identical in every repetition (checked).
    pub stats: RenderStats,
    /// Every repetition's wall time, in the order measured.
    pub totals: Vec<f64>,
    /// Every repetition's T1 (0 for the fused pipeline).
    pub t1s: Vec<f64>,
}

/// Median of a non-empty list.
///
/// # Panics
/// If `v` is empty or holds a NaN.
#[must_use]
pub fn median(v: &[f64]) -> f64 {
    assert!(!v.is_empty(), "median of nothing");
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).expect("no NaN timings"));
    let n = s.len();
    if n % 2 == 1 { s[n / 2] } else { 0.5 * (s[n / 2 - 1] + s[n / 2]) }
}

/// Counters without the times, for comparing repetitions and thread counts.
#[must_use]
pub fn counters(s: &RenderStats) -> RenderStats {
    RenderStats { rgbo_build_seconds: 0.0, render_seconds: 0.0, ..*s }
}

/// Reduces the timings of one frame. Errors if the counters differ between repetitions (they
/// are exact and deterministic, so that would be a bug in the core).
pub fn summarise(key: FrameKey, size: (u32, u32), timings: &[Timing]) -> anyhow::Result<Summary> {
    let first = timings.first().ok_or_else(|| anyhow::anyhow!("no timings for {key:?}"))?;
    if let Some(t) = timings.iter().find(|t| counters(&t.stats) != counters(&first.stats)) {
        anyhow::bail!("counters differ between repetitions of {key:?}: {:?} vs {:?}", first.stats, t.stats);
    }
    let pick = |f: fn(&Timing) -> f64| timings.iter().map(f).collect::<Vec<_>>();
    let total = pick(|t| t.total_s);
    let table = &TABLES[key.table];
    Ok(Summary {
        key,
        width: size.0,
        height: size.1,
        units: f64::from(size.0) * f64::from(size.1) / f64::from(table.sr),
        reps: timings.len(),
        median_s: median(&total),
        min_s: total.iter().copied().fold(f64::INFINITY, f64::min),
        max_s: total.iter().copied().fold(0.0, f64::max),
        t1_median_s: median(&pick(|t| t.t1_s)),
        ray_median_s: median(&pick(|t| t.ray_s)),
        wait_ratio_median: if timings.iter().all(|t| t.wait_s.is_some()) {
            median(&pick(|t| t.wait_s.unwrap_or(0.0) / t.total_s.max(1e-9)))
        } else {
            f64::NAN
        },
        cpu_median_s: if timings.iter().all(|t| t.cpu_s.is_some()) {
            median(&pick(|t| t.cpu_s.unwrap_or(0.0)))
        } else {
            f64::NAN
        },
        stats: counters(&first.stats),
        totals: total,
        t1s: pick(|t| t.t1_s),
    })
}
