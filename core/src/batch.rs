//! Four consecutive samples of one ray at a time: positions, cell location, fractions, the
//! trilinear value (and Levoy's trilinear opacity) and the lookup-table index of samples
//! `k .. k + 4`, each lane one sample, in glam's `Vec4`. glam compiles `Vec4` to SSE2 on x86_64
//! (baseline, no opt-in), to simd128 on wasm32 when that target feature is enabled
//! (`RUSTFLAGS=-C target-feature=+simd128`), and to plain scalar code elsewhere: a stable,
//! portable SIMD path without `unsafe` or a new dependency.
//!
//! The voxel gathers stay scalar (eight per sample, at computed addresses), and so do the
//! gradient and shading, which only visible samples pay (section 3.2): the kernels finish the
//! four lanes one by one, in order, from these results.
//!
//! # Identical to the scalar path
//! Every lane performs the scalar path's operations in the same order: `start + delta * k`, the
//! clamp, truncation, `p - trunc(p)`, the lerps `a + t (b - a)` (separate multiply and add: no
//! fused multiply-add on any target) and the table index, so images and counters are equal bit
//! for bit (asserted across pipelines, volumes and views in `core/tests/shared/batch.rs`).

pub use crate::lanes::{LANES, lerp4, whole_lanes};
use crate::ray::RaySegment;
use crate::sampling::{Cell, CellIndex, Interp, Lattice};
use crate::volume::Voxel;
use glam::{Vec3, Vec4};

/// Four located cells ([`Lattice::locate`] lane by lane): each lane's cell (origin, corner
/// offsets; its `f` unused) and the fractional positions, one `Vec4` per axis.
#[derive(Clone, Copy, Debug)]
pub struct Located4 {
    pub cells: [CellIndex; LANES],
    pub f: [Vec4; 3],
}

impl Located4 {
    /// Lane `lane`'s fractional position.
    #[inline(always)]
    #[must_use]
    pub fn f_lane(&self, lane: usize) -> Vec3 {
        Vec3::new(self.f[0][lane], self.f[1][lane], self.f[2][lane])
    }

    /// Lane `lane`'s cell, as [`Lattice::locate`] gives it for that sample.
    #[inline(always)]
    #[must_use]
    pub fn lane(&self, lane: usize) -> CellIndex {
        CellIndex { f: self.f_lane(lane), ..self.cells[lane] }
    }

    /// Linear indices of lane `lane`'s eight corners, index `x + 2y + 4z`.
    #[inline(always)]
    #[must_use]
    pub fn corners(&self, lane: usize) -> [usize; 8] {
        self.cells[lane].corners()
    }
}

impl Lattice {
    /// Locates the cells of samples `k .. k + 4` of `ray`, as [`Lattice::locate`] does each (the
    /// same border rule: origin `min(floor(q), n-2)` inside, the edge voxel without a far corner
    /// in the outer half voxel).
    #[inline(always)]
    #[must_use]
    pub fn locate4(&self, ray: &RaySegment, k: u32) -> Located4 {
        let kf = Vec4::new(k as f32, (k + 1) as f32, (k + 2) as f32, (k + 3) as f32);
        let axis = |start: f32, delta: f32, max: f32| {
            let p = Vec4::splat(start) + Vec4::splat(delta) * kf;
            let top = Vec4::splat(max);
            let q = p.clamp(Vec4::ZERO, top);
            let last_cell = Vec4::splat((max - 1.0).max(0.0));
            let whole = Vec4::select(p.cmpgt(top), top, q.trunc().min(last_cell));
            let far = (p.cmpge(Vec4::ZERO) & whole.cmplt(top)).bitmask();
            (whole_lanes(whole), far, q - whole)
        };
        let (i, fi, fx) = axis(ray.start.x, ray.delta.x, self.max.x);
        let (j, fj, fy) = axis(ray.start.y, ray.delta.y, self.max.y);
        let (k, fk, fz) = axis(ray.start.z, ray.delta.z, self.max.z);
        let far = |mask: u32, l: usize| mask >> l & 1 != 0;
        let cells =
            std::array::from_fn(|l| self.cell_with(i[l], j[l], k[l], [far(fi, l), far(fj, l), far(fk, l)], Vec3::ZERO));
        Located4 { cells, f: [fx, fy, fz] }
    }
}

/// `value(lane, corner)` of four cells' eight corners, one `Vec4` per corner (lane = sample).
/// Plain loops: `array::map` over nested arrays is not always inlined, and then copies.
#[inline(always)]
#[must_use]
pub fn gather4(mut value: impl FnMut(usize, usize) -> f32) -> [Vec4; 8] {
    let mut c = [[0.0; LANES]; 8];
    for (corner, lanes) in c.iter_mut().enumerate() {
        for (lane, v) in lanes.iter_mut().enumerate() {
            *v = value(lane, corner);
        }
    }
    c.map(Vec4::from_array)
}

/// Trilinear interpolation of four cells' corners: 7 lerps on four lanes, as [`crate::sampling::trilerp`].
#[inline(always)]
#[must_use]
pub fn trilerp4(c: &[Vec4; 8], f: &[Vec4; 3]) -> Vec4 {
    let c00 = lerp4(c[0], c[1], f[0]);
    let c10 = lerp4(c[2], c[3], f[0]);
    let c01 = lerp4(c[4], c[5], f[0]);
    let c11 = lerp4(c[6], c[7], f[0]);
    lerp4(lerp4(c00, c10, f[1]), lerp4(c01, c11, f[1]), f[2])
}

/// Four scalar cells gathered and interpolated together, keeping the intermediates the fused
/// gradient (eq. 6) reuses, as [`Cell::interpolate`] does per cell.
#[derive(Clone, Copy, Debug)]
pub struct Cells4 {
    pub at: Located4,
    pub c: [Vec4; 8],
    pub value: Vec4,
    pub edges: [Vec4; 4],
    pub faces: [Vec4; 2],
}

impl Cells4 {
    /// Gathers the cells of samples `k .. k + 4` of `ray` from `data` and interpolates them.
    #[inline(always)]
    #[must_use]
    pub fn gather<T: Voxel>(data: &[T], lattice: &Lattice, ray: &RaySegment, k: u32) -> Self {
        let at = lattice.locate4(ray, k);
        let corners: [[usize; 8]; LANES] = std::array::from_fn(|l| at.corners(l));
        let c = gather4(|lane, corner| data[corners[lane][corner]].to_f32());
        let f = &at.f;
        let edges =
            [lerp4(c[0], c[1], f[0]), lerp4(c[2], c[3], f[0]), lerp4(c[4], c[5], f[0]), lerp4(c[6], c[7], f[0])];
        let faces = [lerp4(edges[0], edges[1], f[1]), lerp4(edges[2], edges[3], f[1])];
        Self { at, c, value: lerp4(faces[0], faces[1], f[2]), edges, faces }
    }

    /// Lane `lane` as the scalar path's cell and interpolation, bit for bit.
    #[inline(always)]
    #[must_use]
    pub fn lane(&self, lane: usize) -> (Cell, Interp) {
        let cell = Cell { c: self.c.map(|v| v[lane]), f: self.at.f_lane(lane) };
        let it =
            Interp { value: self.value[lane], edges: self.edges.map(|v| v[lane]), faces: self.faces.map(|v| v[lane]) };
        (cell, it)
    }
}
