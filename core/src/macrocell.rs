//! Macrocells: the grid of `MACROCELL`-cell cubes that empty-space skipping classifies, and the
//! per-macrocell value ranges a volume caches ([`MinMax`]). Below the volume and everything that
//! reads these ranges (the volume's cache, the prefilter's coefficients, Levoy's RGBO maxima and
//! [`crate::empty_space`]): it depends on nothing else in the crate.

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

/// `(min, max)` of `value(linear index)` over each macrocell's voxels `[8b - apron, 8b + 8 + apron]`
/// (clamped to the volume).
pub fn ranges(dims: [usize; 3], apron: usize, value: impl Fn(usize) -> f32) -> Vec<(f32, f32)> {
    let cells = macro_dims(dims);
    let index = |i: usize, j: usize, k: usize| i + dims[0] * (j + dims[1] * k);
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
                            let v = value(index(i, j, k));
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
