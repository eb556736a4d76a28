//! Bootstrap over repetitions: a seeded SplitMix64 generator (deterministic: the same run gives
//! the same intervals), resampling with replacement, and percentile intervals.

/// SplitMix64 (Steele, Lea and Flood 2014): tiny, seeded, statistically good enough for
/// resampling indices.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    #[must_use]
    pub const fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`), by Lemire's multiply-shift (bias below 2^-32 for small n).
    pub fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }
}

/// The median of `v` resampled with replacement (as many draws as values).
///
/// # Panics
/// If `v` is empty.
pub fn resampled_median(v: &[f64], rng: &mut Rng) -> f64 {
    assert!(!v.is_empty(), "nothing to resample");
    let draw: Vec<f64> = (0..v.len()).map(|_| v[rng.below(v.len())]).collect();
    crate::measure::median(&draw)
}

/// Resamples drawn by default.
pub const RESAMPLES: usize = 1000;
/// The seed of every bootstrap in a report.
pub const SEED: u64 = 0x5EED_2026_0016;

/// A central interval: the 2.5th and 97.5th percentiles of a bootstrap distribution, with the
/// point estimate from the original data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub point: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    /// `point` with the percentile interval of `draws` (non-finite draws are dropped; with none
    /// left the interval is the point).
    #[must_use]
    pub fn from_draws(point: f64, draws: &[f64]) -> Self {
        let mut d: Vec<f64> = draws.iter().copied().filter(|v| v.is_finite()).collect();
        if d.is_empty() {
            return Self { point, lo: point, hi: point };
        }
        d.sort_by(f64::total_cmp);
        Self { point, lo: percentile(&d, 0.025), hi: percentile(&d, 0.975) }
    }

    /// True when `v` lies inside `[lo, hi]`.
    #[must_use]
    pub fn contains(&self, v: f64) -> bool {
        (self.lo..=self.hi).contains(&v)
    }

    /// Scaled by `k` (positive).
    #[must_use]
    pub fn scaled(self, k: f64) -> Self {
        Self { point: self.point * k, lo: self.lo * k, hi: self.hi * k }
    }
}

/// The `q` quantile of sorted `v` by linear interpolation between order statistics.
///
/// # Panics
/// If `v` is empty.
#[must_use]
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    assert!(!sorted.is_empty(), "percentile of nothing");
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < sorted.len() { sorted[i] + f * (sorted[i + 1] - sorted[i]) } else { sorted[i] }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_generator_is_seeded_and_uniform_enough() {
        let (mut a, mut b) = (Rng::new(7), Rng::new(7));
        assert_eq!(a.next_u64(), b.next_u64());
        let mut counts = [0usize; 5];
        for _ in 0..50_000 {
            counts[a.below(5)] += 1;
        }
        assert!(counts.iter().all(|&c| (9_500..10_500).contains(&c)), "{counts:?}");
    }

    #[test]
    fn percentiles_interpolate_order_statistics() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&v, 0.5), 3.0);
        assert_eq!(percentile(&v, 1.0), 5.0);
        assert!((percentile(&v, 0.125) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn the_bootstrap_interval_of_a_median_covers_it_and_shrinks_with_constant_data() {
        let mut rng = Rng::new(SEED);
        let v = [10.0, 11.0, 9.0, 10.5, 30.0, 10.2, 9.8];
        let draws: Vec<f64> = (0..RESAMPLES).map(|_| resampled_median(&v, &mut rng)).collect();
        let i = Interval::from_draws(crate::measure::median(&v), &draws);
        assert!(i.lo <= i.point && i.point <= i.hi, "{i:?}");
        assert!(i.hi < 30.0, "one outlier does not drag the median's interval: {i:?}");
        let c = [5.0; 6];
        let draws: Vec<f64> = (0..100).map(|_| resampled_median(&c, &mut rng)).collect();
        assert_eq!(Interval::from_draws(5.0, &draws), Interval { point: 5.0, lo: 5.0, hi: 5.0 });
    }
}
