//! Slices at uneven distances along their stack, put onto a regular grid.
//!
//! Scanners write series whose slices are not equally spaced: head CT protocols with thin slices
//! at the skull base and thicker ones above, or a gantry-tilted series with variable increments.
//! Such a series is resampled along the stack by linear interpolation between the two
//! neighbouring slices, onto the smallest gap, from the first slice to the last (both kept as
//! they are), as 3D Slicer and dcm2niix do. A gap that is a whole multiple of the smallest with
//! regular gaps on both sides is not uneven spacing but missing slices, and stays an error.

use voxcast_core::VoxelData;

/// How the sorted slices lie along their stack, from the gaps between neighbours.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Spacing {
    /// Every gap equals the smallest within the tolerance: the slices are the grid.
    Even,
    /// Gap `index` (between slices `index` and `index + 1`) is `multiple` times the smallest and
    /// its neighbours are regular: `multiple - 1` slices are missing there.
    Missing { index: usize, multiple: u32 },
    /// Gaps of different sizes; `index` is the first that is not the smallest.
    Uneven { index: usize },
}

/// Classifies `gaps` (each positive) against their smallest, `tol` apart at most for equal.
pub(crate) fn classify(gaps: &[f64], tol: f64) -> Spacing {
    let smallest = gaps.iter().copied().fold(f64::INFINITY, f64::min);
    let regular = |g: f64| (g - smallest).abs() <= tol;
    let neighbour_regular = |i: Option<usize>| i.and_then(|i| gaps.get(i)).is_none_or(|&g| regular(g));
    let mut first_uneven = None;
    for (i, &g) in gaps.iter().enumerate() {
        if regular(g) {
            continue;
        }
        let multiple = (g / smallest).round();
        let whole = multiple >= 2.0 && (g - multiple * smallest).abs() <= tol * multiple;
        if whole && neighbour_regular(i.checked_sub(1)) && neighbour_regular(i.checked_add(1)) {
            return Spacing::Missing { index: i, multiple: multiple as u32 };
        }
        first_uneven.get_or_insert(i);
    }
    first_uneven.map_or(Spacing::Even, |index| Spacing::Uneven { index })
}

/// Slices of the regular grid from the first position to the last, `span` apart, at the
/// smallest gap (rounded to a whole number of steps; at least 2). `None` when that count does
/// not fit a `usize`.
pub(crate) fn grid_count(span: f64, smallest: f64) -> Option<usize> {
    let steps = (span / smallest).round();
    (steps.is_finite() && steps >= 1.0 && steps < usize::MAX as f64 / 2.0).then(|| (steps as usize).saturating_add(1))
}

/// Where the sorted slices lie, in their own frame: the first slice's position is the origin,
/// `heights` are the slices' distances along the normal (ascending, the first 0) and `offsets`
/// their in-plane displacements from the first (mm along the row and the column direction; zero
/// unless the stack is tilted).
pub(crate) struct Stack<'a> {
    pub heights: &'a [f64],
    pub offsets: &'a [[f64; 2]],
    /// Millimetres between columns (along the row direction) and between rows.
    pub pixel: [f64; 2],
    pub columns: usize,
    pub rows: usize,
}

impl Stack<'_> {
    /// Whether any slice is displaced in its plane by more than 1 % of a pixel.
    pub(crate) fn tilted(&self) -> bool {
        self.offsets.iter().any(|o| (o[0] / self.pixel[0]).abs() > 0.01 || (o[1] / self.pixel[1]).abs() > 0.01)
    }
}

/// `data` (the stack's slices) resampled onto `count` slices along the normal, evenly from the
/// first height to the last, each voxel where the first slice's grid puts it: the linear
/// interpolation along the normal of the two slices around it, each sampled bilinearly in its
/// plane at the voxel's position (exactly a voxel of its own where it is not displaced).
/// Positions outside a slice take `pad`; integer voxels are rounded to the nearest.
pub(crate) fn resample(data: &VoxelData, stack: &Stack<'_>, count: usize, pad: f64) -> VoxelData {
    match data {
        VoxelData::U8(v) => VoxelData::U8(onto(v, stack, count, pad, |x| x.round().clamp(0.0, 255.0) as u8)),
        VoxelData::U16(v) => VoxelData::U16(onto(v, stack, count, pad, |x| x.round().clamp(0.0, 65535.0) as u16)),
        VoxelData::F32(v) => VoxelData::F32(onto(v, stack, count, pad, |x| x as f32)),
    }
}

fn onto<T: Copy + Into<f64>>(v: &[T], stack: &Stack<'_>, count: usize, pad: f64, out: impl Fn(f64) -> T) -> Vec<T> {
    let t = stack.heights;
    let (Some(&first), Some(&last)) = (t.first(), t.last()) else { return Vec::new() };
    let (columns, rows) = (stack.columns, stack.rows);
    let slice_len = columns.saturating_mul(rows);
    let slice = |k: usize| v.get(k.saturating_mul(slice_len)..k.saturating_add(1).saturating_mul(slice_len));
    // Voxel (i, j) of the grid on slice k: its in-plane position there, in that slice's pixels.
    let sample = |k: usize, i: usize, j: usize| -> f64 {
        let Some(s) = slice(k) else { return pad };
        let o = stack.offsets.get(k).copied().unwrap_or([0.0; 2]);
        let x = i as f64 - o[0] / stack.pixel[0];
        let y = j as f64 - o[1] / stack.pixel[1];
        let at = |x: usize, y: usize| s.get(y.saturating_mul(columns).saturating_add(x)).map_or(pad, |&v| v.into());
        let (max_x, max_y) = (columns.saturating_sub(1) as f64, rows.saturating_sub(1) as f64);
        if !(-1e-9..=max_x + 1e-9).contains(&x) || !(-1e-9..=max_y + 1e-9).contains(&y) {
            return pad;
        }
        let (x, y) = (x.clamp(0.0, max_x), y.clamp(0.0, max_y));
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as usize, y0 as usize);
        let (x1, y1) =
            (x0.saturating_add(1).min(columns.saturating_sub(1)), y0.saturating_add(1).min(rows.saturating_sub(1)));
        let row = |y: usize| if fx == 0.0 { at(x0, y) } else { at(x0, y) + (at(x1, y) - at(x0, y)) * fx };
        if fy == 0.0 { row(y0) } else { row(y0) + (row(y1) - row(y0)) * fy }
    };
    let mut resampled = Vec::with_capacity(slice_len.saturating_mul(count));
    let steps = count.saturating_sub(1).max(1) as f64;
    let mut below = 0usize;
    for k in 0..count {
        // The last slice at the last height exactly, the others on the grid.
        let at = if k.saturating_add(1) == count { last } else { first + (last - first) * k as f64 / steps };
        while below.saturating_add(2) < t.len() && t.get(below.saturating_add(1)).is_some_and(|&next| next <= at) {
            below = below.saturating_add(1);
        }
        let above = below.saturating_add(1).min(t.len().saturating_sub(1));
        let t0 = t.get(below).copied().unwrap_or(first);
        let t1 = t.get(above).copied().unwrap_or(last);
        let w = if t1 > t0 { ((at - t0) / (t1 - t0)).clamp(0.0, 1.0) } else { 0.0 };
        for j in 0..rows {
            for i in 0..columns {
                // Exactly a slice's value at its own height (w 0 or 1), not a blend rounded.
                let value = if w == 0.0 {
                    sample(below, i, j)
                } else if w == 1.0 {
                    sample(above, i, j)
                } else {
                    let (a, b) = (sample(below, i, j), sample(above, i, j));
                    a + (b - a) * w
                };
                resampled.push(out(value));
            }
        }
    }
    resampled
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_are_even_missing_or_uneven() {
        assert_eq!(classify(&[2.5, 2.5, 2.5], 0.025), Spacing::Even);
        assert_eq!(classify(&[2.5, 2.51, 2.49], 0.025), Spacing::Even);
        // One gap of two steps between regular ones: one slice missing.
        assert_eq!(classify(&[2.5, 5.0, 2.5], 0.025), Spacing::Missing { index: 1, multiple: 2 });
        assert_eq!(classify(&[2.5, 7.5], 0.025), Spacing::Missing { index: 1, multiple: 3 });
        // A run of larger gaps is a region of another spacing, not missing slices.
        assert_eq!(classify(&[2.5, 2.5, 5.0, 5.0, 5.0], 0.025), Spacing::Uneven { index: 2 });
        assert_eq!(classify(&[1.08, 1.08, 3.9, 6.99, 5.0], 0.0108), Spacing::Uneven { index: 2 });
        assert_eq!(classify(&[2.5, 2.7, 2.3], 0.023), Spacing::Uneven { index: 0 });
    }

    #[test]
    fn grid_counts_round_to_whole_steps() {
        assert_eq!(grid_count(10.0, 2.5), Some(5));
        assert_eq!(grid_count(10.4, 2.5), Some(5));
        assert_eq!(grid_count(0.1, 2.5), None);
        assert_eq!(grid_count(f64::INFINITY, 1.0), None);
    }

    #[test]
    fn linear_values_are_resampled_exactly() {
        // One row of two voxels a slice, f = 3 t + 1 and f = -t, slices at uneven heights t.
        let t = [0.0, 1.0, 4.0, 5.0, 8.0];
        let v: Vec<f32> = t.iter().flat_map(|&t| [3.0 * t as f32 + 1.0, -t as f32]).collect();
        let offsets = [[0.0; 2]; 5];
        let stack = Stack { heights: &t, offsets: &offsets, pixel: [1.0, 1.0], columns: 2, rows: 1 };
        assert!(!stack.tilted());
        let VoxelData::F32(r) = resample(&VoxelData::F32(v), &stack, 9, 0.0) else { panic!("f32 in, f32 out") };
        let want: Vec<f32> = (0..9).flat_map(|k| [3.0 * k as f32 + 1.0, -(k as f32)]).collect();
        assert_eq!(r, want);
        let stack = Stack { heights: &[0.0, 1.0, 4.0], offsets: &offsets[..3], pixel: [1.0, 1.0], columns: 1, rows: 1 };
        let VoxelData::U8(r) = resample(&VoxelData::U8(vec![0, 10, 40]), &stack, 5, 0.0) else {
            panic!("u8 in, u8 out")
        };
        assert_eq!(r, [0, 10, 20, 30, 40]);
    }

    #[test]
    fn displaced_slices_are_shifted_back_and_the_outside_padded() {
        // Three columns; the second slice displaced by half a column: its voxel 0.5 is between
        // the grid's 0 and 1; what falls off its end is padded.
        let t = [0.0, 1.0];
        let offsets = [[0.0, 0.0], [0.5, 0.0]];
        let stack = Stack { heights: &t, offsets: &offsets, pixel: [1.0, 1.0], columns: 3, rows: 1 };
        assert!(stack.tilted());
        let VoxelData::F32(r) = resample(&VoxelData::F32(vec![0.0, 1.0, 2.0, 10.0, 20.0, 30.0]), &stack, 2, -1.0)
        else {
            panic!("f32 in, f32 out")
        };
        // Grid voxel i of slice 1 is its pixel i - 0.5: pad, then 15, 25.
        assert_eq!(r, [0.0, 1.0, 2.0, -1.0, 15.0, 25.0]);
    }
}
