//! NumPy `.npy` arrays and `.npz` archives of them.

use std::io::Cursor;

use crate::compress::{self, Inflate, trailing_note};
use crate::convert::{self, Endian, ScalarType};
use crate::error::shown;
use crate::geometry;
use crate::limits::{Declared, Limits};
use crate::{Format, FormatError, Loaded};

const MAGIC: &[u8] = b"\x93NUMPY";
const MAX_HEADER: usize = 1 << 20;

struct NpyHeader {
    ty: ScalarType,
    endian: Endian,
    is_bool: bool,
    dims: [usize; 3],
    count: usize,
    /// Stored bytes of the array.
    bytes: usize,
}

/// Parses a `.npy` file.
///
/// # Accepted
/// - `.npy` format versions 1, 2 and 3; a header dict with `descr`, `fortran_order`, `shape`.
/// - `descr` `<`/`>`/`|`/`=` (native is taken as little-endian) with `u1`, `i1`, `b1` (bool,
///   read as uint8), `u2`, `i2`, `u4`, `i4`, `u8`, `i8`, `f4`, `f8`.
/// - 3-D `shape`: C order `(z, y, x)` (x fastest) or, with `fortran_order: True`, `(x, y, z)`.
/// - `.npz`: a zip (stored or deflated entries, via the `zip` crate with only its pure-Rust
///   deflate); the first `.npy` entry is read, with a note naming it when there are others.
///   Inflation is bounded by what the entry's `.npy` header implies.
/// - No spacing is stored: spacing is 1 with a note.
///
/// # Rejected
/// A bad magic, unknown versions, structured, string, object, complex, half-float or datetime
/// dtypes, other dimensionalities, headers over 1 MiB, truncated or over-long data, zips without
/// a `.npy` entry or with other compression methods, and non-finite float voxels.
pub fn parse_npy(bytes: &[u8]) -> Result<Loaded, FormatError> {
    parse(bytes, &Limits::default())
}

/// [`parse_npy`] within `limits`.
pub(crate) fn parse(bytes: &[u8], limits: &Limits) -> Result<Loaded, FormatError> {
    let f = Format::Npy;
    let (prefix, header_len) = preamble(f, bytes)?;
    // Both are small (a preamble of 10 or 12 bytes, a header of at most MAX_HEADER).
    let start = prefix.saturating_add(header_len);
    let text = bytes.get(prefix..start).ok_or_else(|| FormatError::truncated(f, "header", start, bytes.len()))?;
    let h = dict(f, text, limits)?;
    let n = h.bytes;
    let rest = bytes.get(start..).unwrap_or_default();
    if rest.len() < n {
        return Err(FormatError::truncated(f, "array data", n, rest.len()));
    }
    if rest.len() > n {
        return Err(FormatError::inconsistent(f, format!("{} bytes of data, the shape implies {n}", rest.len())));
    }
    build(f, &h, rest, Vec::new())
}

/// Parses a `.npz` archive: the first `.npy` entry.
pub fn parse_npz(bytes: &[u8]) -> Result<Loaded, FormatError> {
    parse_archive(bytes, &Limits::default())
}

/// [`parse_npz`] within `limits`.
pub(crate) fn parse_archive(bytes: &[u8], limits: &Limits) -> Result<Loaded, FormatError> {
    let f = Format::Npz;
    if !bytes.starts_with(b"PK") {
        return Err(FormatError::BadMagic { format: f, detail: "no zip signature `PK`".into() });
    }
    let zip_err = |e: zip::result::ZipError| match e {
        zip::result::ZipError::UnsupportedArchive(m) => FormatError::unsupported(f, "zip feature", m.to_string()),
        e => FormatError::Decompress { format: f, codec: "zip", detail: e.to_string() },
    };
    let mut archive = zip::ZipArchive::new(Cursor::new(bytes)).map_err(zip_err)?;
    let names: Vec<String> = archive.file_names().filter(|n| n.ends_with(".npy")).map(str::to_owned).collect();
    // `file_names` is unordered: pick by archive index for a stable "first".
    let mut first = None;
    for i in 0..archive.len() {
        let entry = archive.by_index_raw(i).map_err(zip_err)?;
        if entry.name().ends_with(".npy") {
            first = Some((i, entry.name().to_owned()));
            break;
        }
    }
    let Some((index, name)) = first else {
        return Err(FormatError::inconsistent(f, "the archive has no `.npy` entry"));
    };
    let mut notes = Vec::new();
    if names.len() > 1 {
        notes.push(format!("archive has {} arrays: read `{name}`", names.len()));
    }
    let entry = archive.by_index(index).map_err(zip_err)?;
    // The entry's stated compressed size is the archive's word: never more than the archive.
    let compressed = usize::try_from(entry.compressed_size()).unwrap_or(usize::MAX).min(bytes.len());
    let mut z: Inflate<_> = compress::wrap(f, "zip", compressed, entry, &limits.inflation);
    let mut pre = z.read_exact_vec(10, "npy preamble")?;
    if pre.get(6).is_some_and(|&major| major >= 2) {
        pre.extend(z.read_exact_vec(2, "npy preamble")?);
    }
    let (prefix, header_len) = preamble(f, &pre)?;
    debug_assert_eq!(prefix, pre.len());
    let text = z.read_exact_vec(header_len, "npy header")?;
    let h = dict(f, &text, limits)?;
    let data = z.read_exact_vec(h.bytes, "array data")?;
    trailing_note(z.finish()?, "array data", &mut notes);
    let mut loaded = build(f, &h, &data, notes)?;
    loaded.name = name.trim_end_matches(".npy").to_owned();
    Ok(loaded)
}

fn build(f: Format, h: &NpyHeader, data: &[u8], mut notes: Vec<String>) -> Result<Loaded, FormatError> {
    if h.is_bool {
        if let Some((i, b)) = data.iter().take(h.count).enumerate().find(|(_, b)| **b > 1) {
            return Err(FormatError::inconsistent(f, format!("bool voxel {i} is {b}, not 0 or 1")));
        }
        notes.push("bool array read as uint8 0/1".into());
    }
    let spacing = geometry::spacing(f, "spacing", 0, [None; 3], &mut notes)?;
    let voxels = convert::decode(f, data, h.ty, h.endian, h.count, &mut notes)?;
    let volume = convert::make_volume(f, h.dims, spacing, voxels)?;
    Ok(Loaded { volume, name: String::new(), format: f, source_type: h.ty, notes, modality: None, frames: 1 })
}

/// Checks the magic and version; returns the preamble length and the header length.
fn preamble(f: Format, b: &[u8]) -> Result<(usize, usize), FormatError> {
    if !b.starts_with(MAGIC) {
        return Err(FormatError::BadMagic { format: f, detail: "no `\\x93NUMPY` magic".into() });
    }
    let short = || FormatError::truncated(f, "npy preamble", 12, b.len());
    let major = *b.get(6).ok_or_else(short)?;
    let (prefix, len) = match major {
        1 => (10, usize::from(u16::from_le_bytes([*b.get(8).ok_or_else(short)?, *b.get(9).ok_or_else(short)?]))),
        2 | 3 => {
            let &[a, b1, c, d] = b.get(8..12).ok_or_else(short)? else {
                return Err(short());
            };
            (12, usize::try_from(u32::from_le_bytes([a, b1, c, d])).unwrap_or(usize::MAX))
        }
        v => return Err(FormatError::unsupported(f, "npy version", v.to_string())),
    };
    if len > MAX_HEADER {
        return Err(FormatError::field(
            f,
            0,
            "header length",
            format!("{len} bytes is more than the {MAX_HEADER} allowed"),
        ));
    }
    Ok((prefix, len))
}

/// Parses the header dict, e.g. `{'descr': '<i2', 'fortran_order': False, 'shape': (256, 128, 128), }`.
fn dict(f: Format, text: &[u8], limits: &Limits) -> Result<NpyHeader, FormatError> {
    let text = std::str::from_utf8(text).map_err(|_| FormatError::field(f, 0, "header", "not text"))?;
    let value_of = |key: &'static str| -> Result<&str, FormatError> {
        let quoted = [format!("'{key}'"), format!("\"{key}\"")];
        let rest = quoted
            .iter()
            .find_map(|q| text.split_once(q.as_str()).map(|(_, rest)| rest))
            .ok_or(FormatError::MissingField { format: f, field: key })?;
        let (_, value) = rest.split_once(':').ok_or_else(|| FormatError::field(f, 0, key, "no `:` after the key"))?;
        Ok(value.trim_start())
    };

    let descr = value_of("descr")?;
    let mut chars = descr.chars();
    let quote = chars.next().filter(|c| *c == '\'' || *c == '"').ok_or_else(|| {
        FormatError::unsupported(f, "dtype", format!("`{}` (structured dtypes are not read)", shown(descr)))
    })?;
    let inner = chars.as_str();
    let descr = inner.split_once(quote).map_or(inner, |(d, _)| d);
    let mut chars = descr.chars();
    let order = chars.next();
    let code = chars.as_str();
    let endian = match order {
        Some('<' | '|' | '=') => Endian::Little,
        Some('>') => Endian::Big,
        _ => return Err(FormatError::unsupported(f, "dtype", shown(descr))),
    };
    let (ty, is_bool) = match code {
        "u1" => (ScalarType::U8, false),
        "b1" => (ScalarType::U8, true),
        "i1" => (ScalarType::I8, false),
        "u2" => (ScalarType::U16, false),
        "i2" => (ScalarType::I16, false),
        "u4" => (ScalarType::U32, false),
        "i4" => (ScalarType::I32, false),
        "u8" => (ScalarType::U64, false),
        "i8" => (ScalarType::I64, false),
        "f4" => (ScalarType::F32, false),
        "f8" => (ScalarType::F64, false),
        _ => return Err(FormatError::unsupported(f, "dtype", shown(descr))),
    };

    let fortran = value_of("fortran_order")?;
    let fortran = if fortran.starts_with("True") {
        true
    } else if fortran.starts_with("False") {
        false
    } else {
        return Err(FormatError::field(f, 0, "fortran_order", "expected True or False"));
    };

    let shape = value_of("shape")?;
    let inner = shape
        .strip_prefix('(')
        .and_then(|s| s.split_once(')').map(|(inner, _)| inner))
        .ok_or_else(|| FormatError::field(f, 0, "shape", "expected a tuple"))?;
    let shape: Vec<u64> = inner
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.trim_end_matches('L')
                .parse::<u64>()
                .map_err(|_| FormatError::field(f, 0, "shape", format!("`{}` is not a size", shown(t))))
        })
        .collect::<Result<_, _>>()?;
    let &[s0, s1, s2] = shape.as_slice() else {
        return Err(FormatError::unsupported(f, "shape", format!("{shape:?}: only 3-D arrays are read")));
    };
    let Declared { count, bytes } = limits.declare(f, &shape, ty)?;
    let d = if fortran { [s0, s1, s2] } else { [s2, s1, s0] };
    // Each is at most the count, which fits in usize.
    Ok(NpyHeader { ty, endian, is_bool, dims: d.map(|x| usize::try_from(x).unwrap_or(usize::MAX)), count, bytes })
}
