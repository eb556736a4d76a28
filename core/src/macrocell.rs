//! Macrocells: the grid of cubes of cells that empty-space skipping classifies ([`MacroGrid`]),
//! and the per-macrocell value ranges a volume caches ([`MinMax`]). Below the volume and
//! everything that reads these ranges (the volume's cache, the prefilter's coefficients, Levoy's
//! RGBO maxima and [`crate::empty_space`]): it depends on nothing else in the crate.

/// Cells per macrocell side of the fine grid, chosen when it stays small enough
/// ([`FINE_MAX_MACROCELLS`]).
pub const FINE: usize = 4;

/// Cells per macrocell side of the coarse grid, for every larger volume.
pub const COARSE: usize = 8;

/// The most macrocells the fine grid may have. Every frame classifies every macrocell and builds
/// its reach map, serially, before its rays start: at this bound that costs no more than the
/// coarse grid of a 512^3 volume. A smaller macrocell hugs surfaces closer, so rays take fewer of
/// the transparent samples beside them, for the same image (docs/decisions.md, "Empty-space
/// skipping").
pub const FINE_MAX_MACROCELLS: usize = 1 << 18;

/// The macrocell grid of a volume: how many cells a macrocell has on a side, and how many
/// macrocells there are per axis (the last ones may be cut short by the volume's border).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MacroGrid {
    /// Cells per macrocell side ([`FINE`] or [`COARSE`]).
    pub size: usize,
    /// Macrocells per axis.
    pub cells: [usize; 3],
}

impl MacroGrid {
    /// The grid for a volume of `dims` voxels: [`FINE`] macrocells when there are at most
    /// [`FINE_MAX_MACROCELLS`] of them, else [`COARSE`] ones.
    #[must_use]
    pub fn of(dims: [usize; 3]) -> Self {
        let fine = Self::with_size(dims, FINE);
        if fine.count() <= FINE_MAX_MACROCELLS { fine } else { Self::with_size(dims, COARSE) }
    }

    /// The grid of `size`-cell macrocells over a volume of `dims` voxels.
    #[must_use]
    pub fn with_size(dims: [usize; 3], size: usize) -> Self {
        Self { size, cells: dims.map(|n| n.saturating_sub(1).div_ceil(size).max(1)) }
    }

    /// Macrocells in the grid.
    #[must_use]
    pub fn count(&self) -> usize {
        self.cells.iter().product()
    }
}

/// Per-macrocell value range of a volume, computed once per volume.
#[derive(Clone, Debug, PartialEq)]
pub struct MinMax {
    pub grid: MacroGrid,
    /// `(min, max)` over each macrocell's voxels, without and with a one-voxel apron.
    pub range: Vec<(f32, f32)>,
    pub range_apron: Vec<(f32, f32)>,
    /// A 64-bit hash (FNV-1a) of the grid and of every range's bits: equal ranges have equal
    /// fingerprints, so a classification kept under a key that holds it is never taken for
    /// another volume's (`empty_space::ClassKey`).
    pub fingerprint: u64,
}

impl MinMax {
    /// The ranges of `grid`'s macrocells, with their fingerprint.
    #[must_use]
    pub fn from_ranges(grid: MacroGrid, range: Vec<(f32, f32)>, range_apron: Vec<(f32, f32)>) -> Self {
        let words = grid.cells.iter().map(|&n| n as u64).chain([grid.size as u64]);
        let bits =
            range.iter().chain(&range_apron).flat_map(|&(lo, hi)| [u64::from(lo.to_bits()), u64::from(hi.to_bits())]);
        let fingerprint =
            words.chain(bits).fold(0xcbf2_9ce4_8422_2325u64, |h, w| (h ^ w).wrapping_mul(0x100_0000_01b3));
        Self { grid, range, range_apron, fingerprint }
    }
}

/// `(min, max)` of `value(linear index)` over each macrocell's voxels
/// `[s b - apron, s b + s + apron]` per axis (`s` the grid's size; clamped to the volume), x
/// fastest. The box is separable: the range over x of each row of voxels first, then over y of
/// those, then over z, so each voxel is read once (`value` is called once per voxel) and the
/// work is a few operations a voxel, not one per voxel and macrocell that holds it.
#[must_use]
pub fn ranges(dims: [usize; 3], grid: MacroGrid, apron: usize, value: impl Fn(usize) -> f32) -> Vec<(f32, f32)> {
    let s = grid.size;
    let [cx, cy, cz] = grid.cells;
    let [nx, ny, nz] = dims;
    let span = |b: usize, n: usize| (b * s).saturating_sub(apron)..=(b * s + s + apron).min(n - 1);
    // Over x: per row of voxels (j, k) and macrocell column bx, at bx + cx (j + ny k), as two
    // planes (lows, highs) so that the passes over y and z run over whole rows of them.
    let mut row = vec![0.0f32; nx];
    let (mut lo_x, mut hi_x) = (Vec::with_capacity(cx * ny * nz), Vec::with_capacity(cx * ny * nz));
    for r in 0..ny * nz {
        for (i, v) in row.iter_mut().enumerate() {
            *v = value(r * nx + i);
        }
        for bx in 0..cx {
            let (lo, hi) = extremes(&row[span(bx, nx)]);
            lo_x.push(lo);
            hi_x.push(hi);
        }
    }
    // Over y, at bx + cx (by + cy k); then over z, at bx + cx (by + cy bz).
    let (lo_y, hi_y) = join_rows(&lo_x, &hi_x, cx, ny, nz, cy, |by| span(by, ny));
    let (lo, hi) = join_rows(&lo_y, &hi_y, cx * cy, nz, 1, cz, |bz| span(bz, nz));
    lo.into_iter().zip(hi).collect()
}

/// `(min, max)` of a non-empty run of finite values (plain comparisons: the volume's values are
/// finite, so no NaN handling is needed, and this is what a vector unit does lane by lane).
#[inline]
fn extremes(values: &[f32]) -> (f32, f32) {
    let (mut lo, mut hi) = (values[0], values[0]);
    for &v in &values[1..] {
        lo = if v < lo { v } else { lo };
        hi = if v > hi { v } else { hi };
    }
    (lo, hi)
}

/// The pass of [`ranges`] along one axis: planes of `outer` blocks of `n` rows of `inner` values,
/// and per output row `b` of `cells` the element-wise (min, max) over input rows `span(b)`.
fn join_rows(
    lo: &[f32],
    hi: &[f32],
    inner: usize,
    n: usize,
    outer: usize,
    cells: usize,
    span: impl Fn(usize) -> std::ops::RangeInclusive<usize>,
) -> (Vec<f32>, Vec<f32>) {
    let (mut out_lo, mut out_hi) =
        (Vec::with_capacity(inner * cells * outer), Vec::with_capacity(inner * cells * outer));
    for o in 0..outer {
        for b in 0..cells {
            let rows = span(b);
            let first = inner * (*rows.start() + n * o);
            let (mut l, mut h) = (lo[first..first + inner].to_vec(), hi[first..first + inner].to_vec());
            for j in rows.skip(1) {
                let at = inner * (j + n * o);
                for (a, &v) in l.iter_mut().zip(&lo[at..at + inner]) {
                    *a = if v < *a { v } else { *a };
                }
                for (a, &v) in h.iter_mut().zip(&hi[at..at + inner]) {
                    *a = if v > *a { v } else { *a };
                }
            }
            out_lo.extend(l);
            out_hi.extend(h);
        }
    }
    (out_lo, out_hi)
}
