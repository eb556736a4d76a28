//! Legacy VTK (`# vtk DataFile Version x.y`) `STRUCTURED_POINTS` files.

use crate::convert::{self, Endian, ScalarType};
use crate::error::{shown, widen};
use crate::geometry;
use crate::limits::{Declared, Limits};
use crate::lines::Lines;
use crate::{Format, FormatError, Loaded};

const F: Format = Format::VtkLegacy;

/// The next non-blank line as text.
fn next_text<'a>(lines: &mut Lines<'a>, expecting: &str) -> Result<&'a str, FormatError> {
    loop {
        let Some(l) = lines.next_line() else {
            return Err(FormatError::inconsistent(F, format!("header ends before {expecting}")));
        };
        let s = std::str::from_utf8(l)
            .map_err(|_| FormatError::field(F, lines.line, "-", format!("expected {expecting}, found binary bytes")))?;
        if !s.trim().is_empty() {
            return Ok(s.trim());
        }
    }
}

/// Parses a legacy VTK `STRUCTURED_POINTS` file (self-contained; no data files).
///
/// # Accepted
/// - `BINARY` (big-endian, as the VTK file-format spec requires) and `ASCII` data.
/// - `DATASET STRUCTURED_POINTS` with `DIMENSIONS`, `SPACING` or `ASPECT_RATIO` (default 1 with a
///   note), `ORIGIN` and `DIRECTION` (nine numbers, row-major as VTK 9 writes image data: column
///   `a` is voxel axis `a`'s direction), in any order; VTK's world frame is taken as LPS.
/// - `POINT_DATA n` (must equal the voxel count) followed by `SCALARS name type [1]` and an
///   optional `LOOKUP_TABLE name`; keywords are matched case-insensitively.
/// - types `unsigned_char`, `char`, `short`, `unsigned_short`, `int`, `unsigned_int`, `float`,
///   `double` and the sized `vtktypeint8` … `vtktypefloat64` spellings.
/// - the title line becomes the volume name; anything after the first scalars is ignored.
///
/// # Rejected
/// Other dataset types, `CELL_DATA` or other attributes before the scalars, `bit`, `long`
/// (its size depends on the writer's platform) and `vtkIdType`, more than one component,
/// `POINT_DATA` differing from the dims, dims past the limits, a spacing outside
/// [`crate::MIN_SPACING`]..=[`crate::MAX_SPACING`], truncated data, and non-finite float voxels.
pub fn parse_vtk_legacy(bytes: &[u8]) -> Result<Loaded, FormatError> {
    parse(bytes, &Limits::default())
}

/// [`parse_vtk_legacy`] within `limits`.
pub(crate) fn parse(bytes: &[u8], limits: &Limits) -> Result<Loaded, FormatError> {
    let mut lines = Lines::new(bytes);
    let magic = lines.next_line().unwrap_or_default();
    if !magic.starts_with(b"# vtk DataFile") {
        let first = shown(&String::from_utf8_lossy(magic));
        return Err(FormatError::BadMagic {
            format: F,
            detail: format!("first line `{first}` is not `# vtk DataFile Version x.y`"),
        });
    }
    let title = lines.next_line().map(|t| String::from_utf8_lossy(t).trim().to_owned()).unwrap_or_default();
    let mode = next_text(&mut lines, "ASCII or BINARY")?;
    let binary = match mode.to_ascii_uppercase().as_str() {
        "BINARY" => true,
        "ASCII" => false,
        other => {
            return Err(FormatError::field(F, lines.line, "file type", format!("`{other}` is not ASCII or BINARY")));
        }
    };
    let ds = next_text(&mut lines, "DATASET")?;
    let mut words = ds.split_whitespace();
    if !words.next().is_some_and(|w| w.eq_ignore_ascii_case("DATASET")) {
        return Err(FormatError::field(
            F,
            lines.line,
            "DATASET",
            format!("expected `DATASET STRUCTURED_POINTS`, found `{ds}`"),
        ));
    }
    let kind = words.next().unwrap_or("");
    if !kind.eq_ignore_ascii_case("STRUCTURED_POINTS") {
        return Err(FormatError::unsupported(F, "dataset", format!("{kind} (only STRUCTURED_POINTS is read)")));
    }

    let mut notes = Vec::new();
    let mut dims: Option<(usize, [u64; 3])> = None;
    let mut spacing: Option<(usize, [f64; 3])> = None;
    let mut origin: Option<(usize, [f64; 3])> = None;
    let mut direction: Option<(usize, [[f64; 3]; 3])> = None;
    let point_data = loop {
        let l = next_text(&mut lines, "POINT_DATA")?;
        let mut w = l.split_whitespace();
        let key = w.next().unwrap_or("").to_ascii_uppercase();
        let args: Vec<&str> = w.collect();
        let line = lines.line;
        match key.as_str() {
            "DIMENSIONS" => dims = Some((line, three(&args, line, "DIMENSIONS", |t| t.parse::<u64>().ok())?)),
            "SPACING" | "ASPECT_RATIO" => {
                spacing = Some((line, three(&args, line, "SPACING", |t| t.parse::<f64>().ok())?))
            }
            "ORIGIN" => origin = Some((line, three(&args, line, "ORIGIN", |t| t.parse::<f64>().ok())?)),
            "DIRECTION" => {
                let v: Vec<f64> = args
                    .iter()
                    .map(|t| t.parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| FormatError::field(F, line, "DIRECTION", "expected nine numbers".to_owned()))?;
                let &[a, b, c, d, e, g, h, i, j] = v.as_slice() else {
                    return Err(FormatError::field(F, line, "DIRECTION", format!("{} values, expected 9", v.len())));
                };
                direction = Some((line, [[a, d, h], [b, e, i], [c, g, j]]));
            }
            "POINT_DATA" => {
                let n: u64 = args
                    .first()
                    .and_then(|t| t.parse().ok())
                    .ok_or_else(|| FormatError::field(F, line, "POINT_DATA", "expected a point count"))?;
                break (line, n);
            }
            "CELL_DATA" => {
                return Err(FormatError::unsupported(F, "attribute", "CELL_DATA before POINT_DATA"));
            }
            _ => {
                return Err(FormatError::field(F, line, key, "unexpected keyword in a STRUCTURED_POINTS header"));
            }
        }
    };
    let (dline, d) = dims.ok_or(FormatError::MissingField { format: F, field: "DIMENSIONS" })?;
    let count = limits.voxels(F, &d)?;
    if point_data.1 != widen(count) {
        return Err(FormatError::inconsistent(
            F,
            format!(
                "POINT_DATA {} (line {}) differs from DIMENSIONS {d:?} = {count} points (line {dline})",
                point_data.1, point_data.0
            ),
        ));
    }
    let spacing = match spacing {
        Some((line, s)) => geometry::spacing(F, "SPACING", line, s.map(Some), &mut notes)?,
        None => geometry::spacing(F, "SPACING", 0, [None; 3], &mut notes)?,
    };

    let orientation = match (direction, origin) {
        (None, None) => None,
        (direction, origin) => {
            let (field, line) = match (direction, origin) {
                (Some((line, _)), _) => ("DIRECTION", line),
                (None, Some((line, _))) => ("ORIGIN", line),
                (None, None) => ("ORIGIN", 0),
            };
            let columns = direction.map_or([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], |d| d.1);
            let origin = origin.map_or([0.0; 3], |o| o.1);
            if !origin.iter().all(|v| v.is_finite()) {
                return Err(FormatError::field(F, line, "ORIGIN", format!("{origin:?} is not three finite numbers")));
            }
            Some(geometry::orientation(F, field, line, geometry::Frame::LPS, columns, origin, &mut notes)?)
        }
    };

    let sc = next_text(&mut lines, "SCALARS")?;
    let sline = lines.line;
    let w: Vec<&str> = sc.split_whitespace().collect();
    let key = w.first().map(|k| k.to_ascii_uppercase()).unwrap_or_default();
    if key != "SCALARS" {
        return Err(FormatError::unsupported(
            F,
            "attribute",
            format!("`{key}` at line {sline}; only SCALARS directly after POINT_DATA is read"),
        ));
    }
    let Some(type_name) = w.get(2) else {
        return Err(FormatError::field(F, sline, "SCALARS", "expected `SCALARS name type [components]`"));
    };
    let ty = scalar_type(type_name, sline)?;
    let Declared { count, bytes: total } = limits.declare(F, &d, ty)?;
    if let Some(n) = w.get(3) {
        if *n != "1" {
            return Err(FormatError::unsupported(
                F,
                "SCALARS components",
                format!("{n} (line {sline}); only 1 is read"),
            ));
        }
    }
    // Optional LOOKUP_TABLE line; data starts after it (or after SCALARS when absent).
    let mut data_start = lines.pos;
    {
        let mut peek = lines.clone();
        while let Some(l) = peek.next_line() {
            if l.iter().all(u8::is_ascii_whitespace) && !binary {
                continue;
            }
            if l.trim_ascii_start().get(..12).is_some_and(|t| t.eq_ignore_ascii_case(b"LOOKUP_TABLE")) {
                data_start = peek.pos;
            }
            break;
        }
    }
    let rest = bytes.get(data_start..).unwrap_or_default();
    let (data, endian) = if binary {
        let (data, after) = rest
            .split_at_checked(total)
            .ok_or_else(|| FormatError::truncated(F, "binary scalars", total, rest.len()))?;
        if after.iter().any(|b| !b.is_ascii_whitespace()) {
            notes.push(format!("{} bytes after the scalars were ignored", after.len()));
        }
        (std::borrow::Cow::Borrowed(data), Endian::Big)
    } else {
        (std::borrow::Cow::Owned(convert::parse_ascii(F, rest, ty, count, &mut notes)?), Endian::Little)
    };
    let voxels = convert::decode(F, &data, ty, endian, count, &mut notes)?;
    let volume = convert::make_volume(F, d.map(|x| usize::try_from(x).unwrap_or(usize::MAX)), spacing, voxels)?;
    let volume = match orientation {
        Some(o) => volume.with_orientation(o),
        None => volume,
    };
    Ok(Loaded { volume, name: title, format: F, source_type: ty, notes, modality: None, frames: 1 })
}

fn three<T: Copy + Default>(
    args: &[&str],
    line: usize,
    key: &str,
    parse: impl Fn(&str) -> Option<T>,
) -> Result<[T; 3], FormatError> {
    if args.len() != 3 {
        return Err(FormatError::field(F, line, key, format!("expected 3 values, found {}", args.len())));
    }
    let mut out = [T::default(); 3];
    for (o, a) in out.iter_mut().zip(args) {
        *o =
            parse(a).ok_or_else(|| FormatError::field(F, line, key, format!("`{}` is not a valid value", shown(a))))?;
    }
    Ok(out)
}

fn scalar_type(name: &str, line: usize) -> Result<ScalarType, FormatError> {
    Ok(match name.to_ascii_lowercase().as_str() {
        "unsigned_char" | "vtktypeuint8" => ScalarType::U8,
        "char" | "signed_char" | "vtktypeint8" => ScalarType::I8,
        "short" | "vtktypeint16" => ScalarType::I16,
        "unsigned_short" | "vtktypeuint16" => ScalarType::U16,
        "int" | "vtktypeint32" => ScalarType::I32,
        "unsigned_int" | "vtktypeuint32" => ScalarType::U32,
        "vtktypeint64" => ScalarType::I64,
        "vtktypeuint64" => ScalarType::U64,
        "float" | "vtktypefloat32" => ScalarType::F32,
        "double" | "vtktypefloat64" => ScalarType::F64,
        other => {
            return Err(FormatError::unsupported(F, "SCALARS type", format!("{other} (line {line})")));
        }
    })
}
