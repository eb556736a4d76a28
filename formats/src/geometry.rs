//! Spacing and orientation: what headers say about geometry, reduced to what
//! [`voxcast_core::Volume`] keeps (a positive spacing per axis; no orientation, no origin).

use crate::{Format, FormatError};

/// Turns per-axis spacings from a header into the positive `f32` spacing a volume needs.
///
/// `None` or NaN (unknown) becomes 1 with a note; a negative spacing keeps its magnitude with a
/// note (the flip is dropped); zero or infinite is an error naming `field`.
pub(crate) fn spacing(
    format: Format,
    field: &str,
    line: usize,
    raw: [Option<f64>; 3],
    notes: &mut Vec<String>,
) -> Result<[f32; 3], FormatError> {
    let mut out = [1.0f32; 3];
    let mut unknown = Vec::new();
    for (axis, s) in raw.iter().enumerate() {
        match *s {
            None => unknown.push(axis),
            Some(x) if x.is_nan() => unknown.push(axis),
            Some(x) if x == 0.0 || x.is_infinite() || x.abs() > f64::from(f32::MAX) => {
                return Err(FormatError::field(
                    format,
                    line,
                    field,
                    format!("spacing {x} on axis {axis} must be finite and non-zero"),
                ));
            }
            Some(x) => {
                if x < 0.0 {
                    notes.push(format!(
                        "negative spacing {x} on axis {axis}: using its magnitude (the flip is not applied)"
                    ));
                }
                let v = x.abs() as f32;
                if v <= 0.0 {
                    return Err(FormatError::field(
                        format,
                        line,
                        field,
                        format!("spacing {x} on axis {axis} underflows f32"),
                    ));
                }
                out[axis] = v;
            }
        }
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
    let norms = dirs.map(|d| {
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n.is_finite() { Some(n) } else { None }
    });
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
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n.is_nan() || n <= 0.0 || !n.is_finite() {
            return; // degenerate: spacing validation reports it
        }
        let big = d.iter().filter(|c| (*c / n).abs() > TOL).count();
        if big != 1 {
            aligned = false;
        }
        if (d[axis] / n - 1.0).abs() > TOL {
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
