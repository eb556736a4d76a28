//! Spacing and orientation: what headers say about geometry, reduced to what
//! [`voxcast_core::Volume`] keeps: a positive spacing per axis (the norm of each axis's vector
//! where a header gives vectors) and an [`Orientation`] in LPS patient space (unit direction of
//! each voxel axis and the position of voxel `(0, 0, 0)`).

use crate::{Format, FormatError};
use voxcast_core::{Orientation, OrientationError};

/// A patient frame a header names its vectors in, as the signs that turn its `x, y, z` into LPS.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Frame {
    pub signs: [f64; 3],
    /// How a note names it (`RAS`, `LPS`, ...).
    pub name: &'static str,
}

impl Frame {
    pub const LPS: Self = Self { signs: [1.0, 1.0, 1.0], name: "LPS" };
    pub const RAS: Self = Self { signs: [-1.0, -1.0, 1.0], name: "RAS" };
    pub const LAS: Self = Self { signs: [1.0, -1.0, 1.0], name: "LAS" };

    fn to_lps(self, v: [f64; 3]) -> [f64; 3] {
        let [a, b, c] = self.signs;
        let [x, y, z] = v;
        [a * x, b * y, c * z]
    }
}

/// The orientation of a volume whose voxel axes `i, j, k` have the vectors `columns` (any
/// non-zero length; only the direction is kept) and whose voxel `(0, 0, 0)` sits at `origin`,
/// both in `frame`. Pushes a note saying what was read (the axes' anatomical code, whether
/// oblique, the origin) and, for a sheared matrix, that rendering uses its nearest rotation. A
/// non-finite value, a zero vector or (nearly) coplanar axes are an error naming `field`.
pub(crate) fn orientation(
    format: Format,
    field: &str,
    line: usize,
    frame: Frame,
    columns: [[f64; 3]; 3],
    origin: [f64; 3],
    notes: &mut Vec<String>,
) -> Result<Orientation, FormatError> {
    let lps = columns.map(|c| frame.to_lps(c));
    let origin = frame.to_lps(origin);
    // Normalised in f64 first, so vectors of any magnitude within f64 survive the cast to f32.
    let mut unit = [[0.0f32; 3]; 3];
    for (u, c) in unit.iter_mut().zip(&lps) {
        let n = norm(c);
        let [x, y, z] = *c;
        *u = if n.is_finite() && n > 0.0 {
            [(x / n) as f32, (y / n) as f32, (z / n) as f32]
        } else {
            [x as f32, y as f32, z as f32]
        };
    }
    let origin32 = origin.map(|v| v as f32);
    let o = Orientation::new(unit, origin32).map_err(|e| orientation_error(format, line, field, e))?;
    let kind = if o.is_identity_direction() {
        "the identity"
    } else if o.is_axis_aligned() {
        "axis-aligned"
    } else {
        "oblique"
    };
    let [ox, oy, oz] = origin32;
    notes.push(format!(
        "orientation from {field} ({} frame): voxel axes point {} ({kind}, LPS patient space), voxel (0, 0, 0) at \
         ({ox}, {oy}, {oz}) mm LPS",
        frame.name,
        o.code()
    ));
    if o.shear() > Orientation::SHEAR_NOTE {
        notes.push(format!(
            "the {field} axes are not perpendicular (up to {:.3} off an orthonormal frame): rendered with the nearest \
             rotation, without the shear",
            o.shear()
        ));
    }
    Ok(o)
}

/// Why `Orientation::new` refused an orientation, as an error naming `field`.
pub(crate) fn orientation_error(format: Format, line: usize, field: &str, e: OrientationError) -> FormatError {
    let why = match e {
        OrientationError::NonFinite { .. } => "values must be finite numbers".to_owned(),
        OrientationError::ZeroAxis { axis } => format!("the vector of voxel axis {axis} is zero"),
        OrientationError::Degenerate { det } => format!(
            "the voxel axes are (nearly) coplanar (determinant {det:.2e} of the unit vectors): not an orientation"
        ),
    };
    FormatError::field(format, line, field, why)
}

/// Three finite numbers from `values` (a position or vector), or an error naming `field`.
pub(crate) fn three(format: Format, field: &str, line: usize, values: &[f64]) -> Result<[f64; 3], FormatError> {
    let &[x, y, z] = values else {
        return Err(FormatError::field(format, line, field, format!("{} values, expected 3", values.len())));
    };
    if ![x, y, z].iter().all(|v| v.is_finite()) {
        return Err(FormatError::field(format, line, field, format!("({x}, {y}, {z}) is not three finite numbers")));
    }
    Ok([x, y, z])
}

/// Smallest accepted spacing (in the file's units). Below it the box is too small for `f32` ray
/// math (and 1e-40 is not even a normal `f32`): such a file would load and render blank.
pub const MIN_SPACING: f64 = 1e-6;
/// Largest accepted spacing.
pub const MAX_SPACING: f64 = 1e6;

/// Turns per-axis spacings from a header into the positive `f32` spacing a volume needs.
///
/// `None` (not given) becomes 1 with a note; a negative spacing keeps its magnitude with a note
/// (the flip is dropped). A given spacing that is NaN, infinite, zero, or whose magnitude is
/// outside [`MIN_SPACING`]..=[`MAX_SPACING`] is an error naming `field` and the axis.
pub(crate) fn spacing(
    format: Format,
    field: &str,
    line: usize,
    raw: [Option<f64>; 3],
    notes: &mut Vec<String>,
) -> Result<[f32; 3], FormatError> {
    let mut out = [1.0f32; 3];
    let mut unknown = Vec::new();
    for (axis, (s, o)) in raw.iter().zip(out.iter_mut()).enumerate() {
        let Some(x) = *s else {
            unknown.push(axis);
            continue;
        };
        let bad =
            |why: String| FormatError::field(format, line, field, format!("spacing {} on axis {axis} {why}", show(x)));
        if !x.is_finite() {
            return Err(bad("is not a finite number".into()));
        }
        // Compared in f32, the type stored: a spacing given as f32 1e-6 is accepted.
        let m = x.abs() as f32;
        if !(MIN_SPACING as f32..=MAX_SPACING as f32).contains(&m) {
            return Err(bad(format!(
                "is outside the accepted range: its magnitude must be within {MIN_SPACING:e}..={MAX_SPACING:e}"
            )));
        }
        if x < 0.0 {
            notes.push(format!("negative spacing {x} on axis {axis}: using its magnitude (the flip is not applied)"));
        }
        *o = m;
    }
    if unknown.len() == 3 {
        notes.push("no spacing given: using 1 1 1".into());
    } else if !unknown.is_empty() {
        notes.push(format!("no spacing for axes {unknown:?}: using 1 there"));
    }
    Ok(out)
}

/// The Euclidean norm of a direction vector.
pub(crate) fn norm(d: &[f64; 3]) -> f64 {
    let [x, y, z] = *d;
    (x * x + y * y + z * z).sqrt()
}

/// A spacing as a reader would write it: plain for ordinary magnitudes, in exponent form for tiny
/// or huge ones (1e-40 rather than forty zeros).
fn show(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e7).contains(&x.abs()) { format!("{x:e}") } else { format!("{x}") }
}
