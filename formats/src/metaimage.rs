//! MetaImage (ITK MetaIO): `.mha` with `ElementDataFile = LOCAL`, and `.mhd` with a data file.

use std::borrow::Cow;

use crate::compress::{self, is_gzip, trailing_note};
use crate::convert::{self, Endian, ScalarType};
use crate::error::shown;
use crate::geometry;
use crate::limits::{Declared, Limits};
use crate::lines::Lines;
use crate::resolve::{Resolve, fetch};
use crate::{Format, FormatError, Loaded};
use voxcast_core::Orientation;

const F: Format = Format::MetaImage;

struct Field<'a> {
    line: usize,
    /// Lower-cased, for lookup.
    key: String,
    /// As written, for messages.
    name: &'a str,
    value: &'a str,
}

/// Parses a MetaImage header with its local data (`.mha`), or a `.mhd` header whose data file is
/// requested from `resolve`.
///
/// # Accepted
/// - `Key = Value` lines, keys matched case-insensitively, up to `ElementDataFile` (the last
///   field, as MetaIO requires); `ObjectType` must be `Image` when present.
/// - `NDims = 3`; `DimSize`; `ElementSpacing` (else `ElementSize`, else 1 with a note).
/// - `ElementType`: `MET_CHAR`, `MET_UCHAR`, `MET_SHORT`, `MET_USHORT`, `MET_INT`, `MET_UINT`,
///   `MET_LONG`, `MET_ULONG` (4 bytes, as in MetaIO), `MET_LONG_LONG`, `MET_ULONG_LONG`,
///   `MET_FLOAT`, `MET_DOUBLE`.
/// - `ElementByteOrderMSB` or `BinaryDataByteOrderMSB` (`True` = big-endian; default little).
/// - `CompressedData = True` (zlib, or gzip by magic, as MetaIO's inflate accepts both);
///   `BinaryData = False` (ASCII values); `HeaderSize` bytes skipped in the data file (`-1`:
///   the data is the last bytes of an uncompressed file); `ElementNumberOfChannels = 1`.
/// - `ElementDataFile = LOCAL` (data follows that line) or a relative file name fetched through
///   the [`Resolve`].
/// - Orientation, in LPS (ITK's frame): `TransformMatrix` (or `Rotation`/`Orientation`), nine
///   numbers, each three the direction of voxel axis `i`, `j`, `k` (MetaIO's order); without
///   one, `AnatomicalOrientation` (ITK's three-letter code naming where each axis comes *from*:
///   `RAI` is the identity, axes towards L, P, S; `?` letters mean unknown and are ignored);
///   `Offset` (or `Origin`/`Position`) is the position of voxel `(0, 0, 0)`. A code that
///   disagrees with the matrix is noted (the matrix wins).
///
/// # Rejected
/// Other `NDims`, multi-channel or array element types, `ElementDataFile = LIST` or a file
/// pattern, missing required fields, truncated data, zlib data inflating past the header's
/// size, a spacing outside [`crate::MIN_SPACING`]..=[`crate::MAX_SPACING`], and non-finite float
/// voxels.
pub fn parse_metaimage(bytes: &[u8], resolve: impl Resolve) -> Result<Loaded, FormatError> {
    parse(bytes, resolve, &Limits::default())
}

/// [`parse_metaimage`] within `limits`.
pub(crate) fn parse(bytes: &[u8], mut resolve: impl Resolve, limits: &Limits) -> Result<Loaded, FormatError> {
    let (fields, data_start) = split_header(bytes)?;
    let get = |k: &str| fields.iter().find(|f| f.key == k);
    let require =
        |k: &'static str| get(&k.to_ascii_lowercase()).ok_or(FormatError::MissingField { format: F, field: k });
    let mut notes = Vec::new();

    if let Some(f) = get("objecttype") {
        if !f.value.eq_ignore_ascii_case("image") {
            return Err(FormatError::unsupported(F, "ObjectType", f.value.to_owned()));
        }
    }
    let nd = require("NDims")?;
    let ndims: usize = nd
        .value
        .parse()
        .map_err(|_| FormatError::field(F, nd.line, "NDims", format!("`{}` is not a number", nd.value)))?;
    if ndims != 3 {
        return Err(FormatError::unsupported(
            F,
            "NDims",
            format!("{ndims} (line {}); only 3-D images are read", nd.line),
        ));
    }
    let ds = require("DimSize")?;
    let sizes: Vec<u64> = ds
        .value
        .split_whitespace()
        .map(|t| {
            t.parse().map_err(|_| {
                FormatError::field(F, ds.line, "DimSize", format!("`{}` is not a non-negative integer", shown(t)))
            })
        })
        .collect::<Result<_, _>>()?;
    let &[dx, dy, dz] = sizes.as_slice() else {
        return Err(FormatError::field(F, ds.line, "DimSize", format!("{} sizes for NDims 3", sizes.len())));
    };

    let et = require("ElementType")?;
    let ty = element_type(et)?;
    let Declared { count, bytes: total } = limits.declare(F, &sizes, ty)?;
    let dims = [dx, dy, dz].map(|d| usize::try_from(d).unwrap_or(usize::MAX));
    if let Some(f) = get("elementnumberofchannels") {
        if f.value.trim() != "1" {
            return Err(FormatError::unsupported(F, "ElementNumberOfChannels", f.value.to_owned()));
        }
    }

    let spacing_field =
        get("elementspacing").map(|f| (f, "ElementSpacing")).or_else(|| get("elementsize").map(|f| (f, "ElementSize")));
    let spacing = match spacing_field {
        Some((f, name)) => {
            let v = floats(f, name)?;
            let &[x, y, z] = v.as_slice() else {
                return Err(FormatError::field(F, f.line, name, format!("{} values for NDims 3", v.len())));
            };
            geometry::spacing(F, name, f.line, [Some(x), Some(y), Some(z)], &mut notes)?
        }
        None => geometry::spacing(F, "ElementSpacing", 0, [None; 3], &mut notes)?,
    };
    let orientation = orientation(&get, &mut notes)?;

    let msb = match get("elementbyteordermsb").or_else(|| get("binarydatabyteordermsb")) {
        Some(f) => boolean(f)?,
        None => false,
    };
    let endian = if msb { Endian::Big } else { Endian::Little };
    let binary = get("binarydata").map(boolean).transpose()?.unwrap_or(true);
    let compressed = get("compresseddata").map(boolean).transpose()?.unwrap_or(false);
    let header_size: i64 = match get("headersize") {
        Some(f) => f.value.parse().map_err(|_| {
            FormatError::field(F, f.line, "HeaderSize", format!("`{}` is not an integer", shown(f.value)))
        })?,
        None => 0,
    };
    if header_size < -1 || (header_size == -1 && (compressed || !binary)) {
        let line = get("headersize").map_or(0, |f| f.line);
        return Err(FormatError::field(
            F,
            line,
            "HeaderSize",
            format!("{header_size} is below -1, or -1 with compressed or ASCII data"),
        ));
    }

    let df = require("ElementDataFile")?;
    let file: Cow<'_, [u8]> = if df.value.eq_ignore_ascii_case("local") {
        Cow::Borrowed(bytes.get(data_start..).unwrap_or_default())
    } else if df.value.to_ascii_uppercase().starts_with("LIST") || df.value.contains('%') {
        return Err(FormatError::unsupported(
            F,
            "ElementDataFile",
            format!("`{}`: file lists and patterns are not read", df.value),
        ));
    } else {
        Cow::Owned(fetch(&mut resolve, F, df.value)?)
    };
    let what = if df.value.eq_ignore_ascii_case("local") {
        "local data".to_owned()
    } else {
        format!("data file `{}`", df.value)
    };
    let skip = usize::try_from(header_size).ok();
    let after_skip = |skip: usize| {
        file.get(skip..)
            .ok_or_else(|| FormatError::truncated(F, format!("{what} (HeaderSize {skip})"), skip, file.len()))
    };

    let owned;
    let (data, endian): (&[u8], Endian) = if !binary {
        owned = convert::parse_ascii(F, after_skip(skip.unwrap_or(0))?, ty, count, &mut notes)?;
        (&owned, Endian::Little)
    } else if compressed {
        let stream = after_skip(skip.unwrap_or(0))?;
        let stream = match get("compresseddatasize") {
            Some(f) => {
                let n: usize = f.value.parse().map_err(|_| {
                    FormatError::field(F, f.line, "CompressedDataSize", format!("`{}` is not a size", shown(f.value)))
                })?;
                stream
                    .get(..n)
                    .ok_or_else(|| FormatError::truncated(F, format!("{what} (CompressedDataSize)"), n, stream.len()))?
            }
            None => stream,
        };
        owned = if is_gzip(stream) {
            compress::gunzip_exact(F, stream, 0, total, &what, &mut notes, &limits.inflation)?
        } else {
            compress::unzlib_exact(F, stream, total, &what, &mut notes, &limits.inflation)?
        };
        (&owned, endian)
    } else {
        let d = match skip {
            None => file
                .len()
                .checked_sub(total)
                .and_then(|s| file.get(s..))
                .ok_or_else(|| FormatError::truncated(F, what.clone(), total, file.len()))?,
            Some(s) => {
                let rest = after_skip(s)?;
                let d = rest.get(..total).ok_or_else(|| FormatError::truncated(F, what.clone(), total, rest.len()))?;
                trailing_note(rest.len().saturating_sub(total), &what, &mut notes);
                d
            }
        };
        (d, endian)
    };
    let voxels = convert::decode(F, data, ty, endian, count, &mut notes)?;
    let volume = convert::make_volume(F, dims, spacing, voxels)?;
    let volume = match orientation {
        Some(o) => volume.with_orientation(o),
        None => volume,
    };
    Ok(Loaded { volume, name: String::new(), format: F, source_type: ty, notes, modality: None, frames: 1 })
}

/// Header fields up to and including `ElementDataFile`, and the offset just after that line.
fn split_header(bytes: &[u8]) -> Result<(Vec<Field<'_>>, usize), FormatError> {
    let mut fields: Vec<Field<'_>> = Vec::new();
    let mut lines = Lines::new(bytes);
    while let Some(raw) = lines.next_line() {
        let line_no = lines.line;
        let Ok(line) = std::str::from_utf8(raw) else {
            return Err(if line_no == 1 {
                FormatError::BadMagic { format: F, detail: "the first line is not text".into() }
            } else {
                missing_data_file(line_no, "is not text")
            });
        };
        if line.trim().is_empty() {
            continue;
        }
        let Some((key, value)) = line.split_once('=').filter(|(k, _)| !k.trim().is_empty()) else {
            return Err(if fields.is_empty() {
                FormatError::BadMagic {
                    format: F,
                    detail: format!("first line `{}` is not `Key = Value`", truncate(line)),
                }
            } else if fields.iter().any(|f| f.key == "ndims" || f.key == "dimsize") {
                // Binary data after a header that never named its data file.
                missing_data_file(line_no, "is not `Key = Value`")
            } else {
                FormatError::field(F, line_no, truncate(line), "expected `Key = Value`")
            });
        };
        let name = key.trim();
        let key = name.to_ascii_lowercase();
        if fields.iter().any(|f| f.key == key) {
            return Err(FormatError::field(F, line_no, name, "given twice"));
        }
        let done = key == "elementdatafile";
        fields.push(Field { line: line_no, key, name, value: value.trim() });
        if done {
            return Ok((fields, lines.pos));
        }
    }
    if fields.is_empty() {
        return Err(FormatError::BadMagic { format: F, detail: "no `Key = Value` header".into() });
    }
    Err(FormatError::MissingField { format: F, field: "ElementDataFile" })
}

fn truncate(s: &str) -> String {
    shown(s)
}

/// The header ran into a line that cannot be a field before `ElementDataFile` ended it.
fn missing_data_file(line: usize, why: &str) -> FormatError {
    FormatError::inconsistent(
        F,
        format!(
            "required field `ElementDataFile` is missing: line {line} {why}, and the header must end with \
             `ElementDataFile = LOCAL` (data follows) or `ElementDataFile = <file name>`"
        ),
    )
}

fn element_type(f: &Field<'_>) -> Result<ScalarType, FormatError> {
    Ok(match f.value.to_ascii_uppercase().as_str() {
        "MET_CHAR" => ScalarType::I8,
        "MET_UCHAR" => ScalarType::U8,
        "MET_SHORT" => ScalarType::I16,
        "MET_USHORT" => ScalarType::U16,
        "MET_INT" | "MET_LONG" => ScalarType::I32,
        "MET_UINT" | "MET_ULONG" => ScalarType::U32,
        "MET_LONG_LONG" => ScalarType::I64,
        "MET_ULONG_LONG" => ScalarType::U64,
        "MET_FLOAT" => ScalarType::F32,
        "MET_DOUBLE" => ScalarType::F64,
        other => {
            return Err(FormatError::unsupported(F, "ElementType", format!("{other} (line {})", f.line)));
        }
    })
}

fn boolean(f: &Field<'_>) -> Result<bool, FormatError> {
    match f.value.to_ascii_lowercase().as_str() {
        "true" | "1" | "yes" => Ok(true),
        "false" | "0" | "no" => Ok(false),
        _ => Err(FormatError::field(F, f.line, f.name, format!("`{}` is not True or False", f.value))),
    }
}

fn floats(f: &Field<'_>, name: &str) -> Result<Vec<f64>, FormatError> {
    f.value
        .split_whitespace()
        .map(|t| {
            t.parse::<f64>().map_err(|_| FormatError::field(F, f.line, name, format!("`{}` is not a number", shown(t))))
        })
        .collect()
}

/// The orientation of `TransformMatrix` (or `AnatomicalOrientation`) and `Offset`; `None` when
/// the header states none of them.
fn orientation<'f>(
    get: &impl Fn(&str) -> Option<&'f Field<'f>>,
    notes: &mut Vec<String>,
) -> Result<Option<Orientation>, FormatError> {
    let matrix = [("transformmatrix", "TransformMatrix"), ("rotation", "Rotation"), ("orientation", "Orientation")]
        .into_iter()
        .find_map(|(k, name)| get(k).map(|f| (f, name)));
    let offset = [("offset", "Offset"), ("origin", "Origin"), ("position", "Position")]
        .into_iter()
        .find_map(|(k, name)| get(k).map(|f| (f, name)));
    let code = get("anatomicalorientation");
    let from_code = match code {
        Some(f) => anatomical(f, notes)?,
        None => None,
    };
    let origin = match offset {
        Some((f, name)) => (geometry::three(F, name, f.line, &floats(f, name)?)?, f.line, name),
        None => ([0.0; 3], 0, ""),
    };
    let (columns, field, line) = match (matrix, from_code) {
        (Some((f, name)), _) => {
            let v = floats(f, name)?;
            let &[a, b, c, d, e, g, h, i, j] = v.as_slice() else {
                return Err(FormatError::field(F, f.line, name, format!("{} values, expected 9", v.len())));
            };
            ([[a, b, c], [d, e, g], [h, i, j]], name, f.line)
        }
        (None, Some(columns)) => (columns, "AnatomicalOrientation", code.map_or(0, |f| f.line)),
        (None, None) if offset.is_some() => ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], origin.2, origin.1),
        (None, None) => return Ok(None),
    };
    let o = geometry::orientation(F, field, line, geometry::Frame::LPS, columns, origin.0, notes)?;
    if let (Some(f), Some(code_columns), true) = (code, from_code, matrix.is_some()) {
        let agrees = geometry::orientation(
            F,
            "AnatomicalOrientation",
            f.line,
            geometry::Frame::LPS,
            code_columns,
            origin.0,
            &mut Vec::new(),
        )
        .is_ok_and(|c| c.code() == o.code());
        if !agrees {
            notes.push(format!(
                "AnatomicalOrientation `{}` disagrees with the matrix (axes towards {}): the matrix is used",
                f.value.trim(),
                o.code()
            ));
        }
    }
    Ok(Some(o))
}

/// ITK's anatomical code (each letter where an axis comes from) as unit axis vectors in LPS;
/// `None` for a code with unknown (`?`) letters.
fn anatomical(f: &Field<'_>, notes: &mut Vec<String>) -> Result<Option<[[f64; 3]; 3]>, FormatError> {
    let code = f.value.trim().to_ascii_uppercase();
    if code.contains('?') {
        notes.push(format!("AnatomicalOrientation `{}` is partly unknown: ignored", f.value.trim()));
        return Ok(None);
    }
    // From-letters: an axis coming from R points to L, and so on.
    let towards: String = code
        .chars()
        .map(|c| match c {
            'R' => 'L',
            'L' => 'R',
            'A' => 'P',
            'P' => 'A',
            'I' => 'S',
            'S' => 'I',
            other => other,
        })
        .collect();
    let Some(o) = Orientation::from_code(&towards, [0.0; 3]) else {
        return Err(FormatError::field(
            F,
            f.line,
            "AnatomicalOrientation",
            format!(
                "`{}` is not three letters, one of each pair R/L, A/P, I/S (ITK's code, e.g. RAI)",
                shown(f.value.trim())
            ),
        ));
    };
    let d = o.direction();
    Ok(Some([d.x_axis, d.y_axis, d.z_axis].map(|c| c.to_array().map(f64::from))))
}
