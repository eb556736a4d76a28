//! Bootstrap intervals for one group's fit: every frame's repetitions are resampled with
//! replacement (wall time and T1 of a repetition together), the medians refitted, and T1, T2,
//! T3, T2/T3, the crossover, the case and each row's T_Levoy / T_New collected over the draws.

use crate::bootstrap::{Interval, RESAMPLES, Rng, SEED};
use crate::measure::{Summary, median};
use crate::model::{Case, GroupFit, find, fit_with};
use std::collections::HashMap;
use voxcast_core::Pipeline;

/// One row's `T_Levoy / T_New` (above 1: the fused pipeline is faster).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RowRatio {
    pub row: usize,
    pub units: f64,
    pub ratio: Interval,
}

/// Where a row stands: its whole interval above 1, below 1, or straddling 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Faster {
    Fused,
    Levoy,
    Undecided,
}

impl RowRatio {
    #[must_use]
    pub fn faster(&self) -> Faster {
        if self.ratio.lo > 1.0 {
            Faster::Fused
        } else if self.ratio.hi < 1.0 {
            Faster::Levoy
        } else {
            Faster::Undecided
        }
    }
}

/// The bootstrap of one group.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupUncertainty {
    /// Seconds.
    pub t1: Interval,
    /// Seconds per sample.
    pub t2: Interval,
    pub t3: Interval,
    pub t2_over_t3: Interval,
    /// `X*Y/SR` of the crossing, over the draws that have one.
    pub crossover: Interval,
    /// Share of draws with a crossing (the fused pipeline slower per unit).
    pub crossing_share: f64,
    /// Share of draws in case 1, 2 and 3.
    pub case_shares: [f64; 3],
    /// Rows with rays.
    pub rows: Vec<RowRatio>,
    pub resamples: usize,
    /// The draws of T2 and T3 (seconds per sample), for intervals of quantities that combine
    /// groups (the change from SR 0.2 to 0.8: independent frames, so draws pair index by index).
    pub t2_draws: Vec<f64>,
    pub t3_draws: Vec<f64>,
}

impl GroupUncertainty {
    /// The share of draws in `case`.
    #[must_use]
    pub fn share(&self, case: Case) -> f64 {
        self.case_shares[usize::from(case.number() - 1)]
    }
}

/// Bootstraps `fit` (fitted on the medians of `summaries`) with `resamples` draws.
#[must_use]
pub fn bootstrap_group(summaries: &[Summary], fit: &GroupFit, resamples: usize) -> GroupUncertainty {
    let levoy = find(summaries, fit.run, fit.table, fit.threads, Pipeline::Levoy);
    let fused = find(summaries, fit.run, fit.table, fit.threads, Pipeline::Fused);
    // The same seed for every group: each group's draws are reproducible on their own.
    let mut rng = Rng::new(SEED ^ (fit.table as u64) << 8 ^ u64::from(fit.threads.parallel()) << 16);
    let (mut t1, mut t2, mut t3, mut ratio, mut cross) = (vec![], vec![], vec![], vec![], vec![]);
    let mut cases = [0usize; 3];
    let mut crossings = 0;
    let mut row_draws: HashMap<usize, Vec<f64>> = HashMap::new();
    for _ in 0..resamples {
        let mut time: HashMap<(Pipeline, usize), (f64, f64)> = HashMap::new();
        for s in levoy.iter().chain(&fused) {
            let idx: Vec<usize> = (0..s.totals.len()).map(|_| rng.below(s.totals.len())).collect();
            let tot = median(&idx.iter().map(|&i| s.totals[i]).collect::<Vec<_>>());
            let t1s = median(&idx.iter().map(|&i| s.t1s[i]).collect::<Vec<_>>());
            time.insert((s.key.pipeline, s.key.row), (tot, t1s));
        }
        let key = |s: &Summary| time[&(s.key.pipeline, s.key.row)];
        let Some(g) = fit_with(&levoy, &fused, &|s| key(s).0, &|s| key(s).1) else { continue };
        t1.push(g.t1);
        t2.push(g.t2.value);
        t3.push(g.t3.value);
        ratio.push(g.t2.value / g.t3.value);
        cases[usize::from(g.case.number() - 1)] += 1;
        if let Some(x) = g.crossover {
            crossings += 1;
            cross.push(x);
        }
        for r in &g.rows {
            if r.fused_measured > 0.0 && r.units > 0.0 {
                row_draws.entry(r.row).or_default().push(r.levoy_measured / r.fused_measured);
            }
        }
    }
    let n = t2.len().max(1) as f64;
    let rows = fit
        .rows
        .iter()
        .filter(|r| r.units > 0.0)
        .map(|r| RowRatio {
            row: r.row,
            units: r.units,
            ratio: Interval::from_draws(r.levoy_measured / r.fused_measured, row_draws.get(&r.row).map_or(&[], |v| v)),
        })
        .collect();
    GroupUncertainty {
        t1: Interval::from_draws(fit.t1, &t1),
        t2: Interval::from_draws(fit.t2.value, &t2),
        t3: Interval::from_draws(fit.t3.value, &t3),
        t2_over_t3: Interval::from_draws(fit.t2.value / fit.t3.value, &ratio),
        crossover: Interval::from_draws(fit.crossover.unwrap_or(f64::NAN), &cross),
        crossing_share: crossings as f64 / n,
        case_shares: cases.map(|c| c as f64 / n),
        rows,
        resamples,
        t2_draws: t2,
        t3_draws: t3,
    }
}

/// The interval of `b / a - 1` from paired draws (see [`GroupUncertainty::t2_draws`]), with the
/// point estimate `b_point / a_point - 1`.
#[must_use]
pub fn relative_change(a_point: f64, a: &[f64], b_point: f64, b: &[f64]) -> Interval {
    let draws: Vec<f64> = a.iter().zip(b).map(|(x, y)| y / x - 1.0).collect();
    Interval::from_draws(b_point / a_point - 1.0, &draws)
}

/// [`bootstrap_group`] with [`RESAMPLES`] draws.
#[must_use]
pub fn bootstrap(summaries: &[Summary], fit: &GroupFit) -> GroupUncertainty {
    bootstrap_group(summaries, fit, RESAMPLES)
}
