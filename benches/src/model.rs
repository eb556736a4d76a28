//! The paper's analytical model (eq. 7 to 11) fitted to our measurements:
//! `T_Levoy = T1 + N_Levoy * T2` and `T_new = N_fused * T3`, with `N` the **exact** sample
//! counters of each frame (not `X*Y/SR*r` estimates), `T1` the measured RGBO build, and `T2`, `T3`
//! least-squares slopes through the origin over the image sizes, per run, table and thread mode.
//! Extended models (a per-ray term, costs per SR) are compared in [`crate::comparison`].

use crate::config::{Run, Threads};
use crate::measure::Summary;
use voxcast_core::Pipeline;

/// A fitted coefficient and its standard error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Coef {
    pub value: f64,
    pub se: f64,
}

/// Ordinary least squares of `y` on the columns of `x` (no implicit intercept: add a column of
/// ones for one). Returns the coefficients with standard errors, or `None` when the normal
/// equations are singular or there are no more rows than columns.
#[must_use]
pub fn least_squares(x: &[Vec<f64>], y: &[f64]) -> Option<Vec<Coef>> {
    let k = x.first()?.len();
    let n = x.len();
    if n <= k || y.len() != n {
        return None;
    }
    // Normal equations, inverted by Gauss-Jordan with partial pivoting (k is 1 or 2).
    let mut a = vec![vec![0.0; 2 * k]; k];
    for (i, row) in a.iter_mut().enumerate() {
        for j in 0..k {
            row[j] = x.iter().map(|r| r[i] * r[j]).sum();
        }
        row[k + i] = 1.0;
    }
    let scale = a.iter().map(|r| r[..k].iter().fold(0.0_f64, |m, v| m.max(v.abs()))).fold(0.0, f64::max);
    for c in 0..k {
        let p = (c..k).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() <= scale * 1e-12 {
            return None;
        }
        a.swap(c, p);
        let d = a[c][c];
        a[c].iter_mut().for_each(|v| *v /= d);
        for r in 0..k {
            if r != c {
                let f = a[r][c];
                let pivot = a[c].clone();
                a[r].iter_mut().zip(&pivot).for_each(|(v, p)| *v -= f * p);
            }
        }
    }
    let inv: Vec<&[f64]> = a.iter().map(|r| &r[k..]).collect();
    let xty: Vec<f64> = (0..k).map(|i| x.iter().zip(y).map(|(r, y)| r[i] * y).sum()).collect();
    let beta: Vec<f64> = (0..k).map(|i| (0..k).map(|j| inv[i][j] * xty[j]).sum()).collect();
    let rss: f64 =
        x.iter().zip(y).map(|(r, y)| (y - r.iter().zip(&beta).map(|(a, b)| a * b).sum::<f64>()).powi(2)).sum();
    let sigma2 = rss / (n - k) as f64;
    Some((0..k).map(|i| Coef { value: beta[i], se: (sigma2 * inv[i][i]).max(0.0).sqrt() }).collect())
}

/// `(predicted - measured) / measured`.
#[must_use]
pub fn relative_error(predicted: f64, measured: f64) -> f64 {
    (predicted - measured) / measured
}

/// Worst absolute and root-mean-square relative error over pairs `(predicted, measured)` whose
/// prediction is non-zero (a zero prediction, the fused pipeline at size 0, has no relative error).
#[must_use]
pub fn error_summary(pairs: impl IntoIterator<Item = (f64, f64)>) -> ErrorSummary {
    let errs: Vec<f64> =
        pairs.into_iter().filter(|&(p, m)| p > 0.0 && m > 0.0).map(|(p, m)| relative_error(p, m)).collect();
    let worst = errs.iter().copied().fold(0.0, |w: f64, e| if e.abs() > w.abs() { e } else { w });
    let rms = if errs.is_empty() { 0.0 } else { (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt() };
    ErrorSummary { worst, rms, count: errs.len() }
}

/// Relative errors of a model over a set of rows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ErrorSummary {
    /// The relative error of largest magnitude, signed.
    pub worst: f64,
    pub rms: f64,
    pub count: usize,
}

/// Which of the paper's three cases holds (section 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Case {
    /// `T2 < T3`: the fused pipeline is faster only below the equal-performance point.
    One,
    /// `T2 = T3` within [`EQUAL_WITHIN`]: the pipelines differ by about T1 at every size.
    Two,
    /// `T2 > T3`: the fused pipeline is faster at every size.
    Three,
}

impl Case {
    pub const ALL: [Self; 3] = [Self::One, Self::Two, Self::Three];

    #[must_use]
    pub const fn number(self) -> u8 {
        match self {
            Self::One => 1,
            Self::Two => 2,
            Self::Three => 3,
        }
    }

    /// "T2 < T3" and so on.
    #[must_use]
    pub const fn relation(self) -> &'static str {
        match self {
            Self::One => "T2 < T3",
            Self::Two => "T2 = T3",
            Self::Three => "T2 > T3",
        }
    }
}

/// The practical-equivalence margin for case 2: `|T2 - T3|` at most 5 % of their mean. Exact
/// equality has probability zero; the bootstrap share of each case says how firm the verdict is.
pub const EQUAL_WITHIN: f64 = 0.05;

/// The case of per-sample costs `t2`, `t3`.
#[must_use]
pub fn decide_case(t2: f64, t3: f64) -> Case {
    if (t3 - t2).abs() <= EQUAL_WITHIN * 0.5 * (t2 + t3) {
        Case::Two
    } else if t3 > t2 {
        Case::One
    } else {
        Case::Three
    }
}

/// `X*Y/SR` at which both pipelines take the same time, `T1 / (r_fused T3 - r_Levoy T2)`, or
/// `None` when the fused pipeline's cost per unit is not above Levoy's (no crossing: it is faster
/// at every size).
#[must_use]
pub fn crossover_units(t1: f64, t2: f64, t3: f64, rbar_levoy: f64, rbar_fused: f64) -> Option<f64> {
    let per_unit = rbar_fused * t3 - rbar_levoy * t2;
    (per_unit > 0.0).then(|| t1 / per_unit)
}

/// One row's prediction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RowPrediction {
    pub row: usize,
    pub units: f64,
    pub levoy_measured: f64,
    pub levoy_predicted: f64,
    pub fused_measured: f64,
    pub fused_predicted: f64,
}

/// The model fitted to one run, table and thread mode.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupFit {
    pub run: Run,
    /// Index into [`crate::paper::TABLES`].
    pub table: usize,
    pub threads: Threads,
    /// T1, seconds: the median RGBO build time over this group's Levoy frames.
    pub t1: f64,
    /// Seconds per sample.
    pub t2: Coef,
    pub t3: Coef,
    /// Samples per `X*Y/SR` unit (the paper's average ray length, in voxels), by least squares.
    pub rbar_levoy: f64,
    pub rbar_fused: f64,
    pub levoy_errors: ErrorSummary,
    pub fused_errors: ErrorSummary,
    pub rows: Vec<RowPrediction>,
    pub case: Case,
    pub crossover: Option<f64>,
}

impl GroupFit {
    /// Worst relative error over both pipelines.
    #[must_use]
    pub fn worst_error(&self) -> f64 {
        let f = self.fused_errors.worst;
        if f.abs() > self.levoy_errors.worst.abs() { f } else { self.levoy_errors.worst }
    }
}

/// The summaries of one group and pipeline, by row.
#[must_use]
pub fn find(summaries: &[Summary], run: Run, table: usize, threads: Threads, pipeline: Pipeline) -> Vec<&Summary> {
    let mut v: Vec<&Summary> = summaries
        .iter()
        .filter(|s| s.key.run == run && s.key.table == table && s.key.threads == threads && s.key.pipeline == pipeline)
        .collect();
    v.sort_by_key(|s| s.key.row);
    v
}

/// Least-squares slope through the origin of points `(x, y)`.
#[must_use]
pub fn slope(points: &[(f64, f64)]) -> Option<Coef> {
    let x: Vec<Vec<f64>> = points.iter().map(|p| vec![p.0]).collect();
    let y: Vec<f64> = points.iter().map(|p| p.1).collect();
    least_squares(&x, &y).map(|c| c[0])
}

/// Fits one group from per-frame times: `time(s)` gives a frame's time (its median, or a
/// bootstrap draw) and `t1(s)` its T1. `None` if a pipeline has fewer than two sizes with samples.
#[must_use]
pub fn fit_with(
    levoy: &[&Summary],
    fused: &[&Summary],
    time: &dyn Fn(&Summary) -> f64,
    t1_of: &dyn Fn(&Summary) -> f64,
) -> Option<GroupFit> {
    if levoy.len() != fused.len() || levoy.iter().zip(fused).any(|(l, f)| l.key.row != f.key.row) {
        return None;
    }
    let first = levoy.first()?;
    let t1s: Vec<f64> = levoy.iter().map(|s| t1_of(s)).collect();
    let t1 = crate::measure::median(&t1s);
    let n = |s: &Summary| s.stats.samples as f64;
    let with_rays = |v: &[&Summary]| v.iter().filter(|s| s.stats.samples > 0).count();
    if with_rays(levoy) < 2 || with_rays(fused) < 2 {
        return None;
    }
    let t2 = slope(&levoy.iter().map(|s| (n(s), time(s) - t1)).collect::<Vec<_>>())?;
    let t3 = slope(&fused.iter().map(|s| (n(s), time(s))).collect::<Vec<_>>())?;
    let rbar = |v: &[&Summary]| slope(&v.iter().map(|s| (s.units, n(s))).collect::<Vec<_>>()).map(|c| c.value);
    let (rbar_levoy, rbar_fused) = (rbar(levoy)?, rbar(fused)?);
    let rows: Vec<RowPrediction> = levoy
        .iter()
        .zip(fused)
        .map(|(l, f)| RowPrediction {
            row: l.key.row,
            units: l.units,
            levoy_measured: time(l),
            levoy_predicted: t1 + n(l) * t2.value,
            fused_measured: time(f),
            fused_predicted: n(f) * t3.value,
        })
        .collect();
    let levoy_errors = error_summary(rows.iter().map(|r| (r.levoy_predicted, r.levoy_measured)));
    let fused_errors = error_summary(rows.iter().map(|r| (r.fused_predicted, r.fused_measured)));
    Some(GroupFit {
        run: first.key.run,
        table: first.key.table,
        threads: first.key.threads,
        t1,
        t2,
        t3,
        rbar_levoy,
        rbar_fused,
        levoy_errors,
        fused_errors,
        rows,
        case: decide_case(t2.value, t3.value),
        crossover: crossover_units(t1, t2.value, t3.value, rbar_levoy, rbar_fused),
    })
}

/// Fits one group on the medians.
#[must_use]
pub fn fit_group(summaries: &[Summary], run: Run, table: usize, threads: Threads) -> Option<GroupFit> {
    let levoy = find(summaries, run, table, threads, Pipeline::Levoy);
    let fused = find(summaries, run, table, threads, Pipeline::Fused);
    fit_with(&levoy, &fused, &|s| s.median_s, &|s| s.t1_median_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_squares_recovers_an_exact_line() {
        let x: Vec<Vec<f64>> = (1..6).map(|i| vec![1.0, f64::from(i)]).collect();
        let y: Vec<f64> = (1..6).map(|i| 2.0 + 3.0 * f64::from(i)).collect();
        let c = least_squares(&x, &y).unwrap();
        assert!((c[0].value - 2.0).abs() < 1e-9 && (c[1].value - 3.0).abs() < 1e-9, "{c:?}");
        assert!(c[1].se < 1e-9);
    }

    #[test]
    fn cases_follow_the_costs_and_the_crossover_the_costs_per_unit() {
        assert_eq!(decide_case(20.0, 24.0), Case::One);
        assert_eq!(decide_case(24.0, 20.0), Case::Three);
        assert_eq!(decide_case(20.0, 20.5), Case::Two);
        // T1 = 0.03 s, per unit 15 * 24 - 15 * 20 = 60 ns: crossing at 500,000 units.
        let x = crossover_units(0.03, 20e-9, 24e-9, 15.0, 15.0).unwrap();
        assert!((x - 500_000.0).abs() < 1e-6, "{x}");
        assert_eq!(crossover_units(0.03, 24e-9, 20e-9, 15.0, 15.0), None);
    }
}
