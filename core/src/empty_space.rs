//! Empty-space skipping, the paper's "hierarchical spatial enumeration" in one level: a grid of
//! macrocells, each `MACROCELL` cells on a side, classified per frame as empty when no sample
//! inside it can be visible. Rays leap over empty macrocells without sampling them.
//!
//! Exactness: a trilinear sample in a cell is a convex combination of the cell's eight corners,
//! so its value lies within the min..max of the voxels of the macrocell's cells (voxels
//! `[8b, 8b + 8]`, faces shared with the neighbours). If every lookup-table entry that range can
//! reach has opacity at or below the skip threshold, every sample in the macrocell would be
//! skipped anyway: leaping changes no pixel (asserted in the tests). The cubic B-spline reads one
//! more voxel on each side, so its ranges get a one-voxel apron; Catmull–Rom's weights go negative
//! (it can overshoot any range), so it never leaps. Levoy's pipeline classifies macrocells from the
//! stored RGBO opacities instead, which is exact for what it resamples.

use crate::pipeline::RaySegment;
use crate::sampling::Lattice;
use crate::transfer::{LUT_SIZE, Lut};
use crate::volume::{Volume, Voxel, VoxelData};
use glam::Vec3;

/// Cells per macrocell side.
pub const MACROCELL: usize = 8;

/// Per-macrocell value range of a volume, computed once per volume.
#[derive(Clone, Debug, PartialEq)]
pub struct MinMax {
    pub cells: [usize; 3],
    /// `(min, max)` over each macrocell's voxels, without and with a one-voxel apron.
    pub range: Vec<(f32, f32)>,
    pub range_apron: Vec<(f32, f32)>,
}

impl MinMax {
    /// Computes the ranges (one pass over the volume per apron).
    #[must_use]
    pub fn new(volume: &Volume) -> Self {
        let dims = volume.dims();
        let (range, range_apron) = match volume.data() {
            VoxelData::U8(d) => (ranges(dims, 0, |i| d[i].to_f32()), ranges(dims, 1, |i| d[i].to_f32())),
            VoxelData::U16(d) => (ranges(dims, 0, |i| d[i].to_f32()), ranges(dims, 1, |i| d[i].to_f32())),
            VoxelData::F32(d) => (ranges(dims, 0, |i| d[i]), ranges(dims, 1, |i| d[i])),
        };
        Self { cells: macro_dims(dims), range, range_apron }
    }
}

/// `(min, max)` of `value(linear index)` over each macrocell's voxels `[8b - apron, 8b + 8 + apron]`
/// (clamped to the volume).
pub(crate) fn ranges(dims: [usize; 3], apron: usize, value: impl Fn(usize) -> f32) -> Vec<(f32, f32)> {
    let cells = macro_dims(dims);
    let lattice = Lattice::new(dims);
    let span =
        |b: usize, n: usize| (b * MACROCELL).saturating_sub(apron)..=(b * MACROCELL + MACROCELL + apron).min(n - 1);
    let mut out = Vec::with_capacity(cells[0] * cells[1] * cells[2]);
    for bz in 0..cells[2] {
        for by in 0..cells[1] {
            for bx in 0..cells[0] {
                let mut r = (f32::INFINITY, f32::NEG_INFINITY);
                for k in span(bz, dims[2]) {
                    for j in span(by, dims[1]) {
                        for i in span(bx, dims[0]) {
                            let v = value(lattice.index(i, j, k));
                            r = (r.0.min(v), r.1.max(v));
                        }
                    }
                }
                out.push(r);
            }
        }
    }
    out
}

/// Macrocells per axis for a volume of `dims` voxels.
#[must_use]
pub fn macro_dims(dims: [usize; 3]) -> [usize; 3] {
    dims.map(|n| n.saturating_sub(1).div_ceil(MACROCELL).max(1))
}

/// Which macrocells are empty for one frame.
#[derive(Clone, Debug)]
pub struct EmptySpace {
    cells: [usize; 3],
    empty: Vec<bool>,
}

impl EmptySpace {
    /// Classifies the macrocells of `minmax` against `lut`: empty when every table entry their
    /// value range reaches has opacity at or below `skip_threshold`.
    #[must_use]
    pub fn classify(minmax: &MinMax, lut: &Lut, skip_threshold: f32, apron: bool) -> Self {
        // visible_before[i]: how many entries below i are visible, for O(1) range queries.
        let mut visible_before = vec![0u32; LUT_SIZE + 1];
        for i in 0..LUT_SIZE {
            visible_before[i + 1] = visible_before[i] + u32::from(lut.entry(i).alpha > skip_threshold);
        }
        let ranges = if apron { &minmax.range_apron } else { &minmax.range };
        let empty = ranges
            .iter()
            .map(|&(lo, hi)| {
                let (a, b) = (lut.index(lo), lut.index(hi));
                visible_before[b + 1] == visible_before[a]
            })
            .collect();
        Self { cells: minmax.cells, empty }
    }

    /// Classifies macrocells from per-macrocell maxima of stored opacity (Levoy's RGBO volume).
    #[must_use]
    pub fn from_max_alpha(cells: [usize; 3], max_alpha: &[f32], skip_threshold: f32) -> Self {
        Self { cells, empty: max_alpha.iter().map(|&a| a <= skip_threshold).collect() }
    }

    /// Fraction of macrocells that are empty.
    #[must_use]
    pub fn empty_fraction(&self) -> f64 {
        self.empty.iter().filter(|&&e| e).count() as f64 / self.empty.len().max(1) as f64
    }

    /// If the sample at `p` (voxel coordinates, sample `k` of `ray`) lies in an empty macrocell,
    /// the index of the first later sample that may lie outside it; else `None`. Conservative: it
    /// never jumps past a sample of a non-empty macrocell (the exit is pulled back by 1e-3 voxel
    /// and the next sample re-checks).
    #[inline(always)]
    #[must_use]
    pub fn leap(&self, lattice: &Lattice, p: Vec3, ray: &RaySegment, k: u32) -> Option<u32> {
        let c = lattice.cell_coords(p);
        let b: [usize; 3] = std::array::from_fn(|a| (c[a] / MACROCELL).min(self.cells[a] - 1));
        if !self.empty[b[0] + self.cells[0] * (b[1] + self.cells[1] * b[2])] {
            return None;
        }
        // The macrocell's box in voxel coordinates; border macrocells extend over the outer half
        // voxel (which reads clamp-to-edge, i.e. from the same cells).
        let lo = Vec3::from_array(std::array::from_fn(|a| {
            if b[a] == 0 { f32::NEG_INFINITY } else { (b[a] * MACROCELL) as f32 }
        }));
        let hi = Vec3::from_array(std::array::from_fn(|a| {
            if b[a] + 1 >= self.cells[a] { f32::INFINITY } else { ((b[a] + 1) * MACROCELL) as f32 }
        }));
        // Samples advance by ray.delta: find how many steps stay inside [lo, hi).
        let mut steps = f32::INFINITY;
        for a in 0..3 {
            let d = ray.delta[a];
            let bound = if d > 0.0 {
                hi[a]
            } else if d < 0.0 {
                lo[a]
            } else {
                continue;
            };
            if bound.is_finite() {
                steps = steps.min((bound - p[a] - 1e-3 * d.signum()) / d);
            }
        }
        // Samples k+1 ..= k+floor(steps) are still inside: the first that may not be is after them.
        let next =
            if steps.is_finite() { k.saturating_add(1).saturating_add(steps.max(0.0) as u32) } else { ray.samples };
        Some(next.min(ray.samples))
    }
}
