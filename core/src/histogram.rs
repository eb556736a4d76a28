//! A volume's value histogram, and the statistics presets and defaults are placed from:
//! quantiles (percentiles), Otsu's background threshold, whether the voxels are whole numbers and
//! which values occur.
//!
//! # Bins
//! Whole-number volumes whose range spans at most [`BINS`] values get one bin per value (exact
//! counts; `distinct` lists the values that occur); everything else gets [`BINS`] equal bins over
//! the value range. For quantiles a bin's voxels are spread evenly over the bin's interval: an
//! integer bin for value `v` covers `[v - 0.5, v + 0.5]`, clamped to the value range. A quantile is
//! so within one bin width of the exact one (asserted on analytic histograms).

use crate::volume::{Volume, VoxelData};

/// Bins of a histogram (and the most distinct whole values it lists).
pub const BINS: usize = 4096;

/// Voxel counts over a volume's value range, computed once per volume.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    lo: f32,
    hi: f32,
    counts: Vec<u64>,
    total: u64,
    /// One bin per whole value (`lo` is then a whole number).
    integer_bins: bool,
    integer: bool,
}

impl Histogram {
    /// Counts every voxel of `volume`.
    #[must_use]
    pub fn of(volume: &Volume) -> Self {
        let (lo, hi) = volume.value_range();
        let integer = match volume.data() {
            VoxelData::U8(_) | VoxelData::U16(_) => true,
            VoxelData::F32(v) => v.iter().all(|x| x.fract() == 0.0),
        };
        let integer_bins = integer && f64::from(hi) - f64::from(lo) < BINS as f64;
        let bins = if integer_bins { (hi - lo) as usize + 1 } else { BINS };
        let mut counts = vec![0u64; bins];
        let scale = if hi > lo { BINS as f64 / (f64::from(hi) - f64::from(lo)) } else { 0.0 };
        let bin = |v: f32| -> usize {
            if integer_bins {
                (v - lo) as usize
            } else {
                (((f64::from(v) - f64::from(lo)) * scale) as usize).min(BINS - 1)
            }
        };
        match volume.data() {
            VoxelData::U8(v) => v.iter().for_each(|&x| counts[bin(f32::from(x))] += 1),
            VoxelData::U16(v) => v.iter().for_each(|&x| counts[bin(f32::from(x))] += 1),
            VoxelData::F32(v) => v.iter().for_each(|&x| counts[bin(x)] += 1),
        }
        Self { lo, hi, counts, total: volume.voxel_count() as u64, integer_bins, integer }
    }

    /// The value range `(min, max)`.
    #[must_use]
    pub fn range(&self) -> (f32, f32) {
        (self.lo, self.hi)
    }

    /// Voxels counted.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.total
    }

    /// The counts per bin (see the module docs for the bins).
    #[must_use]
    pub fn counts(&self) -> &[u64] {
        &self.counts
    }

    /// Whether every voxel is a whole number.
    #[must_use]
    pub fn is_integer(&self) -> bool {
        self.integer
    }

    /// The values that occur, ascending, with their counts, when the volume is whole-numbered
    /// with a range of at most [`BINS`] values; `None` otherwise.
    #[must_use]
    pub fn distinct(&self) -> Option<Vec<(f32, u64)>> {
        self.integer_bins.then(|| {
            self.counts.iter().enumerate().filter(|(_, c)| **c > 0).map(|(i, c)| (self.lo + i as f32, *c)).collect()
        })
    }

    /// The interval bin `i` covers (clamped to the value range).
    fn bin_interval(&self, i: usize) -> (f64, f64) {
        let (lo, hi) = (f64::from(self.lo), f64::from(self.hi));
        if self.integer_bins {
            let v = lo + i as f64;
            ((v - 0.5).max(lo), (v + 0.5).min(hi))
        } else {
            let w = (hi - lo) / BINS as f64;
            (lo + i as f64 * w, if i + 1 == BINS { hi } else { lo + (i + 1) as f64 * w })
        }
    }

    /// Share of the voxels whose value lies in `[a, b]`, counting whole bins whose interval lies
    /// inside and a partial bin in proportion (exact for one-bin-per-value histograms when `a` and
    /// `b` are whole values widened by 0.5).
    #[must_use]
    pub fn fraction_between(&self, a: f32, b: f32) -> f64 {
        if self.total == 0 || b < a {
            return 0.0;
        }
        let (a, b) = (f64::from(a), f64::from(b));
        let mut n = 0.0;
        for (i, &c) in self.counts.iter().enumerate() {
            if c == 0 {
                continue;
            }
            let (x0, x1) = self.bin_interval(i);
            if x1 <= x0 {
                // A single-value bin (a constant volume, or an end bin clamped to a point).
                if (a..=b).contains(&x0) {
                    n += c as f64;
                }
                continue;
            }
            let overlap = (x1.min(b) - x0.max(a)).max(0.0);
            n += c as f64 * overlap / (x1 - x0);
        }
        n / self.total as f64
    }

    /// The value below which a share `q` (in `[0, 1]`) of the voxels lies.
    #[must_use]
    pub fn quantile(&self, q: f64) -> f32 {
        self.quantile_of(0, q)
    }

    /// The quantile `q` of the voxels above `threshold` (the foreground, when `threshold` is a
    /// background threshold such as [`Histogram::otsu`]); the maximum when none lies above it.
    #[must_use]
    pub fn quantile_above(&self, threshold: f32, q: f64) -> f32 {
        let first = (0..self.counts.len()).find(|&i| self.bin_interval(i).0 >= f64::from(threshold));
        match first {
            // Bins entirely above the threshold: the partial bin holding it is left out, so the
            // foreground starts at the first bin above (within one bin of the exact answer).
            Some(i) if self.counts[i..].iter().any(|&c| c > 0) => self.quantile_of(i, q),
            _ => self.hi,
        }
    }

    /// Quantile `q` of the voxels in bins `from..`.
    fn quantile_of(&self, from: usize, q: f64) -> f32 {
        let q = if q.is_nan() { 0.0 } else { q.clamp(0.0, 1.0) };
        let total: u64 = self.counts[from..].iter().sum();
        if total == 0 {
            return self.lo;
        }
        let target = q * total as f64;
        let mut below = 0.0;
        for (i, &c) in self.counts.iter().enumerate().skip(from) {
            if c == 0 {
                continue;
            }
            let c = c as f64;
            if below + c >= target {
                let (x0, x1) = self.bin_interval(i);
                let t = ((target - below) / c).clamp(0.0, 1.0);
                return (x0 + t * (x1 - x0)).clamp(f64::from(self.lo), f64::from(self.hi)) as f32;
            }
            below += c;
        }
        self.hi
    }

    /// Otsu's threshold: the value splitting the histogram into two classes of the largest
    /// between-class variance (the background/foreground cut of a scan with air around it).
    /// Returned as the upper edge of the last background bin.
    #[must_use]
    pub fn otsu(&self) -> f32 {
        let centre = |i: usize| {
            let (a, b) = self.bin_interval(i);
            0.5 * (a + b)
        };
        let n = self.total as f64;
        if n == 0.0 {
            return self.lo;
        }
        let sum: f64 = self.counts.iter().enumerate().map(|(i, &c)| c as f64 * centre(i)).sum();
        let (mut w0, mut sum0, mut best, mut best_i) = (0.0, 0.0, -1.0, 0);
        for (i, &c) in self.counts.iter().enumerate() {
            w0 += c as f64;
            sum0 += c as f64 * centre(i);
            let w1 = n - w0;
            if w0 == 0.0 || w1 <= 0.0 {
                continue;
            }
            let (m0, m1) = (sum0 / w0, (sum - sum0) / w1);
            let between = w0 * w1 * (m0 - m1) * (m0 - m1);
            if between > best {
                (best, best_i) = (between, i);
            }
        }
        self.bin_interval(best_i).1 as f32
    }
}
