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

    /// Largest `|length - 1|` of a column taken as already unit: such a column is kept bit for
    /// bit. Dividing any column by its length lands within it (f32 rounding of a unit vector's
    /// length is a few ulps, this is about 8), so normalising is idempotent: an orientation
    /// built from another's [`Orientation::direction`] has the very same bits (a stored volume's
    /// content hash, which covers them, survives a round trip).
    pub const UNIT_TOLERANCE: f32 = 1e-6;

    /// An orientation from the directions of the voxel axes `i`, `j`, `k` (`columns[a]`, in LPS,
    /// any non-zero length: each is normalised unless it is unit within
    /// [`Orientation::UNIT_TOLERANCE`], so `new` of a `direction()` is the same orientation) and the
    /// LPS position of voxel `(0, 0, 0)`.
    pub fn new(columns: [[f32; 3]; 3], origin: [f32; 3]) -> Result<Self, OrientationError> {
        if columns.iter().flatten().chain(origin.iter()).any(|v| !v.is_finite()) {
            return Err(OrientationError::NonFinite { direction: columns, origin });
        }
        let mut unit = [Vec3::ZERO; 3];
        for (axis, (c, u)) in columns.iter().zip(unit.iter_mut()).enumerate() {
            *u = canonical_axis(Vec3::from(*c)).ok_or(OrientationError::ZeroAxis { axis })?;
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

/// `v` as a unit vector, idempotently: kept as it is when its length is within
/// [`Orientation::UNIT_TOLERANCE`] of 1, else divided by its length (whose result is within it).
/// `None` for a zero (or non-finite length) vector.
fn canonical_axis(v: Vec3) -> Option<Vec3> {
    let n = v.length();
    if !(n.is_finite() && n > 0.0) {
        return None;
    }
    if (n - 1.0).abs() <= Orientation::UNIT_TOLERANCE {
        return Some(v);
    }
    let u = v / n;
    // Dividing lands within the tolerance (asserted by the tests over random vectors); one more
    // division makes sure of it for any input, so a second call never changes the bits.
    if (u.length() - 1.0).abs() <= Orientation::UNIT_TOLERANCE { Some(u) } else { Some(u / u.length()) }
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

    /// A tiny deterministic generator (xorshift64*), so the property tests need no crate.
    struct Rng(u64);

    impl Rng {
        fn unit(&mut self) -> f32 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32) / (1u64 << 24) as f32
        }
    }

    #[test]
    fn normalising_is_idempotent_bit_for_bit() {
        // Random directions of every magnitude from 1e-3 to 1e3, near-unit ones and near-axis
        // ones: a column divided by its length is kept by the next call, bit for bit.
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for i in 0..200_000 {
            let scale = match i % 4 {
                0 => 1.0 + (rng.unit() - 0.5) * 1e-5,
                1 => 10f32.powf(rng.unit() * 6.0 - 3.0),
                _ => 1.0,
            };
            let mut v = Vec3::new(rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5);
            if i % 7 == 0 {
                v = Vec3::new(1.0, v.y * 1e-4, v.z * 1e-6);
            }
            let Some(once) = canonical_axis(v * scale) else { continue };
            assert!((once.length() - 1.0).abs() <= Orientation::UNIT_TOLERANCE, "{v:?} * {scale}");
            let twice = canonical_axis(once).unwrap();
            assert_eq!(once.to_array().map(f32::to_bits), twice.to_array().map(f32::to_bits), "{v:?} * {scale}");
        }
    }

    #[test]
    fn an_orientation_rebuilt_from_its_direction_is_the_same() {
        let mut rng = Rng(7);
        let mut checked = 0;
        for _ in 0..20_000 {
            let mut c = [[0.0f32; 3]; 3];
            c.iter_mut().flatten().for_each(|x| *x = (rng.unit() - 0.5) * 3.0);
            let origin = [rng.unit() * 500.0 - 250.0, rng.unit() * 500.0, -rng.unit() * 900.0];
            let Ok(o) = Orientation::new(c, origin) else { continue };
            let d = o.direction();
            let again = Orientation::new([d.x_axis.to_array(), d.y_axis.to_array(), d.z_axis.to_array()], origin);
            assert_eq!(again, Ok(o), "{c:?}");
            checked += 1;
        }
        assert!(checked > 10_000, "only {checked} random matrices were orientations");
    }
}
