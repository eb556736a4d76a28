//! Reconstruction of the scalar field between voxels: trilinear value, the paper's fused value and
//! gradient from the same eight corners (eq. 6), and central differences at voxels (eq. 3).
//!
//! # What a sampler reads (the table Open VKL asks for)
//! The rule is the same for every reconstruction ([`crate::reconstruction`]) and on the low and
//! the high face of every axis alike (asserted per method, both faces, in
//! `core/tests/shared/borders.rs`):
//!
//! | position (voxel coordinates)            | value                         | gradient                  |
//! |-----------------------------------------|-------------------------------|---------------------------|
//! | inside `[0, n-1]` on every axis         | the method's (trilinear here) | the method's (here the exact derivative of the trilinear cell); at `p = n-1` exactly the limit from inside |
//! | in the outer half voxel `[-0.5, 0)` or `(n-1, n-0.5]` | clamp-to-edge: the value at the clamped position | 0 along that axis, the other components those at the clamped position |
//! | beyond the domain box                   | never asked: rays are clipped | never asked               |
//! | an axis with `n = 1`                    | the single voxel              | 0 along that axis         |
//!
//! [`Lattice::locate`] implements it for every method: inside, the cell is the one whose origin is
//! `min(floor(p), n-2)` (so `p = n-1` is the last cell's far face, `f = 1`, not a cell of width 0);
//! outside, the cell is the edge voxel with `f = 0` and no far corner (offset 0), so a gradient
//! along that axis is 0 by construction and a method masks its own with [`CellIndex::inside`].
//!
//! Coordinates are clamped before indexing, so no read leaves the voxel array whatever the input
//! (a NaN coordinate clamps to 0). Gradients returned here are in value units per **voxel**;
//! [`Grid::grad_to_world`] divides by the spacing.

use crate::lanes::F32s;
use crate::volume::{Volume, Voxel};
use glam::Vec3;

/// Linear interpolation, `a + t (b - a)`: the unit the paper counts.
#[inline(always)]
#[must_use]
pub fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + t * (b - a)
}

/// Cell location on a grid of given dims: clamping, cell index and corner offsets. Shared by the
/// scalar grid and Levoy's RGBO grid so both read corners the same way.
#[derive(Debug, Clone, Copy)]
pub struct Lattice {
    pub dims: [usize; 3],
    /// Largest valid voxel coordinate per axis, `n - 1`.
    pub(crate) max: Vec3,
    pub(crate) stride_y: usize,
    pub(crate) stride_z: usize,
}

/// A located cell: its origin voxel, the linear index of that voxel, offsets to the far corners
/// along each axis (0 in the outer half voxel and on an axis of one voxel), and the fractional
/// position.
#[derive(Debug, Clone, Copy)]
pub struct CellIndex {
    /// Integer coordinates of the origin corner.
    pub ijk: [usize; 3],
    pub base: usize,
    pub dx: usize,
    pub dy: usize,
    pub dz: usize,
    pub f: Vec3,
}

impl CellIndex {
    /// Linear indices of the eight corners, index `x + 2y + 4z`.
    #[inline(always)]
    #[must_use]
    pub fn corners(&self) -> [usize; 8] {
        let (o, dx, dy, dz) = (self.base, self.dx, self.dy, self.dz);
        [o, o + dx, o + dy, o + dx + dy, o + dz, o + dx + dz, o + dy + dz, o + dx + dy + dz]
    }

    /// 1 along the axes where the cell has a far corner, 0 where it has none (the outer half
    /// voxel, an axis of one voxel): the mask a method applies to its gradient so that the
    /// component along a face normal is 0 outside `[0, n-1]`.
    #[inline(always)]
    #[must_use]
    pub fn inside(&self) -> Vec3 {
        let on = |d: usize| if d == 0 { 0.0 } else { 1.0 };
        Vec3::new(on(self.dx), on(self.dy), on(self.dz))
    }
}

impl Lattice {
    #[must_use]
    pub fn new(dims: [usize; 3]) -> Self {
        Self {
            dims,
            max: Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) - Vec3::ONE,
            stride_y: dims[0],
            stride_z: dims[0] * dims[1],
        }
    }

    /// Linear index of voxel `(i, j, k)`.
    #[inline(always)]
    #[must_use]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.stride_y * j + self.stride_z * k
    }

    /// Integer coordinates of the cell containing `p` (clamped like [`Lattice::locate`]).
    #[inline(always)]
    #[must_use]
    pub fn cell_coords(&self, p: Vec3) -> [usize; 3] {
        let q = p.clamp(Vec3::ZERO, self.max);
        [trunc_index(q.x), trunc_index(q.y), trunc_index(q.z)]
    }

    /// Locates the cell of voxel position `p` by the rule of the module table: clamped to
    /// `[0, n-1]` (a NaN clamps to 0); inside, the cell with origin `min(floor(p), n-2)`, so that
    /// `p = n-1` is the far face (`f = 1`) of the last cell; in the outer half voxel, the edge
    /// voxel with `f = 0` and no far corner.
    #[inline(always)]
    #[must_use]
    pub fn locate(&self, p: Vec3) -> CellIndex {
        let q = p.clamp(Vec3::ZERO, self.max);
        let (i, fi) = self.axis(p.x, q.x, 0);
        let (j, fj) = self.axis(p.y, q.y, 1);
        let (k, fk) = self.axis(p.z, q.z, 2);
        // `i as u32 as f32`: exact (i < 2^24 on any axis a volume can have) and, unlike
        // `usize as f32`, a single conversion instruction.
        let f = q - Vec3::new(i as u32 as f32, j as u32 as f32, k as u32 as f32);
        self.cell_with(i, j, k, [fi, fj, fk], f)
    }

    /// The origin coordinate along `axis` of the cell of a sample at `p` (clamped: `q`), and
    /// whether the cell has a far corner along it.
    #[inline(always)]
    fn axis(&self, p: f32, q: f32, axis: usize) -> (usize, bool) {
        let n = self.dims[axis];
        let i = if p > self.max[axis] { n - 1 } else { trunc_index(q).min(n.saturating_sub(2)) };
        (i, p >= 0.0 && i + 1 < n)
    }

    /// The cell whose origin corner is voxel `(i, j, k)`, at fractional position `f`, with a far
    /// corner along every axis where the lattice has one. The far corner stays inside the array:
    /// on the last voxel (or an axis of size 1) it repeats the near one.
    #[inline(always)]
    #[must_use]
    pub fn cell_index(&self, i: usize, j: usize, k: usize, f: Vec3) -> CellIndex {
        self.cell_with(i, j, k, [true; 3], f)
    }

    /// [`Lattice::cell_index`] with the far corners allowed only along the axes of `far`.
    #[inline(always)]
    #[must_use]
    pub fn cell_with(&self, i: usize, j: usize, k: usize, far: [bool; 3], f: Vec3) -> CellIndex {
        CellIndex {
            ijk: [i, j, k],
            base: self.index(i, j, k),
            dx: usize::from(far[0] && i + 1 < self.dims[0]),
            dy: if far[1] && j + 1 < self.dims[1] { self.stride_y } else { 0 },
            dz: if far[2] && k + 1 < self.dims[2] { self.stride_z } else { 0 },
            f,
        }
    }

    /// Linear-index stride along `axis`.
    #[inline(always)]
    #[must_use]
    pub fn stride(&self, axis: usize) -> usize {
        [1, self.stride_y, self.stride_z][axis]
    }
}

/// `floor(v)` as an index, for `v` already clamped to `[0, n-1]`: non-negative, so truncation is
/// floor and needs no libm `floorf` (targets without SSE4.1). Through `i32`, whose saturating
/// conversion is one instruction and two compares; `f32 as usize` needs a longer sequence on
/// x86_64 (a 64-bit unsigned conversion has no instruction before AVX-512).
#[inline(always)]
#[must_use]
pub fn trunc_index(v: f32) -> usize {
    v as i32 as usize
}

/// Trilinear interpolation of eight corner values (index `x + 2y + 4z`): 7 lerps.
#[inline(always)]
#[must_use]
pub fn trilerp(c: &[f32; 8], f: Vec3) -> f32 {
    // Interpolate the four x-edges, then the two y-edges of the z = 0 and z = 1 faces, then z.
    let c00 = lerp(c[0], c[1], f.x);
    let c10 = lerp(c[2], c[3], f.x);
    let c01 = lerp(c[4], c[5], f.x);
    let c11 = lerp(c[6], c[7], f.x);
    lerp(lerp(c00, c10, f.y), lerp(c01, c11, f.y), f.z)
}

/// A borrowed, typed view of a volume's voxels; built once per frame.
#[derive(Debug, Clone, Copy)]
pub struct Grid<'a, T> {
    pub data: &'a [T],
    pub lattice: Lattice,
    inv_spacing: Vec3,
}

/// The eight corners of a cell and the position inside it.
#[derive(Debug, Clone, Copy)]
pub struct Cell {
    /// Corner values, index `x + 2y + 4z` (`c[0]` at the cell origin).
    pub c: [f32; 8],
    /// Fractional position in the cell, each in `[0, 1]`.
    pub f: Vec3,
}

/// Value and gradient (value units per voxel) at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValueGrad {
    pub value: f32,
    pub grad: Vec3,
}

impl<'a, T: Voxel> Grid<'a, T> {
    /// A view of `data` laid out as `volume` describes.
    ///
    /// # Panics
    /// If `data.len()` does not match the volume's dims.
    #[must_use]
    pub fn new(volume: &Volume, data: &'a [T]) -> Self {
        let dims = volume.dims();
        assert_eq!(data.len(), dims[0] * dims[1] * dims[2], "grid data length");
        Self { data, lattice: Lattice::new(dims), inv_spacing: volume.spacing().recip() }
    }

    /// A view of `data` laid out on `lattice`, with unit spacing (for sampling in voxel units).
    ///
    /// # Panics
    /// If `data.len()` does not match the lattice's dims.
    #[must_use]
    pub fn on_lattice(data: &'a [T], lattice: Lattice) -> Self {
        let dims = lattice.dims;
        assert_eq!(data.len(), dims[0] * dims[1] * dims[2], "grid data length");
        Self { data, lattice, inv_spacing: Vec3::ONE }
    }

    /// Voxel `(i, j, k)` with each index clamped into range.
    #[inline(always)]
    #[must_use]
    pub fn at_clamped(&self, i: isize, j: isize, k: isize) -> f32 {
        let d = self.lattice.dims;
        let c = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
        self.data[self.lattice.index(c(i, d[0]), c(j, d[1]), c(k, d[2]))].to_f32()
    }

    /// Gathers the cell of voxel position `p` ([`Lattice::locate`]).
    #[inline(always)]
    #[must_use]
    pub fn cell(&self, p: Vec3) -> Cell {
        self.gather(&self.lattice.locate(p))
    }

    /// Gathers the eight corners of a located cell.
    #[inline(always)]
    #[must_use]
    pub fn gather(&self, at: &CellIndex) -> Cell {
        // A loop, not `array::map`: the map was compiled as a function of its own (`try_map`)
        // once the ray set-up was inlined beside it, a call per sample.
        let index = at.corners();
        let mut c = [0.0; 8];
        for (c, &i) in c.iter_mut().zip(&index) {
            *c = self.data[i].to_f32();
        }
        Cell { c, f: at.f }
    }

    /// Voxel at linear index `i`, as `f32`.
    #[inline(always)]
    #[must_use]
    pub fn at_index(&self, i: usize) -> f32 {
        self.data[i].to_f32()
    }

    /// Trilinear value at `p`: 7 lerps.
    #[inline(always)]
    #[must_use]
    pub fn trilinear(&self, p: Vec3) -> f32 {
        self.cell(p).value()
    }

    /// The paper's fused value and gradient at `p` (eq. 6), see [`Cell::value_grad`].
    #[inline(always)]
    #[must_use]
    pub fn value_grad(&self, p: Vec3) -> ValueGrad {
        self.cell(p).value_grad()
    }

    /// 6-neighbour central difference at voxel `(i, j, k)` (eq. 3), in value units per voxel.
    /// At a border the difference is one-sided (`f(1) - f(0)`, not halved); an axis with one voxel
    /// has derivative 0.
    #[must_use]
    pub fn central_difference(&self, i: usize, j: usize, k: usize) -> Vec3 {
        let (i, j, k) = (i as isize, j as isize, k as isize);
        let axis = |n: usize, at: isize, f: &dyn Fn(isize) -> f32| -> f32 {
            let n = n as isize;
            if n == 1 {
                0.0
            } else if at == 0 {
                f(1) - f(0)
            } else if at == n - 1 {
                f(at) - f(at - 1)
            } else {
                0.5 * (f(at + 1) - f(at - 1))
            }
        };
        Vec3::new(
            axis(self.lattice.dims[0], i, &|x| self.at_clamped(x, j, k)),
            axis(self.lattice.dims[1], j, &|y| self.at_clamped(i, y, k)),
            axis(self.lattice.dims[2], k, &|z| self.at_clamped(i, j, z)),
        )
    }

    /// Converts a gradient in value units per voxel to value units per world unit.
    #[inline(always)]
    #[must_use]
    pub fn grad_to_world(&self, g: Vec3) -> Vec3 {
        g * self.inv_spacing
    }

    /// [`Grid::grad_to_world`] of `N` gradients on lanes, lane by lane the same numbers.
    #[inline(always)]
    #[must_use]
    pub fn grad_to_world_n<const N: usize>(&self, g: [F32s<N>; 3]) -> [F32s<N>; 3] {
        let s = self.inv_spacing;
        [g[0] * F32s::splat(s.x), g[1] * F32s::splat(s.y), g[2] * F32s::splat(s.z)]
    }
}

impl Cell {
    /// Trilinear value: 7 lerps (four x-edges, two y-edges, one z).
    #[inline(always)]
    #[must_use]
    pub fn value(&self) -> f32 {
        trilerp(&self.c, self.f)
    }

    /// Trilinear value keeping the x-edge and face intermediates that the fused gradient reuses.
    #[inline(always)]
    #[must_use]
    pub fn interpolate(&self) -> Interp {
        let (c, f) = (&self.c, self.f);
        let edges = [lerp(c[0], c[1], f.x), lerp(c[2], c[3], f.x), lerp(c[4], c[5], f.x), lerp(c[6], c[7], f.x)];
        let faces = [lerp(edges[0], edges[1], f.y), lerp(edges[2], edges[3], f.y)];
        Interp { value: lerp(faces[0], faces[1], f.z), edges, faces }
    }

    /// The gradient of the trilinear polynomial (eq. 5) at the cell position, from the corners
    /// and the intermediates of [`Cell::interpolate`] (eq. 6): **5 lerps and 6 subtractions**.
    /// - `df/dz = f(x,y,1) - f(x,y,0)`: the two face values, 1 subtraction;
    /// - `df/dy = f(x,1,z) - f(x,0,z)`: the x-edges lerped along z (2 lerps), 1 subtraction;
    /// - `df/dx = f(1,y,z) - f(0,y,z)`: by linearity, the bilinear (y,z) interpolation of the
    ///   four x-edge differences (4 subtractions, 3 lerps) instead of two bilinears.
    #[inline(always)]
    #[must_use]
    pub fn grad_from(&self, it: &Interp) -> Vec3 {
        let (c, f) = (&self.c, self.f);
        let [e00, e10, e01, e11] = it.edges;
        let gz = it.faces[1] - it.faces[0];
        let gy = lerp(e10, e11, f.z) - lerp(e00, e01, f.z);
        let (d00, d10, d01, d11) = (c[1] - c[0], c[3] - c[2], c[5] - c[4], c[7] - c[6]);
        let gx = lerp(lerp(d00, d10, f.y), lerp(d01, d11, f.y), f.z);
        Vec3::new(gx, gy, gz)
    }

    /// Value and gradient from the same eight corners (eq. 6), in value units per voxel:
    /// **12 lerps and 6 subtractions** in all (the paper counts 15 lerps): 7 for the value
    /// ([`Cell::interpolate`]) and 5 for the gradient ([`Cell::grad_from`]). The fused pipeline
    /// calls the two halves separately so that a transparent sample pays only the first.
    #[inline(always)]
    #[must_use]
    pub fn value_grad(&self) -> ValueGrad {
        let it = self.interpolate();
        ValueGrad { value: it.value, grad: self.grad_from(&it) }
    }
}

/// The trilinear value with the intermediates of its evaluation (see [`Cell::interpolate`]).
#[derive(Debug, Clone, Copy)]
pub struct Interp {
    pub value: f32,
    /// The four x-edge values, index `y + 2z`.
    pub edges: [f32; 4],
    /// The z = 0 and z = 1 face values.
    pub faces: [f32; 2],
}

/// Lerps per sample of each reconstruction, as implemented (reported by benchmarks and docs).
pub mod lerp_counts {
    /// Trilinear value alone.
    pub const TRILINEAR: u32 = 7;
    /// Fused value + gradient (eq. 6) as implemented here; the paper counts 15.
    pub const FUSED_VALUE_GRAD: u32 = 12;
    /// Levoy's resampling of R, G, B and O.
    pub const RGBO: u32 = 28;
}
