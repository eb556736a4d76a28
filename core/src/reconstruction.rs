//! How the fused pipeline reconstructs value and gradient at a sample: the paper's trilinear
//! derivative (eq. 6) and the alternatives the accuracy study compares it with.
//!
//! | method | value | gradient | voxels read | cost |
//! |---|---|---|---|---|
//! | [`Reconstruction::TrilinearEq6`] | trilinear | derivative of the trilinear polynomial, from the same 8 corners (eq. 6) | 8 | 7 + 5 lerps |
//! | [`Reconstruction::TrilinearCentral`] (the default) | trilinear | central differences (eq. 3, one-sided at border voxels) at the 8 corners, interpolated trilinearly | 32 | 7 + 21 lerps, 24 differences |
//! | [`Reconstruction::CubicBSpline`] | cubic B-spline (approximating: smooths) | its analytic derivative | 64 | value: 4 weights per axis; gradient (visible samples only): the 64 taps again with 4 weights and 4 derivative weights per axis |
//! | [`Reconstruction::CatmullRom`] | Catmull–Rom (interpolating) | its analytic derivative | 64 | as B-spline |
//! | [`Reconstruction::CubicBSplinePrefiltered`] | cubic B-spline over prefiltered coefficients (interpolating, [`crate::prefilter`]) | its analytic derivative | 64 coefficients (f32, 4 bytes a voxel, built once per volume) | as B-spline |
//!
//! The eq. 6 gradient is continuous inside a cell but jumps across cell faces (the trilinear
//! polynomial is only C0); interpolated central differences are continuous everywhere; the cubic
//! B-spline is C2 and Catmull–Rom C1. All follow the border rule of [`crate::sampling`] on both
//! faces of every axis: their own value and gradient inside `[0, n-1]` (at `p = n-1` the limit
//! from inside), clamp-to-edge value and a zero gradient component along the face normal in the
//! outer half voxel.
//!
//! # One sample path for every method
//! Each method is a [`Reconstruct`] impl, monomorphised into the fused kernels. The four-lane
//! path ([`crate::batch`]) runs every method: [`Reconstruct::value4`] evaluates four consecutive
//! samples of a ray at once (by default each lane through [`Reconstruct::value`], correct for any
//! method; the cubics weigh their 64 taps on lanes). The trilinear-valued methods run on the
//! `N`-lane cells of [`crate::wide::CellsN`] (in wasm on [`crate::batch::Cells4`]) and take the
//! gradients of a batch with a visible lane on lanes ([`TrilinearValued::grad_n`]); the cubics'
//! gradient runs only for visible lanes. Either way from the same located cell as the scalar
//! loop's, so images and counters are identical (asserted for every method in
//! `core/tests/shared/batch.rs`). Every method leaps empty space
//! ([`Reconstruction::value_bound`]).

use crate::batch::{Cells4, LANES, Located4};
use crate::lanes::mask;
use crate::prefilter::prefilter;
use crate::ray::RaySegment;
use crate::sampling::{Cell, CellIndex, Grid, Interp, Lattice, lerp};
use crate::volume::{Volume, Voxel, VoxelData};
use crate::wide::{CellsN, F32s, LocatedN, lerp_n};
use glam::{Vec3, Vec4};

/// The reconstruction filter and gradient estimator of the fused pipeline.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Reconstruction {
    /// The paper's: trilinear value and its exact derivative from the same eight corners (eq. 6).
    TrilinearEq6,
    /// Trilinear value; gradient by trilinear interpolation of central differences at the corners.
    /// The default: free of eq. 6's contour lines at cell faces on real scans, for a modest cost
    /// over eq. 6 (measured in `docs/accuracy/default.md`).
    #[default]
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

    /// Value and gradient (value units per voxel) at voxel position `p`, exactly as the fused
    /// kernel computes them with this method (the kernel itself dispatches once per frame).
    /// The prefiltered B-spline prefilters `grid` on every call here (O(n));
    /// [`Reconstruction::value_grad_volume`] reads a volume's cached coefficients instead.
    #[must_use]
    pub fn value_grad<T: Voxel>(self, grid: &Grid<'_, T>, p: Vec3) -> (f32, Vec3) {
        let prefiltered = std::cell::OnceCell::new();
        let coefficients = || Grid::on_lattice(prefiltered.get_or_init(|| coefficients_of(grid)), grid.lattice);
        self.on_grid(*grid, coefficients, ValueGrad(p))
    }

    /// Value and gradient (value units per voxel) at voxel position `p` of `volume`, as the fused
    /// kernel computes them with this method: from the voxels, or for
    /// [`Reconstruction::CubicBSplinePrefiltered`] from the volume's cached coefficients
    /// ([`Volume::bspline`], built on the first call).
    #[must_use]
    pub fn value_grad_volume(self, volume: &Volume, p: Vec3) -> (f32, Vec3) {
        self.on_volume(volume, ValueGrad(p))
    }

    /// `job` with this method's type ([`Reconstruct`]) over `grid`, or for the prefiltered
    /// B-spline over the coefficient grid `coefficients` gives (f32 whatever the voxel type,
    /// asked for only then): the one match from a method to its type, for the fused pipeline,
    /// the modes and the probes alike. Once per frame or probe, never per sample.
    pub(crate) fn on_grid<'g, T: Voxel, J: MethodJob<'g>>(
        self,
        grid: Grid<'g, T>,
        coefficients: impl FnOnce() -> Grid<'g, f32>,
        job: J,
    ) -> J::Output {
        match self {
            Self::TrilinearEq6 => job.run_trilinear::<T, Eq6>(grid),
            Self::TrilinearCentral => job.run_trilinear::<T, Central>(grid),
            Self::CubicBSpline => job.run::<T, Cubic<false>>(grid),
            Self::CatmullRom => job.run::<T, Cubic<true>>(grid),
            Self::CubicBSplinePrefiltered => job.run::<f32, CubicPrefiltered>(coefficients()),
        }
    }

    /// [`Reconstruction::on_grid`] over `volume`'s voxels (matched once on their type) and its
    /// cached coefficients ([`Volume::bspline`], built on first use).
    pub(crate) fn on_volume<'v, J: MethodJob<'v>>(self, volume: &'v Volume, job: J) -> J::Output {
        let coefficients = || Grid::new(volume, &volume.bspline().coefficients);
        match volume.data() {
            VoxelData::U8(d) => self.on_grid(Grid::new(volume, d), coefficients, job),
            VoxelData::U16(d) => self.on_grid(Grid::new(volume, d), coefficients, job),
            VoxelData::F32(d) => self.on_grid(Grid::new(volume, d), coefficients, job),
        }
    }

    /// Where this method's values lie relative to the voxels it reads, which empty-space skipping
    /// needs to leap exactly ([`crate::empty_space`]).
    #[must_use]
    pub const fn value_bound(self) -> ValueBound {
        match self {
            // A convex combination of the cell's eight corners.
            Self::TrilinearEq6 | Self::TrilinearCentral => ValueBound { apron: false, overshoot: 0.0 },
            // A convex combination of the 4x4x4 taps, one voxel beyond the cell on each side
            // (for the prefiltered B-spline: of its coefficients; mirrored taps stay inside the
            // apron).
            Self::CubicBSpline | Self::CubicBSplinePrefiltered => ValueBound { apron: true, overshoot: 0.0 },
            // Negative lobes: within the taps' range widened by CATMULL_ROM_OVERSHOOT of it.
            Self::CatmullRom => ValueBound { apron: true, overshoot: CATMULL_ROM_OVERSHOOT },
        }
    }
}

/// Where a reconstruction's values lie: within the range `[m, M]` of the voxels of the sample's
/// cell (with `apron`, of the cell widened by one voxel on each side, the 4x4x4 taps of a cubic),
/// widened by `overshoot (M - m)` on each side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValueBound {
    pub apron: bool,
    pub overshoot: f32,
}

/// How far Catmull–Rom can leave its taps' range `[m, M]`, as a fraction of `M - m`, on each side.
///
/// Per axis the weights are `w0 = -t (1-t)^2 / 2`, `w1`, `w2`, `w3 = -t^2 (1-t) / 2` with
/// `w0, w3 <= 0 <= w1, w2` and sum 1, so `sum |w| = 1 - 2 (w0 + w3) = 1 + t (1-t) <= 1.25`
/// (at `t = 1/2`). The tensor product's weights `W` have `sum W = 1` and `sum |W| <= 1.25^3`, so
/// their negative part is `N = (sum |W| - 1) / 2 <= (1.25^3 - 1) / 2` and their positive part
/// `1 + N`; then `v - m = sum W (x - m)` lies in `[-N (M - m), (1 + N)(M - m)]`. The bound is
/// attained at `t = 1/2` on all axes by taps at `M` under positive and `m` under negative weights
/// (asserted in `core/tests/shared/empty_space.rs`).
pub const CATMULL_ROM_OVERSHOOT: f32 = (1.25 * 1.25 * 1.25 - 1.0) / 2.0;

/// Work monomorphised for one reconstruction, which [`Reconstruction::on_grid`] runs with the
/// method's type (as [`voxcast_simd::Job`] is run with a lane count).
pub(crate) trait MethodJob<'g>: Sized {
    type Output;
    /// With the method `R`, any of them, over `grid`.
    fn run<T: Voxel, R: Reconstruct>(self, grid: Grid<'g, T>) -> Self::Output;
    /// With a trilinear-valued method, whose batched paths may share their cells; by default
    /// [`MethodJob::run`].
    fn run_trilinear<T: Voxel, R: TrilinearValued>(self, grid: Grid<'g, T>) -> Self::Output {
        self.run::<T, R>(grid)
    }
}

/// Value and gradient at a position: [`Reconstruction::value_grad`]'s job.
struct ValueGrad(Vec3);

impl<'g> MethodJob<'g> for ValueGrad {
    type Output = (f32, Vec3);
    fn run<T: Voxel, R: Reconstruct>(self, grid: Grid<'g, T>) -> (f32, Vec3) {
        let (v, at) = R::value(&grid, self.0);
        (v, R::grad(&grid, &at))
    }
}

/// A reconstruction, monomorphised into the fused kernels: `value` first (classification needs
/// only it), `grad` later and only for visible samples.
pub(crate) trait Reconstruct: Sync {
    /// What `grad` needs of the sample, from `value`.
    type At: Copy;
    fn value<T: Voxel>(grid: &Grid<'_, T>, p: Vec3) -> (f32, Self::At);
    /// Gradient in value units per voxel.
    fn grad<T: Voxel>(grid: &Grid<'_, T>, at: &Self::At) -> Vec3;

    /// Samples `k .. k + 4` of `ray` on four lanes: their values and what `grad` needs of each.
    /// Must equal `value` at `ray.start + ray.delta * (k + lane) as f32` bit for bit (the scalar
    /// loop's positions); this default is that, lane by lane, so any method is correct on the
    /// four-lane path. Methods override it where lanes pay.
    #[inline(always)]
    fn value4<T: Voxel>(grid: &Grid<'_, T>, ray: &RaySegment, k: u32) -> (Vec4, [Self::At; LANES]) {
        let mut values = [0.0; LANES];
        let at = std::array::from_fn(|lane| {
            let (v, at) = Self::value(grid, ray.start + ray.delta * (k + lane as u32) as f32);
            values[lane] = v;
            at
        });
        (Vec4::from_array(values), at)
    }
}

/// A method whose value is the trilinear one: on the batched paths it shares [`CellsN`] (one
/// gather and 7 lerps on lanes) and takes a batch's gradients on lanes ([`Self::grad_n`]; in
/// wasm from [`Cells4`] made into [`CellsN`]); for volumes too large for `u32` lanes it shares
/// [`Cells4`] and finishes each visible lane from it ([`Self::grad_lane`]).
pub(crate) trait TrilinearValued: Reconstruct {
    /// Lane `lane`'s gradient from the four-lane cells, equal to `grad` of that sample's `value`.
    fn grad_lane<T: Voxel>(grid: &Grid<'_, T>, cells: &Cells4, lane: usize) -> Vec3;
    /// The gradients of `N` cells on lanes ([`crate::wide::CellsN`]), each lane in `needed`
    /// equal to `grad` of that lane's sample bit for bit (the other lanes' are unspecified).
    fn grad_n<T: Voxel, const N: usize>(grid: &Grid<'_, T>, cells: &CellsN<N>, needed: &[bool; N]) -> [F32s<N>; 3];
}

#[derive(Debug)]
pub(crate) struct Eq6;
#[derive(Debug)]
pub(crate) struct Central;
#[derive(Debug)]
pub(crate) struct Cubic<const CATMULL_ROM: bool, const MIRROR: bool = false>;

/// The cubic B-spline over prefiltered coefficients ([`crate::prefilter`]), outer taps mirrored:
/// its grid is the coefficient volume (f32), not the voxels.
pub(crate) type CubicPrefiltered = Cubic<false, true>;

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
        // A corner offset of 0 (outer half voxel) repeats the near corner: the component is 0.
        cell.grad_from(it)
    }
}

impl TrilinearValued for Eq6 {
    #[inline(always)]
    fn grad_lane<T: Voxel>(_: &Grid<'_, T>, cells: &Cells4, lane: usize) -> Vec3 {
        let (cell, it) = cells.lane(lane);
        cell.grad_from(&it)
    }
    /// [`Cell::grad_from`] on every lane: its 5 lerps and 6 subtractions, in its order.
    #[inline(always)]
    fn grad_n<T: Voxel, const N: usize>(_: &Grid<'_, T>, cells: &CellsN<N>, _: &[bool; N]) -> [F32s<N>; 3] {
        let (c, f) = (&cells.c, &cells.at.f);
        let [e00, e10, e01, e11] = cells.edges;
        let gz = cells.faces[1] - cells.faces[0];
        let gy = lerp_n(e10, e11, f[2]) - lerp_n(e00, e01, f[2]);
        let (d00, d10, d01, d11) = (c[1] - c[0], c[3] - c[2], c[5] - c[4], c[7] - c[6]);
        let gx = lerp_n(lerp_n(d00, d10, f[1]), lerp_n(d01, d11, f[1]), f[2]);
        [gx, gy, gz]
    }
}

impl Reconstruct for Central {
    type At = (CellIndex, [f32; 8]);
    #[inline(always)]
    fn value<T: Voxel>(grid: &Grid<'_, T>, p: Vec3) -> (f32, Self::At) {
        let at = grid.lattice.locate(p);
        let cell = grid.gather(&at);
        (cell.value(), (at, cell.c))
    }
    #[inline(always)]
    fn grad<T: Voxel>(grid: &Grid<'_, T>, (at, c): &Self::At) -> Vec3 {
        central_from_cell(grid, at, c)
    }
}

impl TrilinearValued for Central {
    #[inline(always)]
    fn grad_lane<T: Voxel>(grid: &Grid<'_, T>, cells: &Cells4, lane: usize) -> Vec3 {
        central_from_cell(grid, &cells.at.lane(lane), &cells.c.map(|v| v[lane]))
    }
    /// [`central_from_cell`] on lanes: the 24 outer neighbours are read for the needed lanes
    /// only, lane by lane (a lane in the same cell as the needed lane read before it copies that
    /// lane's: consecutive samples share cells); the border rules, the differences and the 21
    /// lerps run on all lanes, in its order.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lane loops index several arrays by the lane
    fn grad_n<T: Voxel, const N: usize>(grid: &Grid<'_, T>, cells: &CellsN<N>, needed: &[bool; N]) -> [F32s<N>; 3] {
        let (lattice, at) = (&grid.lattice, &cells.at);
        let mut outer = [[[[0.0; N]; 2]; 4]; 3];
        central_outer_n(grid, at, needed, &mut outer);
        let f = &at.f;
        let (half, one, zero) = (F32s::splat(0.5), F32s::splat(1.0), F32s::splat(0.0));
        let mut g = [zero; 3];
        for (a, g) in g.iter_mut().enumerate() {
            let (n, bit) = (lattice.dims[a] as u32, 1 << a);
            // The one-sided differences at border voxels (not halved), per lane.
            let i = &at.ijk[a];
            let before_scale = F32s::select_mask(mask(|l| i[l] > 0), half, one);
            let after_scale = F32s::select_mask(mask(|l| i[l] + 2 < n), half, one);
            let mut edges = [zero; 4];
            for (k, (edge, &e)) in edges.iter_mut().zip(&CENTRAL_NEAR[a]).enumerate() {
                let [outer_before, outer_after] = &outer[a][k];
                *edge = lerp_n(
                    (cells.c[e | bit] - F32s(*outer_before)) * before_scale,
                    (F32s(*outer_after) - cells.c[e]) * after_scale,
                    f[a],
                );
            }
            let (u, v) = CENTRAL_ACROSS[a];
            let bilerp = lerp_n(lerp_n(edges[0], edges[1], f[u]), lerp_n(edges[2], edges[3], f[u]), f[v]);
            *g = F32s::select_mask(mask(|l| at.d[a][l] == 0), zero, bilerp);
        }
        g
    }
}

/// The outer neighbours [`central_from_cell`] reads, of the `needed` lanes of `at`: per axis
/// and edge ([`CENTRAL_NEAR`]) the voxel before the near corner and the one after the far
/// corner (at a border voxel, the corner itself), one lane a sample, into `outer` (other lanes
/// are left as they are). A lane whose cell (origin and corner offsets) is the previous needed
/// lane's copies its values instead of reading them again. Written in place: returned, the
/// 768 bytes of eight lanes were copied with `memcpy`.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // lane loops index several arrays by the lane
fn central_outer_n<T: Voxel, const N: usize>(
    grid: &Grid<'_, T>,
    at: &LocatedN<N>,
    needed: &[bool; N],
    outer: &mut [[[[f32; N]; 2]; 4]; 3],
) {
    let lattice = &grid.lattice;
    let corners = at.corners();
    let mut previous: Option<usize> = None;
    for l in 0..N {
        if !needed[l] {
            continue;
        }
        let same = |p: usize| at.base[p] == at.base[l] && (0..3).all(|a| at.d[a][p] == at.d[a][l]);
        match previous {
            Some(p) if same(p) => {
                for axis in outer.iter_mut() {
                    for edge in axis.iter_mut() {
                        for side in edge.iter_mut() {
                            side[l] = side[p];
                        }
                    }
                }
            }
            _ => {
                for (a, axis) in outer.iter_mut().enumerate() {
                    let (i, n, s, bit) = (at.ijk[a][l] as usize, lattice.dims[a], lattice.stride(a), 1 << a);
                    let before = if i > 0 { s } else { 0 };
                    let after = if i + 2 < n { s } else { 0 };
                    for (edge, &e) in axis.iter_mut().zip(&CENTRAL_NEAR[a]) {
                        edge[0][l] = grid.at_index(corners[e][l] as usize - before);
                        edge[1][l] = grid.at_index(corners[e | bit][l] as usize + after);
                    }
                }
            }
        }
        previous = Some(l);
    }
}

/// The near corners of the four edges along each axis (their far corners add the axis bit),
/// ordered so that the bilinear interpolation of [`central_from_cell`] runs over the two other
/// axes ([`CENTRAL_ACROSS`]) in order.
const CENTRAL_NEAR: [[usize; 4]; 3] = [[0, 2, 4, 6], [0, 1, 4, 5], [0, 1, 2, 3]];
/// The two axes across each axis's edges, in the order their lerps run.
const CENTRAL_ACROSS: [(usize, usize); 3] = [(1, 2), (0, 2), (0, 1)];

/// Central differences (eq. 3, one-sided at border voxels) at the eight corners of `p`'s cell,
/// interpolated trilinearly; 0 along a face normal in the outer half voxel.
#[must_use]
pub fn central_interpolated<T: Voxel>(grid: &Grid<'_, T>, p: Vec3) -> Vec3 {
    let at = grid.lattice.locate(p);
    central_from_cell(grid, &at, &grid.gather(&at).c)
}

/// [`central_interpolated`] of a located cell whose corner values are `c`: 24 more reads (the
/// corners' outer neighbours), 24 differences and per axis a lerp of the four edges' end
/// differences (on four lanes) and a bilinear interpolation of the four (3 lerps): 21 lerps in
/// all, as three trilinear interpolations would take. Along an axis without a far corner (outer
/// half voxel, one voxel) the component is 0.
#[inline(always)]
fn central_from_cell<T: Voxel>(grid: &Grid<'_, T>, at: &CellIndex, c: &[f32; 8]) -> Vec3 {
    let f = at.f;
    let corners = at.corners();
    let edges = |a: usize| central_edges(grid, at, &corners, c, a);
    let bilerp = |e: Vec4, s: f32, t: f32| lerp(lerp(e.x, e.y, s), lerp(e.z, e.w, s), t);
    let g = Vec3::new(bilerp(edges(0), f.y, f.z), bilerp(edges(1), f.x, f.z), bilerp(edges(2), f.x, f.y));
    Vec3::select(at.inside().cmpeq(Vec3::ZERO), Vec3::ZERO, g)
}

/// Axis `a`'s four edges of [`central_from_cell`]: the central differences at each edge's near
/// and far corner, lerped along it. A function, not a closure: called three times, the closure
/// was compiled as a function of its own, outside the target-feature function.
#[inline(always)]
fn central_edges<T: Voxel>(grid: &Grid<'_, T>, at: &CellIndex, corners: &[usize; 8], c: &[f32; 8], a: usize) -> Vec4 {
    let (i, n, s) = (at.ijk[a], grid.lattice.dims[a], grid.lattice.stride(a));
    // The neighbour before the near corner and after the far one; at a border voxel the
    // difference is one-sided (the voxel itself, not halved).
    let (before, before_scale) = if i > 0 { (s, 0.5) } else { (0, 1.0) };
    let (after, after_scale) = if i + 2 < n { (s, 0.5) } else { (0, 1.0) };
    let bit = 1 << a;
    let near = lanes(CENTRAL_NEAR[a], |e| c[e]);
    let far = lanes(CENTRAL_NEAR[a], |e| c[e | bit]);
    let before = lanes(CENTRAL_NEAR[a], |e| grid.at_index(corners[e] - before));
    let after = lanes(CENTRAL_NEAR[a], |e| grid.at_index(corners[e | bit] + after));
    crate::lanes::lerp4((far - before) * before_scale, (after - near) * after_scale, Vec4::splat(at.f[a]))
}

/// `v` of four indices, one lane each.
#[inline(always)]
fn lanes(index: [usize; 4], v: impl Fn(usize) -> f32) -> Vec4 {
    Vec4::new(v(index[0]), v(index[1]), v(index[2]), v(index[3]))
}

impl<const CATMULL_ROM: bool, const MIRROR: bool> Reconstruct for Cubic<CATMULL_ROM, MIRROR> {
    type At = CellIndex;
    #[inline(always)]
    fn value<T: Voxel>(grid: &Grid<'_, T>, p: Vec3) -> (f32, Self::At) {
        let at = grid.lattice.locate(p);
        (cubic_value(grid, &at, CATMULL_ROM, MIRROR), at)
    }
    #[inline(always)]
    fn grad<T: Voxel>(grid: &Grid<'_, T>, at: &CellIndex) -> Vec3 {
        cubic_grad(grid, at, CATMULL_ROM, MIRROR)
    }
    /// The 64 taps of four samples weighed on four lanes, each lane in the scalar order.
    #[inline(always)]
    fn value4<T: Voxel>(grid: &Grid<'_, T>, ray: &RaySegment, k: u32) -> (Vec4, [Self::At; LANES]) {
        let located = grid.lattice.locate4(ray, k);
        let values = cubic_value4(grid, &located, CATMULL_ROM, MIRROR);
        (values, std::array::from_fn(|lane| located.lane(lane)))
    }
}

/// Arithmetic shared by one lane (`f32`) and four (`Vec4`), so that the cubic weights of the
/// four-lane path are the scalar ones operation for operation.
trait Lane:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Add<f32, Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Mul<f32, Output = Self>
    + std::ops::Div<f32, Output = Self>
    + std::ops::Neg<Output = Self>
{
}
impl Lane for f32 {}
impl Lane for Vec4 {}

/// Weights of the four taps at fraction `t` (cubic B-spline or Catmull–Rom).
#[inline(always)]
fn cubic_weights<S: Lane>(t: S, catmull_rom: bool) -> [S; 4]
where
    f32: std::ops::Mul<S, Output = S> + std::ops::Sub<S, Output = S>,
{
    let (t2, t3) = (t * t, t * t * t);
    if catmull_rom {
        [
            (-t3 + 2.0 * t2 - t) * 0.5,
            (3.0 * t3 - 5.0 * t2 + 2.0) * 0.5,
            (-3.0 * t3 + 4.0 * t2 + t) * 0.5,
            (t3 - t2) * 0.5,
        ]
    } else {
        let s = 1.0 - t;
        [s * s * s / 6.0, (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0, (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t3 / 6.0]
    }
}

/// Derivative weights of the four taps at fraction `t`.
#[inline(always)]
fn cubic_derivative_weights(t: f32, catmull_rom: bool) -> [f32; 4] {
    let t2 = t * t;
    if catmull_rom {
        [
            (-3.0 * t2 + 4.0 * t - 1.0) * 0.5,
            (9.0 * t2 - 10.0 * t) * 0.5,
            (-9.0 * t2 + 8.0 * t + 1.0) * 0.5,
            (3.0 * t2 - 2.0 * t) * 0.5,
        ]
    } else {
        let s = 1.0 - t;
        [-s * s * 0.5, (3.0 * t2 - 4.0 * t) * 0.5, (-3.0 * t2 + 2.0 * t + 1.0) * 0.5, t2 * 0.5]
    }
}

/// Linear-index offsets of the four taps along each axis around a located cell, `i - 1 ..= i + 2`,
/// clamped to the array, or with `mirror` reflected at the border voxels
/// ([`crate::prefilter::mirror`], the extension the prefilter assumes).
#[inline(always)]
fn cubic_taps<T: Voxel>(grid: &Grid<'_, T>, at: &CellIndex, mirror: bool) -> [[usize; 4]; 3] {
    // Loops, not `array::from_fn`: its closures were compiled as functions of their own in the
    // wide paths' dispatch function, outside its target features.
    let lattice = &grid.lattice;
    let mut taps = [[0; 4]; 3];
    for (a, axis) in taps.iter_mut().enumerate() {
        let (i, n, s) = (at.ijk[a], lattice.dims[a], lattice.stride(a));
        for (o, tap) in axis.iter_mut().enumerate() {
            let t = if mirror {
                crate::prefilter::mirror(i as isize + o as isize - 1, n)
            } else {
                (i + o).saturating_sub(1).min(n - 1)
            };
            *tap = t * s;
        }
    }
    taps
}

/// Tricubic value at a located cell: 4x4x4 taps, rows along x first.
#[inline(always)]
fn cubic_value<T: Voxel>(grid: &Grid<'_, T>, at: &CellIndex, catmull_rom: bool, mirror: bool) -> f32 {
    let [tx, ty, tz] = cubic_taps(grid, at, mirror);
    let (wx, wy, wz) =
        (cubic_weights(at.f.x, catmull_rom), cubic_weights(at.f.y, catmull_rom), cubic_weights(at.f.z, catmull_rom));
    let mut v = 0.0;
    for c in 0..4 {
        for b in 0..4 {
            let mut row = 0.0;
            for a in 0..4 {
                row += wx[a] * grid.at_index(tx[a] + ty[b] + tz[c]);
            }
            v += wy[b] * wz[c] * row;
        }
    }
    v
}

/// [`cubic_value`] of four located cells, one lane each: every lane's operations are the scalar
/// ones in the same order.
#[inline(always)]
fn cubic_value4<T: Voxel>(grid: &Grid<'_, T>, located: &Located4, catmull_rom: bool, mirror: bool) -> Vec4 {
    let mut taps = [[[0; 4]; 3]; LANES];
    for (lane, t) in taps.iter_mut().enumerate() {
        *t = cubic_taps(grid, &located.cells[lane], mirror);
    }
    let [fx, fy, fz] = &located.f;
    let (wx, wy, wz) =
        (cubic_weights(*fx, catmull_rom), cubic_weights(*fy, catmull_rom), cubic_weights(*fz, catmull_rom));
    let mut v = Vec4::ZERO;
    for c in 0..4 {
        for b in 0..4 {
            let mut row = Vec4::ZERO;
            for (a, w) in wx.iter().enumerate() {
                let x = std::array::from_fn(|lane| {
                    let [tx, ty, tz] = &taps[lane];
                    grid.at_index(tx[a] + ty[b] + tz[c])
                });
                row += *w * Vec4::from_array(x);
            }
            v += wy[b] * wz[c] * row;
        }
    }
    v
}

/// Analytic gradient (value units per voxel) of the tricubic at a located cell; 0 along an axis
/// without a far corner (the outer half voxel, where the field is constant along the normal).
#[inline(always)]
fn cubic_grad<T: Voxel>(grid: &Grid<'_, T>, at: &CellIndex, catmull_rom: bool, mirror: bool) -> Vec3 {
    let [tx, ty, tz] = cubic_taps(grid, at, mirror);
    let (wx, wy, wz) =
        (cubic_weights(at.f.x, catmull_rom), cubic_weights(at.f.y, catmull_rom), cubic_weights(at.f.z, catmull_rom));
    let (dx, dy, dz) = (
        cubic_derivative_weights(at.f.x, catmull_rom),
        cubic_derivative_weights(at.f.y, catmull_rom),
        cubic_derivative_weights(at.f.z, catmull_rom),
    );
    // Separably: x along each row (value and derivative), then y within each z plane, then z.
    // Each axis's derivative weights meet whole rows or planes, so taps that are the same numbers
    // on both sides of a sample (mirrored taps at a border voxel centre) cancel exactly.
    let mut g = Vec3::ZERO;
    for c in 0..4 {
        let (mut plane, mut plane_dx, mut plane_dy) = (0.0, 0.0, 0.0);
        for b in 0..4 {
            let (mut row, mut row_d) = (0.0, 0.0);
            for a in 0..4 {
                let x = grid.at_index(tx[a] + ty[b] + tz[c]);
                row += wx[a] * x;
                row_d += dx[a] * x;
            }
            plane += wy[b] * row;
            plane_dx += wy[b] * row_d;
            plane_dy += dy[b] * row;
        }
        g += Vec3::new(wz[c] * plane_dx, wz[c] * plane_dy, dz[c] * plane);
    }
    g * at.inside()
}

/// Tricubic value and analytic gradient (value units per voxel) at `p` (see
/// [`Reconstruction::value_grad`]).
#[must_use]
pub fn cubic_value_grad<T: Voxel>(grid: &Grid<'_, T>, p: Vec3, catmull_rom: bool) -> (f32, Vec3) {
    let at = grid.lattice.locate(p);
    (cubic_value(grid, &at, catmull_rom, false), cubic_grad(grid, &at, catmull_rom, false))
}

/// [`cubic_value_grad`] of `data` laid out on `lattice`, with the outer taps clamped or (`mirror`)
/// reflected at the border voxels.
#[must_use]
pub fn cubic_value_grad_on<T: Voxel>(
    data: &[T],
    lattice: &Lattice,
    p: Vec3,
    catmull_rom: bool,
    mirror: bool,
) -> (f32, Vec3) {
    let grid = Grid::on_lattice(data, *lattice);
    let at = lattice.locate(p);
    (cubic_value(&grid, &at, catmull_rom, mirror), cubic_grad(&grid, &at, catmull_rom, mirror))
}

/// Cubic B-spline value and analytic gradient (value units per voxel) at voxel position `p`, over
/// the 4x4x4 coefficients of `coefficients` around it, outer taps mirrored: exactly what the fused
/// kernel computes ([`CubicPrefiltered`]). With the prefiltered coefficients ([`crate::prefilter`])
/// this interpolates the voxels. In the outer half voxel the position is clamped to `[0, n-1]`
/// (value clamp-to-edge) and the gradient component along that face normal is 0; at the border
/// voxel centre the spline's own normal derivative is 0 (the mirrored taps on both sides are the
/// same numbers), so both are continuous there.
#[must_use]
pub fn bspline_value_grad<T: Voxel>(coefficients: &[T], lattice: &Lattice, p: Vec3) -> (f32, Vec3) {
    cubic_value_grad_on(coefficients, lattice, p, false, true)
}

/// The prefiltered B-spline at `p` of the voxels `grid`, prefiltering them on every call (O(n)
/// per call: for one-off probes; [`Reconstruction::value_grad_volume`] uses the volume's cached
/// coefficients). Equal to what the kernel computes from the cached coefficients.
#[must_use]
pub fn prefiltered_value_grad<T: Voxel>(grid: &Grid<'_, T>, p: Vec3) -> (f32, Vec3) {
    bspline_value_grad(&coefficients_of(grid), &grid.lattice, p)
}

/// The cubic B-spline coefficients of the voxels `grid` ([`crate::prefilter`]), computed anew.
fn coefficients_of<T: Voxel>(grid: &Grid<'_, T>) -> Vec<f32> {
    let mut c: Vec<f32> = grid.data.iter().map(|v| v.to_f32()).collect();
    prefilter(&mut c, grid.lattice.dims);
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::head_phantom;
    use crate::volume::VoxelData;

    /// `R::grad_n` against the scalar `R::grad` of each needed lane's sample, bit for bit, on rays that start
    /// and end outside the volume (its clamps and border rules), in volumes as thin as two voxels.
    fn lanes_are_lane_by_lane<R: TrilinearValued, const N: usize>(dims: [usize; 3], seed: u32) {
        let volume = head_phantom(dims);
        let VoxelData::U8(data) = volume.data() else { panic!("the phantom is u8") };
        let grid = Grid::new(&volume, data);
        let mut state = seed;
        let mut unit = || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            (state >> 8) as f32 / (1u32 << 24) as f32
        };
        let size = Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32);
        for _ in 0..200 {
            let start = Vec3::new(unit(), unit(), unit()) * (size + 4.0) - 2.0;
            let delta = (Vec3::new(unit(), unit(), unit()) - 0.5) * 1.5;
            let ray = RaySegment { start, delta, samples: 64 };
            let k = (unit() * 40.0) as u32;
            let cells = CellsN::<N>::gather(data, &grid.lattice, &ray, k);
            let needed: [bool; N] = std::array::from_fn(|_| unit() < 0.6);
            for needed in [[true; N], needed] {
                let g = R::grad_n(&grid, &cells, &needed);
                for lane in (0..N).filter(|&l| needed[l]) {
                    let (_, at) = R::value(&grid, ray.start + ray.delta * (k + lane as u32) as f32);
                    let want = R::grad(&grid, &at);
                    let got = Vec3::new(g[0].0[lane], g[1].0[lane], g[2].0[lane]);
                    assert_eq!(got.to_array().map(f32::to_bits), want.to_array().map(f32::to_bits), "lane {lane}");
                }
            }
        }
    }

    #[test]
    fn gradients_on_lanes_are_the_gradients_lane_by_lane() {
        for (dims, seed) in [([23, 19, 11], 1), ([2, 9, 3], 2), ([5, 2, 2], 3), ([1, 6, 5], 4), ([7, 1, 1], 5)] {
            lanes_are_lane_by_lane::<Eq6, 4>(dims, seed);
            lanes_are_lane_by_lane::<Eq6, 8>(dims, seed);
            lanes_are_lane_by_lane::<Eq6, 16>(dims, seed);
            lanes_are_lane_by_lane::<Central, 4>(dims, seed);
            lanes_are_lane_by_lane::<Central, 8>(dims, seed);
            lanes_are_lane_by_lane::<Central, 16>(dims, seed);
        }
    }
}
