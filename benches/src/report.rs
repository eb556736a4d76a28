//! The Markdown report and the CSV of a run.

use crate::measure::{Summary, Threads};
use crate::model::{Case, Coef, GroupFit};
use crate::paper::TABLES;
use crate::reproduction::{FIGURE_14, FIGURE_15, FIGURE_16, PAPER_CUBE_RGBO_BYTES, Results};
use std::fmt::Write as _;
use voxcast_core::Pipeline;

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

fn ns_se(c: Coef) -> String {
    format!("{} ± {}", ns(c.value), ns(c.se))
}

fn pct_abs(e: f64) -> String {
    format!("{:.1} %", e * 100.0)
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

fn ratio(a: f64, b: f64) -> String {
    if b > 0.0 { format!("{:.2}", a / b) } else { "–".to_owned() }
}

fn summary(r: &Results, table: usize, row: usize, threads: Threads, p: Pipeline) -> Option<&Summary> {
    r.summaries
        .iter()
        .find(|s| s.key.table == table && s.key.row == row && s.key.threads == threads && s.key.pipeline == p)
}

fn group(r: &Results, table: usize, threads: Threads) -> Option<&GroupFit> {
    r.groups.iter().find(|g| g.table == table && g.threads == threads)
}

/// "case 3 (T2 > T3)" and, for case 1, where the pipelines break even.
#[must_use]
pub fn case_text(case: &Case) -> String {
    match case {
        Case::One { equal_units, equal_side } => format!(
            "case 1 (T2 < T3): the fused pipeline is faster only below X·Y/SR ≈ {} (a square image of about {:.0} x {:.0} \
             pixels at this SR)",
            thousands(*equal_units as u64),
            equal_side,
            equal_side
        ),
        Case::Two => "case 2 (T2 = T3 within 5 % or two standard errors): the pipelines differ by T1".to_owned(),
        Case::Three => "case 3 (T2 > T3): the fused pipeline is faster at every size".to_owned(),
    }
}

/// "X·Y/SR ≈ N (S x S)" for case 1, else "–".
fn equal_point(case: &Case) -> String {
    match case {
        Case::One { equal_units, equal_side } => {
            format!("X·Y/SR ≈ {} ({:.0} x {:.0})", thousands(*equal_units as u64), equal_side, equal_side)
        }
        _ => "–".to_owned(),
    }
}

/// The worst relative error of the kept model over every table and thread mode, with where.
#[must_use]
pub fn worst_error(r: &Results) -> Option<(f64, &GroupFit)> {
    r.groups.iter().map(|g| (g.worst_error(), g)).max_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
}

/// The Markdown report.
#[must_use]
#[allow(clippy::too_many_lines)]
pub fn markdown(r: &Results) -> String {
    let mut o = String::new();
    let m = &r.machine;
    let _ = writeln!(o, "# Reproduction of Zuffo & Lopes, section 5: Tables 1 and 2, Figures 14 and 15\n");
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
        "Written by `{}` (with [the CSV](paper-reproduction.csv), [Figure 14]({FIGURE_14}), [Figure 15]({FIGURE_15}) and [the image]({FIGURE_16}); all are replaced together at the end of a run, so an interrupted run leaves the previous ones intact). Do not edit by hand.\n",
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
        "| load | a shared machine: load averages (1, 5, 15 min) {} at the start, {} at the end; median run-queue wait \
         (time this process was runnable but waited for a CPU, per second of frame time) {} with 1 thread, {} with all \
         threads |",
        m.load_start.as_deref().unwrap_or("unknown"),
        r.load_end.as_deref().unwrap_or("unknown"),
        waits(Threads::Single),
        waits(Threads::All)
    );
    let _ = writeln!(o, "| volume | {} |", r.volume);
    let _ = writeln!(
        o,
        "| view | `OrbitCamera::default()`: perspective, 30° vertical field of view, azimuth 30°, elevation 20°, zoom 1 (the \
         head's bounding sphere fills the image with a 10 % margin) |"
    );
    let _ = writeln!(
        o,
        "| settings | `RenderSettings::default()` but size, step and threads: early ray termination at opacity 0.99; \
         samples of classified opacity 0 skipped in both pipelines (section 3.2, as in the paper); Blinn-Phong \
         headlight; Levoy's RGBO volume stored as 4 x u8 like the paper's; trilinear value and eq. 6 gradient; and \
         empty-space skipping **off** (the core's default is on), because the paper's implementations had none and \
         its model counts every sample along every ray |"
    );
    let _ = writeln!(
        o,
        "| plan | {} sizes x 2 tables x 2 pipelines x 2 thread modes, {} repetition(s) each after an untimed warm-up; \
         repetitions interleaved (every frame once, then again) and both pipelines run back to back at each size, so \
         that load from other users of this shared machine falls on both; times are medians |",
        r.plan.rows.len(),
        r.plan.reps
    );
    let _ = writeln!(
        o,
        "| times | wall time of one frame: set-up (camera, lookup table, shader), Levoy's RGBO build (T1) and ray casting. \
         The 0 x 0 row casts no rays: Levoy's is set-up + T1, the fused pipeline's set-up alone |\n"
    );

    // Summary.
    let _ = writeln!(o, "## Summary\n");
    let _ = writeln!(
        o,
        "Model (eq. 7 to 11): `T_Levoy = T1 + N_Levoy·T2`, `T_New = N_fused·T3`, with `N` the exact sample counter of \
         each frame (`RenderStats::samples`), T1 the measured RGBO build (median of this group's Levoy frames), and T2, \
         T3 least-squares slopes through the origin over the sizes. The paper has no sample counts, so its T2, T3 are \
         per X·Y/SR unit; to compare, ours are also given per unit (`T2·r̄`, with r̄ the measured samples per X·Y/SR unit, \
         the paper's average ray length in voxels).\n"
    );
    let _ = writeln!(
        o,
        "| | SR | T1 | T2 (ns/sample) | T3 (ns/sample) | T2/T3 | T2·r̄, T3·r̄ (µs/unit) | r̄ (voxels) | case | equal performance at | worst model error |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|");
    for (ti, table) in TABLES.iter().enumerate() {
        let pf = table.fit();
        let _ = writeln!(
            o,
            "| paper, Table {} (SGI Indigo R4000) | {} | {:.0} s | – | – | {:.2} (per unit) | {:.1}, {:.1} | – | case {} | – | – |",
            table.number,
            table.sr,
            pf.t1_s,
            pf.t2_per_unit / pf.t3_per_unit,
            pf.t2_per_unit * 1e6,
            pf.t3_per_unit * 1e6,
            if pf.t2_per_unit > pf.t3_per_unit { 3 } else { 1 },
        );
        for threads in Threads::BOTH {
            if let Some(g) = group(r, ti, threads) {
                let _ = writeln!(
                    o,
                    "| ours, Table {}, {} | {} | {} ms | {} | {} | {:.2} | {:.2}, {:.2} | {:.1} | case {} | {} | {} |",
                    table.number,
                    threads.label(),
                    table.sr,
                    ms(g.t1),
                    ns_se(g.t2),
                    ns_se(g.t3),
                    g.t2.value / g.t3.value,
                    g.t2.value * g.rbar_levoy * 1e6,
                    g.t3.value * g.rbar_fused * 1e6,
                    g.rbar_fused,
                    g.case.number(),
                    equal_point(&g.case),
                    pct(g.worst_error()),
                );
            }
        }
    }
    for p in &r.pooled {
        let _ = writeln!(
            o,
            "| ours, both tables pooled, {} | 0.2, 0.8 | per table | {} | {} | {:.2} | | | | | {} |",
            p.threads.label(),
            ns_se(p.t2),
            ns_se(p.t3),
            p.t2.value / p.t3.value,
            pct(p.errors.worst)
        );
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "{}\n", verdict(r));

    for (ti, table) in TABLES.iter().enumerate() {
        side_by_side(&mut o, r, ti);
        let _ = table;
    }

    // The model in detail.
    let _ = writeln!(o, "## The model, row by row\n");
    let _ = writeln!(
        o,
        "Predicted from each table's own fit (the Summary's rows). Error = (predicted − measured) / measured; residual = \
         measured − predicted. The fused pipeline's 0 x 0 row has prediction 0 and no relative error (its measured time \
         is set-up alone, like the paper's 1 s).\n"
    );
    for (ti, table) in TABLES.iter().enumerate() {
        for threads in Threads::BOTH {
            let Some(g) = group(r, ti, threads) else { continue };
            let _ = writeln!(
                o,
                "### Table {} (SR = {}), {}: T1 = {} ms, T2 = {} ns, T3 = {} ns\n",
                table.number,
                table.sr,
                threads.label(),
                ms(g.t1),
                ns(g.t2.value),
                ns(g.t3.value)
            );
            let _ = writeln!(
                o,
                "| X·Y/SR ·10³ | Levoy samples | T_Levoy measured (ms) | predicted (ms) | residual (ms) | error | fused samples | T_New measured (ms) | predicted (ms) | residual (ms) | error |"
            );
            let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|");
            for p in &g.rows {
                let l = summary(r, ti, p.row, threads, Pipeline::Levoy).map_or(0, |s| s.stats.samples);
                let f = summary(r, ti, p.row, threads, Pipeline::Fused).map_or(0, |s| s.stats.samples);
                let fused_err = if p.fused_predicted > 0.0 {
                    pct(crate::model::relative_error(p.fused_predicted, p.fused_measured))
                } else {
                    "–".to_owned()
                };
                let _ = writeln!(
                    o,
                    "| {:.1} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    p.units / 1e3,
                    thousands(l),
                    ms(p.levoy_measured),
                    ms(p.levoy_predicted),
                    ms(p.levoy_measured - p.levoy_predicted),
                    pct(crate::model::relative_error(p.levoy_predicted, p.levoy_measured)),
                    thousands(f),
                    ms(p.fused_measured),
                    ms(p.fused_predicted),
                    ms(p.fused_measured - p.fused_predicted),
                    fused_err,
                );
            }
            let _ = writeln!(o);
            let free = |f: Option<(Coef, Coef)>| {
                f.map_or_else(|| "–".to_owned(), |(a, b)| format!("{} ms + N x {} ns", ms(a.value), ns(b.value)))
            };
            let _ = writeln!(
                o,
                "Errors: Levoy worst {}, RMS {}; fused worst {}, RMS {}. Diagnostic fits with a free intercept: \
                 T_Levoy = {} (vs T1 = {} ms measured), T_New = {}.\n",
                pct(g.levoy_errors.worst),
                pct_abs(g.levoy_errors.rms),
                pct(g.fused_errors.worst),
                pct_abs(g.fused_errors.rms),
                free(g.levoy_free),
                ms(g.t1),
                free(g.fused_free),
            );
        }
    }

    noise_section(&mut o, r);
    two_term_section(&mut o, r);
    memory_section(&mut o, r);

    let _ = writeln!(o, "## Figures\n");
    let _ = writeln!(
        o,
        "In the manner of Figures 14 and 15: time against X·Y/SR, both pipelines (Levoy red circles, fused blue \
         squares), measured medians as points (filled: 1 thread; hollow: all threads) and the fitted model as lines; the paper's own two lines in grey on \
         the right-hand axis (seconds on the SGI Indigo R4000), scaled so that its largest T_Levoy is level with ours: \
         the lines compare in shape.\n"
    );
    let _ = writeln!(o, "![Figure 14 reproduced (SR = 0.2)]({FIGURE_14})\n");
    let _ = writeln!(o, "![Figure 15 reproduced (SR = 0.8)]({FIGURE_15})\n");
    let _ = writeln!(
        o,
        "The image of the evaluation, like the paper's Figure 16: the fused pipeline (left) and Levoy's (right) at \
         384 x 384, SR 0.5, same view, transfer function and settings as the measured frames.\n"
    );
    let _ = writeln!(o, "![Figure 16: the measured view, fused (left) and Levoy (right)]({FIGURE_16})\n");

    let _ = writeln!(o, "## Counters\n");
    if r.counter_failures.is_empty() {
        let _ = writeln!(
            o,
            "All {} counter checks hold: for every frame samples = skipped + composited (none leapt: empty-space \
             skipping is off), shaded ≤ composited, \
             gradients ≤ samples, rays ≤ pixels; every Levoy RGBO build classified all {} voxels; the fused pipeline used \
             no intermediate data; every counter is identical with 1 and all threads, and in every repetition.\n",
            r.counter_checks,
            thousands((r.volume_dims[0] * r.volume_dims[1] * r.volume_dims[2]) as u64)
        );
    } else {
        let _ = writeln!(o, "**{} of {} counter checks failed:**\n", r.counter_failures.len(), r.counter_checks);
        for f in &r.counter_failures {
            let _ = writeln!(o, "- {f}");
        }
        let _ = writeln!(o);
    }

    let _ = writeln!(o, "## Per-sample kernels\n");
    let _ = writeln!(
        o,
        "The costs that make up T2 and T3 are benchmarked one by one (trilinear value, fused value + gradient, RGBA \
         trilinear, classification, shading, compositing, RGBO build per voxel) by `cargo bench -p voxcast-benches \
         --bench kernels`; single-thread samples/s of both pipelines at 512 x 512, step 0.5 by `cargo run --release -p \
         voxcast-benches --bin throughput`.\n"
    );
    let _ = writeln!(o, "## Reproduce\n");
    let _ = writeln!(
        o,
        "```\ncargo run --release -p voxcast-benches --bin reproduce              # this report, about {} min here\n\
         cargo run --release -p voxcast-benches --bin reproduce -- --quick --out /tmp/quick   # under a minute\n```\n",
        ((r.elapsed_s / 60.0).ceil() as u64).max(1)
    );
    let _ = writeln!(
        o,
        "Options: `--reps N`, `--out DIR`, `--volume auto|mri|phantom`, `--data DIR` (default `../shared/data` or \
         `$VOXCAST_DATA`). The program says on its first line which volume it used."
    );
    o
}

/// The paragraph that says which case holds and why, from the measured numbers.
fn verdict(r: &Results) -> String {
    let cases: Vec<u8> = r.groups.iter().map(|g| g.case.number()).collect();
    let mut o = String::new();
    let all_same = cases.windows(2).all(|w| w[0] == w[1]);
    let Some(single) = group(r, 0, Threads::Single) else { return "No fit: too few sizes.".to_owned() };
    if all_same && matches!(single.case, Case::One { .. }) {
        let _ = write!(
            o,
            "**On this machine it is case 1 (T2 < T3), for both tables and both thread modes: the fused pipeline is \
             faster only below the equal-performance point,"
        );
        let points: Vec<String> = r
            .groups
            .iter()
            .map(|g| format!(" {} for Table {}, {}", equal_point(&g.case), TABLES[g.table].number, g.threads.label()))
            .collect();
        let _ = write!(o, "{}.**", points.join(";"));
    } else if all_same {
        let _ =
            write!(o, "**On this machine it is {}, for both tables and both thread modes.**", case_text(&single.case));
    } else {
        let _ = write!(o, "**The case depends on the table and thread mode here:**");
        for g in &r.groups {
            let _ = write!(o, " Table {}, {}: {}.", TABLES[g.table].number, g.threads.label(), case_text(&g.case));
        }
    }
    let _ = write!(o, " The paper found case 3 (T2 > T3) on the SGI Indigo R4000.");
    // Why, from the measurements: the single-thread fits and the counters of the largest frames.
    let largest = |ti: usize, p: Pipeline| {
        r.summaries
            .iter()
            .filter(|s| s.key.table == ti && s.key.pipeline == p && s.key.threads == Threads::Single)
            .max_by_key(|s| s.stats.samples)
    };
    let _ = write!(o, "\n\nWhy, from the measurements (1 thread).");
    for (ti, table) in TABLES.iter().enumerate() {
        let (Some(g), Some(l), Some(f)) =
            (group(r, ti, Threads::Single), largest(ti, Pipeline::Levoy), largest(ti, Pipeline::Fused))
        else {
            continue;
        };
        let diff = g.t2.value - g.t3.value;
        let _ = write!(
            o,
            " At SR = {} a Levoy sample costs T2 = {} ns and a fused one T3 = {} ns ({} ns {} per sample); T1 is {} ms, \
             {:.1} % of Levoy's time at the largest size (the paper's: {:.1} %, {} s of {} s).",
            table.sr,
            ns(g.t2.value),
            ns(g.t3.value),
            ns(diff.abs()),
            if diff >= 0.0 { "saved by the fused pipeline" } else { "more in the fused pipeline" },
            ms(g.t1),
            100.0 * g.t1 / l.median_s,
            100.0 * table.rows[0].levoy_s / table.rows[15].levoy_s,
            table.rows[0].levoy_s,
            table.rows[15].levoy_s,
        );
        if ti == 0 {
            let skipped = f.stats.samples_skipped as f64 / f.stats.samples.max(1) as f64;
            let _ = write!(
                o,
                " In the largest frame of Table 1, {:.0} % of the fused pipeline's samples are transparent and skipped \
                 after resampling one byte channel and classifying (7 lerps and a lookup); the other {} samples also get \
                 the eq. 6 gradient (5 lerps) and Blinn-Phong shading. Levoy's shaded {} voxels once in T1 instead, and \
                 its samples resample four channels (opacity first, 7 lerps, then 21 more for visible ones) from a \
                 volume four times the size. The paper argues from lerp counts (28 against 15); the per-kernel costs \
                 on this machine are measured by the kernel benchmarks (below).",
                skipped * 100.0,
                thousands(f.stats.samples_composited),
                thousands(l.stats.voxels_shaded),
            );
        }
    }
    o.push_str(if !all_same {
        ""
    } else {
        match single.case {
        Case::Three => " So the fused pipeline saves T1 and a part of every sample, as in the paper.",
        Case::Two => {
            " So per sample the two are equal within noise here, and the fused pipeline's advantage is T1 alone: a \
             constant, a shrinking share as images grow."
        }
        Case::One { .. } => {
            " So here Levoy's samples are cheaper, and the fused pipeline is ahead only while the T1 it saves outweighs \
             that, below the equal-performance point."
            }
        }
    });
    if let Some((worst, g)) = worst_error(r) {
        let _ = write!(
            o,
            "\n\nThe model's worst prediction error over every row of both tables and both thread modes is {} (Table {}, \
             {}).",
            pct(worst),
            TABLES[g.table].number,
            g.threads.label()
        );
    }
    o
}

fn side_by_side(o: &mut String, r: &Results, ti: usize) {
    let table = &TABLES[ti];
    let _ = writeln!(
        o,
        "## Table {} (SR = {}) side by side with the paper\n\nThe paper's seconds on the SGI Indigo R4000 next to our \
         milliseconds; \"L/N\" is T_Levoy / T_New (above 1: the fused pipeline is faster).{}\n",
        table.number,
        table.sr,
        if r.plan.side_scale == 1.0 {
            String::new()
        } else {
            format!(" Our image sides are the paper's times {} (quick mode).", r.plan.side_scale)
        }
    );
    let _ = writeln!(
        o,
        "| X | Y | X·Y/SR ·10³ | paper T_Levoy (s) | paper T_New (s) | paper L/N | ours X x Y | 1 thread T_Levoy (ms) | T_New (ms) | L/N | all threads T_Levoy (ms) | T_New (ms) | L/N | samples (fused) |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for &row in &r.plan.rows {
        let p = &table.rows[row];
        let get = |t, pl| summary(r, ti, row, t, pl);
        let (l1, f1, la, fa) = (
            get(Threads::Single, Pipeline::Levoy),
            get(Threads::Single, Pipeline::Fused),
            get(Threads::All, Pipeline::Levoy),
            get(Threads::All, Pipeline::Fused),
        );
        let t = |s: Option<&Summary>| s.map_or(0.0, |s| s.median_s);
        let (w, h) = l1.map_or((0, 0), |s| (s.width, s.height));
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} | {w} x {h} | {} | {} | {} | {} | {} | {} | {} |",
            p.x,
            p.y,
            p.units_k,
            p.levoy_s,
            p.new_s,
            ratio(p.levoy_s, p.new_s),
            ms(t(l1)),
            ms(t(f1)),
            ratio(t(l1), t(f1)),
            ms(t(la)),
            ms(t(fa)),
            ratio(t(la), t(fa)),
            thousands(f1.map_or(0, |s| s.stats.samples)),
        );
    }
    let _ = writeln!(o);
}

fn noise_section(o: &mut String, r: &Results) {
    if r.cpu.is_empty() {
        return;
    }
    let _ = writeln!(o, "## Noise check: the single-thread fit on CPU time\n");
    let _ = writeln!(
        o,
        "This machine is shared: other users' work takes CPU time from ours, which lengthens wall times (the paper's \
         measure) without changing the work done. The same model fitted to the on-CPU time of each single-threaded \
         frame (Linux `schedstat`) shows how far that moved the fit; where the two disagree, the CPU-time fit is the \
         one to trust for T2 against T3.\n"
    );
    let _ = writeln!(
        o,
        "| | T1 on CPU (ms) | T2 (ns) | T3 (ns) | T2/T3 | worst error | median wall / CPU time | wall-time T2, T3 (ns) |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|");
    for c in &r.cpu {
        let wall = group(r, c.table, Threads::Single)
            .map_or_else(|| "–".to_owned(), |g| format!("{}, {}", ns(g.t2.value), ns(g.t3.value)));
        let _ = writeln!(
            o,
            "| Table {}, 1 thread | {} | {} | {} | {:.2} | {} | {:.2} | {} |",
            TABLES[c.table].number,
            ms(c.t1),
            ns_se(c.t2),
            ns_se(c.t3),
            c.t2.value / c.t3.value,
            pct(c.errors.worst),
            c.wall_over_cpu,
            wall
        );
    }
    let _ = writeln!(o);
}

fn two_term_section(o: &mut String, r: &Results) {
    let _ = writeln!(o, "## Two terms for the fused pipeline?\n");
    let _ = writeln!(
        o,
        "A fused sample costs more when it is visible (gradient, shading, compositing) than when it is skipped. The \
         two-term model `T_New = N_skipped·Ts + N_composited·Tc` (both exact counters) is kept only if it is clearly \
         better: both coefficients positive and known to within 25 % (two standard errors), and a worst relative \
         error at most half the one-term model's.\n"
    );
    let _ = writeln!(
        o,
        "| | one-term T3 (ns) | worst | RMS | Ts skipped (ns) | Tc composited (ns) | worst | RMS | skipped/composited over sizes | kept |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|");
    let mut any_kept = false;
    for g in &r.groups {
        let Some(t) = &g.two_term else { continue };
        any_kept |= t.kept;
        let _ = writeln!(
            o,
            "| Table {}, {} | {} | {} | {} | {} | {} | {} | {} | {:.3} to {:.3} | {} |",
            TABLES[g.table].number,
            g.threads.label(),
            ns(g.t3.value),
            pct(g.fused_errors.worst),
            pct_abs(g.fused_errors.rms),
            ns_se(t.skipped),
            ns_se(t.shaded),
            pct(t.errors.worst),
            pct_abs(t.errors.rms),
            t.ratio_range.0,
            t.ratio_range.1,
            if t.kept { "**yes**" } else { "no" }
        );
    }
    let _ = writeln!(
        o,
        "\n{}\n",
        if any_kept {
            "Where marked, the two-term model is clearly better and its errors count as the model's."
        } else {
            "The one-term model is kept everywhere. Within a table every size renders the same view, so the share of \
             skipped samples is almost the same at every size (the narrow range in the table): the two counters are \
             nearly collinear and the data cannot split T3 between them (hence two-term coefficients with standard \
             errors larger than themselves, some negative). The split is measured directly by the kernel benchmarks \
             instead."
        }
    );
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

/// The CSV: one row per table, size, thread mode and pipeline, with medians, counters and the
/// model's prediction.
#[must_use]
pub fn csv(r: &Results) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "table,sr,row,width,height,units,threads,pipeline,reps,median_s,min_s,max_s,t1_median_s,ray_median_s,\
         pixels,rays,rays_terminated,samples,samples_leapt,samples_skipped,samples_composited,samples_gradient,samples_shaded,\
         voxels_classified,voxels_shaded,intermediate_bytes,cpu_median_s,wait_ratio_median,predicted_s,relative_error,paper_width,\
         paper_height,paper_s"
    );
    for s in &r.summaries {
        let table = &TABLES[s.key.table];
        let prediction = group(r, s.key.table, s.key.threads).and_then(|g| g.rows.iter().find(|p| p.row == s.key.row));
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
        let _ = writeln!(
            o,
            "{},{},{},{},{},{:.0},{},{},{},{:.9},{:.9},{:.9},{:.9},{:.9},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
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
            paper_s
        );
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_groups_digits() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(67_108_864), "67,108,864");
    }
}
