//! Empty-space skipping, the paper's "hierarchical spatial enumeration" in one level: a grid of
//! macrocells, each `s` cells on a side ([`MacroGrid`]: 4, or 8 for large volumes), classified
//! per frame as empty when no sample inside it can be visible. Rays leap over empty macrocells
//! without sampling them, across whole cubes of them at once ([`reach_maps`]).
//!
//! Exactness: every reconstruction's value lies within a known bound of the voxels it reads
//! ([`crate::reconstruction::ValueBound`]). A trilinear sample in a cell is a convex combination
//! of the cell's eight corners, so its value lies within the min..max of the voxels of the
//! macrocell's cells (voxels `[sb, sb + s]`, faces shared with the neighbours). The cubics read
//! the 4x4x4 taps `i - 1 ..= i + 2` around a cell of origin `i` in `[sb, sb + s - 1]`: one voxel
//! before the macrocell's first cell and two after its last cell's origin, i.e. the voxels
//! `[sb - 1, sb + s + 1]` (the range with a one-voxel apron). The B-spline is a convex combination of
//! them; Catmull–Rom's negative lobes can leave their range `[m, M]` by at most
//! [`crate::reconstruction::CATMULL_ROM_OVERSHOOT`]` (M - m)` on each side, so its range is
//! widened by that. Every range is widened further by [`ROUNDING_MARGIN`] of its magnitude for
//! float rounding (the 64-term sums of the cubics round by far less). If every lookup-table entry
//! the widened range can reach has opacity at or below the skip threshold, every sample in the
//! macrocell would be skipped anyway: leaping changes no pixel and no counter but
//! `samples_leapt` (asserted in the tests for every method). Levoy's pipeline classifies
//! macrocells from the stored RGBO opacities instead, which is exact for what it resamples.

use crate::lanes::TWO_23;
pub use crate::macrocell::{MacroGrid, MinMax, ranges};
use crate::ray::RaySegment;
use crate::reconstruction::ValueBound;
use crate::sampling::Lattice;
use crate::transfer::{LUT_SIZE, Lut};
use glam::{Vec3, Vec3A};

/// Relative margin added to every macrocell range for float rounding: a reconstruction's value
/// is a weighted sum of at most 64 voxels whose computed result may differ from the exact one by
/// a few units in the last place of the largest magnitude involved (2^-24 each); 1e-4 of it is
/// far more, and far less than a lookup-table entry (1/1024 of the value range).
pub const ROUNDING_MARGIN: f32 = 1e-4;

/// `[lo, hi]` widened by `overshoot (hi - lo)` and the rounding margin on each side.
#[inline]
#[must_use]
pub fn widen(lo: f32, hi: f32, overshoot: f32) -> (f32, f32) {
    let extra = overshoot * (hi - lo) + ROUNDING_MARGIN * lo.abs().max(hi.abs());
    (lo - extra, hi + extra)
}

/// A stretch of a ray's samples inside one macrocell (see [`EmptySpace::run`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MacrocellRun {
    /// The macrocell holds no visible sample: the run is leapt over.
    pub empty: bool,
    /// Index of the first sample after the run.
    pub end: u32,
}

/// Per-ray constants of the macrocell walk ([`EmptySpace::walk`]).
#[derive(Clone, Copy, Debug)]
pub struct Walk {
    pub(crate) inv_delta: Vec3A,
    /// Per axis: 1 where the ray moves up, -1 down, 0 where it does not move.
    pub(crate) sign: Vec3A,
    /// Per axis: 1 where the ray moves up, else 0 (a box's exit face is its far face there).
    pub(crate) up: Vec3A,
    /// Per axis: `sign` times the outermost macrocell coordinate in the ray's direction
    /// (`cells - 1` up, 0 down); a box whose exit coordinate times `sign` reaches it exits the
    /// domain (on an axis the ray does not move along both are 0: never bounded there).
    pub(crate) edge: Vec3A,
    pub(crate) margin: Vec3A,
    /// The lattice's largest voxel coordinates, `n - 1`.
    pub(crate) max: Vec3A,
    /// Cells per macrocell side, and its inverse (both powers of two: exact).
    pub(crate) size: f32,
    pub(crate) inv_size: f32,
    /// The last macrocell's coordinates, `cells - 1`.
    pub(crate) last: Vec3A,
    /// Linear-index strides of macrocell coordinates, `(1, cx, cx cy)`.
    pub(crate) strides: [usize; 3],
    /// Where the reach map of the ray's octant starts ([`EmptySpace::walk`]; 0 from
    /// [`Walk::new`]).
    pub(crate) reach_base: usize,
}

impl Walk {
    /// The per-ray constants of a walk over the macrocells of `grid`, on a lattice whose largest
    /// voxel coordinates are `max` (`n - 1`).
    #[inline(always)]
    #[must_use]
    pub fn new(grid: MacroGrid, max: Vec3, ray: &RaySegment) -> Self {
        let cells = grid.cells;
        let d = Vec3A::from(ray.delta);
        let still = d.cmpeq(Vec3A::ZERO);
        let up = d.cmpgt(Vec3A::ZERO);
        let sign = Vec3A::select(still, Vec3A::ZERO, Vec3A::select(up, Vec3A::ONE, Vec3A::NEG_ONE));
        let last = Vec3A::from_array(cells.map(|n| (n - 1) as f32));
        Self {
            // Axes the ray does not move along get 0 (their steps are set infinite in `exit`).
            inv_delta: Vec3A::select(still, Vec3A::ZERO, d.recip()),
            sign,
            up: Vec3A::select(up, Vec3A::ONE, Vec3A::ZERO),
            edge: Vec3A::select(up, last, Vec3A::ZERO) * sign,
            margin: Vec3A::select(still, Vec3A::ZERO, 1e-3 * d.signum()),
            max: Vec3A::from(max),
            size: grid.size as f32,
            inv_size: 1.0 / grid.size as f32,
            last,
            strides: [1, cells[0], cells[0] * cells[1]],
            reach_base: 0,
        }
    }

    /// The macrocell of the sample at voxel position `p`: its coordinates,
    /// `min(floor(clamp(p)) / s, cells - 1)` per axis, and its linear index. Every coordinate is
    /// a whole number below 2^23 (a lattice axis has fewer than 2^24 voxels, a macrocell at least
    /// 2 on a side), so the truncation `(v + 2^23) - 2^23` (one less where that rounded up) and
    /// the integers from the mantissa bits are exact, with no saturating conversion.
    #[inline(always)]
    #[must_use]
    pub fn locate(&self, p: Vec3) -> (Vec3A, usize) {
        let q = (Vec3A::from(p).clamp(Vec3A::ZERO, self.max)) * self.inv_size;
        let r = (q + TWO_23) - TWO_23;
        let b = (r - Vec3A::select(r.cmpgt(q), Vec3A::ONE, Vec3A::ZERO)).min(self.last);
        let [x, y, z] = (b + TWO_23).to_array().map(|v| (v.to_bits() - TWO_23.to_bits()) as usize);
        (b, x + self.strides[1] * y + self.strides[2] * z)
    }

    /// The index of the first sample after sample `k` of `ray` (at `p`, inside the box) that may
    /// lie outside the box of macrocells from `b` (coordinates) to `r` macrocells ahead of it in
    /// the ray's direction along every axis (clipped to the grid; the ray, moving away from the
    /// box's other faces, can only leave it through these). Boxes at the border extend over the
    /// outer half voxel (which reads clamp-to-edge, i.e. from the same cells) and beyond: a ray
    /// leaving through them leaves the domain. Conservative: the exit is pulled back by 1e-3 voxel
    /// (far more than the rounding of `p` and of the step count), so samples `k .. exit` all lie
    /// in the box.
    #[inline(always)]
    #[must_use]
    pub fn exit(&self, p: Vec3, b: Vec3A, r: f32, ray: &RaySegment, k: u32) -> u32 {
        // The box's coordinate on the exit side, per axis: `b + r` up, `b - r` down.
        let e = b + self.sign * r;
        let outer = (e * self.sign).cmpge(self.edge);
        // Its exit face: `(e + 1) s` up, `e s` down. Samples advance by ray.delta: how many
        // steps stay inside the box, per axis.
        let steps = ((e + self.up) * self.size - Vec3A::from(p) - self.margin) * self.inv_delta;
        let steps = Vec3A::select(outer, Vec3A::INFINITY, steps).min_element().max(0.0);
        // Samples k+1 ..= k+floor(steps) are still inside: the first that may not be is after them
        // (the ray's end when that is nearer, or when no face bounds the box).
        let room = ray.samples.saturating_sub(k.saturating_add(1));
        if steps < room as f32 {
            k.saturating_add(1).saturating_add(steps as u32).min(ray.samples)
        } else {
            ray.samples
        }
    }

    /// The macrocell of sample `k` (at `p`) and the index of the first later sample that may lie
    /// outside it (the walk of a test that depends on more than the macrocell, as the modes').
    #[inline(always)]
    #[must_use]
    pub fn cell_run(&self, p: Vec3, ray: &RaySegment, k: u32) -> (usize, u32) {
        let (b, index) = self.locate(p);
        (index, self.exit(p, b, 0.0, ray, k))
    }
}

/// The longest leap the reach maps record, in macrocells: an empty macrocell of reach `r` is the
/// corner of a cube of `r^3` empty macrocells that extends in the ray's direction ([`reach_maps`]),
/// which one run crosses (`r` is capped here, so a leap through open air takes a run per
/// `MAX_REACH` macrocells at most).
pub const MAX_REACH: u8 = 16;

/// Everything a scalar classification ([`EmptySpace::classify_bound`]) depends on: the macrocell
/// ranges it reads (by their fingerprint), which table entries are visible (opacity above the skip
/// threshold), how values map to entries, and the reconstruction's value bound. Frames with equal
/// keys over the same ranges classify identically, so a caller that renders one volume frame
/// after frame (the web viewer, band by band) may keep the classification
/// ([`crate::Prepared::with_empty_space`]). A step or lighting change that leaves every entry's
/// visibility alone keeps the key.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ClassKey {
    /// The ranges read: their fingerprint ([`MinMax::fingerprint`], which covers the grid) and
    /// whether they are the prefiltered B-spline coefficients'.
    pub ranges: u64,
    pub coefficients: bool,
    /// Bits of the value-to-entry map (`lo`, `scale`) and of the bound's overshoot; the apron.
    mapping: [u32; 3],
    apron: bool,
    /// One bit per table entry: visible.
    visible: [u64; LUT_SIZE / 64],
}

impl ClassKey {
    /// The key of classifying `minmax` (the coefficients' when `coefficients`) against `lut`.
    #[must_use]
    pub fn new(minmax: &MinMax, coefficients: bool, lut: &Lut, skip_threshold: f32, bound: ValueBound) -> Self {
        let mut visible = [0u64; LUT_SIZE / 64];
        for i in 0..LUT_SIZE {
            visible[i / 64] |= u64::from(lut.entry(i).alpha > skip_threshold) << (i % 64);
        }
        Self {
            ranges: minmax.fingerprint,
            coefficients,
            mapping: [lut.lo.to_bits(), lut.scale.to_bits(), bound.overshoot.to_bits()],
            apron: bound.apron,
            visible,
        }
    }

    fn is_visible(&self, i: usize) -> bool {
        self.visible[i / 64] >> (i % 64) & 1 == 1
    }
}

/// Which macrocells are empty for one frame, and how far around each the emptiness reaches.
#[derive(Clone, Debug)]
pub struct EmptySpace {
    pub(crate) grid: MacroGrid,
    /// Eight reach maps ([`reach_maps`]), one per octant of ray directions, one after the other:
    /// per macrocell 0 when it may hold a visible sample; otherwise the side, capped at
    /// [`MAX_REACH`], of the largest cube of empty macrocells that has it as its corner and extends
    /// in the octant's direction along every axis, so a ray of that octant may leap the cube.
    pub(crate) reach: Vec<u8>,
}

/// The octant of a ray direction `d`: bit `a` set where the ray moves down axis `a` (an axis it
/// does not move along counts as up: the ray stays in its macrocell's slab there).
#[inline(always)]
#[must_use]
pub fn octant(d: Vec3) -> usize {
    usize::from(d.x < 0.0) | usize::from(d.y < 0.0) << 1 | usize::from(d.z < 0.0) << 2
}

/// The reach maps of a grid of `cells` macrocells whose `empty` flags are given, one per octant
/// ([`octant`]), one after the other. For octant `o`, with `s_a = -1` where bit `a` of `o` is set
/// and `+1` elsewhere, macrocell `b`'s entry is `min(MAX_REACH, d)` with `d` the distance
/// `max_a s_a (c_a - b_a)` to the nearest non-empty macrocell `c` of the quadrant
/// `s_a (c_a - b_a) >= 0` (0 for a non-empty `b`; `MAX_REACH` when the quadrant has none:
/// macrocells beyond the grid count as empty, a ray leaves the domain there). So every macrocell
/// `c` with `0 <= s_a (c_a - b_a) < d` on every axis is empty: a ray moving in the octant's
/// directions from `b` leaps that cube, which reaches twice as far ahead as a cube centred on `b`
/// would, and is not shortened by what lies behind the ray.
///
/// The distance is separable, one axis after the other: along x the capped distance to the row's
/// nearest non-empty macrocell on the octant's side (one sweep), then along y and along z
/// `d'(x) = min over 0 <= o < MAX_REACH of max(o, d(x + s o))`, whole rows of macrocells at a
/// time (capping commutes with every pass, so the capped result is exact; checked against a
/// brute-force search in the tests). The two x maps feed four y maps, which feed the eight.
#[must_use]
pub fn reach_maps(cells: [usize; 3], empty: &[bool]) -> Vec<u8> {
    let cap = MAX_REACH;
    let base: Vec<u8> = empty.iter().map(|&e| if e { cap } else { 0 }).collect();
    if base.is_empty() {
        return base;
    }
    let along_x = |down: bool| {
        let mut d = base.clone();
        for row in d.chunks_mut(cells[0]) {
            // Up: the nearest non-empty at or after x, so the sweep runs from the row's end.
            let mut from = cap;
            let mut step = |v: &mut u8| {
                from = if *v == 0 { 0 } else { from.saturating_add(1).min(cap) };
                *v = from;
            };
            if down { row.iter_mut().for_each(&mut step) } else { row.iter_mut().rev().for_each(&mut step) }
        }
        d
    };
    let along = |src: &[u8], axis: usize, down: bool| {
        let (inner, n) = (if axis == 1 { cells[0] } else { cells[0] * cells[1] }, cells[axis]);
        let mut d = src.to_vec();
        for (dst, src) in d.chunks_mut(inner * n).zip(src.chunks(inner * n)) {
            for o in 1..usize::from(cap).min(n) {
                let via = o as u8;
                for x in 0..n {
                    let Some(y) = (if down { x.checked_sub(o) } else { (x + o < n).then_some(x + o) }) else {
                        continue;
                    };
                    let row = &mut dst[x * inner..(x + 1) * inner];
                    for (t, &s) in row.iter_mut().zip(&src[y * inner..(y + 1) * inner]) {
                        *t = (*t).min(s.max(via));
                    }
                }
            }
        }
        d
    };
    let x = [along_x(false), along_x(true)];
    let xy: Vec<Vec<u8>> = (0..4).map(|o| along(&x[o & 1], 1, o & 2 != 0)).collect();
    let mut maps = Vec::with_capacity(8 * base.len());
    for o in 0..8 {
        maps.extend_from_slice(&along(&xy[o & 3], 2, o & 4 != 0));
    }
    maps
}

impl EmptySpace {
    /// Classifies the macrocells of `minmax` against `lut` for a trilinear-valued method
    /// (`apron: false`) or a convex cubic (`apron: true`); see [`EmptySpace::classify_bound`].
    #[must_use]
    pub fn classify(minmax: &MinMax, lut: &Lut, skip_threshold: f32, apron: bool) -> Self {
        Self::classify_bound(minmax, lut, skip_threshold, ValueBound { apron, overshoot: 0.0 })
    }

    /// Classifies the macrocells of `minmax` against `lut`: empty when every table entry that
    /// a value of the reconstruction can reach (the macrocell's range, with the apron and
    /// overshoot of `bound` and the rounding margin) has opacity at or below `skip_threshold`.
    #[must_use]
    pub fn classify_bound(minmax: &MinMax, lut: &Lut, skip_threshold: f32, bound: ValueBound) -> Self {
        Self::classify_keyed(minmax, lut, &ClassKey::new(minmax, false, lut, skip_threshold, bound), bound)
    }

    /// [`EmptySpace::classify_bound`] with the key already made (its visible entries).
    #[must_use]
    pub fn classify_keyed(minmax: &MinMax, lut: &Lut, key: &ClassKey, bound: ValueBound) -> Self {
        // visible_before[i]: how many entries below i are visible, for O(1) range queries.
        let mut visible_before = vec![0u32; LUT_SIZE + 1];
        for i in 0..LUT_SIZE {
            visible_before[i + 1] = visible_before[i] + u32::from(key.is_visible(i));
        }
        let ranges = if bound.apron { &minmax.range_apron } else { &minmax.range };
        let empty: Vec<bool> = ranges
            .iter()
            .map(|&(lo, hi)| {
                let (lo, hi) = widen(lo, hi, bound.overshoot);
                let (a, b) = (lut.index(lo), lut.index(hi));
                visible_before[b + 1] == visible_before[a]
            })
            .collect();
        Self::from_empty(minmax.grid, &empty)
    }

    /// From per-macrocell emptiness flags (the macrocells of `grid`, x fastest).
    #[must_use]
    pub fn from_empty(grid: MacroGrid, empty: &[bool]) -> Self {
        Self { grid, reach: reach_maps(grid.cells, empty) }
    }

    /// Whether macrocell `b` is empty.
    #[must_use]
    pub fn is_empty(&self, b: [usize; 3]) -> bool {
        self.reach_at(b, 0) > 0
    }

    /// Macrocell `b`'s reach for rays of octant `octant` (see [`reach_maps`]).
    #[must_use]
    pub fn reach_at(&self, b: [usize; 3], octant: usize) -> u8 {
        let [cx, cy, _] = self.grid.cells;
        self.reach[octant * self.grid.count() + b[0] + cx * (b[1] + cy * b[2])]
    }

    /// Classifies macrocells from per-macrocell maxima of stored opacity (Levoy's RGBO volume).
    #[must_use]
    pub fn from_max_alpha(grid: MacroGrid, max_alpha: &[f32], skip_threshold: f32) -> Self {
        let empty: Vec<bool> = max_alpha.iter().map(|&a| a <= skip_threshold).collect();
        Self::from_empty(grid, &empty)
    }

    /// Bytes held (eight a macrocell).
    #[must_use]
    pub fn byte_size(&self) -> usize {
        self.reach.len()
    }

    /// Fraction of macrocells that are empty.
    #[must_use]
    pub fn empty_fraction(&self) -> f64 {
        let first = &self.reach[..self.grid.count().min(self.reach.len())];
        first.iter().filter(|&&r| r > 0).count() as f64 / first.len().max(1) as f64
    }

    /// The per-ray constants of [`EmptySpace::run`].
    #[inline(always)]
    #[must_use]
    pub fn walk(&self, lattice: &Lattice, ray: &RaySegment) -> Walk {
        Walk { reach_base: octant(ray.delta) * self.grid.count(), ..Walk::new(self.grid, lattice.max, ray) }
    }

    /// The macrocell run that sample `k` of `ray` (at voxel position `p`) starts: whether its
    /// macrocell is empty, and the index of the first later sample that may lie outside the run's
    /// box: the macrocell itself when it is not empty, else the cube of macrocells its reach for
    /// the ray's octant guarantees empty ([`reach_maps`]). Samples `k .. end` all lie in that box (so in the
    /// macrocell, or in empty macrocells). Conservative: the exit is pulled back by 1e-3 voxel
    /// (far more than the rounding of `p` and of the step count), so a run never claims a sample
    /// outside its box, and the sample at `end` starts a new run. This is the ray's macrocell walk
    /// (a DDA that visits each macrocell, or cube of empty ones, once instead of testing every
    /// sample), branch-free over the three axes.
    #[inline(always)]
    #[must_use]
    pub fn run(&self, walk: &Walk, p: Vec3, ray: &RaySegment, k: u32) -> MacrocellRun {
        let (b, index) = walk.locate(p);
        let reach = self.reach[walk.reach_base + index];
        // The run's box in macrocells: `b` alone, or the cube of side `reach` from `b` on in the
        // ray's direction (the exit faces are `reach - 1` macrocells ahead).
        let r = f32::from(reach.saturating_sub(1));
        MacrocellRun { empty: reach > 0, end: walk.exit(p, b, r, ray, k) }
    }
}
