//! Cropping: an axis-aligned crop box and one arbitrary clip plane, applied to every ray's
//! segment ([`crate::RaySetup::segment`]) before any sample is taken.
//!
//! # Coordinates
//! - The **crop box** is in normalised coordinates of the volume's domain box: `0` is the outer
//!   face of the first voxel (voxel coordinate `-0.5`), `1` the outer face of the last (`n - 0.5`),
//!   per axis `x`, `y`, `z` of the voxel grid (`i`, `j`, `k`). Normalised, so one box means the same
//!   part of any volume and survives resampling; the default `[0, 1]^3` crops nothing.
//! - The **clip plane** is in the renderer's world frame (the volume centred on the origin, mm):
//!   a unit `normal` and an `offset`, the plane's signed distance from the volume centre as a
//!   fraction of the bounding radius (half the domain box's diagonal), so `offset` in `[-1, 1]`
//!   sweeps the plane through the whole volume whatever its size. What lies on the side the normal
//!   points to is removed: a point `x` is kept when `normal · x <= offset * radius`.
//!
//! # Exactness
//! Cropping only shortens a ray's segment (a new `t_near`, `t_far`); samples then sit at
//! `t_near + k dt` from the new entry, and everything after (leaping, early termination, the
//! counters) runs unchanged on the shorter segment, so empty-space skipping stays exact (asserted:
//! same image and counters but `samples_leapt`, with and without leaping). Without a crop the
//! segment is computed exactly as before (the crop is `None` in [`crate::RaySetup`]).
//!
//! # The cut face
//! Compositing shades a sample on a cut face by the data's gradient like any other; a cut through
//! homogeneous tissue has (almost) no gradient there, and the zero-gradient rule of
//! [`crate::Shader`] gives it the flat colour `rgb * (ambient + diffuse)` (lit as facing the
//! light), never black (asserted). The isosurface mode, whose solid may be cut open, shades a ray
//! that enters the solid through a cut with the cut's own normal (a cap): see
//! [`VoxelCrop::nearest_face_normal`].

use crate::camera::intersect_box;
use crate::volume::Volume;
use glam::Vec3;

/// The clip plane (module docs): keeps `normal · x <= offset * radius`, world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ClipPlane {
    /// Points towards the part removed; need not be unit (it is normalised).
    pub normal: [f32; 3],
    /// Signed distance of the plane from the volume centre, in bounding radii, in `[-1, 1]`.
    pub offset: f32,
}

/// The crop of a frame (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Crop {
    /// Low corner of the crop box, normalised per axis, in `[0, 1]`.
    pub lo: [f32; 3],
    /// High corner, normalised, in `[0, 1]`, above `lo` on every axis.
    pub hi: [f32; 3],
    pub plane: Option<ClipPlane>,
}

impl Default for Crop {
    fn default() -> Self {
        Self::FULL
    }
}

/// Why a crop is invalid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CropError {
    #[error("crop {axis}: [{lo}, {hi}] must be finite, within [0, 1] and low below high")]
    Box { axis: &'static str, lo: f32, hi: f32 },
    #[error("clip plane normal must be finite and non-zero")]
    Normal,
    #[error("clip plane offset = {0} must be finite and in [-1, 1]")]
    Offset(f32),
}

impl Crop {
    /// Crops nothing.
    pub const FULL: Self = Self { lo: [0.0; 3], hi: [1.0; 3], plane: None };

    /// True when nothing is cropped.
    #[must_use]
    pub fn is_full(&self) -> bool {
        *self == Self::FULL
    }

    pub fn validate(&self) -> Result<(), CropError> {
        for (axis, (lo, hi)) in ["x", "y", "z"].into_iter().zip(self.lo.into_iter().zip(self.hi)) {
            if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 1.0) {
                return Err(CropError::Box { axis, lo, hi });
            }
        }
        if let Some(p) = self.plane {
            let n = Vec3::from(p.normal);
            if !n.is_finite() || n.length_squared() == 0.0 || !n.normalize().is_finite() {
                return Err(CropError::Normal);
            }
            if !(p.offset.is_finite() && (-1.0..=1.0).contains(&p.offset)) {
                return Err(CropError::Offset(p.offset));
            }
        }
        Ok(())
    }

    /// The crop in a volume's voxel coordinates, or `None` when it crops nothing.
    #[must_use]
    pub fn to_voxel(&self, volume: &Volume) -> Option<VoxelCrop> {
        if self.is_full() {
            return None;
        }
        let (box_lo, box_hi) = volume.voxel_box();
        let size = box_hi - box_lo;
        let lo = box_lo + Vec3::from(self.lo) * size;
        let hi = box_lo + Vec3::from(self.hi) * size;
        let plane = self.plane.map(|p| {
            let unit = Vec3::from(p.normal).normalize();
            let radius = volume.world_half_extent().length();
            // normal · ((q - centre) spacing) <= offset radius, with q in voxel coordinates.
            let n = unit * volume.spacing();
            VoxelPlane { n, d: n.dot(volume.centre_voxel()) + p.offset * radius, world_normal: unit }
        });
        Some(VoxelCrop { lo, hi, spacing: volume.spacing(), plane })
    }
}

/// The clip plane in voxel coordinates: keeps `n · q <= d`; `n · q - d` is the signed world
/// distance (mm) from the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelPlane {
    pub n: Vec3,
    pub d: f32,
    /// Unit world normal (towards the removed side).
    pub world_normal: Vec3,
}

/// A crop resolved for one volume: the box in voxel coordinates and the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelCrop {
    pub lo: Vec3,
    pub hi: Vec3,
    spacing: Vec3,
    pub plane: Option<VoxelPlane>,
}

impl VoxelCrop {
    /// The whole domain box of `volume`, no plane (what a frame without a crop keeps).
    #[must_use]
    pub fn domain(volume: &Volume) -> Self {
        let (lo, hi) = volume.voxel_box();
        Self { lo, hi, spacing: volume.spacing(), plane: None }
    }

    /// Narrows the ray `o + t d` (voxel coordinates)'s interval `[t_near, t_far]` to the crop;
    /// `None` when nothing is left.
    #[inline]
    #[must_use]
    pub fn clip(&self, o: Vec3, d: Vec3, t_near: f32, t_far: f32) -> Option<(f32, f32)> {
        let (b_near, b_far) = intersect_box(o, d, self.lo, self.hi)?;
        let (mut t_near, mut t_far) = (t_near.max(b_near), t_far.min(b_far));
        if let Some(p) = &self.plane {
            let (f0, slope) = (p.n.dot(o) - p.d, p.n.dot(d));
            if slope == 0.0 {
                if f0 > 0.0 {
                    return None;
                }
            } else {
                let t = -f0 / slope;
                if slope > 0.0 {
                    t_far = t_far.min(t);
                } else {
                    t_near = t_near.max(t);
                }
            }
        }
        (t_near <= t_far).then_some((t_near, t_far))
    }

    /// The unit world normal of the crop face nearest to voxel position `q` (the six box faces and
    /// the plane), pointing out of the kept region: the face a ray entered the region through when
    /// `q` is its first sample (within one step of the entry).
    #[must_use]
    pub fn nearest_face_normal(&self, q: Vec3) -> Vec3 {
        let mut best = (f32::INFINITY, Vec3::ZERO);
        for axis in 0..3 {
            let unit = Vec3::AXES[axis];
            let s = self.spacing[axis];
            for (dist, normal) in [((q[axis] - self.lo[axis]) * s, -unit), ((self.hi[axis] - q[axis]) * s, unit)] {
                if dist.abs() < best.0 {
                    best = (dist.abs(), normal);
                }
            }
        }
        if let Some(p) = &self.plane {
            let dist = (p.n.dot(q) - p.d).abs();
            if dist < best.0 {
                best = (dist, p.world_normal);
            }
        }
        best.1
    }
}
