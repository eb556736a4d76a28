//! A Zarr array's metadata, from version 2 (`.zarray`) or version 3 (`zarr.json`), reduced to what
//! reading it needs: its shape, chunk grid, element type, fill value, chunk key encoding and the
//! chain of codecs a chunk went through.

use serde_json::Value;

use crate::convert::{Endian, ScalarType};
use crate::error::shown;
use crate::{Format, FormatError};

const F: Format = Format::Zarr;

/// Most dimensions an array may have (NGFF images have at most 5: t, c, z, y, x).
pub(crate) const MAX_DIMS: usize = 8;
/// Deepest nesting of sharding codecs.
const MAX_NESTING: usize = 4;

/// An array's element type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct DType {
    pub scalar: ScalarType,
    /// `bool` elements (read as `uint8` 0/1).
    pub boolean: bool,
}

impl DType {
    pub(crate) const fn size(self) -> usize {
        self.scalar.size()
    }
}

/// One codec of a chain, in the order the writer applied them.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Codec {
    /// Array to array: the chunk's axes were permuted, `order[i]` is the source axis of axis `i`.
    Transpose(Vec<usize>),
    /// Array to bytes: elements in this byte order.
    Bytes(Endian),
    /// Array to bytes: inner chunks with an index (`sharding_indexed`).
    Sharding(Box<Sharding>),
    /// Bytes to bytes.
    Gzip,
    Zlib,
    Zstd,
    Blosc,
    /// numcodecs' `lz4`: an LZ4 block after its decoded length (4 bytes, little-endian).
    Lz4,
    /// A CRC-32C of the bytes, appended (4 bytes, little-endian).
    Crc32c,
}

/// The configuration of a `sharding_indexed` codec.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Sharding {
    pub inner_chunks: Vec<u64>,
    pub codecs: Vec<Codec>,
    pub index_codecs: Vec<Codec>,
    pub index_at_end: bool,
}

/// How a chunk's grid indices become its key below the array's path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct KeyEncoding {
    /// `c` for version 3's default encoding, nothing for version 2's.
    pub prefix: Option<&'static str>,
    pub separator: char,
}

impl KeyEncoding {
    /// The key of the chunk at grid `indices`.
    pub(crate) fn key(&self, indices: &[u64]) -> String {
        let sep = self.separator.to_string();
        let joined = if indices.is_empty() {
            "0".to_owned()
        } else {
            indices.iter().map(u64::to_string).collect::<Vec<_>>().join(&sep)
        };
        match self.prefix {
            Some(p) if indices.is_empty() => p.to_owned(),
            Some(p) => format!("{p}{sep}{joined}"),
            None => joined,
        }
    }
}

/// What reading an array needs to know.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ArrayMeta {
    pub zarr_format: u8,
    pub shape: Vec<u64>,
    /// The chunk grid's chunk shape (for a sharded array: the shard's).
    pub chunks: Vec<u64>,
    pub dtype: DType,
    /// One element of the fill value, little-endian.
    pub fill: Vec<u8>,
    pub key: KeyEncoding,
    pub codecs: Vec<Codec>,
    /// Version 3's `dimension_names`, when given.
    pub dimension_names: Option<Vec<Option<String>>>,
}

/// Parses `.zarray` (version 2). `path` names the array in messages.
pub(crate) fn parse_v2(bytes: &[u8], path: &str) -> Result<ArrayMeta, FormatError> {
    let v = json(bytes, &format!("{path}/.zarray"))?;
    let field = |name: &str| v.get(name);
    match field("zarr_format").and_then(Value::as_u64) {
        Some(2) => {}
        other => return Err(bad(path, "zarr_format", format!("{other:?}, expected 2"))),
    }
    let shape = dims(path, "shape", field("shape"))?;
    let chunks = dims(path, "chunks", field("chunks"))?;
    same_rank(path, &shape, &chunks, "chunks")?;
    let (dtype, endian) = v2_dtype(path, field("dtype"))?;
    let fill = fill_value(path, field("fill_value").unwrap_or(&Value::Null), dtype)?;
    let order = field("order").and_then(Value::as_str).unwrap_or("C");
    let mut codecs = Vec::new();
    match order {
        "C" => {}
        // Fortran order: the chunk's axes reversed.
        "F" => codecs.push(Codec::Transpose((0..shape.len()).rev().collect())),
        other => return Err(bad(path, "order", format!("`{}`, expected \"C\" or \"F\"", shown(other)))),
    }
    codecs.push(Codec::Bytes(endian));
    match field("filters") {
        None | Some(Value::Null) => {}
        Some(Value::Array(a)) if a.is_empty() => {}
        Some(other) => {
            return Err(FormatError::unsupported(F, "Zarr filter", format!("{path}: filters {}", brief(other))));
        }
    }
    match field("compressor") {
        None | Some(Value::Null) => {}
        Some(c) => codecs.push(v2_compressor(path, c)?),
    }
    let separator = match field("dimension_separator").and_then(Value::as_str) {
        None | Some(".") => '.',
        Some("/") => '/',
        Some(other) => {
            return Err(bad(path, "dimension_separator", format!("`{}`, expected \".\" or \"/\"", shown(other))));
        }
    };
    Ok(ArrayMeta {
        zarr_format: 2,
        shape,
        chunks,
        dtype,
        fill,
        key: KeyEncoding { prefix: None, separator },
        codecs,
        dimension_names: None,
    })
}

/// Parses an array's `zarr.json` (version 3), already read as `v`.
pub(crate) fn parse_v3(v: &Value, path: &str) -> Result<ArrayMeta, FormatError> {
    let field = |name: &str| v.get(name);
    let shape = dims(path, "shape", field("shape"))?;
    let grid = field("chunk_grid").ok_or_else(|| missing(path, "chunk_grid"))?;
    let (grid_name, grid_conf) = named(path, "chunk_grid", grid)?;
    if grid_name != "regular" {
        return Err(FormatError::unsupported(F, "Zarr chunk grid", format!("{path}: `{}`", shown(&grid_name))));
    }
    let chunks = dims(path, "chunk_grid.configuration.chunk_shape", grid_conf.and_then(|c| c.get("chunk_shape")))?;
    same_rank(path, &shape, &chunks, "chunk_shape")?;
    let dtype = v3_dtype(path, field("data_type"))?;
    let fill = fill_value(path, field("fill_value").ok_or_else(|| missing(path, "fill_value"))?, dtype)?;
    let key = match field("chunk_key_encoding") {
        None => KeyEncoding { prefix: Some("c"), separator: '/' },
        Some(k) => {
            let (name, conf) = named(path, "chunk_key_encoding", k)?;
            let sep = conf.and_then(|c| c.get("separator")).and_then(Value::as_str);
            let (prefix, default) = match name.as_str() {
                "default" => (Some("c"), '/'),
                "v2" => (None, '.'),
                other => {
                    return Err(FormatError::unsupported(
                        F,
                        "Zarr chunk key encoding",
                        format!("{path}: `{}`", shown(other)),
                    ));
                }
            };
            let separator = match sep {
                None => default,
                Some("/") => '/',
                Some(".") => '.',
                Some(other) => {
                    return Err(bad(path, "chunk_key_encoding.separator", format!("`{}`", shown(other))));
                }
            };
            KeyEncoding { prefix, separator }
        }
    };
    let codecs = v3_codecs(path, "codecs", field("codecs"), shape.len(), 0)?;
    let dimension_names = match field("dimension_names") {
        None | Some(Value::Null) => None,
        Some(Value::Array(a)) if a.len() == shape.len() => {
            Some(a.iter().map(|n| n.as_str().map(str::to_owned)).collect())
        }
        Some(other) => {
            return Err(bad(path, "dimension_names", format!("{} for {} dimensions", brief(other), shape.len())));
        }
    };
    if let Some(Value::Array(ext)) = field("storage_transformers") {
        if !ext.is_empty() {
            return Err(FormatError::unsupported(
                F,
                "Zarr storage transformer",
                format!("{path}: {}", brief(&ext[..].into())),
            ));
        }
    }
    Ok(ArrayMeta { zarr_format: 3, shape, chunks, dtype, fill, key, codecs, dimension_names })
}

/// A JSON document, or an error naming `what`.
pub(crate) fn json(bytes: &[u8], what: &str) -> Result<Value, FormatError> {
    serde_json::from_slice(bytes).map_err(|e| FormatError::field(F, 0, what.to_owned(), format!("not valid JSON: {e}")))
}

fn bad(path: &str, field: &str, message: impl Into<String>) -> FormatError {
    FormatError::field(F, 0, format!("{path}: {field}"), message)
}

fn missing(path: &str, field: &str) -> FormatError {
    FormatError::field(F, 0, format!("{path}: {field}"), "required, but missing")
}

/// A value for a message: its JSON text, at most 60 characters.
fn brief(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 { format!("{}…", s.chars().take(60).collect::<String>()) } else { s }
}

fn dims(path: &str, field: &str, v: Option<&Value>) -> Result<Vec<u64>, FormatError> {
    let a = v.and_then(Value::as_array).ok_or_else(|| bad(path, field, "must be a list of integers"))?;
    if a.is_empty() || a.len() > MAX_DIMS {
        return Err(bad(path, field, format!("{} dimensions; 1 to {MAX_DIMS} are read", a.len())));
    }
    a.iter()
        .map(|d| d.as_u64().ok_or_else(|| bad(path, field, format!("{} is not a non-negative integer", brief(d)))))
        .collect()
}

fn same_rank(path: &str, shape: &[u64], chunks: &[u64], field: &str) -> Result<(), FormatError> {
    if shape.len() != chunks.len() {
        return Err(FormatError::inconsistent(
            F,
            format!("{path}: shape has {} dimensions, {field} {}", shape.len(), chunks.len()),
        ));
    }
    if chunks.contains(&0) {
        return Err(bad(path, field, format!("{chunks:?} contains a zero")));
    }
    Ok(())
}

/// `{"name": ..., "configuration": {...}}` (or a bare name string).
fn named<'v>(path: &str, field: &str, v: &'v Value) -> Result<(String, Option<&'v Value>), FormatError> {
    if let Some(s) = v.as_str() {
        return Ok((s.to_owned(), None));
    }
    let name = v.get("name").and_then(Value::as_str).ok_or_else(|| bad(path, field, "has no `name`"))?;
    Ok((name.to_owned(), v.get("configuration")))
}

fn v2_dtype(path: &str, v: Option<&Value>) -> Result<(DType, Endian), FormatError> {
    let s = v.and_then(Value::as_str).ok_or_else(|| bad(path, "dtype", "must be a string such as \"<u2\""))?;
    let mut chars = s.chars();
    let order = chars.next();
    let code: String = chars.collect();
    let endian = match order {
        Some('<' | '|' | '=') => Endian::Little,
        Some('>') => Endian::Big,
        _ => return Err(bad(path, "dtype", format!("`{}` has no byte order (<, > or |)", shown(s)))),
    };
    let (scalar, boolean) = match code.as_str() {
        "b1" => (ScalarType::U8, true),
        "i1" => (ScalarType::I8, false),
        "u1" => (ScalarType::U8, false),
        "i2" => (ScalarType::I16, false),
        "u2" => (ScalarType::U16, false),
        "i4" => (ScalarType::I32, false),
        "u4" => (ScalarType::U32, false),
        "i8" => (ScalarType::I64, false),
        "u8" => (ScalarType::U64, false),
        "f4" => (ScalarType::F32, false),
        "f8" => (ScalarType::F64, false),
        _ => return Err(FormatError::unsupported(F, "Zarr dtype", format!("{path}: `{}`", shown(s)))),
    };
    Ok((DType { scalar, boolean }, endian))
}

fn v3_dtype(path: &str, v: Option<&Value>) -> Result<DType, FormatError> {
    let s = v.and_then(Value::as_str).ok_or_else(|| bad(path, "data_type", "must be a string such as \"uint16\""))?;
    let (scalar, boolean) = match s {
        "bool" => (ScalarType::U8, true),
        "int8" => (ScalarType::I8, false),
        "uint8" => (ScalarType::U8, false),
        "int16" => (ScalarType::I16, false),
        "uint16" => (ScalarType::U16, false),
        "int32" => (ScalarType::I32, false),
        "uint32" => (ScalarType::U32, false),
        "int64" => (ScalarType::I64, false),
        "uint64" => (ScalarType::U64, false),
        "float32" => (ScalarType::F32, false),
        "float64" => (ScalarType::F64, false),
        other => return Err(FormatError::unsupported(F, "Zarr data type", format!("{path}: `{}`", shown(other)))),
    };
    Ok(DType { scalar, boolean })
}

fn v2_compressor(path: &str, c: &Value) -> Result<Codec, FormatError> {
    let id = c.get("id").and_then(Value::as_str).ok_or_else(|| bad(path, "compressor", "has no `id`"))?;
    Ok(match id {
        "blosc" => Codec::Blosc,
        "zstd" => Codec::Zstd,
        "gzip" => Codec::Gzip,
        "zlib" => Codec::Zlib,
        "lz4" => Codec::Lz4,
        other => return Err(FormatError::unsupported(F, "Zarr compressor", format!("{path}: `{}`", shown(other)))),
    })
}

fn v3_codecs(path: &str, field: &str, v: Option<&Value>, rank: usize, depth: usize) -> Result<Vec<Codec>, FormatError> {
    if depth > MAX_NESTING {
        return Err(bad(path, field, format!("sharding nested deeper than {MAX_NESTING}")));
    }
    let list = v.and_then(Value::as_array).ok_or_else(|| bad(path, field, "must be a list of codecs"))?;
    let mut out = Vec::new();
    let mut seen_array_to_bytes = false;
    for c in list {
        let (name, conf) = named(path, field, c)?;
        let conf_str = |key: &str| conf.and_then(|c| c.get(key)).and_then(Value::as_str);
        let codec = match name.as_str() {
            "transpose" => {
                let order = conf.and_then(|c| c.get("order")).and_then(Value::as_array).ok_or_else(|| {
                    bad(path, &format!("{field}: transpose"), "needs `order`, a permutation of the dimensions")
                })?;
                let order: Vec<usize> = order
                    .iter()
                    .map(|o| o.as_u64().and_then(|o| usize::try_from(o).ok()).unwrap_or(usize::MAX))
                    .collect();
                let mut sorted = order.clone();
                sorted.sort_unstable();
                if sorted != (0..rank).collect::<Vec<_>>() {
                    return Err(bad(
                        path,
                        &format!("{field}: transpose"),
                        format!("order {order:?} is not a permutation of 0..{rank}"),
                    ));
                }
                Codec::Transpose(order)
            }
            "bytes" => Codec::Bytes(match conf_str("endian") {
                None | Some("little") => Endian::Little,
                Some("big") => Endian::Big,
                Some(other) => return Err(bad(path, &format!("{field}: bytes"), format!("endian `{}`", shown(other)))),
            }),
            "sharding_indexed" => {
                let sub = |key: &str| conf.and_then(|c| c.get(key));
                let inner_chunks = dims(path, &format!("{field}: sharding_indexed.chunk_shape"), sub("chunk_shape"))?;
                if inner_chunks.len() != rank || inner_chunks.contains(&0) {
                    return Err(bad(
                        path,
                        &format!("{field}: sharding_indexed.chunk_shape"),
                        format!("{inner_chunks:?} for {rank} dimensions"),
                    ));
                }
                let codecs = v3_codecs(
                    path,
                    &format!("{field}: sharding_indexed.codecs"),
                    sub("codecs"),
                    rank,
                    depth.saturating_add(1),
                )?;
                let index_codecs = v3_codecs(
                    path,
                    &format!("{field}: sharding_indexed.index_codecs"),
                    sub("index_codecs"),
                    rank,
                    depth.saturating_add(1),
                )?;
                let index_at_end = match sub("index_location").and_then(Value::as_str) {
                    None | Some("end") => true,
                    Some("start") => false,
                    Some(other) => {
                        return Err(bad(
                            path,
                            &format!("{field}: sharding_indexed.index_location"),
                            format!("`{}`", shown(other)),
                        ));
                    }
                };
                Codec::Sharding(Box::new(Sharding { inner_chunks, codecs, index_codecs, index_at_end }))
            }
            "gzip" => Codec::Gzip,
            "zstd" => Codec::Zstd,
            "blosc" => Codec::Blosc,
            "crc32c" => Codec::Crc32c,
            "numcodecs.zlib" => Codec::Zlib,
            "numcodecs.lz4" => Codec::Lz4,
            other => return Err(FormatError::unsupported(F, "Zarr codec", format!("{path}: `{}`", shown(other)))),
        };
        let kind = match codec {
            Codec::Transpose(_) => 0,
            Codec::Bytes(_) | Codec::Sharding(_) => 1,
            _ => 2,
        };
        match (kind, seen_array_to_bytes) {
            (1, true) => return Err(bad(path, field, "more than one array-to-bytes codec")),
            (1, false) => seen_array_to_bytes = true,
            (0, true) => return Err(bad(path, field, "`transpose` after the array-to-bytes codec")),
            (2, false) => return Err(bad(path, field, format!("`{name}` before the array-to-bytes codec"))),
            _ => {}
        }
        out.push(codec);
    }
    if !seen_array_to_bytes {
        return Err(bad(path, field, "no array-to-bytes codec (`bytes` or `sharding_indexed`)"));
    }
    Ok(out)
}

/// One element of `v` as little-endian bytes of `dtype`.
fn fill_value(path: &str, v: &Value, dtype: DType) -> Result<Vec<u8>, FormatError> {
    let wrong = |why: &str| bad(path, "fill_value", format!("{} {why} for {}", brief(v), dtype.scalar.name()));
    let float = |x: f64| -> Vec<u8> {
        match dtype.scalar {
            ScalarType::F32 => (x as f32).to_le_bytes().to_vec(),
            _ => x.to_le_bytes().to_vec(),
        }
    };
    let is_float = matches!(dtype.scalar, ScalarType::F32 | ScalarType::F64);
    match v {
        Value::Null => Ok(vec![0; dtype.size()]),
        Value::Bool(b) => {
            if dtype.boolean {
                Ok(vec![u8::from(*b)])
            } else {
                Err(wrong("is a boolean"))
            }
        }
        Value::String(s) if is_float => match s.as_str() {
            "NaN" => Ok(float(f64::NAN)),
            "Infinity" => Ok(float(f64::INFINITY)),
            "-Infinity" => Ok(float(f64::NEG_INFINITY)),
            hex => {
                let digits = hex.strip_prefix("0x").ok_or_else(|| wrong("is not a number"))?;
                let bits = u64::from_str_radix(digits, 16).map_err(|_| wrong("is not a hexadecimal bit pattern"))?;
                match dtype.scalar {
                    ScalarType::F32 => {
                        u32::try_from(bits).map(|b| b.to_le_bytes().to_vec()).map_err(|_| wrong("overflows"))
                    }
                    _ => Ok(bits.to_le_bytes().to_vec()),
                }
            }
        },
        Value::Number(n) if is_float => n.as_f64().map(float).ok_or_else(|| wrong("is not a number")),
        Value::Number(n) => {
            let int: i128 = if let Some(i) = n.as_i64() {
                i128::from(i)
            } else if let Some(u) = n.as_u64() {
                i128::from(u)
            } else {
                // An integral float such as 0.0, as some writers put it.
                let x = n
                    .as_f64()
                    .filter(|x| x.fract() == 0.0 && x.abs() < 1.8e19)
                    .ok_or_else(|| wrong("is not an integer"))?;
                x as i128
            };
            let out_of_range = || wrong("is out of range");
            Ok(match dtype.scalar {
                ScalarType::I8 => i8::try_from(int).map_err(|_| out_of_range())?.to_le_bytes().to_vec(),
                ScalarType::U8 => u8::try_from(int).map_err(|_| out_of_range())?.to_le_bytes().to_vec(),
                ScalarType::I16 => i16::try_from(int).map_err(|_| out_of_range())?.to_le_bytes().to_vec(),
                ScalarType::U16 => u16::try_from(int).map_err(|_| out_of_range())?.to_le_bytes().to_vec(),
                ScalarType::I32 => i32::try_from(int).map_err(|_| out_of_range())?.to_le_bytes().to_vec(),
                ScalarType::U32 => u32::try_from(int).map_err(|_| out_of_range())?.to_le_bytes().to_vec(),
                ScalarType::I64 => i64::try_from(int).map_err(|_| out_of_range())?.to_le_bytes().to_vec(),
                ScalarType::U64 => u64::try_from(int).map_err(|_| out_of_range())?.to_le_bytes().to_vec(),
                ScalarType::F32 | ScalarType::F64 => return Err(wrong("is not a float")),
            })
        }
        _ => Err(wrong("is not a number")),
    }
}
