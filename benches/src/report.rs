//! The Markdown report and the CSV of a run. Findings are worded by [`crate::prose`] from the
//! numbers they are about; this module lays out tables and calls it.

use crate::comparison::{ModelKind, predict_sweep};
use crate::config::{Run, Threads};
use crate::measure::Summary;
use crate::mechanism::{KernelCosts, OpsPerSample, case3_budget, ops_per_sample, rebuild};
use crate::model::{Case, GroupFit};
use crate::paper::TABLES;
use crate::prose::{self, interval, share, sig};
use crate::reproduction::{FIGURE_14, FIGURE_15, FIGURE_16, PAPER_CUBE_RGBO_BYTES, Results, SWEEP_SRS};
use crate::uncertainty::{GroupUncertainty, relative_change};
use std::fmt::Write as _;
use voxcast_core::{Pipeline, SimdPath};

/// Seconds as milliseconds, about three significant figures.
#[must_use]
pub fn ms(s: f64) -> String {
    let v = s * 1e3;
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// Seconds per sample as nanoseconds.
#[must_use]
pub fn ns(s: f64) -> String {
    format!("{:.2}", s * 1e9)
}

fn pct(e: f64) -> String {
    if e.is_finite() { format!("{:+.1} %", e * 100.0) } else { "–".to_owned() }
}

/// An integer with thousands separators.
#[must_use]
pub fn thousands(v: u64) -> String {
    let s = v.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn mib(bytes: u64) -> String {
    format!("{} B ({:.2} MiB)", thousands(bytes), bytes as f64 / (1024.0 * 1024.0))
}

fn summary(r: &Results, run: Run, table: usize, row: usize, threads: Threads, p: Pipeline) -> Option<&Summary> {
    r.summaries.iter().find(|s| {
        s.key.run == run && s.key.table == table && s.key.row == row && s.key.threads == threads && s.key.pipeline == p
    })
}

/// "case 1 (T2 < T3)".
#[must_use]
pub fn case_text(case: Case) -> String {
    format!("case {} ({})", case.number(), case.relation())
}

/// The worst relative error of the per-table model over every group, with where.
#[must_use]
pub fn worst_error(r: &Results) -> Option<(f64, &GroupFit)> {
    r.groups.iter().map(|g| (g.worst_error(), g)).max_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
}

fn group_name(g: &GroupFit) -> String {
    format!("{}, Table {} (SR {}), {}", g.run.label(), TABLES[g.table].number, TABLES[g.table].sr, g.threads.label())
}

/// The crossover as "X·Y/SR ≈ 480k [430k, 540k] (square side 310 [290, 330] px)" or why none.
fn crossover_text(g: &GroupFit, u: &GroupUncertainty) -> String {
    let sr = f64::from(TABLES[g.table].sr);
    match g.crossover {
        Some(_) if u.crossing_share > 0.0 => {
            let side = |v: f64| (v * sr).sqrt();
            format!(
                "{}k [{}k, {}k]; side {} [{}, {}] px; crossing in {} of draws",
                sig(u.crossover.point / 1e3),
                sig(u.crossover.lo / 1e3),
                sig(u.crossover.hi / 1e3),
                sig(side(u.crossover.point)),
                sig(side(u.crossover.lo)),
                sig(side(u.crossover.hi)),
                share(u.crossing_share)
            )
        }
        _ => format!("none (fused cheaper per unit); a crossing in {} of draws", share(u.crossing_share)),
    }
}

fn ops(r: &Results, run: Run, table: usize, p: Pipeline) -> Option<OpsPerSample> {
    let last = *r.plan.rows.iter().max()?;
    summary(r, run, table, last, Threads::Single, p).map(|s| ops_per_sample(p, &s.stats, run.eq1()))
}

fn kernels_at(r: &Results, table: usize) -> Option<&KernelCosts> {
    r.kernels.iter().find(|(sr, _)| *sr == TABLES[table].sr).map(|(_, k)| k)
}

/// The Markdown report.
#[must_use]
pub fn markdown(r: &Results) -> String {
    let mut o = String::new();
    header(&mut o, r);
    summary_section(&mut o, r);
    departures(&mut o, r);
    for ti in 0..TABLES.len() {
        side_by_side(&mut o, r, ti);
    }
    sr_effect(&mut o, r);
    model_section(&mut o, r);
    mechanism_section(&mut o, r);
    figures_section(&mut o, r);
    memory_section(&mut o, r);
    counters_section(&mut o, r);
    let _ = writeln!(
        o,
        "## Reproduce\n\n```\ncargo run --release -p voxcast-benches --bin reproduce              # this report (this run: {:.0} s)\n\
         cargo run --release -p voxcast-benches --bin reproduce -- --quick --out /tmp/quick   # under a minute\n```\n\n\
         Options: `--reps N`, `--out DIR`, `--volume auto|mri|phantom`, `--data DIR` (default `../shared/data` or \
         `$VOXCAST_DATA`). The program says on its first line which volume it used.",
        r.elapsed_s
    );
    o
}

/// The SIMD path a run's frames take on this machine (forced, or detected at run time).
fn run_simd_path(run: Run) -> SimdPath {
    run.settings(Pipeline::Fused, Threads::Single, 0.5, 1, 1).simd_path.unwrap_or_else(SimdPath::detect)
}

/// A run's sample path, e.g. "scalar loop" or "avx2, 8 lanes".
fn run_path(run: Run) -> String {
    prose::sample_path(run.settings(Pipeline::Fused, Threads::Single, 0.5, 1, 1).simd, run_simd_path(run))
}

fn header(o: &mut String, r: &Results) {
    let m = &r.machine;
    let _ = writeln!(o, "# Reproduction of Zuffo & Lopes, section 5: Tables 1 and 2, Figures 14 to 16\n");
    if r.quick {
        let _ = writeln!(
            o,
            "> **Quick mode**: {} of the 16 sizes, image sides scaled by {}, {} repetition(s). A smoke test of the \
             program, not a measurement to quote.\n",
            r.plan.rows.len(),
            r.plan.side_scale,
            r.plan.reps
        );
    }
    let _ = writeln!(
        o,
        "Written by `{}` (with [the CSV](paper-reproduction.csv), [Figure 14]({FIGURE_14}), [Figure 15]({FIGURE_15}) and \
         [Figure 16]({FIGURE_16}); all are replaced together at the end of a run). Do not edit by hand: every finding \
         below is worded by the program from the numbers next to it (`voxcast_benches::prose`).\n",
        r.command
    );
    let _ = writeln!(o, "| | |\n|---|---|");
    let _ = writeln!(
        o,
        "| machine | {} ({} logical CPUs; \"all threads\" = rayon's pool of {}) |",
        m.cpu, m.logical_cpus, m.rayon_threads
    );
    let _ = writeln!(o, "| system | {}, {} |", m.os, m.rustc);
    let _ = writeln!(o, "| commit | `{}` (`git rev-parse HEAD` when the run started) |", m.commit);
    let _ = writeln!(o, "| date | {} UTC; the run took {:.0} s |", m.date_utc, r.elapsed_s);
    let waits = |t: Threads| {
        let v: Vec<f64> = r
            .summaries
            .iter()
            .filter(|s| s.key.threads == t && s.stats.samples > 0 && s.wait_ratio_median.is_finite())
            .map(|s| s.wait_ratio_median)
            .collect();
        if v.is_empty() { "unknown".to_owned() } else { format!("{:.1} %", 100.0 * crate::measure::median(&v)) }
    };
    let _ = writeln!(
        o,
        "| load | a shared 2-core machine: load averages (1, 5, 15 min) {} at the start, {} after each repetition, {} at \
         the end; median run-queue wait (time this process was runnable but waited for a CPU, per second of frame \
         time) {} with 1 thread, {} with all threads |",
        m.load_start.as_deref().unwrap_or("unknown"),
        r.load_during
            .iter()
            .map(|l| l.split_whitespace().next().unwrap_or("?").to_owned())
            .collect::<Vec<_>>()
            .join(", "),
        r.load_end.as_deref().unwrap_or("unknown"),
        waits(Threads::Single),
        waits(Threads::All)
    );
    let _ = writeln!(o, "| volume | {} |", r.volume);
    let _ = writeln!(
        o,
        "| eq. 1 (run A) | opacity x min(1, \\|∇f\\| / {:.4}), the reference being the median central-difference gradient \
         (normalised value per voxel) of the voxels the transfer function makes visible |",
        r.gradient_reference
    );
    let _ = writeln!(
        o,
        "| view | `OrbitCamera::default()`: perspective, 30° vertical field of view, azimuth 30°, elevation 20°, zoom 1 (the \
         head's bounding sphere fills the image with a 10 % margin) |"
    );
    for run in &r.plan.runs {
        let s = run.settings(Pipeline::Fused, Threads::Single, 0.5, 1, 1);
        let _ = writeln!(
            o,
            "| {} | sample path: **{}** (`RenderSettings::simd = {}`); reconstruction `{:?}`; early ray termination at \
             opacity {}{}; empty-space skipping {}; eq. 1 {}; section 3.2's skip of samples of opacity 0 in both \
             pipelines; Blinn-Phong headlight; RGBO 4 x u8; threads: {} |",
            run.label(),
            run_path(*run),
            s.simd,
            s.reconstruction,
            s.early_termination,
            if s.early_termination >= 1.0 { " (i.e. off: a ray stops only at exactly full opacity)" } else { "" },
            if s.empty_space_skipping { "on" } else { "off" },
            if run.eq1() { "on, both pipelines" } else { "off" },
            run.threads().iter().map(|t| t.label()).collect::<Vec<_>>().join(" and ")
        );
    }
    let _ = writeln!(
        o,
        "| plan | {} sizes x 2 tables x 2 pipelines; run A on 1 thread at {} of them (rows {}: its frames cost several \
         times run B's), run B on 1 and all threads at all; plus an SR sweep \
         ({} at one size, 1 thread, both runs); {} repetition(s) of every frame after an untimed warm-up, interleaved \
         (every frame once, then again), the two pipelines and the two runs of a size back to back so that other \
         users' load falls on all of them; points are medians, intervals bootstrap 95 % over the repetitions |",
        r.plan.rows.len(),
        r.plan.paper_rows.len(),
        r.plan.paper_rows.iter().map(ToString::to_string).collect::<Vec<_>>().join(", "),
        SWEEP_SRS.iter().map(|s| format!("SR {s}")).collect::<Vec<_>>().join(", "),
        r.plan.reps
    );
    let _ = writeln!(
        o,
        "| times | wall time of one frame: set-up (camera, lookup table, shader), Levoy's RGBO build (T1) and ray casting. \
         The 0 x 0 row casts no rays: Levoy's is set-up + T1, the fused pipeline's set-up alone |\n"
    );
}

fn summary_section(o: &mut String, r: &Results) {
    let _ = writeln!(o, "## Summary\n");
    let _ = writeln!(
        o,
        "Model (eq. 7 to 11), fitted per run, table and thread mode: `T_Levoy = T1 + N_Levoy·T2`, `T_New = N_fused·T3`, \
         with `N` the exact sample counter of each frame, T1 the measured RGBO build (median over the group's Levoy \
         frames), T2 and T3 least-squares slopes through the origin. Brackets: bootstrap 95 % intervals ({} draws; \
         every frame's repetitions resampled, the model refitted). Case 2 is taken as |T2 − T3| within {} % of their \
         mean. The paper's T2, T3 are per X·Y/SR unit (it has no sample counts); ours per unit are `T·r̄`, r̄ the \
         measured samples per unit.\n",
        crate::bootstrap::RESAMPLES,
        crate::model::EQUAL_WITHIN * 100.0
    );
    let _ = writeln!(
        o,
        "| | T1 (ms) | T2 (ns/sample) | T3 (ns/sample) | T2/T3 | T2·r̄, T3·r̄ (µs/unit) | r̄ Levoy, fused | case (bootstrap share) | crossover X·Y/SR |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|");
    for (ti, table) in TABLES.iter().enumerate() {
        let pf = table.fit();
        let pc = crate::model::decide_case(pf.t2_per_unit, pf.t3_per_unit);
        let _ = writeln!(
            o,
            "| paper, Table {} (SR {}), SGI Indigo R4000 | {:.0} s | – | – | {:.2} (per unit) | {:.1}, {:.1} | – | {} | none |",
            table.number,
            table.sr,
            pf.t1_s,
            pf.t2_per_unit / pf.t3_per_unit,
            pf.t2_per_unit * 1e6,
            pf.t3_per_unit * 1e6,
            case_text(pc),
        );
        for (g, u) in r.groups.iter().zip(&r.uncertainty).filter(|(g, _)| g.table == ti) {
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} | {} | {:.2}, {:.2} | {:.1}, {:.1} | {} ({}) | {} |",
                group_name(g),
                interval(&u.t1, 1e3),
                interval(&u.t2, 1e9),
                interval(&u.t3, 1e9),
                interval(&u.t2_over_t3, 1.0),
                g.t2.value * g.rbar_levoy * 1e6,
                g.t3.value * g.rbar_fused * 1e6,
                g.rbar_levoy,
                g.rbar_fused,
                case_text(g.case),
                share(u.share(g.case)),
                crossover_text(g, u),
            );
        }
    }
    let _ = writeln!(o, "\nFindings, group by group (each sentence is computed from the row above it):\n");
    for (g, u) in r.groups.iter().zip(&r.uncertainty) {
        let x = g.crossover.map(|_| (&u.crossover, u.crossing_share)).filter(|_| u.crossing_share > 0.0);
        let _ = writeln!(
            o,
            "- **{}**: {}; {}.",
            group_name(g),
            prose::verdict(g.case, u),
            prose::crossover_against_rows(x, &u.rows).trim_end_matches('.')
        );
    }
    let _ = writeln!(o, "\nThe paper found case 3 (T2 > T3) on the SGI Indigo R4000 in both tables.\n");
}

fn departures(o: &mut String, r: &Results) {
    let [sx, sy, sz] = r.spacing;
    let lanes = run_simd_path(Run::Today).lanes();
    let _ = writeln!(o, "## Departures from the paper\n");
    let _ = writeln!(
        o,
        "Run A removes every departure the core can remove; run B is today's default path. \"Expected effect\" is the \
         direction we expect before measuring; the sections below measure what can be measured.\n"
    );
    let _ = writeln!(o, "| | the paper | here | expected effect | runs |\n|---|---|---|---|---|");
    let rows: Vec<[String; 5]> = vec![
        [
            "data".into(),
            "Hoffman's 128x128x60 MRI head (Iowa), voxel size not given".into(),
            format!(
                "{}x{}x{} voxels of {sx:.2} x {sy:.2} x {sz:.2} (mm for the MRI head: chris_t1, 188x256x190 at 0.88 \
                 mm, box-prefiltered and resampled over the same box, so each axis keeps its extent); see the volume row",
                r.volume_dims[0], r.volume_dims[1], r.volume_dims[2]
            ),
            "same voxel count, so the same T1 work; a different head changes how many samples are visible (r̄ and \
             the visible share), hence T2 and T3; the anisotropic voxels (2.2x thicker along z than x) put fewer \
             samples per voxel along z"
                .into(),
            "A, B".into(),
        ],
        [
            "SR unit".into(),
            "SR in voxels".into(),
            format!("SR in voxels of the smallest spacing ({sx:.2}), marched in world units"),
            "the same number of samples per unit length along the finest axis; fewer per voxel along the coarse axes"
                .into(),
            "A, B".into(),
        ],
        [
            "transfer function".into(),
            "not given; Figure 16 shows a skin surface".into(),
            r.transfer_name.clone(),
            "decides the visible share, which decides how often the fused pipeline pays gradient and shading".into(),
            "A, B (the same function)".into(),
        ],
        [
            "eq. 1 (gradient opacity)".into(),
            "on in Levoy's pipeline; the proposed pipeline classifies \"equal to Levoy's approach\"".into(),
            "run A: on in both pipelines; run B: off".into(),
            "lowers opacities, so fewer composited samples and more rays reaching the far side; the fused \
             pipeline pays one more lookup and a power per gradient"
                .into(),
            "A on, B off".into(),
        ],
        [
            "early ray termination".into(),
            "not used (the model counts every sample of every ray)".into(),
            "run A: off (opacity 1.0); run B: at 0.99 (the default)".into(),
            "fewer samples; with the exact counters the model still holds per sample taken".into(),
            "A off, B on".into(),
        ],
        [
            "empty-space skipping".into(),
            "not used (named as possible)".into(),
            "run A: off; run B: on (the default macrocell walk)".into(),
            "fewer samples, mostly transparent ones, so the remaining samples are dearer on average".into(),
            "A off, B on".into(),
        ],
        [
            "section 3.2 skip".into(),
            "in both implementations".into(),
            "threshold 0 in both pipelines (samples of classified opacity 0 skip the rest)".into(),
            "the lerps actually done fall far below 28 and 15 (see the mechanism)".into(),
            "A, B".into(),
        ],
        [
            "sample path".into(),
            "scalar C".into(),
            format!("run A: {}; run B: {}", run_path(Run::Paper), run_path(Run::Today)),
            format!(
                "{lanes} lanes issue the gathers of {lanes} samples before the first test: fewer stalls, same operations"
            ),
            format!("A scalar, B {lanes} lanes"),
        ],
        [
            "threads".into(),
            "one (sequential)".into(),
            "run A: 1; run B: 1 and all".into(),
            "all threads divide the ray casting and T1; set-up stays serial".into(),
            "A 1, B both".into(),
        ],
        [
            "storage".into(),
            "one byte per channel (section 6)".into(),
            "RGBO 4 x u8, premultiplied".into(),
            "none on time against the paper; faint opacities quantise".into(),
            "A, B".into(),
        ],
        [
            "lerp counts".into(),
            "15 for value + gradient".into(),
            "12 (7 for the value, keeping the x-edge and face intermediates, + 5 for eq. 6)".into(),
            "the fused sample is cheaper than the paper's by 3 lerps when visible".into(),
            "A, B".into(),
        ],
        [
            "machine".into(),
            "SGI Indigo R4000, 1993 C compiler".into(),
            r.machine.cpu.clone(),
            "memory and arithmetic costs in a different ratio: the case can change (it is the question)".into(),
            "A, B".into(),
        ],
        [
            "Figure 16".into(),
            "one image of the proposed pipeline".into(),
            "both pipelines at the timed 400 x 400 rows of run A, their difference, PSNR and SSIM".into(),
            "–".into(),
            "A".into(),
        ],
    ];
    for row in rows {
        let _ = writeln!(o, "| {} |", row.join(" | "));
    }
    let _ = writeln!(o);
}

fn side_by_side(o: &mut String, r: &Results, ti: usize) {
    let table = &TABLES[ti];
    let _ = writeln!(o, "## Table {} (SR = {}) side by side with the paper\n", table.number, table.sr);
    let _ = writeln!(
        o,
        "The paper's seconds next to our milliseconds (medians; L/N = T_Levoy / T_New with its bootstrap 95 % interval; \
         above 1: the fused pipeline is faster).\n"
    );
    let mut head = "| X·Y/SR ·10³ | paper T_Levoy (s) | T_New (s) | L/N | ours X x Y |".to_owned();
    let mut sep = "|---|---|---|---|---|".to_owned();
    let groups: Vec<(Run, Threads)> =
        r.plan.runs.iter().flat_map(|&run| run.threads().into_iter().map(move |t| (run, t))).collect();
    for (run, t) in &groups {
        let tag = if *run == Run::Paper { "A" } else { "B" };
        let th = if *t == Threads::Single { "1 thr" } else { "all" };
        let _ = write!(head, " {tag} {th}: T_Levoy (ms) | T_New (ms) | L/N |");
        sep.push_str("---|---|---|");
    }
    let _ = writeln!(o, "{head}\n{sep}");
    for &row in &r.plan.rows {
        let p = &table.rows[row];
        let size = r.plan.size(table, row);
        let mut line = format!(
            "| {} | {} | {} | {:.2} | {} x {} |",
            p.units_k,
            p.levoy_s,
            p.new_s,
            p.levoy_s / p.new_s,
            size.0,
            size.1
        );
        for &(run, t) in &groups {
            let l = summary(r, run, ti, row, t, Pipeline::Levoy);
            let f = summary(r, run, ti, row, t, Pipeline::Fused);
            let ratio = r.group(run, ti, t).and_then(|(_, u)| u.rows.iter().find(|x| x.row == row)).map_or_else(
                || match (l, f) {
                    (Some(l), Some(f)) => format!("{:.0} (T1 alone)", l.median_s / f.median_s.max(1e-12)),
                    _ => "–".to_owned(),
                },
                |x| format!("{:.2} [{:.2}, {:.2}]", x.ratio.point, x.ratio.lo, x.ratio.hi),
            );
            let _ = write!(
                line,
                " {} | {} | {} |",
                l.map_or("–".to_owned(), |s| ms(s.median_s)),
                f.map_or("–".to_owned(), |s| ms(s.median_s)),
                ratio
            );
        }
        let _ = writeln!(o, "{line}");
    }
    let _ = writeln!(o);
}

fn sr_effect(o: &mut String, r: &Results) {
    let _ = writeln!(o, "## The SR effect\n");
    let (p1, p2) = (TABLES[0].fit(), TABLES[1].fit());
    let _ = writeln!(
        o,
        "In the paper, from SR 0.2 to 0.8 the cost per X·Y/SR unit of Levoy's ray casting goes from {:.1} to {:.1} µs \
         (x{:.2}) and the proposed pipeline's from {:.1} to {:.1} µs (x{:.2}); T2/T3 per unit goes from {:.2} to {:.2}. \
         The paper explains the SR dependence by \"more opacity and shading calculations are needed when the sampling \
         rate is smaller\", which would make the smaller SR dearer per unit, the opposite of its own tables. Here, per \
         sample (bootstrap 95 % intervals of the change; draws of the two tables paired):\n",
        p1.t2_per_unit * 1e6,
        p2.t2_per_unit * 1e6,
        p2.t2_per_unit / p1.t2_per_unit,
        p1.t3_per_unit * 1e6,
        p2.t3_per_unit * 1e6,
        p2.t3_per_unit / p1.t3_per_unit,
        p1.t2_per_unit / p1.t3_per_unit,
        p2.t2_per_unit / p2.t3_per_unit
    );
    let _ = writeln!(
        o,
        "| | T2 from SR 0.2 to 0.8 | T3 from SR 0.2 to 0.8 | T2/T3 at 0.2 | at 0.8 |\n|---|---|---|---|---|"
    );
    for &run in &r.plan.runs {
        for t in run.threads() {
            let (Some((g1, u1)), Some((g2, u2))) = (r.group(run, 0, t), r.group(run, 1, t)) else { continue };
            let c2 = relative_change(g1.t2.value, &u1.t2_draws, g2.t2.value, &u2.t2_draws);
            let c3 = relative_change(g1.t3.value, &u1.t3_draws, g2.t3.value, &u2.t3_draws);
            let _ = writeln!(
                o,
                "| {}, {} | {} | {} | {} | {} |",
                run.label(),
                t.label(),
                prose::change(&c2),
                prose::change(&c3),
                interval(&u1.t2_over_t3, 1.0),
                interval(&u2.t2_over_t3, 1.0)
            );
        }
    }
    let _ = writeln!(
        o,
        "\nWhy a per-sample cost can depend on SR at all, from the counters and kernels below: at SR 0.2 about five \
         consecutive samples fall in one cell (its eight corners stay in L1), at 0.8 about one, so a larger step pays \
         more new cache lines per sample; and the visible share per sample and the per-ray set-up spread over the ray's \
         samples differ between the tables (a ray at SR 0.8 has a quarter of the samples). The model comparison below \
         tests the per-ray explanation.\n"
    );
}

fn model_section(o: &mut String, r: &Results) {
    let _ = writeln!(o, "## The model tested and extended\n");
    let _ = writeln!(
        o,
        "Each pipeline's times over both tables at once (T1 subtracted for Levoy's), weighted least squares with weights \
         1/time² so residuals are relative. M0 is the paper's model as written: one T2 and one T3 whatever the SR. M1 \
         adds a cost per ray (`RenderStats::rays`: ray set-up). M2 gives each SR its own per-sample cost (what the \
         per-table fits of the Summary do). AICc = n ln(RSS/n) + 2k + 2k(k+1)/(n−k−1); the model kept is the one with \
         fewest parameters within 2 of the lowest AICc. \"LOO\": each row predicted from a fit without it; \
         \"small → large\": the larger half of each table's sizes predicted from a fit to the smaller half; \"SR 0.2 → \
         0.8\": M0 fitted to Table 1 alone predicting Table 2 (the paper's assumption). Within one table samples per ray \
         are almost constant, so M1 and M2 span nearly the same columns and fit the tables almost equally well; the SR \
         sweep (below), at SRs neither table has, separates them: M1 predicts it, M2 has no cost for those SRs.\n"
    );
    for c in &r.comparisons {
        let _ = writeln!(o, "### {}, {}\n", c.run.label(), c.threads.label());
        let _ = writeln!(
            o,
            "| pipeline | model | coefficients | RMS residual | worst | AICc | ΔAICc | LOO RMS | small → large RMS, worst | kept |\n\
             |---|---|---|---|---|---|---|---|---|---|"
        );
        for pc in &c.pipelines {
            let best = pc.fits.iter().map(|f| f.aicc).fold(f64::INFINITY, f64::min);
            for f in &pc.fits {
                let coefs = match f.kind {
                    ModelKind::M0 => format!("{} ns/sample", ns_se(&f.coefs[0])),
                    ModelKind::M1 => format!("{} ns/sample, {} ns/ray", ns_se(&f.coefs[0]), ns_se(&f.coefs[1])),
                    ModelKind::M2 => {
                        format!("{} (SR 0.2), {} (SR 0.8) ns/sample", ns_se(&f.coefs[0]), ns_se(&f.coefs[1]))
                    }
                };
                let _ = writeln!(
                    o,
                    "| {} | {} | {} | {:.1} % | {} | {:.1} | {:.1} | {:.1} % | {:.1} %, {} | {} |",
                    pc.pipeline.name(),
                    f.kind.name(),
                    coefs,
                    f.rms * 100.0,
                    pct(f.worst),
                    f.aicc,
                    f.aicc - best,
                    f.loo_rms * 100.0,
                    f.extrapolation_rms * 100.0,
                    pct(f.extrapolation_worst),
                    if f.kind == pc.kept { "**kept**" } else { "" }
                );
            }
        }
        for pc in &c.pipelines {
            let m0 = pc.fit(ModelKind::M0);
            let _ = writeln!(
                o,
                "\n- {}: kept {}. M0 fitted to SR 0.2 predicts SR 0.8 with RMS error {:.1} % (worst {}){}.",
                pc.pipeline.name(),
                pc.kept.short(),
                pc.cross_sr_rms * 100.0,
                pct(pc.cross_sr_worst),
                m0.map_or(String::new(), |m| format!(
                    "; fitted to both, its LOO error is {:.1} %, against {:.1} % for the model kept",
                    m.loo_rms * 100.0,
                    pc.fit(pc.kept).map_or(f64::NAN, |k| k.loo_rms) * 100.0
                ))
            );
        }
        let _ = writeln!(o);
        // The sweep: rows no model was fitted to.
        let sweep: Vec<_> = r.sweep.iter().filter(|p| p.run == c.run).collect();
        if c.threads == Threads::Single && !sweep.is_empty() {
            let _ = writeln!(
                o,
                "SR sweep at {} x {} (1 thread; not fitted): measured median [min, max] and each model's prediction. \
                 Levoy's predictions use the T1 of Table 1's fit.\n",
                sweep[0].width, sweep[0].height
            );
            let _ = writeln!(
                o,
                "| SR | pipeline | samples | rays | measured (ms) | M0 (error) | M1 (error) | M2 |\n|---|---|---|---|---|---|---|---|"
            );
            let mut errs = [Vec::new(), Vec::new()];
            for p in &sweep {
                let Some(pc) = c.pipelines.iter().find(|x| x.pipeline == p.pipeline) else { continue };
                let t1 = r.group(c.run, 0, Threads::Single).map_or(0.0, |(g, _)| g.t1);
                let cell = |k: ModelKind, slot: usize, errs: &mut [Vec<f64>; 2]| {
                    predict_sweep(pc, k, p, t1).map_or("–".to_owned(), |(pr, me)| {
                        let e = (pr - me) / me;
                        errs[slot].push(e);
                        format!("{} ({})", ms(pr), pct(e))
                    })
                };
                let m0 = cell(ModelKind::M0, 0, &mut errs);
                let m1 = cell(ModelKind::M1, 1, &mut errs);
                let _ = writeln!(
                    o,
                    "| {} | {} | {} | {} | {} [{}, {}] | {m0} | {m1} | no cost for this SR |",
                    p.sr,
                    p.pipeline.name(),
                    thousands(p.samples),
                    thousands(p.rays),
                    ms(p.median_s),
                    ms(p.min_s),
                    ms(p.max_s)
                );
            }
            let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt();
            let (e0, e1) = (rms(&errs[0]), rms(&errs[1]));
            let _ = writeln!(
                o,
                "\nOn the sweep M0's RMS error is {:.1} % and M1's {:.1} %: {}.\n",
                e0 * 100.0,
                e1 * 100.0,
                if e1 < 0.8 * e0 {
                    "the per-ray term predicts SRs it was not fitted to better than the paper's model"
                } else if e0 < 0.8 * e1 {
                    "the paper's single cost per sample predicts the unseen SRs better than the per-ray term"
                } else {
                    "neither predicts the unseen SRs clearly better (within a factor 0.8 of each other)"
                }
            );
        }
    }
}

fn ns_se(c: &crate::model::Coef) -> String {
    format!("{} ± {}", sig(c.value * 1e9), sig(2.0 * c.se * 1e9))
}

fn mechanism_section(o: &mut String, r: &Results) {
    let _ = writeln!(o, "## The mechanism\n");
    let _ = writeln!(
        o,
        "Operations per sample taken, from the exact counters of the largest frame of each table (1 thread; the \
         ratios hardly change with size), following the kernels in `core/src/pipeline/{{levoy,fused}}.rs`: Levoy's \
         sample gathers 8 RGBO texels and does 7 lerps for opacity, and 21 more for R, G, B only when visible; the fused \
         sample gathers 8 voxels, does 7 lerps and a table lookup, and only when visible 5 lerps for the eq. 6 gradient \
         (`sampling::lerp_counts`), eq. 1 (run A), shading and compositing. Levoy's classification, gradient and shading \
         happen per voxel in T1, not per sample.\n"
    );
    let _ = writeln!(
        o,
        "| run | SR | pipeline | gathers | lerps (paper; here with none skipped) | classifications | gradients | shadings | composites | samples skipped |\n\
         |---|---|---|---|---|---|---|---|---|---|"
    );
    let last = r.plan.rows.iter().copied().max().unwrap_or(0);
    for &run in &r.plan.runs {
        for (ti, t) in TABLES.iter().enumerate() {
            for p in [Pipeline::Levoy, Pipeline::Fused] {
                let (Some(x), Some(s)) = (ops(r, run, ti, p), summary(r, run, ti, last, Threads::Single, p)) else {
                    continue;
                };
                let _ = writeln!(
                    o,
                    "| {} | {} | {} | {:.0} | {:.2} ({}; {}) | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} % |",
                    if run == Run::Paper { "A" } else { "B" },
                    t.sr,
                    p.name(),
                    x.gathers,
                    x.lerps,
                    x.paper_lerps,
                    x.full_lerps,
                    x.classifications,
                    x.gradients,
                    x.shadings,
                    x.composites,
                    100.0 * s.stats.samples_skipped as f64 / s.stats.samples.max(1) as f64
                );
            }
        }
    }
    let _ = writeln!(o);
    for &run in &r.plan.runs {
        if let (Some(l), Some(f)) = (ops(r, run, 0, Pipeline::Levoy), ops(r, run, 0, Pipeline::Fused)) {
            let _ = writeln!(o, "- {}, SR 0.2: {}.", run.label(), prose::lerp_sentence(l.lerps, f.lerps));
        }
    }
    let _ = writeln!(o);
    if r.kernels.is_empty() {
        let _ = writeln!(o, "Kernel micro-timings need a u8 volume; not measured.\n");
        return;
    }
    let _ = writeln!(
        o,
        "Cost of each part on this machine (`voxcast_benches::mechanism::measure_kernels`: the core's own kernels on \
         this volume, one thread, positions along seeded straight walks at the table's step, median ns per call over \
         {} batches of {}; the criterion versions are in `benches/kernels/benches/kernels.rs`):\n",
        r.kernels[0].1.repeats, r.kernels[0].1.batch
    );
    let _ = writeln!(
        o,
        "| SR | fused value + classify (8 gathers, 7 lerps, lookup) | eq. 6 gradient (5 lerps) | eq. 1 | shade | composite | Levoy opacity (8 gathers, 7 lerps) | Levoy colour (21 lerps) |\n\
         |---|---|---|---|---|---|---|---|"
    );
    for (sr, k) in &r.kernels {
        let _ = writeln!(
            o,
            "| {sr} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
            k.fused_value_classify, k.gradient, k.eq1, k.shade, k.composite, k.levoy_opacity, k.levoy_colour
        );
    }
    let _ = writeln!(
        o,
        "\nT2 and T3 rebuilt from these parts and the operation counts (ns per sample; run A on the scalar loop is the \
         like-for-like one, the kernels being scalar too), against the fitted values; the remainder is the sample loop \
         itself (stepping, bookkeeping, stalls between dependent loads), which the parts do not contain:\n"
    );
    let _ = writeln!(
        o,
        "| run | SR | fused: value+classify, gradient(+eq. 1), shade, composite = sum | T3 fitted | remainder (loop) | Levoy: opacity, colour, composite = sum | T2 fitted | remainder (loop) |\n|---|---|---|---|---|---|---|---|"
    );
    let mut explain = Vec::new();
    for &run in &r.plan.runs {
        for (ti, table) in TABLES.iter().enumerate() {
            let (Some(k), Some(l), Some(f), Some((g, u))) = (
                kernels_at(r, ti),
                ops(r, run, ti, Pipeline::Levoy),
                ops(r, run, ti, Pipeline::Fused),
                r.group(run, ti, Threads::Single),
            ) else {
                continue;
            };
            let rb = rebuild(k, &l, &f, run.eq1());
            let _ = writeln!(
                o,
                "| {} | {} | {:.2}, {:.2}, {:.2}, {:.2} = **{:.2}** | {} | {} | {:.2}, {:.2}, {:.2} = **{:.2}** | {} | {} |",
                if run == Run::Paper { "A" } else { "B" },
                table.sr,
                rb.fused_parts[0],
                rb.fused_parts[1],
                rb.fused_parts[2],
                rb.fused_parts[3],
                rb.fused_ns,
                interval(&u.t3, 1e9),
                sig(g.t3.value * 1e9 - rb.fused_ns),
                rb.levoy_parts[0],
                rb.levoy_parts[1],
                rb.levoy_parts[2],
                rb.levoy_ns,
                interval(&u.t2, 1e9),
                sig(g.t2.value * 1e9 - rb.levoy_ns)
            );
            let grad_shade =
                k.gradient + if run.eq1() { k.eq1 } else { 0.0 } + k.shade * f.shadings / f.gradients.max(1e-12);
            let budget = case3_budget(g.t2.value * 1e9, g.t3.value * 1e9, &f, grad_shade);
            explain.push(why_case(run, ti, g, u, &l, &f, &rb, grad_shade, budget));
        }
    }
    let _ = writeln!(o, "\nWhy this case, from these numbers:\n");
    for e in explain {
        let _ = writeln!(o, "- {e}");
    }
    let _ = writeln!(
        o,
        "\nThe paper's argument (28 against 15 lerps) assumes every sample does all of its work. With section 3.2's \
         skip, which the paper itself applies, most samples of both pipelines stop after the first 7 lerps and the \
         table test, so what separates the pipelines is what a *visible* sample costs: Levoy's 21 colour lerps against \
         the fused gradient, eq. 1 and shading.\n"
    );
}

#[allow(clippy::too_many_arguments)]
fn why_case(
    run: Run,
    ti: usize,
    g: &GroupFit,
    u: &GroupUncertainty,
    l: &OpsPerSample,
    f: &OpsPerSample,
    rb: &crate::mechanism::Rebuilt,
    grad_shade: f64,
    budget: Option<f64>,
) -> String {
    let visible_fused = rb.fused_parts[1] + rb.fused_parts[2];
    let visible_levoy = rb.levoy_parts[1];
    let visible = if visible_fused > visible_levoy {
        "the fused pipeline's visible-only work is the dearer"
    } else {
        "Levoy's visible-only work is the dearer"
    };
    let always = if rb.fused_parts[0] > rb.levoy_parts[0] {
        "the fused pipeline's is the dearer"
    } else {
        "Levoy's is the dearer"
    };
    let (rem_f, rem_l) = (g.t3.value * 1e9 - rb.fused_ns, g.t2.value * 1e9 - rb.levoy_ns);
    let loops = if rem_f > rem_l { "the fused pipeline's is the larger" } else { "Levoy's is the larger" };
    let base = format!(
        "{} (SR {}), {}: a visible share of {:.1} % (fused) and {:.1} % (Levoy) of the samples. Per sample taken, the \
         visible-only work costs {:.2} ns in the fused pipeline (gradient{} and shading) and {:.2} ns in Levoy's (21 \
         colour lerps): {visible}; the always-paid part costs {:.2} ns (fused value + classify) and {:.2} ns (Levoy \
         opacity): {always}; the loop remainder not in the kernels is {} and {} ns: {loops}",
        run.label(),
        TABLES[ti].sr,
        prose::verdict(g.case, u),
        100.0 * f.gradients,
        100.0 * l.composites,
        visible_fused,
        if run.eq1() { ", eq. 1" } else { "" },
        visible_levoy,
        rb.fused_parts[0],
        rb.levoy_parts[0],
        sig(rem_f),
        sig(rem_l),
    );
    let tail = match (g.case, budget) {
        (Case::Three, _) => ". It is already the paper's case 3.".to_owned(),
        (_, Some(b)) => format!(
            ". For case 3 (T3 below T2 = {} ns) the gradient{} and shading of a visible fused sample would have to \
             cost under {} ns instead of {:.0} ns (x{:.2}), other costs unchanged; or the visible share would have to \
             fall",
            sig(g.t2.value * 1e9),
            if run.eq1() { ", eq. 1" } else { "" },
            sig(b),
            grad_shade,
            b / grad_shade
        ),
        (_, None) => format!(
            ". Case 3 cannot be reached by cheaper gradients and shading alone: even at no cost the rest of the fused \
             sample ({} ns, of which {} ns loop remainder) stays above T2 = {} ns; its loop, resampling or \
             classification would have to get cheaper",
            sig(g.t3.value * 1e9 - f.gradients * grad_shade),
            sig(rem_f),
            sig(g.t2.value * 1e9)
        ),
    };
    format!("{base}{tail}.").replace("..", ".")
}

fn figures_section(o: &mut String, r: &Results) {
    let _ = writeln!(o, "## Figures\n");
    let _ = writeln!(
        o,
        "In the manner of Figures 14 and 15, three panels that never put one set of numbers on the other's scale: (a) \
         our times (run A filled, run B hollow, 1 thread; medians, bars from the fastest to the slowest of the {} \
         repetitions, the per-table model as lines); (b) the paper's own seconds, on its own axis; (c) T_Levoy / T_New, \
         which has no unit and compares directly (bars: bootstrap 95 %).\n",
        r.plan.reps
    );
    let _ = writeln!(
        o,
        "![Figure 14 reproduced (SR = 0.2)]({FIGURE_14})\n\n![Figure 15 reproduced (SR = 0.8)]({FIGURE_15})\n"
    );
    let _ = writeln!(
        o,
        "Figure 16 as a comparison at the timed 400 x 400 rows of run A (rows: SR 0.2, then SR 0.8; columns: fused, \
         Levoy, |fused − Levoy| x 4):\n\n![Figure 16: fused, Levoy and their difference]({FIGURE_16})\n"
    );
    let _ = writeln!(
        o,
        "| SR | size | PSNR fused vs Levoy | SSIM | pixels differing by > 8 levels | largest difference | PSNR vs own SR {} render: fused, Levoy | SSIM vs own fine: fused, Levoy |\n|---|---|---|---|---|---|---|---|",
        crate::figure16::REFERENCE_SR
    );
    for c in &r.fig16 {
        let _ = writeln!(
            o,
            "| {} | {} x {} | {:.1} dB | {:.3} | {:.1} % | {} | {:.1} dB, {:.1} dB | {:.3}, {:.3} |",
            c.sr,
            c.width,
            c.height,
            c.psnr_db,
            c.ssim,
            100.0 * c.share_over_8,
            c.max_diff,
            c.psnr_vs_fine_db[0],
            c.psnr_vs_fine_db[1],
            c.ssim_vs_fine[0],
            c.ssim_vs_fine[1]
        );
    }
    let _ = writeln!(o);
    for c in &r.fig16 {
        let _ = writeln!(o, "- {}", fig16_sentence(c));
    }
    let _ = writeln!(
        o,
        "\nNo analytic reference exists for an MRI head (the accuracy study's references are analytic fields), so each \
         pipeline is compared with itself at SR {} (Levoy's with f32 RGBO storage: at a small step the per-step \
         opacities are faint and 8-bit storage quantises them). What the committed image shows, looked at when this \
         code was written (a 400 x 400 run at load 13): both pipelines draw the scalp as an opaque skin surface with \
         horizontal terraces, one per slice of the 60-slice volume (2.79 mm apart), the same at SR 0.2 and 0.8, so \
         they come from the data's slices, not from the step. The \
         terraces are harder in the fused image: its eq. 6 derivative along an axis is constant inside a cell and \
         jumps at every cell face, so the normal, and the shading, change in steps from slice to slice; Levoy's \
         normals are central differences interpolated trilinearly in colour, which blurs them. The difference image \
         is brightest along the terraces and in a thin shell at the silhouette, where Levoy's pipeline blends \
         premultiplied colour and opacity of the skin voxels and their transparent neighbours (a partial-volume \
         shell of lower opacity) while the fused pipeline classifies the interpolated value (a sharper edge). No \
         colour bleeding from transparent voxels is visible: the RGBO volume is premultiplied.\n",
        crate::figure16::REFERENCE_SR
    );
}

/// One setting of Figure 16 in words, from its numbers: how far the pipelines are from each
/// other and from their own fine-step renders, and so whether the difference is the step's or
/// the pipelines'.
#[must_use]
pub fn fig16_sentence(c: &crate::figure16::Comparison16) -> String {
    let [f, l] = c.psnr_vs_fine_db;
    let steps = if (f - l).abs() < 1.0 {
        "both are about equally far from their fine-step renders (within 1 dB)".to_owned()
    } else if f < l {
        format!(
            "the fused image is the further from its fine-step render ({f:.1} against {l:.1} dB): the stronger step artefacts (step, and for Levoy 8-bit storage) are the fused pipeline's"
        )
    } else {
        format!(
            "Levoy's image is the further from its fine-step render ({l:.1} against {f:.1} dB): the stronger artefacts of step and storage are Levoy's (its image stores 8-bit RGBO, its reference f32)"
        )
    };
    let whose = if f.min(l) > c.psnr_db + 6.0 {
        "each pipeline is much closer to its own fine-step render than to the other pipeline, so what separates the two images is the pipeline (classification order, gradient), not the step"
    } else {
        "the step's artefacts are of the same order as the difference between the pipelines"
    };
    format!(
        "SR {}: fused and Levoy differ by {:.1} dB PSNR (SSIM {:.3}; {:.1} % of pixels by more than 8 levels); {steps}; {whose}.",
        c.sr,
        c.psnr_db,
        c.ssim,
        100.0 * c.share_over_8
    )
}

fn counters_section(o: &mut String, r: &Results) {
    let _ = writeln!(o, "## Counters\n");
    if r.counter_failures.is_empty() {
        let _ = writeln!(
            o,
            "All {} counter checks hold: for every frame samples = skipped + composited, none leapt in run A, shaded ≤ \
             composited, gradients ≤ samples, rays ≤ pixels; every Levoy RGBO build classified all {} voxels; the fused \
             pipeline used no intermediate data; every counter is identical with 1 and all threads, and in every \
             repetition.\n",
            r.counter_checks,
            thousands(r.volume_dims.iter().product::<usize>() as u64)
        );
    } else {
        let _ = writeln!(o, "{} of {} counter checks FAILED:\n", r.counter_failures.len(), r.counter_checks);
        for f in &r.counter_failures {
            let _ = writeln!(o, "- {f}");
        }
        let _ = writeln!(o);
    }
}
fn memory_section(o: &mut String, r: &Results) {
    let _ = writeln!(o, "## Memory\n");
    if r.memory.is_empty() {
        let _ = writeln!(o, "Not measured in this run.\n");
        return;
    }
    let _ = writeln!(
        o,
        "Levoy's pipeline keeps an RGBO volume of 4 bytes a voxel (the paper's storage; no gradient volume is stored: \
         central differences are computed and consumed voxel by voxel during the build); the fused pipeline keeps none. \
         Resident memory (`VmRSS`/`VmHWM`) is that of one child process per pipeline running this binary \
         single-threaded; each loads the volume and prepares the frame, then resets its peak (`clear_refs`) so that \
         the peak it reports is the frame's: \"frame peak\" is that peak minus the resident set just before the frame. \
         A baseline child does the same and renders nothing.\n"
    );
    let _ = writeln!(
        o,
        "| volume | dims | voxels (bytes) | frame | RGBO volume (Levoy) | gradient volume | fused intermediate | resident before the frame | frame peak: baseline | Levoy | fused | Levoy T1 in its child (1 thread, first build) |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let kib = |v: Option<u64>| v.map_or_else(|| "–".to_owned(), |k| format!("{:.1} MiB", k as f64 / 1024.0));
    let dkib = |v: Option<i64>| v.map_or_else(|| "–".to_owned(), |k| format!("{:+.1} MiB", k as f64 / 1024.0));
    for row in &r.memory {
        let l = &row.levoy;
        let [a, b, c] = l.dims;
        let _ = writeln!(
            o,
            "| {} | {a}x{b}x{c} | {} | {} x {}, SR {} | {} | 0 | {} | {} | {} | {} | {} | {} ms |",
            if l.volume == crate::memory::ChildVolume::Head { r.volume_short } else { "the same head at 256^3" },
            thousands(l.volume_bytes),
            l.width,
            l.height,
            l.step,
            mib(l.intermediate_bytes),
            mib(row.fused.intermediate_bytes),
            kib(l.before_kib),
            dkib(row.baseline.frame_peak_kib()),
            dkib(l.frame_peak_kib()),
            dkib(row.fused.frame_peak_kib()),
            ms(l.t1_s),
        );
    }
    let cube = r.memory.iter().find(|m| m.levoy.volume == crate::memory::ChildVolume::Cube);
    if let Some(c) = cube {
        let _ = writeln!(
            o,
            "\nThe paper's example (section 6): 256^3 voxels at 4 bytes = {} (\"64 Mbytes\"); measured here: {}. Both \
             pipelines also hold the output image ({} bytes at this frame size). Resident memory counts only pages \
             written: the RGBO volume is allocated zeroed and the build writes only voxels that are not transparent, \
             so the pages of empty space never become resident and Levoy's frame peak can be below the RGBO bytes.\n",
            mib(PAPER_CUBE_RGBO_BYTES),
            mib(c.levoy.intermediate_bytes),
            thousands(c.levoy.image_bytes)
        );
    }
}

/// The CSV: one row per run, table, size, thread mode and pipeline, with medians, every
/// repetition, counters and the per-table model's prediction.
#[must_use]
pub fn csv(r: &Results) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "run,table,sr,row,width,height,units,threads,pipeline,reps,median_s,min_s,max_s,t1_median_s,ray_median_s,\
         pixels,rays,rays_terminated,samples,samples_leapt,samples_skipped,samples_composited,samples_gradient,samples_shaded,\
         voxels_classified,voxels_shaded,intermediate_bytes,cpu_median_s,wait_ratio_median,predicted_s,relative_error,paper_width,\
         paper_height,paper_s,rep_times_s"
    );
    for s in &r.summaries {
        let table = &TABLES[s.key.table];
        let prediction = r
            .group(s.key.run, s.key.table, s.key.threads)
            .and_then(|(g, _)| g.rows.iter().find(|p| p.row == s.key.row));
        let predicted = prediction.map_or(f64::NAN, |p| match s.key.pipeline {
            Pipeline::Levoy => p.levoy_predicted,
            Pipeline::Fused => p.fused_predicted,
        });
        let rel = if predicted > 0.0 { crate::model::relative_error(predicted, s.median_s) } else { f64::NAN };
        let paper = &table.rows[s.key.row];
        let paper_s = match s.key.pipeline {
            Pipeline::Levoy => paper.levoy_s,
            Pipeline::Fused => paper.new_s,
        };
        let st = &s.stats;
        let num = |v: f64| if v.is_finite() { format!("{v:.9}") } else { String::new() };
        let reps: Vec<String> = s.totals.iter().map(|t| format!("{t:.6}")).collect();
        let _ = writeln!(
            o,
            "{},{},{},{},{},{},{:.0},{},{},{},{:.9},{:.9},{:.9},{:.9},{:.9},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            s.key.run.key(),
            table.number,
            table.sr,
            s.key.row,
            s.width,
            s.height,
            s.units,
            s.key.threads.key(),
            s.key.pipeline.name(),
            s.reps,
            s.median_s,
            s.min_s,
            s.max_s,
            s.t1_median_s,
            s.ray_median_s,
            st.pixels,
            st.rays,
            st.rays_terminated,
            st.samples,
            st.samples_leapt,
            st.samples_skipped,
            st.samples_composited,
            st.samples_gradient,
            st.samples_shaded,
            st.voxels_classified,
            st.voxels_shaded,
            st.intermediate_bytes,
            num(s.cpu_median_s),
            num(s.wait_ratio_median),
            num(predicted),
            num(rel),
            paper.x,
            paper.y,
            paper_s,
            reps.join(";")
        );
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figure16::Comparison16;

    fn c16(psnr_db: f64, fine: [f64; 2]) -> Comparison16 {
        Comparison16 {
            sr: 0.2,
            width: 10,
            height: 10,
            psnr_db,
            ssim: 0.9,
            psnr_vs_fine_db: fine,
            ssim_vs_fine: [0.99, 0.99],
            max_diff: 10,
            share_over_8: 0.1,
        }
    }

    #[test]
    fn the_figure_16_sentence_follows_its_numbers() {
        let s = fig16_sentence(&c16(27.0, [52.0, 39.0]));
        assert!(s.contains("Levoy's image is the further") && s.contains("is the pipeline"), "{s}");
        let s = fig16_sentence(&c16(27.0, [30.0, 45.0]));
        assert!(s.contains("the fused image is the further") && s.contains("same order"), "{s}");
        let s = fig16_sentence(&c16(27.0, [40.0, 40.5]));
        assert!(s.contains("about equally far"), "{s}");
    }

    #[test]
    fn thousands_groups_digits() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(67_108_864), "67,108,864");
    }
}
