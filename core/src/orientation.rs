//! Where a volume sits in patient space, and what kind of scan it is.
//!
//! One convention for the whole project: **LPS** patient space, in millimetres (DICOM's and
//! ITK's): `+x` is the patient's left, `+y` posterior, `+z` superior. An [`Orientation`] holds the
//! unit directions, in LPS, of the voxel axes `i`, `j`, `k` (the columns of a direction matrix,
//! DICOM's direction cosines) and the LPS position of the centre of voxel `(0, 0, 0)`. Readers of
//! RAS files (NIfTI) negate the first two rows. The spacing stays on the [`crate::Volume`]: the
//! patient position of voxel coordinate `p` is `origin + direction * (p * spacing)`.
//!
//! A file without orientation gets [`Orientation::IDENTITY`]: voxel axes along L, P, S, origin 0.

use glam::{Mat3, Vec3};

/// Direction cosines and origin of a volume in LPS patient space (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orientation {
    direction: Mat3,
    origin: Vec3,
}

/// Why a direction matrix or origin was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OrientationError {
    #[error("orientation values must be finite, got direction {direction:?} and origin {origin:?}")]
    NonFinite { direction: [[f32; 3]; 3], origin: [f32; 3] },
    #[error("direction of voxel axis {axis} is the zero vector")]
    ZeroAxis { axis: usize },
    #[error("the voxel axes' directions are (nearly) coplanar: determinant {det:e} of the normalised matrix")]
    Degenerate { det: f32 },
}

impl Default for Orientation {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Orientation {
    /// Voxel axes along L, P, S; voxel `(0, 0, 0)` at the origin.
    pub const IDENTITY: Self = Self { direction: Mat3::IDENTITY, origin: Vec3::ZERO };

    /// Smallest accepted `|det|` of the normalised direction matrix: below it the axes are too
    /// close to coplanar to invert in `f32` ray math.
    pub const MIN_DET: f32 = 1e-3;

    /// An orientation from the directions of the voxel axes `i`, `j`, `k` (`columns[a]`, in LPS,
    /// any non-zero length: each is normalised) and the LPS position of voxel `(0, 0, 0)`.
    pub fn new(columns: [[f32; 3]; 3], origin: [f32; 3]) -> Result<Self, OrientationError> {
        if columns.iter().flatten().chain(origin.iter()).any(|v| !v.is_finite()) {
            return Err(OrientationError::NonFinite { direction: columns, origin });
        }
        let mut unit = [Vec3::ZERO; 3];
        for (axis, (c, u)) in columns.iter().zip(unit.iter_mut()).enumerate() {
            let v = Vec3::from(*c);
            let n = v.length();
            if !(n.is_finite() && n > 0.0) {
                return Err(OrientationError::ZeroAxis { axis });
            }
            *u = v / n;
        }
        let direction = Mat3::from_cols(unit[0], unit[1], unit[2]);
        let det = direction.determinant();
        if det.is_nan() || det.abs() < Self::MIN_DET {
            return Err(OrientationError::Degenerate { det });
        }
        Ok(Self { direction, origin: Vec3::from(origin) })
    }

    /// The direction matrix: column `a` is the unit LPS direction of voxel axis `a`.
    #[must_use]
    pub fn direction(&self) -> Mat3 {
        self.direction
    }

    /// The LPS position (mm) of the centre of voxel `(0, 0, 0)`.
    #[must_use]
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// Whether every voxel axis runs along a patient axis (a permutation with signs).
    #[must_use]
    pub fn is_axis_aligned(&self) -> bool {
        [self.direction.x_axis, self.direction.y_axis, self.direction.z_axis]
            .iter()
            .all(|c| c.abs().max_element() == 1.0 && c.abs().element_sum() == 1.0)
    }

    /// Whether the direction matrix is the identity (the origin may be anything).
    #[must_use]
    pub fn is_identity_direction(&self) -> bool {
        self.direction == Mat3::IDENTITY
    }
}

/// What kind of scan a volume is, as far as its file says or its values show. Chooses the
/// presets a volume opens with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Modality {
    /// Computed tomography; values in Hounsfield units when the file says so.
    Ct,
    /// Magnetic resonance; arbitrary units.
    Mr,
    /// A label map: small non-negative integers, each a structure.
    Label,
    /// Anything else, or not known.
    Other,
}

impl Modality {
    /// The modality's name in the API (`ct`, `mr`, `label`, `other`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Ct => "ct",
            Self::Mr => "mr",
            Self::Label => "label",
            Self::Other => "other",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalises_columns_and_checks_them() {
        let o = Orientation::new([[2.0, 0.0, 0.0], [0.0, 0.0, -3.0], [0.0, 0.5, 0.0]], [1.0, 2.0, 3.0]).unwrap();
        assert_eq!(o.direction().x_axis, Vec3::X);
        assert_eq!(o.direction().y_axis, -Vec3::Z);
        assert_eq!(o.direction().z_axis, Vec3::Y);
        assert!(o.is_axis_aligned());
        assert!(!o.is_identity_direction());
        assert_eq!(o.origin(), Vec3::new(1.0, 2.0, 3.0));
        let oblique = Orientation::new([[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]).unwrap();
        assert!(!oblique.is_axis_aligned());
        assert!(Orientation::IDENTITY.is_identity_direction());
        assert_eq!(
            Orientation::new([[0.0; 3], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]),
            Err(OrientationError::ZeroAxis { axis: 0 })
        );
        assert!(matches!(
            Orientation::new([[1.0, 0.0, 0.0], [1.0, 1e-5, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]),
            Err(OrientationError::Degenerate { .. })
        ));
        assert!(matches!(
            Orientation::new([[f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]),
            Err(OrientationError::NonFinite { .. })
        ));
        assert!(matches!(
            Orientation::new([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0, f32::INFINITY, 0.0]),
            Err(OrientationError::NonFinite { .. })
        ));
    }
}
