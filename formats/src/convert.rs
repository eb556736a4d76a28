//! Scalar types, byte order, size checks, and the one place where stored bytes become voxels.
//!
//! # Type policy
//! [`voxcast_core::VoxelData`] holds `u8`, `u16` or `f32`; every other stored type converts:
//!
//! | stored | becomes |
//! |---|---|
//! | `uint8` | `U8` |
//! | `int8` | `U8` when every voxel is `>= 0`, else `F32` (exact) |
//! | `uint16` | `U16` |
//! | `int16` | `U16` when every voxel is `>= 0`, else `F32` (exact; no shifting, values are kept) |
//! | `int32`, `uint32`, `int64`, `uint64` | `F32` (exact up to 2^24; a note counts rounded voxels) |
//! | `float` | `F32`; NaN or infinity is an error |
//! | `double` | `F32`; NaN, infinity or overflow past `f32::MAX` is an error |
//! | any type with a scale (NIfTI `scl_slope`/`scl_inter`) | `F32` of `raw * slope + inter` |
//!
//! Every conversion that changes the type adds a note to [`crate::Loaded::notes`].

use voxcast_core::{Volume, VolumeError, VoxelData};

use crate::error::widen;
use crate::{Format, FormatError};

/// The most voxels any parser accepts (2^31). Dims are checked against it with overflow-checked
/// multiplication before anything is allocated.
pub const MAX_VOXELS: usize = 1 << 31;

/// An element type as stored in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ScalarType {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl ScalarType {
    /// Bytes per element.
    #[must_use]
    pub const fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 => 8,
        }
    }

    /// The conventional name: `int8`, `uint8`, `int16`, … `float`, `double`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::I8 => "int8",
            Self::U8 => "uint8",
            Self::I16 => "int16",
            Self::U16 => "uint16",
            Self::I32 => "int32",
            Self::U32 => "uint32",
            Self::I64 => "int64",
            Self::U64 => "uint64",
            Self::F32 => "float",
            Self::F64 => "double",
        }
    }

    /// Parses the names used by [`ScalarType::name`] plus the Rust spellings (`u8`, `i16`, `f32`,
    /// …); used for raw file names such as `neghip_66x66x66_uint8.raw`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name.to_ascii_lowercase().as_str() {
            "int8" | "i8" => Self::I8,
            "uint8" | "u8" => Self::U8,
            "int16" | "i16" => Self::I16,
            "uint16" | "u16" => Self::U16,
            "int32" | "i32" => Self::I32,
            "uint32" | "u32" => Self::U32,
            "int64" | "i64" => Self::I64,
            "uint64" | "u64" => Self::U64,
            "float" | "float32" | "f32" => Self::F32,
            "double" | "float64" | "f64" => Self::F64,
            _ => return None,
        })
    }
}

/// Byte order of multi-byte elements.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Endian {
    #[default]
    Little,
    Big,
}

/// Bytes needed for `count` elements of `ty`, overflow-checked.
pub(crate) fn byte_len(format: Format, count: usize, ty: ScalarType) -> Result<usize, FormatError> {
    count.checked_mul(ty.size()).ok_or_else(|| FormatError::TooLarge {
        format,
        dims: Vec::new(),
        what: format!("{count} voxels of {}", ty.name()),
        needed: None,
        limit: u64::MAX,
        unit: "bytes",
        limit_name: "address space",
    })
}

/// Builds the [`Volume`], mapping its errors into [`FormatError`].
pub(crate) fn make_volume(
    format: Format,
    dims: [usize; 3],
    spacing: [f32; 3],
    data: VoxelData,
) -> Result<Volume, FormatError> {
    Volume::new(dims, spacing, data).map_err(|source| match source {
        VolumeError::NonFinite { index, value } => FormatError::NonFinite { format, index, value: f64::from(value) },
        VolumeError::TooLarge(d) => {
            let dims: Vec<u64> = d.iter().map(|&x| widen(x)).collect();
            FormatError::TooLarge {
                format,
                what: format!("dims {dims:?}"),
                dims,
                needed: None,
                limit: widen(MAX_VOXELS),
                unit: "voxels",
                limit_name: "voxel limit of the renderer",
            }
        }
        source => FormatError::Volume { format, source },
    })
}

/// One stored element type that can be read from bytes.
trait Element: Copy {
    const SIZE: usize;
    fn read(bytes: &[u8], endian: Endian) -> Self;
    fn to_f64(self) -> f64;
}

macro_rules! element {
    ($($t:ty),*) => {$(
        impl Element for $t {
            const SIZE: usize = std::mem::size_of::<$t>();
            #[inline]
            fn read(bytes: &[u8], endian: Endian) -> Self {
                let mut a = [0u8; std::mem::size_of::<$t>()];
                a.copy_from_slice(bytes);
                match endian {
                    Endian::Little => <$t>::from_le_bytes(a),
                    Endian::Big => <$t>::from_be_bytes(a),
                }
            }
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
        }
    )*};
}
element!(i8, u8, i16, u16, i32, u32, i64, u64, f32, f64);

fn values<T: Element>(bytes: &[u8], endian: Endian) -> impl Iterator<Item = T> + '_ {
    bytes.chunks_exact(T::SIZE).map(move |c| T::read(c, endian))
}

/// Decodes the first `count` elements of `bytes` per the type policy of this module.
///
/// The caller has checked that `bytes` holds at least `count` elements; fewer is reported as
/// truncation rather than a panic all the same.
pub(crate) fn decode(
    format: Format,
    bytes: &[u8],
    ty: ScalarType,
    endian: Endian,
    count: usize,
    notes: &mut Vec<String>,
) -> Result<VoxelData, FormatError> {
    let bytes = exact(format, bytes, ty, count)?;
    Ok(match ty {
        ScalarType::U8 => VoxelData::U8(bytes.to_vec()),
        ScalarType::I8 => {
            if values::<i8>(bytes, endian).all(|v| v >= 0) {
                notes.push("int8 voxels are all >= 0: stored as u8".into());
                VoxelData::U8(bytes.to_vec())
            } else {
                notes.push("int8 has negative voxels: stored as f32".into());
                VoxelData::F32(values::<i8>(bytes, endian).map(f32::from).collect())
            }
        }
        ScalarType::U16 => VoxelData::U16(values::<u16>(bytes, endian).collect()),
        ScalarType::I16 => {
            if values::<i16>(bytes, endian).all(|v| v >= 0) {
                notes.push("int16 voxels are all >= 0: stored as u16".into());
                VoxelData::U16(values::<i16>(bytes, endian).map(|v| v.unsigned_abs()).collect())
            } else {
                notes.push("int16 has negative voxels: stored as f32 (exact)".into());
                VoxelData::F32(values::<i16>(bytes, endian).map(f32::from).collect())
            }
        }
        ScalarType::I32 => wide_to_f32(values::<i32>(bytes, endian), ty, count, notes),
        ScalarType::U32 => wide_to_f32(values::<u32>(bytes, endian), ty, count, notes),
        ScalarType::I64 => wide_to_f32(values::<i64>(bytes, endian), ty, count, notes),
        ScalarType::U64 => wide_to_f32(values::<u64>(bytes, endian), ty, count, notes),
        ScalarType::F32 => VoxelData::F32(finite(format, values::<f32>(bytes, endian).map(f64::from), count)?),
        ScalarType::F64 => {
            notes.push("double converted to f32".into());
            VoxelData::F32(finite(format, values::<f64>(bytes, endian), count)?)
        }
    })
}

/// Decodes `count` elements and applies `raw * slope + inter` (`scale = (slope, inter)`),
/// always giving `F32`.
pub(crate) fn decode_scaled(
    format: Format,
    bytes: &[u8],
    ty: ScalarType,
    endian: Endian,
    count: usize,
    (slope, inter): (f64, f64),
    notes: &mut Vec<String>,
) -> Result<VoxelData, FormatError> {
    let bytes = exact(format, bytes, ty, count)?;
    notes.push(format!("{} scaled by slope {slope} and intercept {inter}: stored as f32", ty.name()));
    fn scaled<T: Element>(b: &[u8], e: Endian, s: f64, i: f64) -> impl Iterator<Item = f64> + '_ {
        values::<T>(b, e).map(move |v| v.to_f64() * s + i)
    }
    let v = match ty {
        ScalarType::I8 => finite(format, scaled::<i8>(bytes, endian, slope, inter), count)?,
        ScalarType::U8 => finite(format, scaled::<u8>(bytes, endian, slope, inter), count)?,
        ScalarType::I16 => finite(format, scaled::<i16>(bytes, endian, slope, inter), count)?,
        ScalarType::U16 => finite(format, scaled::<u16>(bytes, endian, slope, inter), count)?,
        ScalarType::I32 => finite(format, scaled::<i32>(bytes, endian, slope, inter), count)?,
        ScalarType::U32 => finite(format, scaled::<u32>(bytes, endian, slope, inter), count)?,
        ScalarType::I64 => finite(format, scaled::<i64>(bytes, endian, slope, inter), count)?,
        ScalarType::U64 => finite(format, scaled::<u64>(bytes, endian, slope, inter), count)?,
        ScalarType::F32 => finite(format, scaled::<f32>(bytes, endian, slope, inter), count)?,
        ScalarType::F64 => finite(format, scaled::<f64>(bytes, endian, slope, inter), count)?,
    };
    Ok(VoxelData::F32(v))
}

fn exact(format: Format, bytes: &[u8], ty: ScalarType, count: usize) -> Result<&[u8], FormatError> {
    let need = byte_len(format, count, ty)?;
    bytes.get(..need).ok_or_else(|| FormatError::truncated(format, "voxel data", need, bytes.len()))
}

/// Integers wider than 16 bits become `f32`; counts the voxels that round.
fn wide_to_f32<T: Element>(
    it: impl Iterator<Item = T>,
    ty: ScalarType,
    count: usize,
    notes: &mut Vec<String>,
) -> VoxelData {
    const EXACT: f64 = 16_777_216.0; // 2^24
    let mut rounded = 0usize;
    let mut out = Vec::with_capacity(count);
    for v in it {
        let x = v.to_f64();
        if x.abs() > EXACT {
            rounded = rounded.saturating_add(1);
        }
        out.push(x as f32);
    }
    if rounded == 0 {
        notes.push(format!("{} converted to f32 (exact)", ty.name()));
    } else {
        notes.push(format!("{} converted to f32; {rounded} voxels beyond 2^24 were rounded", ty.name()));
    }
    VoxelData::F32(out)
}

/// Collects values as `f32`, failing on the first NaN, infinity or `f32` overflow.
fn finite(format: Format, it: impl Iterator<Item = f64>, count: usize) -> Result<Vec<f32>, FormatError> {
    let mut out = Vec::with_capacity(count);
    for (index, x) in it.enumerate() {
        let y = x as f32;
        if !y.is_finite() {
            return Err(FormatError::NonFinite { format, index, value: x });
        }
        out.push(y);
    }
    Ok(out)
}

/// Parses `count` whitespace- or comma-separated numbers of type `ty` from ASCII `text` into
/// little-endian bytes, ready for [`decode`]. Extra values after `count` are ignored with a note.
pub(crate) fn parse_ascii(
    format: Format,
    text: &[u8],
    ty: ScalarType,
    count: usize,
    notes: &mut Vec<String>,
) -> Result<Vec<u8>, FormatError> {
    // Each value takes at least one digit and one separator: reject before allocating.
    let min_len = count.saturating_mul(2).saturating_sub(1);
    if text.len() < min_len {
        return Err(FormatError::truncated(
            format,
            format!("ascii data (at least {min_len} bytes for {count} values)"),
            min_len,
            text.len(),
        ));
    }
    let mut out = Vec::with_capacity(byte_len(format, count, ty)?);
    let mut tokens = text.split(|b| b.is_ascii_whitespace() || *b == b',').filter(|t| !t.is_empty());
    for index in 0..count {
        let Some(tok) = tokens.next() else {
            return Err(FormatError::inconsistent(format, format!("ascii data has {index} values, expected {count}")));
        };
        let s = std::str::from_utf8(tok).unwrap_or("");
        let bad = || {
            FormatError::inconsistent(
                format,
                format!("ascii value {index} `{}` is not a valid {}", String::from_utf8_lossy(tok), ty.name()),
            )
        };
        match ty {
            ScalarType::F32 => {
                let x: f64 = s.parse().map_err(|_| bad())?;
                out.extend_from_slice(&(x as f32).to_le_bytes());
            }
            ScalarType::F64 => out.extend_from_slice(&s.parse::<f64>().map_err(|_| bad())?.to_le_bytes()),
            ScalarType::U64 => out.extend_from_slice(&parse_int::<u64>(s).ok_or_else(bad)?.to_le_bytes()),
            _ => {
                let v = parse_int::<i64>(s).ok_or_else(bad)?;
                match ty {
                    ScalarType::I8 => out.extend_from_slice(&i8::try_from(v).map_err(|_| bad())?.to_le_bytes()),
                    ScalarType::U8 => out.extend_from_slice(&u8::try_from(v).map_err(|_| bad())?.to_le_bytes()),
                    ScalarType::I16 => out.extend_from_slice(&i16::try_from(v).map_err(|_| bad())?.to_le_bytes()),
                    ScalarType::U16 => out.extend_from_slice(&u16::try_from(v).map_err(|_| bad())?.to_le_bytes()),
                    ScalarType::I32 => out.extend_from_slice(&i32::try_from(v).map_err(|_| bad())?.to_le_bytes()),
                    ScalarType::U32 => out.extend_from_slice(&u32::try_from(v).map_err(|_| bad())?.to_le_bytes()),
                    _ => out.extend_from_slice(&v.to_le_bytes()),
                }
            }
        }
    }
    if tokens.next().is_some() {
        notes.push(format!("values after the first {count} in the ascii data were ignored"));
    }
    Ok(out)
}

/// An integer, also written as an integral float such as `3.0` or `1e2`.
fn parse_int<T: TryFrom<i64> + std::str::FromStr>(s: &str) -> Option<T> {
    if let Ok(v) = s.parse::<T>() {
        return Some(v);
    }
    let x: f64 = s.parse().ok()?;
    let i = x as i64;
    let exact = x.fract() == 0.0 && (i as f64) == x;
    if exact { T::try_from(i).ok() } else { None }
}
