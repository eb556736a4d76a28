//! `N` consecutive samples of one ray at a time, for any lane count `N` (8 on the AVX2 path, 16
//! on AVX-512; [`voxcast_simd`] picks `N` and compiles the kernels for that path's target
//! features). Off wasm32 the four-lane baseline (SSE2) takes these lanes too, with `N = 4`; in
//! wasm it locates and interpolates on [`crate::batch`] (glam's `Vec4`) and shades the visible
//! batches on these lanes ([`CellsN::from_cells4`]).
//!
//! Lanes are plain arrays (`[f32; N]`, `[u32; N]`) whose operations are loops over the lanes,
//! which LLVM turns into `N`-wide vector instructions inside the target-feature function; the
//! voxel gathers stay scalar loads at computed indices (hardware gathers need a raw pointer, i.e.
//! `unsafe`; docs/decisions.md, "SIMD paths chosen at run time", has the measurement).
//!
//! # Identical to the scalar path
//! Every lane performs the scalar path's operations in the same order as [`crate::batch`] does
//! (the same `max` / `min` operand order as SSE2's `maxps` / `minps`, which glam's `clamp` uses;
//! truncation of clamped, non-negative values through `i32`; lerps as separate multiply and add),
//! so images and counters are equal bit for bit to the scalar loop and the four-lane path
//! (asserted per path in `core/tests/shared/batch.rs`).

// Lane loops index several arrays by the lane in one body; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

use crate::batch::Cells4;
pub use crate::lanes::{F32s, lerp_n};
use crate::lanes::{Mask, mask};
use crate::ray::RaySegment;
use crate::sampling::{Cell, CellIndex, Interp, Lattice};
use crate::transfer::{LUT_SIZE, Lut};
use crate::volume::Voxel;
use glam::{Vec3, Vec4};

/// Trilinear interpolation of `N` cells' corners: 7 lerps on `N` lanes.
#[inline(always)]
#[must_use]
pub fn trilerp_n<const N: usize>(c: &[F32s<N>; 8], f: &[F32s<N>; 3]) -> F32s<N> {
    let c00 = lerp_n(c[0], c[1], f[0]);
    let c10 = lerp_n(c[2], c[3], f[0]);
    let c01 = lerp_n(c[4], c[5], f[0]);
    let c11 = lerp_n(c[6], c[7], f[0]);
    lerp_n(lerp_n(c00, c10, f[1]), lerp_n(c01, c11, f[1]), f[2])
}

/// `N` located cells, structure of arrays: origin coordinates, far-corner offsets and fractional
/// positions per lane, and the corner indices (`u32`: a wide kernel runs only on volumes of fewer
/// than 2^32 voxels, [`fits`]).
#[derive(Clone, Copy, Debug)]
pub struct LocatedN<const N: usize> {
    pub ijk: [[u32; N]; 3],
    pub base: [u32; N],
    pub d: [[u32; N]; 3],
    pub f: [F32s<N>; 3],
}

/// Whether a lattice's linear indices fit the wide path's `u32` lanes.
#[must_use]
pub fn fits(lattice: &Lattice) -> bool {
    lattice.dims.iter().try_fold(1u64, |a, &n| a.checked_mul(n as u64)).is_some_and(|n| n <= u64::from(u32::MAX))
}

impl<const N: usize> LocatedN<N> {
    /// Lane `lane`'s cell, as [`Lattice::locate`] gives it for that sample.
    #[inline(always)]
    #[must_use]
    pub fn lane(&self, lane: usize) -> CellIndex {
        CellIndex {
            ijk: self.ijk.map(|a| a[lane] as usize),
            base: self.base[lane] as usize,
            dx: self.d[0][lane] as usize,
            dy: self.d[1][lane] as usize,
            dz: self.d[2][lane] as usize,
            f: self.f_lane(lane),
        }
    }

    /// Lane `lane`'s fractional position.
    #[inline(always)]
    #[must_use]
    pub fn f_lane(&self, lane: usize) -> Vec3 {
        Vec3::new(self.f[0].0[lane], self.f[1].0[lane], self.f[2].0[lane])
    }

    /// Linear indices of every lane's eight corners (index `x + 2y + 4z`): seven additions of
    /// lanes, each corner from one before it.
    #[inline(always)]
    #[must_use]
    pub fn corners(&self) -> [[u32; N]; 8] {
        let add = |a: &[u32; N], d: &[u32; N]| {
            let mut out = *a;
            for l in 0..N {
                out[l] += d[l];
            }
            out
        };
        let [dx, dy, dz] = &self.d;
        let c0 = self.base;
        let c2 = add(&c0, dy);
        let c4 = add(&c0, dz);
        let c6 = add(&c4, dy);
        [c0, add(&c0, dx), c2, add(&c2, dx), c4, add(&c4, dx), c6, add(&c6, dx)]
    }
}

impl Lattice {
    /// Locates the cells of samples `k .. k + N` of `ray`, as [`Lattice::locate`] does each.
    #[inline(always)]
    #[must_use]
    pub fn locate_n<const N: usize>(&self, ray: &RaySegment, k: u32) -> LocatedN<N> {
        let mut kf = [0.0; N];
        for (l, v) in kf.iter_mut().enumerate() {
            *v = (k + l as u32) as f32;
        }
        let kf = F32s(kf);
        let strides = [1, self.stride_y as u32, self.stride_z as u32];
        let axes = [
            locate_axis(kf, ray.start.x, ray.delta.x, self.max.x),
            locate_axis(kf, ray.start.y, ray.delta.y, self.max.y),
            locate_axis(kf, ray.start.z, ray.delta.z, self.max.z),
        ];
        let mut base = [0u32; N];
        let mut d = [[0u32; N]; 3];
        for l in 0..N {
            base[l] = axes[0].0[l] + strides[1] * axes[1].0[l] + strides[2] * axes[2].0[l];
        }
        for a in 0..3 {
            for l in 0..N {
                d[a][l] = axes[a].1[l] & strides[a];
            }
        }
        LocatedN { ijk: [axes[0].0, axes[1].0, axes[2].0], base, d, f: [axes[0].2, axes[1].2, axes[2].2] }
    }
}

/// One axis of [`Lattice::locate_n`]: the cell origins, the mask of those with a far corner,
/// and the fractions. A function, not a closure: a closure is compiled on its own, without the
/// target features of the dispatch function that inlines its caller. Masks and bitwise selects,
/// not `bool`s and `if`s, keep every step one instruction on full vectors.
#[inline(always)]
fn locate_axis<const N: usize>(kf: F32s<N>, start: f32, delta: f32, max: f32) -> ([u32; N], Mask<N>, F32s<N>) {
    let p = F32s::splat(start) + F32s::splat(delta) * kf;
    let top = F32s::splat(max);
    let q = p.max(F32s::splat(0.0)).min(top);
    let last_cell = F32s::splat((max - 1.0).max(0.0));
    let t = q.trunc_small().min(last_cell);
    let whole = F32s::select_mask(p.gt(top), top, t);
    let far = mask(|l| p.0[l] >= 0.0 && whole.0[l] < max);
    (whole.whole(), far, q - whole)
}

/// `value(index)` of every lane's eight corners, one `F32s` per corner.
///
/// The corners come in four x-adjacent pairs, `(j, j + dx)` with `dx` 0 or 1, read as the two
/// voxels `j` and `j + 1` from one index (so one bounds proof, and for `u16` voxels one 32-bit
/// load, a pair). Two cases need a fix, both pure selections, so the values are those of eight
/// separate reads bit for bit: a lane without a far x corner (`dx = 0`) takes the pair's first
/// voxel twice, and a pair whose `j` is the array's last voxel (only possible with `dx = 0`) is
/// read from `j - 1` and takes its second voxel twice.
#[inline(always)]
#[must_use]
pub fn gather_n<const N: usize, T: Voxel>(at: &LocatedN<N>, data: &[T]) -> [F32s<N>; 8] {
    let mut c = [F32s([0.0; N]); 8];
    // Every index is inside already (the cell location clamps); the `min` with the last index
    // of a slice known not to be empty proves it to the compiler (no bounds check per load).
    let Some(last) = data.len().checked_sub(1) else { return c };
    let Some(last_pair) = last.checked_sub(1) else { return gather_corners(at, data, last) };
    let [_, dy, dz] = &at.d;
    let dx0 = mask(|l| at.d[0][l] == 0);
    let mut j = [at.base; 4];
    for l in 0..N {
        j[1][l] += dy[l];
        j[2][l] += dz[l];
        j[3][l] = j[2][l] + dy[l];
    }
    // `fits`: every index and `last_pair` are below 2^32.
    let last_pair32 = last_pair as u32;
    for (q, index) in j.iter().enumerate() {
        let mut words = [T::pair(data, 0); N];
        for l in 0..N {
            words[l] = T::pair(data, (index[l] as usize).min(last_pair));
        }
        let (mut even, mut odd) = (F32s([0.0; N]), F32s([0.0; N]));
        for l in 0..N {
            (even.0[l], odd.0[l]) = T::split(words[l]);
        }
        let at_last = mask(|l| index[l] > last_pair32);
        let even = F32s::select_mask(at_last, odd, even);
        c[2 * q] = even;
        c[2 * q + 1] = F32s::select_mask(dx0, even, odd);
    }
    c
}

/// [`gather_n`] corner by corner (an array of one voxel, which has no pair to read).
#[inline(always)]
fn gather_corners<const N: usize, T: Voxel>(at: &LocatedN<N>, data: &[T], last: usize) -> [F32s<N>; 8] {
    let mut c = [F32s([0.0; N]); 8];
    for (lanes, index) in c.iter_mut().zip(at.corners()) {
        // The loads first, then the conversion of all lanes (one vector conversion).
        let mut raw = [data[0]; N];
        for l in 0..N {
            raw[l] = data[(index[l] as usize).min(last)];
        }
        for l in 0..N {
            lanes.0[l] = raw[l].to_f32();
        }
    }
    c
}

/// `N` scalar cells gathered and interpolated together, keeping the intermediates the fused
/// gradient (eq. 6) reuses, as [`Cell::interpolate`] does per cell.
#[derive(Clone, Copy, Debug)]
pub struct CellsN<const N: usize> {
    pub at: LocatedN<N>,
    pub c: [F32s<N>; 8],
    pub value: F32s<N>,
    pub edges: [F32s<N>; 4],
    pub faces: [F32s<N>; 2],
}

impl<const N: usize> CellsN<N> {
    /// Gathers the cells of samples `k .. k + N` of `ray` from `data` and interpolates them.
    #[inline(always)]
    #[must_use]
    pub fn gather<T: Voxel>(data: &[T], lattice: &Lattice, ray: &RaySegment, k: u32) -> Self {
        let at = lattice.locate_n::<N>(ray, k);
        let c = gather_n(&at, data);
        let f = &at.f;
        let edges =
            [lerp_n(c[0], c[1], f[0]), lerp_n(c[2], c[3], f[0]), lerp_n(c[4], c[5], f[0]), lerp_n(c[6], c[7], f[0])];
        let faces = [lerp_n(edges[0], edges[1], f[1]), lerp_n(edges[2], edges[3], f[1])];
        Self { at, c, value: lerp_n(faces[0], faces[1], f[2]), edges, faces }
    }

    /// Lane `lane` as the scalar path's located cell, cell and interpolation, bit for bit.
    #[inline(always)]
    #[must_use]
    pub fn lane(&self, lane: usize) -> (CellIndex, Cell, Interp) {
        let at = self.at.lane(lane);
        let cell = Cell { c: self.c.map(|v| v.0[lane]), f: at.f };
        let it = Interp {
            value: self.value.0[lane],
            edges: self.edges.map(|v| v.0[lane]),
            faces: self.faces.map(|v| v.0[lane]),
        };
        (at, cell, it)
    }
}

impl CellsN<4> {
    /// The four-lane cells of [`Cells4`] as `N`-lane cells, lane for lane and bit for bit (for a
    /// volume whose linear indices fit `u32` lanes, [`fits`]): wasm's four-lane path locates
    /// and interpolates on `Vec4`s, which V8 runs faster, and shades a batch's visible lanes on
    /// these ([`TrilinearValued::grad_n`](crate::reconstruction)), which it runs faster too.
    #[inline(always)]
    #[must_use]
    pub fn from_cells4(cells: &Cells4) -> Self {
        let cell = &cells.at.cells;
        let mut at = LocatedN { ijk: [[0; 4]; 3], base: [0; 4], d: [[0; 4]; 3], f: lanes_of(&cells.at.f) };
        for l in 0..4 {
            for a in 0..3 {
                at.ijk[a][l] = cell[l].ijk[a] as u32;
            }
            at.base[l] = cell[l].base as u32;
            at.d[0][l] = cell[l].dx as u32;
            at.d[1][l] = cell[l].dy as u32;
            at.d[2][l] = cell[l].dz as u32;
        }
        Self {
            at,
            c: lanes_of(&cells.c),
            value: F32s(cells.value.to_array()),
            edges: lanes_of(&cells.edges),
            faces: lanes_of(&cells.faces),
        }
    }
}

/// `Vec4`s as four-lane `F32s`. A loop: `array::map` is not always inlined in wasm (V8 then
/// runs a call and copies per batch).
#[inline(always)]
fn lanes_of<const K: usize>(v: &[Vec4; K]) -> [F32s<4>; K] {
    let mut out = [F32s([0.0; 4]); K];
    for (o, v) in out.iter_mut().zip(v) {
        *o = F32s(v.to_array());
    }
    out
}

impl Lut {
    /// The table indices of `N` values, as [`Lut::index`] gives each (and [`Lut::index4`]).
    #[inline(always)]
    #[must_use]
    pub fn index_n<const N: usize>(&self, v: F32s<N>) -> [u32; N] {
        let x = (v - F32s::splat(self.lo)) * F32s::splat(self.scale) + F32s::splat(0.5);
        x.max(F32s::splat(0.0)).min(F32s::splat((LUT_SIZE - 1) as f32)).trunc_small().whole()
    }
}
