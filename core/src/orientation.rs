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
//!
//! # Rendering is rigid
//! Rays are turned into the voxel frame by the *nearest rotation* (or rotation with a reflection,
//! when the file's axes are left-handed) of the direction matrix, [`Orientation::rigid`], never by
//! a general inverse: lengths and angles stay those of patient space, so the step, the gradients
//! and the lighting need no correction. A direction matrix a little off orthogonal (rounding in a
//! file) is thereby orthonormalised; a sheared one (axes not perpendicular, e.g. a gantry-tilted
//! CT) renders as its nearest rotation, and [`Orientation::shear`] tells readers how far that is
//! from the file so they can say so in a note ([`Orientation::SHEAR_NOTE`]). The file's matrix is
//! kept and reported ([`Orientation::direction`], [`Orientation::patient_from_voxel`]).

use glam::{Mat3, Vec3};

/// Direction cosines and origin of a volume in LPS patient space (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orientation {
    direction: Mat3,
    /// The nearest orthogonal matrix to `direction` (same determinant sign).
    rigid: Mat3,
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
    pub const IDENTITY: Self = Self { direction: Mat3::IDENTITY, rigid: Mat3::IDENTITY, origin: Vec3::ZERO };

    /// [`Orientation::shear`] above which a reader notes that the rendering uses the nearest
    /// rotation rather than the file's (sheared) axes.
    pub const SHEAR_NOTE: f32 = 1e-3;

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
        let rigid = if direction == Mat3::IDENTITY { Mat3::IDENTITY } else { nearest_orthogonal(direction) };
        Ok(Self { direction, rigid, origin: Vec3::from(origin) })
    }

    /// The rotation (with a reflection when `det < 0`) the renderer uses: the orthogonal matrix
    /// nearest to [`Orientation::direction`] in the Frobenius norm (its polar factor). Exactly the
    /// direction matrix when that is a signed permutation or the identity.
    #[must_use]
    pub fn rigid(&self) -> Mat3 {
        self.rigid
    }

    /// How far the file's direction matrix is from [`Orientation::rigid`]: the largest absolute
    /// difference of an element (0 for an orthonormal matrix, up to rounding).
    #[must_use]
    pub fn shear(&self) -> f32 {
        let d = self.direction - self.rigid;
        [d.x_axis, d.y_axis, d.z_axis].iter().map(|c| c.abs().max_element()).fold(0.0, f32::max)
    }

    /// The LPS position (mm) of voxel coordinate `p` of a volume with voxel `spacing`:
    /// `origin + direction * (p * spacing)` (the file's direction matrix).
    #[must_use]
    pub fn patient_from_voxel(&self, p: Vec3, spacing: Vec3) -> Vec3 {
        self.origin + self.direction * (p * spacing)
    }

    /// The anatomical letters the voxel axes `i`, `j`, `k` point to most (`L`/`R`, `P`/`A`,
    /// `S`/`I`), e.g. `LPS` for the identity and `RAS` for a NIfTI-style volume: ITK's and
    /// MetaImage's `AnatomicalOrientation` code.
    #[must_use]
    pub fn code(&self) -> String {
        [self.direction.x_axis, self.direction.y_axis, self.direction.z_axis]
            .iter()
            .map(|c| {
                let a = c.abs();
                let (axis, v) = if a.x >= a.y && a.x >= a.z {
                    (0, c.x)
                } else if a.y >= a.z {
                    (1, c.y)
                } else {
                    (2, c.z)
                };
                let letters = [('L', 'R'), ('P', 'A'), ('S', 'I')];
                let (pos, neg) = letters.get(axis).copied().unwrap_or(('?', '?'));
                if v >= 0.0 { pos } else { neg }
            })
            .collect()
    }

    /// An orientation from a three-letter anatomical code (`RAI`, `LPS`, ...: the direction each
    /// voxel axis `i`, `j`, `k` points to, ITK's convention) and an origin; `None` for a code
    /// that is not one letter of each of the pairs L/R, P/A, S/I.
    #[must_use]
    pub fn from_code(code: &str, origin: [f32; 3]) -> Option<Self> {
        let mut columns = [[0.0f32; 3]; 3];
        let mut seen = [false; 3];
        let mut chars = code.trim().chars();
        for column in &mut columns {
            let c = chars.next()?.to_ascii_uppercase();
            let (axis, sign) = match c {
                'L' => (0, 1.0),
                'R' => (0, -1.0),
                'P' => (1, 1.0),
                'A' => (1, -1.0),
                'S' => (2, 1.0),
                'I' => (2, -1.0),
                _ => return None,
            };
            let slot = seen.get_mut(axis)?;
            if *slot {
                return None;
            }
            *slot = true;
            *column.get_mut(axis)? = sign;
        }
        if chars.next().is_some() {
            return None;
        }
        Self::new(columns, origin).ok()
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

    /// The same axes with the centre of voxel `(0, 0, 0)` moved by `offset` (LPS, mm).
    #[must_use]
    pub fn moved(&self, offset: Vec3) -> Self {
        Self { origin: self.origin + offset, ..*self }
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

/// The anatomical letters of a world (LPS) direction, strongest first: `L`/`R` for `±x`, `P`/`A`
/// for `±y`, `S`/`I` for `±z`, each component of at least [`LABEL_MIN_COMPONENT`] of the unit
/// vector (so a direction 45° between left and anterior reads `LA` or `AL`, one within 22° of an
/// axis a single letter). The viewer's `orientation.js` computes the same letters.
#[must_use]
pub fn direction_letters(v: Vec3) -> String {
    let v = v.normalize_or_zero();
    let mut parts = [(v.x, 'L', 'R'), (v.y, 'P', 'A'), (v.z, 'S', 'I')];
    // Stable: equal magnitudes keep the x, y, z order.
    parts.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
    parts
        .iter()
        .filter(|p| p.0.abs() >= LABEL_MIN_COMPONENT)
        .map(|&(c, pos, neg)| if c > 0.0 { pos } else { neg })
        .collect()
}

/// Smallest component of a unit direction that [`direction_letters`] names (about sin 22.3°, so
/// the default view's 20° of elevation still labels its top edge `S` alone).
pub const LABEL_MIN_COMPONENT: f32 = 0.38;

/// The patient directions at the four edges of a view whose screen right and up are the world
/// (LPS) vectors `right` and `up`: `[left, right, top, bottom]`, e.g. `["R", "L", "S", "I"]` for
/// the default anterior view (the patient's left on the viewer's right, as when facing them).
#[must_use]
pub fn screen_labels(right: Vec3, up: Vec3) -> [String; 4] {
    [direction_letters(-right), direction_letters(right), direction_letters(up), direction_letters(-up)]
}

/// The orthogonal polar factor of `m` (Higham's iteration `R <- (R + R^-T) / 2`, in f64), with
/// `m`'s determinant sign. `m` must be invertible ([`Orientation::MIN_DET`] is checked before).
fn nearest_orthogonal(m: Mat3) -> Mat3 {
    let mut r = glam::DMat3::from_cols(m.x_axis.as_dvec3(), m.y_axis.as_dvec3(), m.z_axis.as_dvec3());
    for _ in 0..64 {
        let next = (r + r.inverse().transpose()) * 0.5;
        let change = (next - r).to_cols_array().iter().fold(0.0f64, |a, v| a.max(v.abs()));
        r = next;
        if change < 1e-15 {
            break;
        }
    }
    // A signed permutation is its own polar factor and comes out exact (its inverse is exact).
    Mat3::from_cols(r.x_axis.as_vec3(), r.y_axis.as_vec3(), r.z_axis.as_vec3())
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
