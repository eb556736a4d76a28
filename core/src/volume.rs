//! A dense scalar grid and its geometry.
//!
//! # Conventions
//! - Voxels are stored x fastest, then y, then z: index = `i + nx * (j + ny * k)`.
//! - **Voxel-centre convention**: voxel `(i, j, k)` is a point sample at voxel coordinate
//!   `(i, j, k)`. The volume's *domain* is the box `[-0.5, n - 0.5]` on each axis (every voxel owns
//!   the cube around its centre, as a GPU texture does), so a `1 x N x M` volume has thickness one
//!   voxel and still renders.
//! - `world_from_voxel(p) = R ((p - (n - 1) / 2) * spacing)`: the grid is centred on the world
//!   origin, scaled by the (possibly anisotropic) spacing and turned into LPS patient axes by the
//!   orientation's rigid part `R` ([`Orientation::rigid`]; the identity for a file without
//!   orientation, when world = voxel axes as before). So the world frame is patient space (LPS,
//!   mm) translated to put the volume's centre at the origin: the camera orbits there.
//! - **Boundary policy**: rays are clipped to the domain box, so nothing outside it is ever sampled.
//!   Inside the box, positions between a border voxel centre and the box face (the outer half
//!   voxel) read *clamp-to-edge*: the value of the nearest border voxel, so the trilinear field is
//!   constant along the face normal there. No read ever leaves the voxel array.

use crate::macrocell::{MacroGrid, MinMax, ranges};
use crate::orientation::Orientation;
use crate::prefilter::{BSplineCoefficients, prefilter};
use glam::Vec3;
use std::sync::OnceLock;

/// Voxel storage; the element type is matched once per frame, not per sample.
#[derive(Clone, Debug, PartialEq)]
pub enum VoxelData {
    U8(Vec<u8>),
    U16(Vec<u16>),
    F32(Vec<f32>),
}

/// The voxel element type of a [`VoxelData`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VoxelType {
    U8,
    U16,
    F32,
}

impl VoxelType {
    /// Bytes per voxel.
    #[must_use]
    pub const fn size(self) -> usize {
        match self {
            Self::U8 => 1,
            Self::U16 => 2,
            Self::F32 => 4,
        }
    }

    /// Lower-case name: `u8`, `u16`, `f32`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::U8 => "u8",
            Self::U16 => "u16",
            Self::F32 => "f32",
        }
    }
}

impl VoxelData {
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            Self::U8(v) => v.len(),
            Self::U16(v) => v.len(),
            Self::F32(v) => v.len(),
        }
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    #[must_use]
    pub fn voxel_type(&self) -> VoxelType {
        match self {
            Self::U8(_) => VoxelType::U8,
            Self::U16(_) => VoxelType::U16,
            Self::F32(_) => VoxelType::F32,
        }
    }

    /// The voxel at linear index `i` as `f32`.
    ///
    /// # Panics
    /// If `i` is out of bounds.
    #[must_use]
    pub fn get(&self, i: usize) -> f32 {
        match self {
            Self::U8(v) => f32::from(v[i]),
            Self::U16(v) => f32::from(v[i]),
            Self::F32(v) => v[i],
        }
    }
}

/// A voxel element type the samplers can read; implemented for `u8`, `u16` and `f32`.
pub trait Voxel: Copy + Send + Sync + 'static {
    /// Two neighbouring voxels as one value, for reads of pairs ([`crate::wide::gather_n`]).
    type Pair: Copy;
    fn to_f32(self) -> f32;
    /// Voxels `p` and `p + 1` of `data` (`p + 1 < data.len()`: the caller proves it).
    fn pair(data: &[Self], p: usize) -> Self::Pair;
    /// The first and the second voxel of a pair, as `to_f32` gives them.
    fn split(pair: Self::Pair) -> (f32, f32);
}

impl Voxel for u8 {
    type Pair = u32;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
    #[inline(always)]
    fn pair(data: &[Self], p: usize) -> u32 {
        let w = &data[p..p + 2];
        u32::from(w[0]) | u32::from(w[1]) << 8
    }
    #[inline(always)]
    fn split(pair: u32) -> (f32, f32) {
        ((pair & 0xff) as f32, (pair >> 8) as f32)
    }
}
impl Voxel for u16 {
    type Pair = u32;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
    #[inline(always)]
    fn pair(data: &[Self], p: usize) -> u32 {
        let w = &data[p..p + 2];
        u32::from(w[0]) | u32::from(w[1]) << 16
    }
    #[inline(always)]
    fn split(pair: u32) -> (f32, f32) {
        ((pair & 0xffff) as f32, (pair >> 16) as f32)
    }
}
impl Voxel for f32 {
    type Pair = (f32, f32);
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline(always)]
    fn pair(data: &[Self], p: usize) -> (f32, f32) {
        let w = &data[p..p + 2];
        (w[0], w[1])
    }
    #[inline(always)]
    fn split(pair: (f32, f32)) -> (f32, f32) {
        pair
    }
}

/// Why a volume could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum VolumeError {
    #[error("dims must each be at least 1, got {0:?}")]
    EmptyDims([usize; 3]),
    #[error("dims {dims:?} imply {expected} voxels, but {got} were given")]
    LengthMismatch { dims: [usize; 3], expected: usize, got: usize },
    #[error("dims {0:?} overflow the addressable voxel count")]
    TooLarge([usize; 3]),
    #[error("spacing must be finite and positive on every axis, got {0:?}")]
    BadSpacing([f32; 3]),
    #[error(
        "voxel {index} is {value}: float volumes must be finite (NaN and infinity are rejected; see Volume::new_masked)"
    )]
    NonFinite { index: usize, value: f32 },
}

/// A dense scalar volume: dims, spacing and voxels, with its value range computed once and its
/// macrocell ranges (for empty-space skipping) and cubic B-spline coefficients (for the
/// prefiltered B-spline) computed on first use.
#[derive(Clone, Debug)]
pub struct Volume {
    dims: [usize; 3],
    spacing: Vec3,
    data: VoxelData,
    range: (f32, f32),
    orientation: Orientation,
    macrocells: OnceLock<MinMax>,
    bspline: OnceLock<BSplineCoefficients>,
}

impl PartialEq for Volume {
    /// Equal dims, spacing, orientation and voxels; caches do not count.
    fn eq(&self, other: &Self) -> bool {
        self.dims == other.dims
            && self.spacing == other.spacing
            && self.orientation == other.orientation
            && self.data == other.data
    }
}

impl Volume {
    /// Builds a volume, validating dims against the data length and spacing.
    ///
    /// Float volumes must be finite: a NaN or infinite voxel is rejected with
    /// [`VolumeError::NonFinite`]. Use [`Volume::new_masked`] to replace them instead.
    pub fn new(dims: [usize; 3], spacing: [f32; 3], data: VoxelData) -> Result<Self, VolumeError> {
        if dims.contains(&0) {
            return Err(VolumeError::EmptyDims(dims));
        }
        let expected = dims[0]
            .checked_mul(dims[1])
            .and_then(|n| n.checked_mul(dims[2]))
            .filter(|&n| n <= u32::MAX as usize)
            .ok_or(VolumeError::TooLarge(dims))?;
        if data.len() != expected {
            return Err(VolumeError::LengthMismatch { dims, expected, got: data.len() });
        }
        if spacing.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return Err(VolumeError::BadSpacing(spacing));
        }
        if let VoxelData::F32(v) = &data {
            if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(VolumeError::NonFinite { index, value });
            }
        }
        let range = value_range(&data);
        Ok(Self {
            dims,
            spacing: Vec3::from(spacing),
            data,
            range,
            orientation: Orientation::IDENTITY,
            macrocells: OnceLock::new(),
            bspline: OnceLock::new(),
        })
    }

    /// Like [`Volume::new`], but a non-finite float voxel is replaced by the minimum of the finite
    /// voxels (or 0 when none is finite), which transfer functions conventionally map to empty.
    /// Returns the volume and how many voxels were masked.
    pub fn new_masked(dims: [usize; 3], spacing: [f32; 3], mut data: VoxelData) -> Result<(Self, usize), VolumeError> {
        let mut masked = 0;
        if let VoxelData::F32(v) = &mut data {
            let fill = v.iter().copied().filter(|x| x.is_finite()).fold(f32::INFINITY, f32::min);
            let fill = if fill.is_finite() { fill } else { 0.0 };
            for x in v.iter_mut().filter(|x| !x.is_finite()) {
                *x = fill;
                masked += 1;
            }
        }
        Ok((Self::new(dims, spacing, data)?, masked))
    }

    #[must_use]
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    #[must_use]
    pub fn spacing(&self) -> Vec3 {
        self.spacing
    }

    /// Where the volume sits in LPS patient space ([`Orientation::IDENTITY`] unless set).
    #[must_use]
    pub fn orientation(&self) -> &Orientation {
        &self.orientation
    }

    /// `data` on a grid of `dims` voxels over this volume's domain box, placed where this volume
    /// is: per axis the spacing `s n / n'` (`s` itself where the count is unchanged), the same
    /// axes, and the centre of voxel `(0, 0, 0)` moved by half the spacing's change so the box
    /// stays. For volumes derived from this one (resampled, reduced, noisy, quantised): built
    /// with [`Volume::new`] alone they would lose the scan's orientation.
    pub fn regridded(&self, dims: [usize; 3], data: VoxelData) -> Result<Self, VolumeError> {
        let s = self.spacing;
        let spacing = [0, 1, 2]
            .map(|a| if dims[a] == self.dims[a] { s[a] } else { s[a] * self.dims[a] as f32 / dims[a].max(1) as f32 });
        let offset = self.orientation.direction() * ((Vec3::from(spacing) - s) * 0.5);
        Ok(Self::new(dims, spacing, data)?.with_orientation(self.orientation.moved(offset)))
    }

    /// The volume with a value range that covers `lo..hi` as well as its voxels: the range a
    /// transfer function's `[0, 1]`, the shading and the projections span. A box of a multiscale
    /// image takes the image's range, so every level and box maps values alike. A range its voxels
    /// already span leaves the volume as it is.
    #[must_use]
    pub fn covering_range(mut self, lo: f32, hi: f32) -> Self {
        if lo.is_finite() && hi.is_finite() {
            self.range = (self.range.0.min(lo), self.range.1.max(hi));
        }
        self
    }

    /// The volume placed in patient space by `orientation` (voxels and caches unchanged).
    #[must_use]
    pub fn with_orientation(mut self, orientation: Orientation) -> Self {
        self.orientation = orientation;
        self
    }

    #[must_use]
    pub fn data(&self) -> &VoxelData {
        &self.data
    }

    #[must_use]
    pub fn voxel_type(&self) -> VoxelType {
        self.data.voxel_type()
    }

    /// Per-macrocell value ranges, computed on the first call (thread-safe) and kept.
    #[must_use]
    pub fn macrocells(&self) -> &MinMax {
        self.macrocells.get_or_init(|| MinMax::new(self))
    }

    /// Cubic B-spline coefficients of the voxels (f32, 4 bytes a voxel) and their macrocell
    /// ranges, computed on the first call (thread-safe) and kept: what
    /// [`crate::Reconstruction::CubicBSplinePrefiltered`] samples.
    #[must_use]
    pub fn bspline(&self) -> &BSplineCoefficients {
        self.bspline.get_or_init(|| BSplineCoefficients::new(self))
    }

    /// Whether [`Volume::bspline`] has been built (a caller accounting memory may check before
    /// asking for it).
    #[must_use]
    pub fn bspline_built(&self) -> bool {
        self.bspline.get().is_some()
    }

    /// Bytes of the caches built so far (macrocell ranges, B-spline coefficients), beyond
    /// [`Volume::byte_size`]'s voxels.
    #[must_use]
    pub fn cached_bytes(&self) -> usize {
        let ranges = self.macrocells.get().map_or(0, |m| (m.range.len() + m.range_apron.len()) * 8);
        ranges + self.bspline.get().map_or(0, BSplineCoefficients::byte_size)
    }

    /// `(min, max)` over all voxels.
    #[must_use]
    pub fn value_range(&self) -> (f32, f32) {
        self.range
    }

    #[must_use]
    pub fn voxel_count(&self) -> usize {
        self.data.len()
    }

    /// Bytes of voxel storage.
    #[must_use]
    pub fn byte_size(&self) -> usize {
        self.voxel_count() * self.voxel_type().size()
    }

    /// Linear index of voxel `(i, j, k)`.
    #[inline]
    #[must_use]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Voxel `(i, j, k)` as `f32`.
    ///
    /// # Panics
    /// If any index is outside the dims.
    #[must_use]
    pub fn voxel(&self, i: usize, j: usize, k: usize) -> f32 {
        assert!(i < self.dims[0] && j < self.dims[1] && k < self.dims[2], "voxel index out of range");
        self.data.get(self.index(i, j, k))
    }

    /// World position of voxel coordinate `p` (see the module conventions).
    #[must_use]
    pub fn world_from_voxel(&self, p: Vec3) -> Vec3 {
        let axes = (p - self.centre_voxel()) * self.spacing;
        if self.orientation.is_identity_direction() { axes } else { self.orientation.rigid() * axes }
    }

    /// Voxel coordinate of world position `w`; the inverse of [`Volume::world_from_voxel`].
    #[must_use]
    pub fn voxel_from_world(&self, w: Vec3) -> Vec3 {
        let axes = if self.orientation.is_identity_direction() { w } else { self.orientation.rigid().transpose() * w };
        axes / self.spacing + self.centre_voxel()
    }

    /// LPS patient position (mm) of voxel coordinate `p`, by the file's direction matrix and
    /// origin ([`Orientation::patient_from_voxel`]).
    #[must_use]
    pub fn patient_from_voxel(&self, p: Vec3) -> Vec3 {
        self.orientation.patient_from_voxel(p, self.spacing)
    }

    /// LPS patient position of the volume's centre (voxel coordinate `(n - 1) / 2`): the world
    /// origin.
    #[must_use]
    pub fn patient_centre(&self) -> Vec3 {
        self.patient_from_voxel(self.centre_voxel())
    }

    /// The voxel coordinate that maps to the world origin, `(n - 1) / 2` per axis.
    #[must_use]
    pub fn centre_voxel(&self) -> Vec3 {
        (self.dims_f32() - Vec3::ONE) * 0.5
    }

    /// Dims as floats.
    #[must_use]
    pub fn dims_f32(&self) -> Vec3 {
        Vec3::new(self.dims[0] as f32, self.dims[1] as f32, self.dims[2] as f32)
    }

    /// The domain box in voxel coordinates, `[-0.5, n - 0.5]` per axis.
    #[must_use]
    pub fn voxel_box(&self) -> (Vec3, Vec3) {
        (Vec3::splat(-0.5), self.dims_f32() - Vec3::splat(0.5))
    }

    /// Half the world-space extent of the domain box: the box is `[-h, h]`.
    #[must_use]
    pub fn world_half_extent(&self) -> Vec3 {
        self.dims_f32() * self.spacing * 0.5
    }

    /// The smallest spacing: one "voxel" of step length in world units.
    #[must_use]
    pub fn min_spacing(&self) -> f32 {
        self.spacing.min_element()
    }
}

fn value_range(data: &VoxelData) -> (f32, f32) {
    fn fold<T: Voxel>(v: &[T]) -> (f32, f32) {
        v.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), x| {
            let x = x.to_f32();
            (lo.min(x), hi.max(x))
        })
    }
    match data {
        VoxelData::U8(v) => fold(v),
        VoxelData::U16(v) => fold(v),
        VoxelData::F32(v) => fold(v),
    }
}

// The caches' builders: their types live below the volume (`macrocell`, `prefilter`).
impl MinMax {
    /// Computes the ranges (one pass over the volume per apron).
    #[must_use]
    pub fn new(volume: &Volume) -> Self {
        let dims = volume.dims();
        let g = MacroGrid::of(dims);
        let (range, range_apron) = match volume.data() {
            VoxelData::U8(d) => (ranges(dims, g, 0, |i| d[i].to_f32()), ranges(dims, g, 1, |i| d[i].to_f32())),
            VoxelData::U16(d) => (ranges(dims, g, 0, |i| d[i].to_f32()), ranges(dims, g, 1, |i| d[i].to_f32())),
            VoxelData::F32(d) => (ranges(dims, g, 0, |i| d[i]), ranges(dims, g, 1, |i| d[i])),
        };
        Self::from_ranges(g, range, range_apron)
    }
}

impl BSplineCoefficients {
    /// Prefilters `volume` (three passes of the recursive filter) and computes the coefficients'
    /// macrocell ranges.
    #[must_use]
    pub fn new(volume: &Volume) -> Self {
        let dims = volume.dims();
        let mut coefficients: Vec<f32> = match volume.data() {
            VoxelData::U8(d) => d.iter().map(|v| v.to_f32()).collect(),
            VoxelData::U16(d) => d.iter().map(|v| v.to_f32()).collect(),
            VoxelData::F32(d) => d.clone(),
        };
        prefilter(&mut coefficients, dims);
        let c = &coefficients;
        let grid = MacroGrid::of(dims);
        let macrocells = MinMax::from_ranges(grid, ranges(dims, grid, 0, |i| c[i]), ranges(dims, grid, 1, |i| c[i]));
        Self { dims, coefficients, macrocells }
    }
}
