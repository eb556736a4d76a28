//! How the fused pipeline reconstructs value and gradient at a sample: the paper's trilinear
//! derivative (eq. 6) and the alternatives the accuracy study compares it with.
//!
//! | method | value | gradient | voxels read | cost |
//! |---|---|---|---|---|
//! | [`Reconstruction::TrilinearEq6`] | trilinear | derivative of the trilinear polynomial, from the same 8 corners (eq. 6) | 8 | 7 + 5 lerps |
//! | [`Reconstruction::TrilinearCentral`] | trilinear | central differences (eq. 3) at the 8 corners, interpolated trilinearly | 32 | 7 + 21 lerps, 24 differences |
//! | [`Reconstruction::CubicBSpline`] | cubic B-spline (approximating: smooths) | its analytic derivative | 64 | 4 weights and 4 derivative weights per axis |
//! | [`Reconstruction::CatmullRom`] | Catmull–Rom (interpolating) | its analytic derivative | 64 | as B-spline |
//! | [`Reconstruction::CubicBSplinePrefiltered`] | cubic B-spline over prefiltered coefficients (interpolating, [`crate::prefilter`]) | its analytic derivative | 64 coefficients (f32, 4 bytes a voxel, built once per volume) | as B-spline |
//!
//! The eq. 6 gradient is continuous inside a cell but jumps across cell faces (the trilinear
//! polynomial is only C0); interpolated central differences are continuous everywhere; the cubic
//! B-spline is C2 and Catmull–Rom C1. All read clamp-to-edge, like [`crate::sampling`].

use crate::sampling::{Cell, Grid, Interp, trilerp};
use crate::volume::Voxel;
use glam::Vec3;

/// The reconstruction filter and gradient estimator of the fused pipeline.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Reconstruction {
    /// The paper's: trilinear value and its exact derivative from the same eight corners (eq. 6).
    #[default]
    TrilinearEq6,
    /// Trilinear value; gradient by trilinear interpolation of central differences at the corners.
    TrilinearCentral,
    /// Tricubic B-spline value and analytic gradient (no prefilter).
    CubicBSpline,
    /// Tricubic Catmull–Rom value and analytic gradient.
    CatmullRom,
    /// Tricubic B-spline over the volume's prefiltered coefficients (interpolating), value and
    /// analytic gradient ([`crate::prefilter`]).
    CubicBSplinePrefiltered,
}

impl Reconstruction {
    pub const ALL: [Self; 5] = [
        Self::TrilinearEq6,
        Self::TrilinearCentral,
        Self::CubicBSpline,
        Self::CatmullRom,
        Self::CubicBSplinePrefiltered,
    ];

    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::TrilinearEq6 => "eq6",
            Self::TrilinearCentral => "central",
            Self::CubicBSpline => "bspline",
            Self::CatmullRom => "catmull-rom",
            Self::CubicBSplinePrefiltered => "bspline-prefiltered",
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.name() == name)
    }

    /// Value and gradient (value units per voxel) at voxel position `p`, as the fused kernel
    /// computes them with this method (the kernel itself dispatches once per frame, not here).
    /// The prefiltered B-spline prefilters `grid` on every call here (O(n));
    /// [`Reconstruction::value_grad_volume`] reads a volume's cached coefficients instead.
    #[must_use]
    pub fn value_grad<T: Voxel>(self, grid: &Grid<'_, T>, p: Vec3) -> (f32, Vec3) {
        match self {
            Self::TrilinearEq6 => {
                let vg = grid.value_grad(p);
                (vg.value, vg.grad)
            }
            Self::TrilinearCentral => (grid.trilinear(p), central_interpolated(grid, p)),
            Self::CubicBSpline => cubic_value_grad(grid, p, false),
            Self::CatmullRom => cubic_value_grad(grid, p, true),
            Self::CubicBSplinePrefiltered => crate::prefilter::prefiltered_value_grad(grid, p),
        }
    }
}

/// A reconstruction, monomorphised into the fused kernel: `value` first (classification needs
/// only it), `grad` later and only for visible samples.
pub(crate) trait Reconstruct: Sync {
    type At: Copy;
    fn value<T: Voxel>(grid: &Grid<'_, T>, p: Vec3) -> (f32, Self::At);
    /// Gradient in value units per voxel.
    fn grad<T: Voxel>(grid: &Grid<'_, T>, at: &Self::At) -> Vec3;
}

#[derive(Debug)]
pub(crate) struct Eq6;
#[derive(Debug)]
pub(crate) struct Central;
#[derive(Debug)]
pub(crate) struct Cubic<const CATMULL_ROM: bool>;

impl Reconstruct for Eq6 {
    type At = (Cell, Interp);
    #[inline(always)]
    fn value<T: Voxel>(grid: &Grid<'_, T>, p: Vec3) -> (f32, Self::At) {
        let cell = grid.cell(p);
        let it = cell.interpolate();
        (it.value, (cell, it))
    }
    #[inline(always)]
    fn grad<T: Voxel>(_: &Grid<'_, T>, (cell, it): &Self::At) -> Vec3 {
        cell.grad_from(it)
    }
}

impl Reconstruct for Central {
    type At = Vec3;
    #[inline(always)]
    fn value<T: Voxel>(grid: &Grid<'_, T>, p: Vec3) -> (f32, Self::At) {
        (grid.trilinear(p), p)
    }
    #[inline(always)]
    fn grad<T: Voxel>(grid: &Grid<'_, T>, p: &Vec3) -> Vec3 {
        central_interpolated(grid, *p)
    }
}

/// Central differences (eq. 3, one-sided at borders) at the eight corners of `p`'s cell,
/// interpolated trilinearly.
#[must_use]
pub fn central_interpolated<T: Voxel>(grid: &Grid<'_, T>, p: Vec3) -> Vec3 {
    let dims = grid.lattice.dims;
    let max = Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) - Vec3::ONE;
    let q = p.clamp(Vec3::ZERO, max);
    let (i, j, k) = (q.x as usize, q.y as usize, q.z as usize);
    let f = q - Vec3::new(i as f32, j as f32, k as f32);
    let up = |v: usize, n: usize| (v + 1).min(n - 1);
    let corners: [Vec3; 8] = std::array::from_fn(|c| {
        let ci = if c & 1 == 0 { i } else { up(i, dims[0]) };
        let cj = if c & 2 == 0 { j } else { up(j, dims[1]) };
        let ck = if c & 4 == 0 { k } else { up(k, dims[2]) };
        grid.central_difference(ci, cj, ck)
    });
    Vec3::new(trilerp(&corners.map(|g| g.x), f), trilerp(&corners.map(|g| g.y), f), trilerp(&corners.map(|g| g.z), f))
}

impl<const CATMULL_ROM: bool> Reconstruct for Cubic<CATMULL_ROM> {
    type At = Vec3;
    #[inline(always)]
    fn value<T: Voxel>(grid: &Grid<'_, T>, p: Vec3) -> (f32, Self::At) {
        let g = cubic_value_grad(grid, p, CATMULL_ROM);
        (g.0, g.1)
    }
    #[inline(always)]
    fn grad<T: Voxel>(_: &Grid<'_, T>, grad: &Vec3) -> Vec3 {
        *grad
    }
}

/// Weights and derivative weights of the four taps at fraction `t`.
#[inline(always)]
pub(crate) fn cubic_weights(t: f32, catmull_rom: bool) -> ([f32; 4], [f32; 4]) {
    let (t2, t3) = (t * t, t * t * t);
    if catmull_rom {
        (
            [
                (-t3 + 2.0 * t2 - t) * 0.5,
                (3.0 * t3 - 5.0 * t2 + 2.0) * 0.5,
                (-3.0 * t3 + 4.0 * t2 + t) * 0.5,
                (t3 - t2) * 0.5,
            ],
            [
                (-3.0 * t2 + 4.0 * t - 1.0) * 0.5,
                (9.0 * t2 - 10.0 * t) * 0.5,
                (-9.0 * t2 + 8.0 * t + 1.0) * 0.5,
                (3.0 * t2 - 2.0 * t) * 0.5,
            ],
        )
    } else {
        let s = 1.0 - t;
        (
            [
                s * s * s / 6.0,
                (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
                (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0,
                t3 / 6.0,
            ],
            [-s * s * 0.5, (3.0 * t2 - 4.0 * t) * 0.5, (-3.0 * t2 + 2.0 * t + 1.0) * 0.5, t2 * 0.5],
        )
    }
}

/// Tricubic value and analytic gradient (value units per voxel) at `p`, over the 4x4x4 taps
/// around it, clamped to the array. The cubic value is evaluated on the clamped position, so in the
/// outer half voxel it is constant along the face normal, like the trilinear reads.
#[must_use]
pub fn cubic_value_grad<T: Voxel>(grid: &Grid<'_, T>, p: Vec3, catmull_rom: bool) -> (f32, Vec3) {
    let dims = grid.lattice.dims;
    let max = Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) - Vec3::ONE;
    let q = p.clamp(Vec3::ZERO, max);
    let base = Vec3::new((q.x as usize) as f32, (q.y as usize) as f32, (q.z as usize) as f32);
    let f = q - base;
    let (wx, dx) = cubic_weights(f.x, catmull_rom);
    let (wy, dy) = cubic_weights(f.y, catmull_rom);
    let (wz, dz) = cubic_weights(f.z, catmull_rom);
    let tap = |b: f32, o: isize, n: usize| (b as isize + o - 1).clamp(0, n as isize - 1) as usize;
    let (mut v, mut g) = (0.0, Vec3::ZERO);
    for c in 0..4 {
        let k = tap(base.z, c, dims[2]);
        for b in 0..4 {
            let j = tap(base.y, b, dims[1]);
            // Interpolate along x first, value and derivative.
            let (mut row, mut row_d) = (0.0, 0.0);
            for a in 0..4 {
                let x = grid.data[grid.lattice.index(tap(base.x, a, dims[0]), j, k)].to_f32();
                row += wx[a as usize] * x;
                row_d += dx[a as usize] * x;
            }
            let (b, c) = (b as usize, c as usize);
            v += wy[b] * wz[c] * row;
            g += Vec3::new(wy[b] * wz[c] * row_d, dy[b] * wz[c] * row, wy[b] * dz[c] * row);
        }
    }
    // Clamp-to-edge: outside [0, n-1] the field is constant along that axis.
    let inside = Vec3::select(p.cmplt(Vec3::ZERO) | p.cmpgt(max), Vec3::ZERO, Vec3::ONE);
    (v, g * inside)
}
