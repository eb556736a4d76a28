//! NRRD (`NRRD0001`–`NRRD0005`), attached `.nrrd` and detached `.nhdr` headers.

use std::borrow::Cow;

use crate::Inflation;
use crate::compress::{self, trailing_note};
use crate::convert::{self, Endian, ScalarType};
use crate::error::widen;
use crate::geometry;
use crate::limits::{Declared, Limits};
use crate::lines::Lines;
use crate::resolve::{Resolve, fetch};
use crate::{Format, FormatError, Loaded};
use voxcast_core::Orientation;

const F: Format = Format::Nrrd;
/// Most data files a `LIST` or pattern may name.
const MAX_FILES: usize = 1 << 16;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Encoding {
    Raw,
    Gzip,
    Ascii,
    Hex,
}

struct Field<'a> {
    line: usize,
    key: String,
    value: &'a str,
}

struct Header<'a> {
    fields: Vec<Field<'a>>,
    /// Names listed after `data file: LIST`, with their lines.
    list: Vec<String>,
    /// Offset of the attached data (after the blank line), if the header ended with one.
    data_start: Option<usize>,
}

impl<'a> Header<'a> {
    fn get(&self, key: &str) -> Option<&Field<'a>> {
        self.fields.iter().find(|f| f.key == key)
    }

    fn get_any(&self, keys: &[&str]) -> Option<&Field<'a>> {
        keys.iter().find_map(|k| self.get(k))
    }

    fn require(&self, key: &'static str) -> Result<&Field<'a>, FormatError> {
        self.get(key).ok_or(FormatError::MissingField { format: F, field: key })
    }
}

/// Parses an NRRD file or detached header.
///
/// `bytes` is the whole `.nrrd` file, or the `.nhdr` header; data files named by `data file:`
/// are requested from `resolve` by their relative name (checked by
/// [`crate::safe_relative_path`]). Pass [`crate::NoDataFiles`] when none can be provided.
///
/// # Accepted
/// - `dimension: 3`, or `dimension: 4` with a size-1 first or last axis (dropped, with a note).
/// - `type`: every NRRD spelling of int8, uint8, int16, uint16, int32, uint32, int64, uint64,
///   float and double (converted per the crate's type policy).
/// - `encoding`: `raw`, `gzip`/`gz`, `ascii`/`text`/`txt`, `hex`.
/// - `endian: little|big` (required for multi-byte types in binary encodings).
/// - `sizes`; `spacings` or `space directions` (spacing = norm of each direction vector).
/// - orientation from `space directions` (the directions of the three spatial axes) and
///   `space origin`, in the frame `space` names: `left-posterior-superior`/`LPS`,
///   `right-anterior-superior`/`RAS`, `left-anterior-superior`/`LAS` (and their `-time`
///   variants) are turned into LPS; `scanner-xyz`, `3D-right-handed`, `3D-left-handed` (no
///   anatomical meaning) and a bare `space dimension: 3` are taken as LPS, with a note. A
///   `space origin` without directions places the axis-aligned grid.
/// - `line skip` (applied to the data file before decompression), `byte skip` (after
///   decompression; `-1` with `raw` means the data is the last bytes of the file).
/// - `data file: NAME`, `data file: LIST [subdim]` (names on the following header lines) and
///   `data file: FORMAT MIN MAX STEP [subdim]` (`%d`, `%03d`, …): files are fetched through the
///   [`Resolve`] and concatenated, each holding an equal share of the data.
/// - `content` becomes the volume name; other fields and `key:=value` pairs are ignored.
///
/// # Rejected
/// A missing or unknown magic, a malformed or duplicated field, other dimensions, `block` type,
/// `bzip2` encoding, dims over [`crate::MAX_VOXELS`], data shorter than the header implies,
/// gzip data inflating past it, a spacing outside [`crate::MIN_SPACING`]..=[`crate::MAX_SPACING`]
/// or a NaN or infinite `space directions` component, and non-finite float voxels.
pub fn parse_nrrd(bytes: &[u8], resolve: impl Resolve) -> Result<Loaded, FormatError> {
    parse(bytes, resolve, &Limits::default())
}

/// [`parse_nrrd`] within `limits`.
pub(crate) fn parse(bytes: &[u8], mut resolve: impl Resolve, limits: &Limits) -> Result<Loaded, FormatError> {
    let header = split_header(bytes)?;
    let mut notes = Vec::new();

    let ty_field = header.require("type")?;
    let ty = scalar_type(ty_field)?;

    let dim_field = header.require("dimension")?;
    let dimension: usize = dim_field.value.trim().parse().map_err(|_| {
        FormatError::field(F, dim_field.line, "dimension", format!("`{}` is not a number", dim_field.value))
    })?;

    let sizes_field = header.require("sizes")?;
    let sizes: Vec<u64> = numbers(sizes_field, "sizes")?;
    if sizes.len() != dimension {
        return Err(FormatError::field(
            F,
            sizes_field.line,
            "sizes",
            format!("{} sizes given for dimension {dimension}", sizes.len()),
        ));
    }
    let axes = spatial_axes(&sizes, dim_field.line)?;
    if dimension == 4 {
        let dropped = if axes.first() == Some(&1) { 0 } else { 3 };
        notes.push(format!("4-D NRRD: size-1 axis {dropped} dropped"));
    }
    let dims = axes.map(|a| sizes.get(a).copied().unwrap_or(0));

    let enc_field = header.require("encoding")?;
    let encoding = match enc_field.value.trim().to_ascii_lowercase().as_str() {
        "raw" => Encoding::Raw,
        "gzip" | "gz" => Encoding::Gzip,
        "ascii" | "text" | "txt" => Encoding::Ascii,
        "hex" => Encoding::Hex,
        other => return Err(FormatError::unsupported(F, "encoding", other.to_owned())),
    };

    let endian = match header.get("endian") {
        Some(f) => match f.value.trim().to_ascii_lowercase().as_str() {
            "little" => Endian::Little,
            "big" => Endian::Big,
            other => {
                return Err(FormatError::field(F, f.line, "endian", format!("`{other}` is not `little` or `big`")));
            }
        },
        None if ty.size() > 1 && encoding != Encoding::Ascii => {
            return Err(FormatError::MissingField { format: F, field: "endian" });
        }
        None => Endian::Little,
    };

    let spacing = nrrd_spacing(&header, dimension, &axes, &mut notes)?;
    let orientation = nrrd_orientation(&header, dimension, &axes, &mut notes)?;

    let line_skip = match header.get_any(&["line skip", "lineskip"]) {
        Some(f) => parse_num::<usize>(f, "line skip")?,
        None => 0,
    };
    let byte_skip = match header.get_any(&["byte skip", "byteskip"]) {
        Some(f) => {
            let v = parse_num::<i64>(f, "byte skip")?;
            if v < -1 {
                return Err(FormatError::field(F, f.line, "byte skip", format!("{v} is below -1")));
            }
            if v == -1 && encoding != Encoding::Raw {
                return Err(FormatError::field(F, f.line, "byte skip", "-1 is only valid with raw encoding"));
            }
            if v == -1 {
                None
            } else {
                Some(
                    usize::try_from(v)
                        .map_err(|_| FormatError::field(F, f.line, "byte skip", format!("{v} is too large")))?,
                )
            }
        }
        None => Some(0),
    };

    // The data, in the file's byte order (ascii is re-encoded little-endian).
    let Declared { count, bytes: total } = limits.declare(F, &dims, ty)?;
    let dims = dims.map(|d| usize::try_from(d).unwrap_or(usize::MAX));
    let sources = data_sources(&header, count)?;
    let nfiles = match &sources {
        Sources::Attached(_) => 1,
        Sources::Files(names) => names.len(),
    };
    let (Some(share_count), Some(0)) = (count.checked_div(nfiles), count.checked_rem(nfiles)) else {
        return Err(FormatError::inconsistent(
            F,
            format!("{count} voxels cannot be split evenly over {nfiles} data files"),
        ));
    };
    let share = share_count.saturating_mul(ty.size());
    if share.saturating_mul(nfiles) != total {
        return Err(FormatError::inconsistent(F, format!("{total} bytes cannot be split over {nfiles} data files")));
    }
    if encoding == Encoding::Gzip {
        // `byte skip` is inflated and dropped: it counts against the budget like the data.
        let inflated = byte_skip.and_then(|b| widen(b).checked_add(widen(share)));
        limits.check_bytes(F, &sizes, || format!("byte skip {byte_skip:?} plus a data share of {share}"), inflated)?;
    }
    let layout = DataLayout { encoding, ty, line_skip, byte_skip, share, share_count };
    let single; // a lone data file, kept here so its bytes can be borrowed
    let data: Cow<'_, [u8]> = match &sources {
        Sources::Attached(start) => {
            layout.extract(bytes.get(*start..).unwrap_or_default(), "attached data", &mut notes, &limits.inflation)?
        }
        Sources::Files(names) if names.len() == 1 => {
            let name = names.first().map_or("", String::as_str);
            single = fetch(&mut resolve, F, name)?;
            layout.extract(&single, &format!("data file `{name}`"), &mut notes, &limits.inflation)?
        }
        Sources::Files(names) => {
            let mut all = Vec::new();
            for name in names {
                let file = fetch(&mut resolve, F, name)?;
                all.extend_from_slice(&layout.extract(
                    &file,
                    &format!("data file `{name}`"),
                    &mut notes,
                    &limits.inflation,
                )?);
            }
            Cow::Owned(all)
        }
    };
    let endian = if encoding == Encoding::Ascii { Endian::Little } else { endian };
    let voxels = convert::decode(F, &data, ty, endian, count, &mut notes)?;
    drop(data);
    let volume = convert::make_volume(F, dims, spacing, voxels)?;
    let volume = match orientation {
        Some(o) => volume.with_orientation(o),
        None => volume,
    };
    let name = header.get("content").map(|f| f.value.trim().to_owned()).unwrap_or_default();
    Ok(Loaded { volume, name, format: F, source_type: ty, notes, modality: None, frames: 1 })
}

/// Splits the header into fields; stops at the first blank line (attached data) or the end.
fn split_header(bytes: &[u8]) -> Result<Header<'_>, FormatError> {
    let mut header = Header { fields: Vec::new(), list: Vec::new(), data_start: None };
    let mut lines = Lines::new(bytes);
    let mut in_list = false;
    while let Some(raw) = lines.next_line() {
        let line_no = lines.line;
        if line_no == 1 {
            check_magic(raw)?;
            continue;
        }
        if raw.is_empty() {
            header.data_start = Some(lines.pos);
            break;
        }
        let line = std::str::from_utf8(raw).map_err(|_| {
            FormatError::field(F, line_no, "-", "header line is not text (missing blank line before the data?)")
        })?;
        if line.starts_with('#') {
            continue;
        }
        if in_list {
            header.list.push(line.trim().to_owned());
            continue;
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(FormatError::field(F, line_no, shown(line), "expected `field: value`"));
        };
        if value.starts_with('=') {
            continue; // key:=value pair
        }
        let key = key.trim().to_ascii_lowercase();
        let value = value.trim();
        if header.fields.iter().any(|f| f.key == key) {
            return Err(FormatError::field(F, line_no, key, "given twice"));
        }
        if matches!(key.as_str(), "data file" | "datafile")
            && value.split_whitespace().next().is_some_and(|t| t.eq_ignore_ascii_case("list"))
        {
            in_list = true;
        }
        header.fields.push(Field { line: line_no, key, value });
    }
    if lines.line == 0 {
        return Err(FormatError::BadMagic { format: F, detail: "the file is empty".into() });
    }
    Ok(header)
}

fn check_magic(line: &[u8]) -> Result<(), FormatError> {
    let ok = matches!(line, [b'N', b'R', b'R', b'D', b'0', b'0', b'0', b'1'..=b'5']);
    if ok {
        Ok(())
    } else {
        let shown = shown(&String::from_utf8_lossy(line.get(..16).unwrap_or(line)));
        Err(FormatError::BadMagic {
            format: F,
            detail: format!("first line is `{shown}`, expected NRRD0001..NRRD0005"),
        })
    }
}

fn scalar_type(f: &Field<'_>) -> Result<ScalarType, FormatError> {
    let v = f.value.split_whitespace().collect::<Vec<_>>().join(" ").to_ascii_lowercase();
    Ok(match v.as_str() {
        "signed char" | "int8" | "int8_t" => ScalarType::I8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => ScalarType::U8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => ScalarType::I16,
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => ScalarType::U16,
        "int" | "signed int" | "int32" | "int32_t" => ScalarType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => ScalarType::U32,
        "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t" => ScalarType::I64,
        "ulonglong" | "unsigned long long" | "unsigned long long int" | "uint64" | "uint64_t" => ScalarType::U64,
        "float" => ScalarType::F32,
        "double" => ScalarType::F64,
        _ => return Err(FormatError::unsupported(F, "type", v)),
    })
}

/// The three spatial axes among `sizes`: all of a 3-D array, or a 4-D array minus a size-1
/// first or last axis.
fn spatial_axes(sizes: &[u64], line: usize) -> Result<[usize; 3], FormatError> {
    match *sizes {
        [_, _, _] => Ok([0, 1, 2]),
        [1, _, _, _] => Ok([1, 2, 3]),
        [_, _, _, 1] => Ok([0, 1, 2]),
        _ => Err(FormatError::unsupported(
            F,
            "dimension",
            format!(
                "{} with sizes {sizes:?} (line {line}): only 3-D volumes, or 4-D with a size-1 first or last axis",
                sizes.len()
            ),
        )),
    }
}

fn nrrd_spacing(
    header: &Header<'_>,
    dimension: usize,
    axes: &[usize; 3],
    notes: &mut Vec<String>,
) -> Result<[f32; 3], FormatError> {
    if let Some(f) = header.get("space directions") {
        let dirs = directions(f, dimension)?;
        let mut spatial = [[0.0; 3]; 3];
        let mut all = true;
        let spatial_dirs = axes.map(|a| dirs.get(a).copied().flatten());
        for (slot, d) in spatial.iter_mut().zip(&spatial_dirs) {
            match d {
                Some(d) => *slot = *d,
                None => all = false,
            }
        }
        let raw = if all {
            spatial.map(|d| Some(geometry::norm(&d)))
        } else {
            spatial_dirs.map(|d| d.map(|d| geometry::norm(&d)))
        };
        if header.get("spacings").is_some() {
            notes.push("both `spacings` and `space directions` given: using `space directions`".into());
        }
        return geometry::spacing(F, "space directions", f.line, raw, notes);
    }
    if let Some(f) = header.get("spacings") {
        // NRRD writes an unknown spacing as `nan`: that axis gets 1, with a note.
        let vals: Vec<Option<f64>> = f
            .value
            .split_whitespace()
            .map(|t| {
                t.parse::<f64>()
                    .map(|x| if x.is_nan() { None } else { Some(x) })
                    .map_err(|_| FormatError::field(F, f.line, "spacings", format!("`{}` is not a number", shown(t))))
            })
            .collect::<Result<_, _>>()?;
        if vals.len() != dimension {
            return Err(FormatError::field(
                F,
                f.line,
                "spacings",
                format!("{} values for dimension {dimension}", vals.len()),
            ));
        }
        return geometry::spacing(F, "spacings", f.line, axes.map(|a| vals.get(a).copied().flatten()), notes);
    }
    geometry::spacing(F, "spacings", 0, [None; 3], notes)
}

/// The patient frame of `space` (or a bare `space dimension: 3`), with a note for frames that
/// are taken as LPS.
fn space_frame(header: &Header<'_>, notes: &mut Vec<String>) -> Result<geometry::Frame, FormatError> {
    let Some(f) = header.get("space") else {
        if header.get("space dimension").is_some() {
            notes.push("`space dimension` without `space`: the vectors are taken as LPS".into());
        } else {
            notes.push("`space directions` without `space`: the vectors are taken as LPS".into());
        }
        return Ok(geometry::Frame::LPS);
    };
    let v = f.value.trim().to_ascii_lowercase();
    let name = v.strip_suffix("-time").unwrap_or(&v);
    Ok(match name {
        "left-posterior-superior" | "lps" => geometry::Frame::LPS,
        "right-anterior-superior" | "ras" => geometry::Frame::RAS,
        "left-anterior-superior" | "las" => geometry::Frame::LAS,
        "scanner-xyz" | "3d-right-handed" | "3d-left-handed" => {
            notes.push(format!("space `{}` has no anatomical meaning: taken as LPS", f.value.trim()));
            geometry::Frame::LPS
        }
        _ => {
            return Err(FormatError::field(
                F,
                f.line,
                "space",
                format!(
                    "`{}` is not a NRRD space (left-posterior-superior, right-anterior-superior, \
                     left-anterior-superior, scanner-xyz, 3D-right-handed, 3D-left-handed, or their -time variants)",
                    shown(f.value.trim())
                ),
            ));
        }
    })
}

/// The orientation of `space directions` and `space origin`, `None` when the header gives
/// neither (or an axis's direction is `none`).
fn nrrd_orientation(
    header: &Header<'_>,
    dimension: usize,
    axes: &[usize; 3],
    notes: &mut Vec<String>,
) -> Result<Option<Orientation>, FormatError> {
    let dirs_field = header.get("space directions");
    let origin_field = header.get("space origin");
    if dirs_field.is_none() && origin_field.is_none() {
        return Ok(None);
    }
    let frame = space_frame(header, notes)?;
    let origin = match origin_field {
        Some(f) => {
            let v = directions(f, 1).map_err(|_| {
                FormatError::field(F, f.line, "space origin", format!("`{}` is not one vector (x,y,z)", shown(f.value)))
            })?;
            let o =
                v.first().copied().flatten().ok_or_else(|| {
                    FormatError::field(F, f.line, "space origin", "`none` is not a position".to_owned())
                })?;
            (o, f.line)
        }
        None => ([0.0; 3], 0),
    };
    let (columns, line) = match dirs_field {
        Some(f) => {
            let dirs = directions(f, dimension)?;
            let spatial = axes.map(|a| dirs.get(a).copied().flatten());
            let [Some(i), Some(j), Some(k)] = spatial else {
                notes.push("a spatial axis's `space directions` is `none`: orientation not applied".into());
                return Ok(None);
            };
            ([i, j, k], f.line)
        }
        None => ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], origin.1),
    };
    let field = if dirs_field.is_some() { "`space directions`" } else { "`space origin`" };
    geometry::orientation(F, field, line, frame, columns, origin.0, notes).map(Some)
}

/// Parses `(x,y,z) (x,y,z) none …`: one vector or `none` per axis.
fn directions(f: &Field<'_>, dimension: usize) -> Result<Vec<Option<[f64; 3]>>, FormatError> {
    let bad = |m: String| FormatError::field(F, f.line, "space directions", m);
    let mut out = Vec::new();
    let mut rest = f.value.trim();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("none") {
            out.push(None);
            rest = r.trim_start();
            continue;
        }
        let Some(r) = rest.strip_prefix('(') else {
            return Err(bad(format!("expected `(` or `none` at `{}`", shown(rest))));
        };
        let (inside, after) = r.split_once(')').ok_or_else(|| bad("unclosed `(`".into()))?;
        let comps: Vec<f64> = inside
            .split(',')
            .map(|t| {
                let t = t.trim();
                match t.parse::<f64>() {
                    Ok(x) if x.is_finite() => Ok(x),
                    Ok(_) => Err(bad(format!("component `{}` is not a finite number", shown(t)))),
                    Err(_) => Err(bad(format!("`{}` is not a number", shown(t)))),
                }
            })
            .collect::<Result<_, _>>()?;
        let &[x, y, z] = comps.as_slice() else {
            return Err(FormatError::unsupported(
                F,
                "space dimension",
                format!("{} (line {}); only 3-D space is read", comps.len(), f.line),
            ));
        };
        out.push(Some([x, y, z]));
        rest = after.trim_start();
    }
    if out.len() != dimension {
        return Err(bad(format!("{} vectors for dimension {dimension}", out.len())));
    }
    Ok(out)
}

enum Sources {
    /// Data after the header, from this offset.
    Attached(usize),
    /// Detached data files, in order.
    Files(Vec<String>),
}

fn data_sources(header: &Header<'_>, count: usize) -> Result<Sources, FormatError> {
    let Some(f) = header.get_any(&["data file", "datafile"]) else {
        return header.data_start.map(Sources::Attached).ok_or_else(|| {
            FormatError::inconsistent(F, "no `data file` field and no data after a blank line ending the header")
        });
    };
    let value = f.value.trim();
    let tokens: Vec<&str> = value.split_whitespace().collect();
    let field = |m: String| FormatError::field(F, f.line, "data file", m);
    if tokens.first().is_some_and(|t| t.eq_ignore_ascii_case("list")) {
        if header.list.is_empty() {
            return Err(field("`LIST` is not followed by any file names".into()));
        }
        if header.list.len() > MAX_FILES.min(count) {
            return Err(field(format!("{} files listed, more than allowed", header.list.len())));
        }
        return Ok(Sources::Files(header.list.clone()));
    }
    if let [pattern, min, max, step, ..] = tokens.as_slice() {
        if pattern.contains('%') {
            let num = |t: &str| t.parse::<i64>().map_err(|_| field(format!("`{}` is not an integer", shown(t))));
            let (min, max, step) = (num(min)?, num(max)?, num(step)?);
            // i128: no difference, quotient or product of i64 values overflows it.
            let (lo, hi, st) = (i128::from(min), i128::from(max), i128::from(step));
            let span = hi.saturating_sub(lo);
            if step == 0 || span.signum().saturating_mul(st.signum()) < 0 {
                return Err(field(format!("range {min}..{max} step {step} is empty or endless")));
            }
            let n = span.checked_div(st).unwrap_or(i128::MAX).saturating_add(1);
            let allowed = MAX_FILES.min(count);
            let n = usize::try_from(n)
                .ok()
                .filter(|&n| n <= allowed)
                .ok_or_else(|| field(format!("pattern names {n} files, more than the {allowed} allowed")))?;
            let mut names = Vec::with_capacity(n);
            let mut index = lo;
            for _ in 0..n {
                let i = i64::try_from(index).map_err(|_| field(format!("file index {index} overflows")))?;
                let name = format_index(pattern, i)
                    .ok_or_else(|| field(format!("`{}` needs exactly one %d", shown(pattern))))?;
                names.push(name);
                index = index.saturating_add(st);
            }
            return Ok(Sources::Files(names));
        }
    }
    Ok(Sources::Files(vec![value.to_owned()]))
}

/// Expands the single `%d`/`%i`/`%u` conversion (with optional `0` flag and width) in `fmt`.
fn format_index(fmt: &str, i: i64) -> Option<String> {
    let mut out = String::new();
    let mut done = false;
    let mut chars = fmt.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '%' {
            out.push(c);
            continue;
        }
        if chars.peek() == Some(&'%') {
            chars.next();
            out.push('%');
            continue;
        }
        let zero = chars.peek() == Some(&'0');
        if zero {
            chars.next();
        }
        let mut width = 0usize;
        while let Some(d) = chars.peek().and_then(|c| c.to_digit(10)) {
            width = width.checked_mul(10)?.checked_add(d as usize)?;
            chars.next();
        }
        if done || width > 32 || !matches!(chars.next(), Some('d' | 'i' | 'u')) {
            return None;
        }
        if zero {
            out.push_str(&format!("{i:0width$}"));
        } else {
            out.push_str(&format!("{i:width$}"));
        }
        done = true;
    }
    done.then_some(out)
}

fn skip_lines<'d>(raw: &'d [u8], n: usize, what: &str) -> Result<&'d [u8], FormatError> {
    let mut rest = raw;
    for k in 0..n {
        rest = rest
            .iter()
            .position(|&b| b == b'\n')
            .and_then(|nl| rest.get(nl.saturating_add(1)..))
            .ok_or_else(|| FormatError::inconsistent(F, format!("{what}: `line skip: {n}` but only {k} lines")))?;
    }
    Ok(rest)
}

/// The `share` raw bytes of one uncompressed source after `byte skip` (`None` = `-1`: the end).
fn raw_slice<'d>(
    raw: &'d [u8],
    byte_skip: Option<usize>,
    share: usize,
    what: &str,
    notes: &mut Vec<String>,
) -> Result<&'d [u8], FormatError> {
    match byte_skip {
        None => raw
            .len()
            .checked_sub(share)
            .and_then(|start| raw.get(start..))
            .ok_or_else(|| FormatError::truncated(F, what, share, raw.len())),
        Some(skip) => {
            let rest = raw
                .get(skip..)
                .ok_or_else(|| FormatError::truncated(F, format!("{what} (byte skip {skip})"), skip, raw.len()))?;
            let data = rest.get(..share).ok_or_else(|| FormatError::truncated(F, what, share, rest.len()))?;
            trailing_note(rest.len().saturating_sub(share), what, notes);
            Ok(data)
        }
    }
}

/// How each data source (attached data or one data file) holds its share of the voxels.
struct DataLayout {
    encoding: Encoding,
    ty: ScalarType,
    line_skip: usize,
    /// `None` is `byte skip: -1` (raw only): the data is the last bytes.
    byte_skip: Option<usize>,
    /// Bytes and voxels per source.
    share: usize,
    share_count: usize,
}

impl DataLayout {
    /// One source's share of the data, in the file's byte order (ascii is re-encoded
    /// little-endian); raw data is borrowed, not copied.
    fn extract<'d>(
        &self,
        raw: &'d [u8],
        what: &str,
        notes: &mut Vec<String>,
        budget: &Inflation,
    ) -> Result<Cow<'d, [u8]>, FormatError> {
        let raw = skip_lines(raw, self.line_skip, what)?;
        let skip = self.byte_skip.unwrap_or(0);
        let text = || raw.get(skip..).unwrap_or_default();
        Ok(match self.encoding {
            Encoding::Raw => Cow::Borrowed(raw_slice(raw, self.byte_skip, self.share, what, notes)?),
            Encoding::Gzip => Cow::Owned(compress::gunzip_exact(F, raw, skip, self.share, what, notes, budget)?),
            Encoding::Ascii => Cow::Owned(convert::parse_ascii(F, text(), self.ty, self.share_count, notes)?),
            Encoding::Hex => Cow::Owned(hex(text(), self.share, what)?),
        })
    }
}

fn hex(text: &[u8], n: usize, what: &str) -> Result<Vec<u8>, FormatError> {
    let digits = text.iter().filter(|b| !b.is_ascii_whitespace());
    let need = n.saturating_mul(2);
    if text.len() < need {
        return Err(FormatError::truncated(F, format!("{what} (hex digits)"), need, text.len()));
    }
    let mut out = Vec::with_capacity(n);
    let mut hi = None;
    for &b in digits {
        let v = (b as char)
            .to_digit(16)
            .ok_or_else(|| FormatError::inconsistent(F, format!("{what}: `{}` is not a hex digit", b as char)))?;
        match hi.take() {
            None => hi = Some(v),
            Some(h) => {
                out.push(u8::try_from(h.saturating_mul(16).saturating_add(v)).unwrap_or(u8::MAX));
                if out.len() == n {
                    return Ok(out);
                }
            }
        }
    }
    Err(FormatError::truncated(F, format!("{what} (hex)"), n, out.len()))
}

fn numbers(f: &Field<'_>, name: &str) -> Result<Vec<u64>, FormatError> {
    f.value
        .split_whitespace()
        .map(|t| {
            t.parse::<u64>().map_err(|_| {
                FormatError::field(F, f.line, name, format!("`{}` is not a non-negative integer", shown(t)))
            })
        })
        .collect()
}

fn parse_num<T: std::str::FromStr>(f: &Field<'_>, name: &str) -> Result<T, FormatError> {
    f.value
        .trim()
        .parse()
        .map_err(|_| FormatError::field(F, f.line, name, format!("`{}` is not a valid number", shown(f.value.trim()))))
}

/// `s` for an error message: at most 40 characters, control characters escaped.
fn shown(s: &str) -> String {
    crate::error::shown(s)
}

#[cfg(test)]
mod tests {
    use super::format_index;

    #[test]
    fn format_index_expands_one_integer_conversion() {
        assert_eq!(format_index("s%03d.raw", 7).as_deref(), Some("s007.raw"));
        assert_eq!(format_index("s%d.raw", 12).as_deref(), Some("s12.raw"));
        assert_eq!(format_index("s%3i", 5).as_deref(), Some("s  5"));
        assert_eq!(format_index("100%%_%u", 1).as_deref(), Some("100%_1"));
        assert_eq!(format_index("none.raw", 1), None);
        assert_eq!(format_index("%d_%d", 1), None);
        assert_eq!(format_index("%s", 1), None);
        assert_eq!(format_index("%099d", 1), None);
    }
}
