//! The paper's analytical model (eq. 7 to 11) fitted to our measurements:
//! `T_Levoy = T1 + N_Levoy * T2` and `T_new = N_fused * T3`, with `N` the **exact** sample
//! counters of each frame (not `X*Y/SR*r` estimates), `T1` the measured RGBO build, and `T2`, `T3`
//! least-squares slopes through the origin over the image sizes.

use crate::measure::{Summary, Threads};
use crate::paper::TABLES;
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
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Case {
    /// `T2 < T3`: the fused pipeline is faster only below the equal-performance point.
    One {
        /// `X*Y/SR` at which both take the same time: `T1 / (r_fused T3 - r_Levoy T2)`.
        equal_units: f64,
        /// The side of a square image there, pixels: `sqrt(equal_units * SR)`.
        equal_side: f64,
    },
    /// `T2 = T3` within the rule of [`decide_case`]: the pipelines differ by T1 at every size.
    Two,
    /// `T2 > T3`: the fused pipeline is faster at every size.
    Three,
}

impl Case {
    #[must_use]
    pub const fn number(&self) -> u8 {
        match self {
            Self::One { .. } => 1,
            Self::Two => 2,
            Self::Three => 3,
        }
    }
}

/// The rule for "equal": `|T2 - T3|` at most twice its standard error or 5 % of their mean,
/// whichever is larger (run-to-run noise on a shared machine is larger than a fit's own error).
pub const EQUAL_WITHIN: f64 = 0.05;

/// Decides the case from the fitted per-sample costs and, for case 1, where the lines cross.
#[must_use]
pub fn decide_case(t1: f64, t2: Coef, t3: Coef, rbar_levoy: f64, rbar_fused: f64, sr: f64) -> Case {
    let diff = t3.value - t2.value;
    let tolerance = (2.0 * t2.se.hypot(t3.se)).max(EQUAL_WITHIN * 0.5 * (t2.value + t3.value));
    if diff.abs() <= tolerance {
        Case::Two
    } else if diff > 0.0 {
        let per_unit = rbar_fused * t3.value - rbar_levoy * t2.value;
        let equal_units = if per_unit > 0.0 { t1 / per_unit } else { f64::INFINITY };
        Case::One { equal_units, equal_side: (equal_units * sr).sqrt() }
    } else {
        Case::Three
    }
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
    /// Fused pipeline, two-term model.
    pub fused_predicted_two: f64,
}

/// The fused pipeline's cost split into skipped and shaded samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoTerm {
    /// Seconds per skipped (transparent) sample: resample and classify.
    pub skipped: Coef,
    /// Seconds per composited sample: resample, classify, gradient, shade, composite.
    pub shaded: Coef,
    pub errors: ErrorSummary,
    /// Smallest and largest ratio of skipped to composited samples over the sizes: when they are
    /// nearly equal the two counters are collinear and the split is not determined by the data.
    pub ratio_range: (f64, f64),
    /// True when the two-term model is clearly better (see [`two_term_is_clearly_better`]).
    pub kept: bool,
}

/// The rule for keeping the two-term model over the paper's one-term one: both coefficients
/// positive and known to within 25 % (two standard errors under half their value), and a worst
/// relative error at most half the one-term model's. Anything less is not worth a parameter.
#[must_use]
pub fn two_term_is_clearly_better(two: &TwoTerm, one: &ErrorSummary) -> bool {
    let determined = |c: Coef| c.value > 0.0 && 2.0 * c.se < 0.5 * c.value;
    determined(two.skipped) && determined(two.shaded) && two.errors.worst.abs() <= 0.5 * one.worst.abs()
}

/// The model fitted to one table and one thread mode.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupFit {
    /// Index into [`TABLES`].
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
    /// Diagnostics: `T = a + b N` with a free intercept.
    pub levoy_free: Option<(Coef, Coef)>,
    pub fused_free: Option<(Coef, Coef)>,
    pub levoy_errors: ErrorSummary,
    pub fused_errors: ErrorSummary,
    pub two_term: Option<TwoTerm>,
    pub rows: Vec<RowPrediction>,
    pub case: Case,
}

impl GroupFit {
    /// Worst relative error of the model kept (one-term unless the two-term one is kept).
    #[must_use]
    pub fn worst_error(&self) -> f64 {
        let fused = match &self.two_term {
            Some(t) if t.kept => t.errors.worst,
            _ => self.fused_errors.worst,
        };
        if fused.abs() > self.levoy_errors.worst.abs() { fused } else { self.levoy_errors.worst }
    }
}

fn find(summaries: &[Summary], table: usize, threads: Threads, pipeline: Pipeline) -> Vec<&Summary> {
    let mut v: Vec<&Summary> = summaries
        .iter()
        .filter(|s| s.key.table == table && s.key.threads == threads && s.key.pipeline == pipeline)
        .collect();
    v.sort_by_key(|s| s.key.row);
    v
}

fn slope(points: &[(f64, f64)]) -> Option<Coef> {
    let x: Vec<Vec<f64>> = points.iter().map(|p| vec![p.0]).collect();
    let y: Vec<f64> = points.iter().map(|p| p.1).collect();
    least_squares(&x, &y).map(|c| c[0])
}

fn free_line(points: &[(f64, f64)]) -> Option<(Coef, Coef)> {
    let x: Vec<Vec<f64>> = points.iter().map(|p| vec![1.0, p.0]).collect();
    let y: Vec<f64> = points.iter().map(|p| p.1).collect();
    least_squares(&x, &y).map(|c| (c[0], c[1]))
}

/// Fits one table and thread mode. `None` if a pipeline has fewer than two sizes with samples.
#[must_use]
pub fn fit_group(summaries: &[Summary], table: usize, threads: Threads) -> Option<GroupFit> {
    let levoy = find(summaries, table, threads, Pipeline::Levoy);
    let fused = find(summaries, table, threads, Pipeline::Fused);
    if levoy.len() != fused.len() || levoy.iter().zip(&fused).any(|(l, f)| l.key.row != f.key.row) {
        return None;
    }
    let t1s: Vec<f64> = levoy.iter().map(|s| s.t1_median_s).collect();
    let t1 = crate::measure::median(&t1s);
    let n = |s: &Summary| s.stats.samples as f64;
    let with_rays = |v: &[&Summary]| v.iter().filter(|s| s.stats.samples > 0).count();
    if with_rays(&levoy) < 2 || with_rays(&fused) < 2 {
        return None;
    }
    let t2 = slope(&levoy.iter().map(|s| (n(s), s.median_s - t1)).collect::<Vec<_>>())?;
    let t3 = slope(&fused.iter().map(|s| (n(s), s.median_s)).collect::<Vec<_>>())?;
    let rbar = |v: &[&Summary]| slope(&v.iter().map(|s| (s.units, n(s))).collect::<Vec<_>>()).map(|c| c.value);
    let (rbar_levoy, rbar_fused) = (rbar(&levoy)?, rbar(&fused)?);
    let levoy_free = free_line(&levoy.iter().map(|s| (n(s), s.median_s)).collect::<Vec<_>>());
    let fused_free = free_line(&fused.iter().map(|s| (n(s), s.median_s)).collect::<Vec<_>>());

    // Two terms for the fused pipeline: skipped and composited (shaded) samples.
    let x2: Vec<Vec<f64>> =
        fused.iter().map(|s| vec![s.stats.samples_skipped as f64, s.stats.samples_composited as f64]).collect();
    let y2: Vec<f64> = fused.iter().map(|s| s.median_s).collect();
    let two = least_squares(&x2, &y2);

    let rows: Vec<RowPrediction> = levoy
        .iter()
        .zip(&fused)
        .map(|(l, f)| RowPrediction {
            row: l.key.row,
            units: l.units,
            levoy_measured: l.median_s,
            levoy_predicted: t1 + n(l) * t2.value,
            fused_measured: f.median_s,
            fused_predicted: n(f) * t3.value,
            fused_predicted_two: two.as_ref().map_or(f64::NAN, |c| {
                f.stats.samples_skipped as f64 * c[0].value + f.stats.samples_composited as f64 * c[1].value
            }),
        })
        .collect();
    let levoy_errors = error_summary(rows.iter().map(|r| (r.levoy_predicted, r.levoy_measured)));
    let fused_errors = error_summary(rows.iter().map(|r| (r.fused_predicted, r.fused_measured)));
    let two_term = two.map(|c| {
        let ratios: Vec<f64> = fused
            .iter()
            .filter(|s| s.stats.samples_composited > 0)
            .map(|s| s.stats.samples_skipped as f64 / s.stats.samples_composited as f64)
            .collect();
        let mut t = TwoTerm {
            skipped: c[0],
            shaded: c[1],
            errors: error_summary(rows.iter().map(|r| (r.fused_predicted_two, r.fused_measured))),
            ratio_range: (
                ratios.iter().copied().fold(f64::INFINITY, f64::min),
                ratios.iter().copied().fold(0.0, f64::max),
            ),
            kept: false,
        };
        t.kept = two_term_is_clearly_better(&t, &fused_errors);
        t
    });
    let sr = f64::from(TABLES[table].sr);
    Some(GroupFit {
        table,
        threads,
        t1,
        t2,
        t3,
        rbar_levoy,
        rbar_fused,
        levoy_free,
        fused_free,
        levoy_errors,
        fused_errors,
        two_term,
        rows,
        case: decide_case(t1, t2, t3, rbar_levoy, rbar_fused, sr),
    })
}

/// One T2 and one T3 for both tables together (each table keeps its own T1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PooledFit {
    pub threads: Threads,
    pub t2: Coef,
    pub t3: Coef,
    /// Worst relative error over both tables and both pipelines with these costs.
    pub errors: ErrorSummary,
}

/// Fits T2 and T3 over both tables for one thread mode.
#[must_use]
pub fn fit_pooled(summaries: &[Summary], groups: &[GroupFit], threads: Threads) -> Option<PooledFit> {
    let t1_of = |table: usize| groups.iter().find(|g| g.table == table && g.threads == threads).map(|g| g.t1);
    let points = |p: Pipeline| -> Option<Vec<(f64, f64, f64)>> {
        (0..TABLES.len())
            .flat_map(|t| find(summaries, t, threads, p).into_iter().map(move |s| (t, s)))
            .map(|(t, s)| {
                let t1 = if p == Pipeline::Levoy { t1_of(t)? } else { 0.0 };
                Some((s.stats.samples as f64, s.median_s, t1))
            })
            .collect()
    };
    let (l, f) = (points(Pipeline::Levoy)?, points(Pipeline::Fused)?);
    let t2 = slope(&l.iter().map(|&(n, y, t1)| (n, y - t1)).collect::<Vec<_>>())?;
    let t3 = slope(&f.iter().map(|&(n, y, _)| (n, y)).collect::<Vec<_>>())?;
    let pairs = l.iter().map(|&(n, y, t1)| (t1 + n * t2.value, y)).chain(f.iter().map(|&(n, y, _)| (n * t3.value, y)));
    Some(PooledFit { threads, t2, t3, errors: error_summary(pairs.collect::<Vec<_>>()) })
}

/// The single-thread model fitted to on-CPU time instead of wall time: a check of how much the
/// load of other users of a shared machine moved the wall-time fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CpuFit {
    pub table: usize,
    /// T1 on a CPU: the Levoy frame of size 0 (set-up and RGBO build only).
    pub t1: f64,
    pub t2: Coef,
    pub t3: Coef,
    /// Both pipelines' rows with samples, on CPU time.
    pub errors: ErrorSummary,
    /// Median over the frames with samples of wall time / CPU time (1: no waiting).
    pub wall_over_cpu: f64,
}

/// Fits [`CpuFit`] for one table, or `None` without CPU times or enough sizes.
#[must_use]
pub fn fit_cpu(summaries: &[Summary], table: usize) -> Option<CpuFit> {
    let levoy = find(summaries, table, Threads::Single, Pipeline::Levoy);
    let fused = find(summaries, table, Threads::Single, Pipeline::Fused);
    if summaries.iter().any(|s| !s.cpu_median_s.is_finite()) {
        return None;
    }
    let t1 = levoy.iter().find(|s| s.stats.samples == 0)?.cpu_median_s;
    let n = |s: &Summary| s.stats.samples as f64;
    let rays =
        |v: &[&Summary]| v.iter().filter(|s| s.stats.samples > 0).map(|s| (n(s), s.cpu_median_s)).collect::<Vec<_>>();
    let (l, f) = (rays(&levoy), rays(&fused));
    if l.len() < 2 || f.len() < 2 {
        return None;
    }
    let t2 = slope(&l.iter().map(|&(n, y)| (n, y - t1)).collect::<Vec<_>>())?;
    let t3 = slope(&f.iter().map(|&(n, y)| (n, y)).collect::<Vec<_>>())?;
    let pairs = l.iter().map(|&(n, y)| (t1 + n * t2.value, y)).chain(f.iter().map(|&(n, y)| (n * t3.value, y)));
    let ratios: Vec<f64> = levoy
        .iter()
        .chain(&fused)
        .filter(|s| s.stats.samples > 0 && s.cpu_median_s > 0.0)
        .map(|s| s.median_s / s.cpu_median_s)
        .collect();
    Some(CpuFit {
        table,
        t1,
        t2,
        t3,
        errors: error_summary(pairs.collect::<Vec<_>>()),
        wall_over_cpu: if ratios.is_empty() { f64::NAN } else { crate::measure::median(&ratios) },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_squares_recovers_an_exact_line_and_plane() {
        let x: Vec<Vec<f64>> = (1..6).map(|i| vec![f64::from(i)]).collect();
        let y: Vec<f64> = (1..6).map(|i| 3.0 * f64::from(i)).collect();
        let c = least_squares(&x, &y).unwrap();
        assert!((c[0].value - 3.0).abs() < 1e-12 && c[0].se < 1e-9);
        let x: Vec<Vec<f64>> = (0..6).map(|i| vec![1.0, f64::from(i), f64::from(i * i)]).collect();
        let y: Vec<f64> = (0..6).map(|i| 2.0 - f64::from(i) + 0.5 * f64::from(i * i)).collect();
        let c = least_squares(&x, &y).unwrap();
        for (got, want) in c.iter().zip([2.0, -1.0, 0.5]) {
            assert!((got.value - want).abs() < 1e-9, "{c:?}");
        }
    }

    #[test]
    fn least_squares_refuses_collinear_columns() {
        let x: Vec<Vec<f64>> = (1..6).map(|i| vec![f64::from(i), 2.0 * f64::from(i)]).collect();
        let y: Vec<f64> = (1..6).map(f64::from).collect();
        assert!(least_squares(&x, &y).is_none());
    }

    #[test]
    fn cases_follow_the_paper() {
        let c = |v| Coef { value: v, se: 0.0 };
        assert_eq!(decide_case(1.0, c(2.0), c(1.0), 1.0, 1.0, 0.2), Case::Three);
        assert_eq!(decide_case(1.0, c(1.0), c(1.01), 1.0, 1.0, 0.2), Case::Two);
        // T1 = 1, one unit costs 1 more in the fused pipeline: equal at 1 unit.
        let Case::One { equal_units, equal_side } = decide_case(1.0, c(1.0), c(2.0), 1.0, 1.0, 0.25) else {
            panic!("case 1 expected")
        };
        assert!((equal_units - 1.0).abs() < 1e-12 && (equal_side - 0.5).abs() < 1e-12);
    }

    #[test]
    fn error_summary_ignores_zero_predictions() {
        let e = error_summary([(0.0, 1.0), (1.1, 1.0), (0.8, 1.0)]);
        assert_eq!(e.count, 2);
        assert!((e.worst + 0.2).abs() < 1e-12);
    }
}
