//! Every sentence of the report that states a finding is a function of the numbers it is about,
//! so a claim its table contradicts cannot be printed: the words ("faster", "rises", "case 1",
//! "agree") are chosen from the numbers here, and the tests feed numbers that contradict each
//! default wording and check that the sentence follows the numbers.

use crate::bootstrap::Interval;
use crate::model::Case;
use crate::uncertainty::{Faster, GroupUncertainty, RowRatio};
use voxcast_core::SimdPath;

/// A share as a percentage without false precision: "100 %" only when every draw agrees.
#[must_use]
pub fn share(v: f64) -> String {
    if v >= 1.0 {
        "100 %".to_owned()
    } else if v > 0.995 {
        "over 99.5 %".to_owned()
    } else if v <= 0.0 {
        "0 %".to_owned()
    } else if v < 0.005 {
        "under 0.5 %".to_owned()
    } else {
        format!("{:.0} %", v * 100.0)
    }
}

/// Two significant figures (all integer digits when there are more), for quantities whose
/// interval is wider than a percent.
#[must_use]
pub fn sig(v: f64) -> String {
    if !v.is_finite() {
        return "–".to_owned();
    }
    if v == 0.0 {
        return "0".to_owned();
    }
    let mag = v.abs().log10().floor() as i32;
    let decimals = (1 - mag).max(0) as usize;
    let round = 10f64.powi(mag - 1);
    let r = (v / round).round() * round;
    format!("{r:.decimals$}")
}

/// "12 [11, 13]" with [`sig`] on each number, scaled by `k`.
#[must_use]
pub fn interval(i: &Interval, k: f64) -> String {
    format!("{} [{}, {}]", sig(i.point * k), sig(i.lo * k), sig(i.hi * k))
}

/// The case verdict with its bootstrap share. Firm ("it is case N") only when at least 95 % of
/// the draws agree with the point estimate; otherwise every case's share is given.
#[must_use]
pub fn verdict(point: Case, u: &GroupUncertainty) -> String {
    let s = u.share(point);
    if s >= 0.95 {
        format!("case {} ({}) in {} of {} bootstrap draws", point.number(), point.relation(), share(s), u.resamples)
    } else {
        let parts: Vec<String> = Case::ALL
            .iter()
            .filter(|c| u.share(**c) > 0.0)
            .map(|c| format!("case {} in {}", c.number(), share(u.share(*c))))
            .collect();
        format!(
            "not settled: the point estimate is case {}, but the bootstrap gives {}",
            point.number(),
            parts.join(", ")
        )
    }
}

/// What the measured rows say about the model's crossover: where the fused pipeline is faster
/// (its whole interval of T_Levoy / T_New above 1), slower, or undecided, and whether that
/// agrees with the crossover interval (units; `None` when the model has no crossing).
#[must_use]
pub fn crossover_against_rows(crossover: Option<(&Interval, f64)>, rows: &[RowRatio]) -> String {
    let list = |f: Faster| -> Vec<String> {
        rows.iter().filter(|r| r.faster() == f).map(|r| format!("{}k", sig(r.units / 1e3))).collect()
    };
    let (fused, levoy, undecided) = (list(Faster::Fused), list(Faster::Levoy), list(Faster::Undecided));
    let show = |v: &[String]| if v.is_empty() { "none".to_owned() } else { v.join(", ") };
    let measured = format!(
        "measured (each row's bootstrap interval of T_Levoy / T_New): fused faster at X·Y/SR = {}; Levoy faster at {}; \
         undecided at {}",
        show(&fused),
        show(&levoy),
        show(&undecided)
    );
    match crossover {
        Some((x, crossing_share)) => {
            let contradict: Vec<String> = rows
                .iter()
                .filter(|r| {
                    (r.units < x.lo && r.faster() == Faster::Levoy) || (r.units > x.hi && r.faster() == Faster::Fused)
                })
                .map(|r| format!("{}k", sig(r.units / 1e3)))
                .collect();
            let head = format!(
                "the model's crossover is at X·Y/SR ≈ {}k, 95 % interval [{}k, {}k] (a crossing in {} of the draws); {measured}",
                sig(x.point / 1e3),
                sig(x.lo / 1e3),
                sig(x.hi / 1e3),
                share(crossing_share)
            );
            if contradict.is_empty() {
                format!("{head}. The rows agree with the model: none is on the wrong side of the interval.")
            } else {
                format!(
                    "{head}. The rows **contradict** the model's crossover at {}: the fitted lines do not describe \
                     these rows.",
                    contradict.join(", ")
                )
            }
        }
        None => {
            if levoy.is_empty() {
                format!(
                    "the model has no crossover (the fused pipeline is cheaper per unit); {measured}, which agrees."
                )
            } else {
                format!(
                    "the model has no crossover (the fused pipeline is cheaper per unit), but it is {measured}: the \
                     rows **contradict** the model at {}.",
                    levoy.join(", ")
                )
            }
        }
    }
}

/// How a cost changed between two settings, from the bootstrap interval of the relative change
/// `b / a - 1`: "rises by 13 % [9, 17]", "falls by ...", or "does not change measurably".
#[must_use]
pub fn change(rel: &Interval) -> String {
    let body = |v: &Interval, k: f64| format!("{} % [{}, {}]", sig(v.point * k), sig(v.lo * k), sig(v.hi * k));
    if rel.lo > 0.0 {
        format!("rises by {}", body(rel, 100.0))
    } else if rel.hi < 0.0 {
        let neg = Interval { point: -rel.point, lo: -rel.hi, hi: -rel.lo };
        format!("falls by {}", body(&neg, 100.0))
    } else {
        format!(
            "does not change measurably ({} %, interval [{}, {}] includes 0)",
            sig(rel.point * 100.0),
            sig(rel.lo * 100.0),
            sig(rel.hi * 100.0)
        )
    }
}

/// "fewer" / "more" / "as many" for `ours` against `theirs`.
#[must_use]
pub fn fewer_more(ours: f64, theirs: f64) -> &'static str {
    if (ours - theirs).abs() < 1e-9 * theirs.abs().max(1.0) {
        "as many"
    } else if ours < theirs {
        "fewer"
    } else {
        "more"
    }
}

/// A frame's sample path as the report names it: "scalar loop" (`simd: false`), or the SIMD
/// path the core runs (`RenderSettings::simd_path`, else the one detected at run time) with its
/// lane count, e.g. "avx2, 8 lanes" (the trilinear kernels of both pipelines take that many
/// consecutive samples of a ray per batch).
#[must_use]
pub fn sample_path(simd: bool, path: SimdPath) -> String {
    if simd { format!("{}, {} lanes", path.name(), path.lanes()) } else { "scalar loop".to_owned() }
}

/// The lerp comparison: the paper's argument (28 against 15 per sample) against the counts of
/// this workload.
#[must_use]
pub fn lerp_sentence(levoy: f64, fused: f64) -> String {
    let who = if levoy > fused {
        "Levoy's pipeline does more lerps per sample, as the paper argues"
    } else {
        "the fused pipeline does as many or more lerps per sample than Levoy's, the reverse of the paper's argument"
    };
    format!(
        "Per sample taken, Levoy's pipeline does {} lerps (the paper counts 28) and the fused one {} (the paper counts 15): \
         {who}, with a ratio of {:.2} instead of the paper's 1.87",
        sig(levoy),
        sig(fused),
        levoy / fused
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iv(point: f64, lo: f64, hi: f64) -> Interval {
        Interval { point, lo, hi }
    }

    fn unc(shares: [f64; 3]) -> GroupUncertainty {
        GroupUncertainty {
            t1: iv(0.03, 0.029, 0.031),
            t2: iv(20e-9, 19e-9, 21e-9),
            t3: iv(24e-9, 23e-9, 25e-9),
            t2_over_t3: iv(0.83, 0.8, 0.86),
            crossover: iv(5e5, 4e5, 6e5),
            crossing_share: 1.0,
            case_shares: shares,
            rows: vec![],
            resamples: 1000,
            t2_draws: vec![],
            t3_draws: vec![],
        }
    }

    fn row(units: f64, point: f64, lo: f64, hi: f64) -> RowRatio {
        RowRatio { row: 0, units, ratio: iv(point, lo, hi) }
    }

    #[test]
    fn the_verdict_is_firm_only_when_the_draws_agree() {
        assert!(verdict(Case::One, &unc([1.0, 0.0, 0.0])).starts_with("case 1 (T2 < T3) in 100 %"));
        let split = verdict(Case::One, &unc([0.6, 0.3, 0.1]));
        assert!(split.starts_with("not settled"), "{split}");
        assert!(
            split.contains("case 1 in 60 %") && split.contains("case 2 in 30 %") && split.contains("case 3 in 10 %")
        );
        // A point estimate the draws contradict is not printed as the verdict.
        let wrong = verdict(Case::Three, &unc([0.97, 0.03, 0.0]));
        assert!(wrong.starts_with("not settled"), "{wrong}");
    }

    #[test]
    fn rows_that_contradict_the_crossover_are_named() {
        let x = iv(500_000.0, 450_000.0, 550_000.0);
        let agree = [row(100_000.0, 1.8, 1.7, 1.9), row(500_000.0, 1.0, 0.95, 1.05), row(1_500_000.0, 0.9, 0.85, 0.95)];
        let s = crossover_against_rows(Some((&x, 1.0)), &agree);
        assert!(s.contains("The rows agree") && !s.contains("contradict"), "{s}");
        assert!(s.contains("fused faster at X·Y/SR = 100k") && s.contains("Levoy faster at 1500k"), "{s}");
        // The example: fused still faster (L/N above 1) beyond the claimed crossover.
        let against =
            [row(100_000.0, 1.8, 1.7, 1.9), row(600_000.0, 1.06, 1.02, 1.1), row(1_500_000.0, 0.9, 0.85, 0.95)];
        let s = crossover_against_rows(Some((&x, 1.0)), &against);
        assert!(s.contains("**contradict**") && s.contains("at 600k"), "{s}");
        let none = crossover_against_rows(None, &against);
        assert!(none.contains("**contradict**") && none.contains("1500k"), "{none}");
        let none_ok = crossover_against_rows(None, &[row(1e5, 2.0, 1.5, 2.5)]);
        assert!(none_ok.ends_with("which agrees."), "{none_ok}");
    }

    #[test]
    fn changes_are_described_by_their_intervals() {
        assert!(change(&iv(0.13, 0.09, 0.17)).starts_with("rises by 13 % [9.0, 17]"));
        assert!(change(&iv(-0.2, -0.3, -0.1)).starts_with("falls by 20 % [10, 30]"));
        assert!(change(&iv(0.05, -0.02, 0.12)).starts_with("does not change measurably"));
    }

    #[test]
    fn the_lerp_sentence_follows_the_counts() {
        assert!(lerp_sentence(9.1, 7.3).contains("Levoy's pipeline does more lerps per sample, as the paper argues"));
        assert!(lerp_sentence(7.0, 7.3).contains("the reverse of the paper's argument"));
        assert_eq!(fewer_more(7.0, 15.0), "fewer");
        assert_eq!(fewer_more(28.0, 15.0), "more");
    }

    #[test]
    fn the_sample_path_names_its_lanes() {
        assert_eq!(sample_path(false, SimdPath::Avx2), "scalar loop");
        assert_eq!(sample_path(true, SimdPath::Avx2), "avx2, 8 lanes");
        assert_eq!(sample_path(true, SimdPath::Avx512), "avx512, 16 lanes");
        assert!(sample_path(true, SimdPath::Baseline).ends_with(", 4 lanes"));
    }

    #[test]
    fn numbers_are_rounded_to_what_their_intervals_support() {
        assert_eq!(sig(618_037.0), "620000");
        assert_eq!(sig(20.53), "21");
        assert_eq!(sig(0.0123), "0.012");
        assert_eq!(sig(1.234), "1.2");
        assert_eq!(sig(150.0), "150");
        assert_eq!(sig(-0.26), "-0.26");
        assert_eq!(share(0.999), "over 99.5 %");
        assert_eq!(share(0.5), "50 %");
    }
}
