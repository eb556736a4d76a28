//! Undoing a chunk's codecs: the bytes-to-bytes codecs last first (each bounded by the size it
//! must produce), then the byte order, then the transposes, giving the chunk's elements in C
//! order, little-endian.

use crate::compress;
use crate::convert::Endian;
use crate::error::widen;
use crate::zarr::blosc;
use crate::zarr::metadata::Codec;
use crate::{Format, FormatError, Inflation};

const F: Format = Format::Zarr;

/// The position of the chain's array-to-bytes codec (the metadata parser guarantees one).
pub(crate) fn array_to_bytes(codecs: &[Codec]) -> usize {
    codecs.iter().position(|c| matches!(c, Codec::Bytes(_) | Codec::Sharding(_))).unwrap_or(codecs.len())
}

/// Undoes the bytes-to-bytes codecs `codecs` (in the order they were applied) on `data`. The
/// first codec's input must be `expected` bytes when that is known; every stage is bounded by
/// `cap` bytes.
pub(crate) fn undo_bytes(
    codecs: &[Codec],
    mut data: Vec<u8>,
    expected: Option<usize>,
    cap: usize,
    budget: &Inflation,
) -> Result<Vec<u8>, FormatError> {
    for (i, codec) in codecs.iter().enumerate().rev() {
        let want = if i == 0 { expected } else { None };
        data = undo_one(codec, &data, want, cap, budget)?;
    }
    if let Some(n) = expected {
        if data.len() != n {
            return Err(FormatError::inconsistent(
                F,
                format!("a chunk holds {} bytes, its shape implies {n}", data.len()),
            ));
        }
    }
    Ok(data)
}

fn undo_one(
    codec: &Codec,
    data: &[u8],
    want: Option<usize>,
    cap: usize,
    budget: &Inflation,
) -> Result<Vec<u8>, FormatError> {
    Ok(match codec {
        Codec::Gzip => {
            let mut z = compress::gzip(F, data, budget);
            let v = read(&mut z, want, cap)?;
            z.finish()?;
            v
        }
        Codec::Zlib => {
            let mut z = compress::zlib(F, data, budget);
            let v = read(&mut z, want, cap)?;
            z.finish()?;
            v
        }
        Codec::Zstd => {
            let decoder = ruzstd::decoding::StreamingDecoder::new(data).map_err(|e| FormatError::Decompress {
                format: F,
                codec: "zstd",
                detail: e.to_string(),
            })?;
            let mut z = compress::wrap(F, "zstd", data.len(), decoder, budget);
            let v = read(&mut z, want, cap)?;
            z.finish()?;
            v
        }
        Codec::Blosc => {
            let n = match want {
                Some(n) => n,
                // The frame states its size; it must still be within the cap.
                None => {
                    let stated = data
                        .get(4..8)
                        .and_then(|b| b.try_into().ok())
                        .map_or(0, |b| usize::try_from(u32::from_le_bytes(b)).unwrap_or(usize::MAX));
                    if stated > cap {
                        return Err(FormatError::DecompressedTooLarge { format: F, codec: "blosc", limit: widen(cap) });
                    }
                    stated
                }
            };
            blosc::decode(data, n, budget)?
        }
        Codec::Lz4 => {
            let (size, block) =
                data.split_at_checked(4).ok_or_else(|| FormatError::truncated(F, "an LZ4 chunk", 4, data.len()))?;
            let stated = size.try_into().map(u32::from_le_bytes).unwrap_or(0);
            let n = usize::try_from(stated).unwrap_or(usize::MAX);
            if want.is_some_and(|w| w != n) || n > cap {
                return Err(FormatError::inconsistent(
                    F,
                    format!(
                        "an LZ4 chunk states {n} bytes, {}",
                        want.map_or(format!("more than {cap}"), |w| format!("the chunk holds {w}"))
                    ),
                ));
            }
            budget.charge(F, "lz4", "a chunk", widen(n))?;
            let mut out = vec![0u8; n];
            let got = lz4_flex::block::decompress_into(block, &mut out).map_err(|e| FormatError::Decompress {
                format: F,
                codec: "lz4",
                detail: e.to_string(),
            })?;
            if got != n {
                return Err(FormatError::truncated(F, "an LZ4 chunk", n, got));
            }
            out
        }
        Codec::Crc32c => {
            let split = data
                .len()
                .checked_sub(4)
                .ok_or_else(|| FormatError::truncated(F, "a crc32c checksum", 4, data.len()))?;
            let (body, sum) = data.split_at(split);
            let stated = sum.try_into().map(u32::from_le_bytes).unwrap_or(0);
            let actual = crc32c::crc32c(body);
            if stated != actual {
                return Err(FormatError::Decompress {
                    format: F,
                    codec: "crc32c",
                    detail: format!("checksum {stated:#010x} stated, {actual:#010x} computed: the chunk is corrupt"),
                });
            }
            body.to_vec()
        }
        Codec::Transpose(_) | Codec::Bytes(_) | Codec::Sharding(_) => {
            return Err(FormatError::inconsistent(F, "an array codec among the bytes codecs"));
        }
    })
}

/// The whole stream: exactly `want` bytes when known, else at most `cap`.
fn read<R: std::io::Read>(
    z: &mut compress::Inflate<R>,
    want: Option<usize>,
    cap: usize,
) -> Result<Vec<u8>, FormatError> {
    match want {
        Some(n) => z.read_exact_vec(n, "a chunk"),
        None => z.read_within(cap, "a chunk"),
    }
}

/// Elements of `size` bytes to little-endian, in place.
pub(crate) fn to_little_endian(data: &mut [u8], size: usize, endian: Endian) {
    if endian == Endian::Big && size > 1 {
        for e in data.chunks_exact_mut(size) {
            e.reverse();
        }
    }
}

/// Undoes the transposes `codecs` (in the order applied) on `data`, C order over the decoded
/// shape `shape` (the chunk's), elements of `size` bytes.
pub(crate) fn undo_transposes(codecs: &[Codec], data: Vec<u8>, shape: &[u64], size: usize) -> Vec<u8> {
    let orders: Vec<&Vec<usize>> =
        codecs.iter().filter_map(|c| if let Codec::Transpose(o) = c { Some(o) } else { None }).collect();
    if orders.is_empty() {
        return data;
    }
    // The shape before each transpose: shapes[0] is the chunk's, shapes[t + 1] = permuted by t.
    let mut shapes = vec![shape.to_vec()];
    for o in &orders {
        let last = shapes.last().cloned().unwrap_or_default();
        shapes.push(o.iter().map(|&a| last.get(a).copied().unwrap_or(1)).collect());
    }
    let mut data = data;
    for (t, order) in orders.iter().enumerate().rev() {
        let decoded = shapes.get(t).cloned().unwrap_or_default();
        data = permute(&data, &decoded, order, size);
    }
    data
}

/// The C-order strides, in elements, of an array of shape `dims` (the last axis fastest).
pub(crate) fn c_strides(dims: &[u64]) -> Vec<u64> {
    let mut st = vec![1u64; dims.len()];
    for k in (0..dims.len().saturating_sub(1)).rev() {
        let next = st
            .get(k.saturating_add(1))
            .copied()
            .unwrap_or(1)
            .saturating_mul(dims.get(k.saturating_add(1)).copied().unwrap_or(1));
        if let Some(x) = st.get_mut(k) {
            *x = next;
        }
    }
    st
}

/// `encoded` holds, in C order over `decoded` permuted by `order`, what was an array of shape
/// `decoded`; returns it in C order over `decoded`.
fn permute(encoded: &[u8], decoded: &[u64], order: &[usize], size: usize) -> Vec<u8> {
    let n = decoded.len();
    let encoded_shape: Vec<u64> = order.iter().map(|&a| decoded.get(a).copied().unwrap_or(1)).collect();
    // C-order strides (in elements) of the encoded array.
    let estride: Vec<usize> =
        c_strides(&encoded_shape).iter().map(|&s| usize::try_from(s).unwrap_or(usize::MAX)).collect();
    // The stride in `encoded` of each decoded axis: axis m sits at position k where order[k] = m.
    let mut stride = vec![0usize; n];
    for (k, &m) in order.iter().enumerate() {
        if let Some(s) = stride.get_mut(m) {
            *s = estride.get(k).copied().unwrap_or(0);
        }
    }
    let dims: Vec<usize> = decoded.iter().map(|&d| usize::try_from(d).unwrap_or(1)).collect();
    let mut out = Vec::with_capacity(encoded.len());
    let mut index = vec![0usize; n];
    let count = encoded.len().checked_div(size).unwrap_or(0);
    for _ in 0..count {
        let from = index
            .iter()
            .zip(&stride)
            .fold(0usize, |a, (&i, &s)| a.saturating_add(i.saturating_mul(s)))
            .saturating_mul(size);
        match encoded.get(from..from.saturating_add(size)) {
            Some(e) => out.extend_from_slice(e),
            None => out.resize(out.len().saturating_add(size), 0),
        }
        // The odometer, last axis fastest.
        for (i, &d) in index.iter_mut().zip(&dims).rev() {
            *i = i.saturating_add(1);
            if *i < d {
                break;
            }
            *i = 0;
        }
    }
    out
}
