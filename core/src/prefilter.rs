//! The prefiltered cubic B-spline: voxel values turned once per volume into cubic B-spline
//! coefficients by Unser's recursive filter (Unser, Aldroubi & Eden 1991; Thévenaz, Blu & Unser,
//! "Interpolation revisited", 2000), so that the B-spline over the coefficients *interpolates*
//! the voxels instead of smoothing them. Its value and analytic gradient are the cubic kernel of
//! [`crate::reconstruction`] over the coefficients, outer taps mirrored as below
//! ([`crate::reconstruction::bspline_value_grad`]).
//!
//! # The filter
//! Interpolation asks for coefficients `c` with `(c[k-1] + 4 c[k] + c[k+1]) / 6 = s[k]` at every
//! voxel. The inverse of that symmetric filter factors into a causal and an anticausal
//! first-order recursion with the pole `z = sqrt(3) - 2` and the gain `(1 - z)(1 - 1/z) = 6`:
//! `c+[k] = 6 s[k] + z c+[k-1]`, then `c[k] = z (c[k+1] - c+[k])`, run along x, then y, then z
//! (the filter is separable). Arithmetic is f64 along each line; the coefficients are stored as
//! f32 (4 bytes a voxel, whatever the voxel type).
//!
//! # Borders: one extension for the filter and the evaluation
//! Both sides of the equation above need taps outside the array. The filter is initialised for
//! the **whole-sample symmetric (mirror) extension** `s[-k] = s[k]`, `s[n-1+k] = s[n-1-k]`
//! (the exact closed-form initial values of Thévenaz et al.), whose coefficients obey the same
//! mirror; the evaluation reads its outer taps through that same mirror. So the spline equals the
//! data at **every** voxel centre, border voxels included (clamp-to-edge taps would not: they
//! would need another system and would give a non-zero normal derivative at the last voxel).
//! By symmetry the spline's derivative along a face normal is exactly 0 at the border voxel
//! centre, which makes it continuous with the project's rule for the outer half voxel (value
//! clamp-to-edge, gradient component along the face normal 0). The price: near a face the spline
//! bends a field that is not symmetric there (a linear ramp turns flat at the border voxel); the
//! error falls by `|z| = 0.268` per voxel from the face (measured in the tests).
//!
//! # Empty-space leaping
//! B-spline weights are non-negative and sum to 1, so a sample lies within the range of the 64
//! coefficients it reads; the macrocell ranges of [`BSplineCoefficients::macrocells`] are of the
//! coefficients, with the one-voxel apron those taps need (mirrored taps land inside it), so leaping
//! stays exact. The coefficients themselves overshoot the voxel range (an interpolating spline
//! rings), which the lookup table's clamp absorbs in the same monotonic way for samples and ranges.

use crate::macrocell::{MacroGrid, MinMax};

/// The pole of the cubic B-spline's interpolation prefilter, `sqrt(3) - 2`.
pub const POLE: f64 = -0.267_949_192_431_122_7;
/// The gain `(1 - z)(1 - 1/z)` of the prefilter, 6 for the cubic B-spline.
const GAIN: f64 = 6.0;
/// Terms of the truncated causal initialisation: `|z|^HORIZON < f64::EPSILON`; lines this long
/// or shorter use the exact mirror sum.
pub const HORIZON: usize = 28;

/// Cubic B-spline coefficients of a volume (f32, same dims and layout as the voxels), and their
/// macrocell ranges for empty-space leaping. Built once per volume ([`crate::Volume::bspline`],
/// by [`BSplineCoefficients::new`] beside the volume's other caches).
#[derive(Clone, Debug, PartialEq)]
pub struct BSplineCoefficients {
    pub dims: [usize; 3],
    pub coefficients: Vec<f32>,
    /// Per-macrocell `(min, max)` of the coefficients, without and with a one-voxel apron (the
    /// prefiltered reconstruction leaps with the apron ranges).
    pub macrocells: MinMax,
}

impl BSplineCoefficients {
    /// Bytes held: the coefficients and their macrocell ranges ([`BSplineCoefficients::bytes_for`]).
    #[must_use]
    pub fn byte_size(&self) -> usize {
        let ranges = self.macrocells.range.len() + self.macrocells.range_apron.len();
        (self.coefficients.len() + 2 * ranges) * std::mem::size_of::<f32>()
    }

    /// Bytes the coefficients of a volume of `dims` take, before building them: 4 a voxel and
    /// 16 a macrocell (two `(min, max)` ranges).
    #[must_use]
    pub fn bytes_for(dims: [usize; 3]) -> usize {
        (dims[0] * dims[1] * dims[2] + 4 * MacroGrid::of(dims).count()) * std::mem::size_of::<f32>()
    }
}

/// Turns `values` (laid out as a volume of `dims`, x fastest) into cubic B-spline coefficients in
/// place, along x, y and z, with the mirror boundary (see the module docs).
///
/// # Panics
/// If `values.len()` is not the product of `dims`.
pub fn prefilter(values: &mut [f32], dims: [usize; 3]) {
    let [nx, ny, nz] = dims;
    assert_eq!(values.len(), nx * ny * nz, "prefilter: length does not match dims");
    if values.is_empty() {
        return;
    }
    let mut scratch = Vec::new();
    // Along x: each row is a line (one column).
    if nx > 1 {
        for row in values.chunks_mut(nx) {
            scratch.clear();
            scratch.extend(row.iter().map(|&v| GAIN * f64::from(v)));
            filter_columns(&mut scratch, nx, 1);
            for (dst, &c) in row.iter_mut().zip(&scratch) {
                *dst = c as f32;
            }
        }
    }
    // Along y: in each z slice, the ny rows filtered column by column (contiguous rows).
    if ny > 1 {
        for slice in values.chunks_mut(nx * ny) {
            filter_rows(&mut slice.chunks_mut(nx).collect::<Vec<_>>(), &mut scratch);
        }
    }
    // Along z: the rows (j, k) of each j, over k.
    if nz > 1 {
        let mut groups: Vec<Vec<&mut [f32]>> = (0..ny).map(|_| Vec::with_capacity(nz)).collect();
        for (r, row) in values.chunks_mut(nx).enumerate() {
            groups[r % ny].push(row);
        }
        for rows in &mut groups {
            filter_rows(rows, &mut scratch);
        }
    }
}

/// Filters along the row index: `rows[k][col]` is sample `k` of line `col`. All rows have the
/// same length. `scratch` is reused between calls.
fn filter_rows(rows: &mut [&mut [f32]], scratch: &mut Vec<f64>) {
    let n = rows.len();
    if n < 2 {
        return;
    }
    let l = rows[0].len();
    scratch.clear();
    scratch.extend(rows.iter().flat_map(|r| r.iter().map(|&v| GAIN * f64::from(v))));
    filter_columns(scratch, n, l);
    for (row, line) in rows.iter_mut().zip(scratch.chunks(l)) {
        for (dst, &c) in row.iter_mut().zip(line) {
            *dst = c as f32;
        }
    }
}

/// The causal and anticausal recursions over `buf`, `n` samples of `l` independent columns
/// (`buf[k * l + col]`), already multiplied by the gain; `n >= 2`.
fn filter_columns(buf: &mut [f64], n: usize, l: usize) {
    let z = POLE;
    // Causal initialisation, c+[0] = sum_k z^k s~[k] over the mirrored signal: exact for short
    // lines, truncated where z^k no longer changes an f64.
    let mut init = vec![0.0f64; l];
    if n <= HORIZON {
        // (s[0] + z^(n-1) s[n-1] + sum_{k=1}^{n-2} (z^k + z^(2n-2-k)) s[k]) / (1 - z^(2n-2)).
        let z2n2 = z.powi(2 * n as i32 - 2);
        let zn1 = z.powi(n as i32 - 1);
        for (acc, (&first, &last)) in init.iter_mut().zip(buf[..l].iter().zip(&buf[(n - 1) * l..])) {
            *acc = first + zn1 * last;
        }
        for k in 1..n - 1 {
            let w = z.powi(k as i32) + z.powi(2 * n as i32 - 2 - k as i32);
            for (acc, &s) in init.iter_mut().zip(&buf[k * l..(k + 1) * l]) {
                *acc += w * s;
            }
        }
        for acc in &mut init {
            *acc /= 1.0 - z2n2;
        }
    } else {
        let mut w = 1.0;
        for k in 0..HORIZON {
            for (acc, &s) in init.iter_mut().zip(&buf[k * l..(k + 1) * l]) {
                *acc += w * s;
            }
            w *= z;
        }
    }
    buf[..l].copy_from_slice(&init);
    // Causal recursion.
    for k in 1..n {
        let (done, rest) = buf.split_at_mut(k * l);
        for (c, &prev) in rest[..l].iter_mut().zip(&done[(k - 1) * l..]) {
            *c += z * prev;
        }
    }
    // Anticausal initialisation (mirror): c[n-1] = z / (z^2 - 1) (c+[n-1] + z c+[n-2]).
    let (head, last) = buf.split_at_mut((n - 1) * l);
    for (c, &prev) in last.iter_mut().zip(&head[(n - 2) * l..]) {
        *c = z / (z * z - 1.0) * (*c + z * prev);
    }
    // Anticausal recursion.
    for k in (0..n - 1).rev() {
        let (head, tail) = buf.split_at_mut((k + 1) * l);
        for (c, &next) in head[k * l..].iter_mut().zip(&tail[..l]) {
            *c = z * (next - *c);
        }
    }
}

/// Index of tap `i` (which may lie up to two voxels outside `[0, n-1]`) under the mirror
/// extension `s[-k] = s[k]`, `s[n-1+k] = s[n-1-k]` (reflected twice when `n = 2`).
#[inline(always)]
pub(crate) fn mirror(i: isize, n: usize) -> usize {
    let last = n as isize - 1;
    let i = i.abs();
    let i = if i > last { 2 * last - i } else { i };
    i.abs().min(last) as usize
}
