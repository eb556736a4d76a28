//! Spacing and orientation: what headers say about geometry, reduced to what
//! [`voxcast_core::Volume`] keeps (a positive spacing per axis; no orientation, no origin).

use crate::{Format, FormatError};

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
        let bad = |why: String| FormatError::field(format, line, field, format!("spacing {x} on axis {axis} {why}"));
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

/// Spacing from direction vectors (one per axis, in any world frame): the norm of each vector.
/// Also reports, as a note, an orientation that the volume cannot keep.
pub(crate) fn spacing_from_directions(dirs: &[[f64; 3]; 3], source: &str, notes: &mut Vec<String>) -> [Option<f64>; 3] {
    let norms = dirs.map(|d| Some(norm(&d)));
    orientation_note(dirs, source, notes);
    norms
}

/// Pushes a note when the direction vectors are not the identity frame: "oblique" when some
/// axis is not aligned with a world axis, otherwise a flip or permutation. Voxels always stay in
/// file order; only spacing is kept.
pub(crate) fn orientation_note(dirs: &[[f64; 3]; 3], source: &str, notes: &mut Vec<String>) {
    const TOL: f64 = 1e-4;
    let mut aligned = true;
    let mut identity = true;
    for (axis, d) in dirs.iter().enumerate() {
        let n = norm(d);
        if n.is_nan() || n <= 0.0 || !n.is_finite() {
            return; // degenerate: spacing validation reports it
        }
        let big = d.iter().filter(|c| (*c / n).abs() > TOL).count();
        if big != 1 {
            aligned = false;
        }
        if d.get(axis).is_none_or(|c| (c / n - 1.0).abs() > TOL) {
            identity = false;
        }
    }
    if !aligned {
        notes.push(format!(
            "oblique orientation dropped: the {source} is not axis-aligned; only the spacing is kept and voxels stay in file order"
        ));
    } else if !identity {
        notes.push(format!("orientation dropped: the {source} flips or permutes axes; voxels stay in file order"));
    }
}

/// The Euclidean norm of a direction vector.
pub(crate) fn norm(d: &[f64; 3]) -> f64 {
    let [x, y, z] = *d;
    (x * x + y * y + z * z).sqrt()
}
