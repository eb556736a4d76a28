//! Reading a box of an array out of its chunks (and the inner chunks of shards) into one buffer,
//! C order, little-endian, the fill value wherever no chunk is stored.

use crate::error::widen;
use crate::zarr::codec::{array_to_bytes, c_strides, to_little_endian, undo_bytes, undo_transposes};
use crate::zarr::metadata::{ArrayMeta, Codec, Sharding};
use crate::zarr::store::{ZarrChunkCache, ZarrStore, get};
use crate::{Format, FormatError, Limits};

const F: Format = Format::Zarr;

/// A box of an array: its first index and its size on every axis.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Selection {
    pub start: Vec<u64>,
    pub shape: Vec<u64>,
}

/// What reading found, for the notes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Counts {
    /// Chunks (or inner chunks of shards) decoded.
    pub chunks: u64,
    /// Chunks not stored (the fill value).
    pub missing: u64,
}

/// The destination of a read: the selection's elements, C order.
struct Out<'a> {
    sel: &'a Selection,
    data: Vec<u8>,
    size: usize,
}

/// Reads `sel` of the array at `path` (its chunk keys below `path/`). With a `cache`, decoded
/// chunks (and the stored bytes of shards) are taken from it when it holds them and given to it
/// when read.
pub(crate) fn read(
    store: &mut dyn ZarrStore,
    path: &str,
    meta: &ArrayMeta,
    sel: &Selection,
    limits: &Limits,
    mut cache: Option<&mut dyn ZarrChunkCache>,
) -> Result<(Vec<u8>, Counts), FormatError> {
    let size = meta.dtype.size();
    let count = sel.shape.iter().try_fold(1u64, |a, &d| a.checked_mul(d)).and_then(|n| usize::try_from(n).ok());
    let bytes = count
        .and_then(|n| n.checked_mul(size))
        .ok_or_else(|| FormatError::inconsistent(F, "the selection overflows"))?;
    let mut data = Vec::with_capacity(bytes);
    for _ in 0..count.unwrap_or(0) {
        data.extend_from_slice(&meta.fill);
    }
    let mut out = Out { sel, data, size };
    let cap = usize::try_from(limits.max_bytes).unwrap_or(usize::MAX);
    // The chunk grid's indices that meet the selection, per axis.
    let mut first = Vec::new();
    let mut last = Vec::new();
    for ((&s, &n), &c) in sel.start.iter().zip(&sel.shape).zip(&meta.chunks) {
        first.push(s.checked_div(c).unwrap_or(0));
        last.push(s.saturating_add(n).saturating_sub(1).checked_div(c).unwrap_or(0));
    }
    let mut counts = Counts::default();
    let mut index = first.clone();
    let sharded = meta.codecs.iter().any(|c| matches!(c, Codec::Sharding(_)));
    loop {
        let key = meta.key.key(&index);
        let full = if path.is_empty() { key } else { format!("{path}/{key}") };
        let origin: Vec<u64> = index.iter().zip(&meta.chunks).map(|(&i, &c)| i.saturating_mul(c)).collect();
        let raw_key = format!("raw {full}");
        let cached = cache.as_deref_mut().and_then(|c| c.get(if sharded { &raw_key } else { &full }));
        match (cached, sharded) {
            (Some(decoded), false) => {
                copy_into(&mut out, &decoded, &origin, &meta.chunks);
                counts.chunks = counts.chunks.saturating_add(1);
            }
            (Some(shard), true) => {
                place(&meta.codecs, shard.to_vec(), &origin, &meta.chunks, &mut out, cap, limits, &mut counts, &full)?;
            }
            (None, _) => match get(store, &full)? {
                None => counts.missing = counts.missing.saturating_add(1),
                Some(bytes) if sharded => {
                    if let Some(c) = cache.as_deref_mut() {
                        c.put(&raw_key, std::sync::Arc::new(bytes.clone()));
                    }
                    place(&meta.codecs, bytes, &origin, &meta.chunks, &mut out, cap, limits, &mut counts, &full)?;
                }
                Some(bytes) => {
                    let decoded = decode_chunk(&meta.codecs, bytes, &meta.chunks, out.size, cap, limits, &full)?;
                    copy_into(&mut out, &decoded, &origin, &meta.chunks);
                    counts.chunks = counts.chunks.saturating_add(1);
                    if let Some(c) = cache.as_deref_mut() {
                        c.put(&full, std::sync::Arc::new(decoded));
                    }
                }
            },
        }
        if !advance(&mut index, &first, &last) {
            break;
        }
    }
    Ok((out.data, counts))
}

/// The next index of the odometer over `first..=last` (last axis fastest); false after the end.
fn advance(index: &mut [u64], first: &[u64], last: &[u64]) -> bool {
    for ((i, &f), &l) in index.iter_mut().zip(first).zip(last).rev() {
        if *i < l {
            *i = i.saturating_add(1);
            return true;
        }
        *i = f;
    }
    false
}

/// Decodes one stored chunk of shape `shape` at array index `origin` and copies what lies in the
/// selection.
#[allow(clippy::too_many_arguments)]
fn place(
    codecs: &[Codec],
    bytes: Vec<u8>,
    origin: &[u64],
    shape: &[u64],
    out: &mut Out<'_>,
    cap: usize,
    limits: &Limits,
    counts: &mut Counts,
    key: &str,
) -> Result<(), FormatError> {
    let p = array_to_bytes(codecs);
    let (array_codecs, rest) = codecs.split_at(p);
    let (a2b, bytes_codecs) =
        rest.split_first().ok_or_else(|| FormatError::inconsistent(F, "no array-to-bytes codec"))?;
    let elements = shape.iter().try_fold(1u64, |a, &d| a.checked_mul(d));
    let chunk_bytes = elements.and_then(|n| n.checked_mul(widen(out.size)));
    limits.check_bytes(F, shape, || format!("a chunk of shape {shape:?} (`{key}`)"), chunk_bytes)?;

    match a2b {
        Codec::Sharding(sharding) => {
            if !array_codecs.is_empty() {
                return Err(FormatError::unsupported(
                    F,
                    "Zarr codec chain",
                    format!("`{key}`: a transpose before sharding"),
                ));
            }
            let shard = undo_bytes(bytes_codecs, bytes, None, cap, &limits.inflation)?;
            place_shard(sharding, &shard, origin, shape, out, cap, limits, counts, key)
        }
        Codec::Bytes(_) => {
            let data = decode_chunk(codecs, bytes, shape, out.size, cap, limits, key)?;
            copy_into(out, &data, origin, shape);
            counts.chunks = counts.chunks.saturating_add(1);
            Ok(())
        }
        _ => Err(FormatError::inconsistent(F, "no array-to-bytes codec")),
    }
}

/// One unsharded chunk decoded: its elements in C order over `shape`, little-endian.
fn decode_chunk(
    codecs: &[Codec],
    bytes: Vec<u8>,
    shape: &[u64],
    size: usize,
    cap: usize,
    limits: &Limits,
    key: &str,
) -> Result<Vec<u8>, FormatError> {
    let p = array_to_bytes(codecs);
    let (array_codecs, rest) = codecs.split_at(p);
    let (a2b, bytes_codecs) =
        rest.split_first().ok_or_else(|| FormatError::inconsistent(F, "no array-to-bytes codec"))?;
    let Codec::Bytes(endian) = a2b else {
        return Err(FormatError::inconsistent(F, "no array-to-bytes codec"));
    };
    let elements = shape.iter().try_fold(1u64, |a, &d| a.checked_mul(d));
    let chunk_bytes = elements.and_then(|n| n.checked_mul(widen(size)));
    limits.check_bytes(F, shape, || format!("a chunk of shape {shape:?} (`{key}`)"), chunk_bytes)?;
    let chunk_bytes = chunk_bytes.and_then(|n| usize::try_from(n).ok()).unwrap_or(usize::MAX);
    let mut data = undo_bytes(bytes_codecs, bytes, Some(chunk_bytes), cap, &limits.inflation)?;
    to_little_endian(&mut data, size, *endian);
    Ok(undo_transposes(array_codecs, data, shape, size))
}

/// The inner chunks of one shard.
#[allow(clippy::too_many_arguments)]
fn place_shard(
    sharding: &Sharding,
    shard: &[u8],
    origin: &[u64],
    shape: &[u64],
    out: &mut Out<'_>,
    cap: usize,
    limits: &Limits,
    counts: &mut Counts,
    key: &str,
) -> Result<(), FormatError> {
    let inner = &sharding.inner_chunks;
    let mut grid = Vec::new();
    for (&s, &c) in shape.iter().zip(inner) {
        if s.checked_rem(c) != Some(0) {
            return Err(FormatError::inconsistent(
                F,
                format!("`{key}`: the shard shape {shape:?} is not a multiple of its inner chunk shape {inner:?}"),
            ));
        }
        grid.push(s.checked_div(c).unwrap_or(0));
    }
    let n = grid.iter().try_fold(1u64, |a, &g| a.checked_mul(g)).and_then(|n| usize::try_from(n).ok());
    let index_bytes =
        n.and_then(|n| n.checked_mul(16)).ok_or_else(|| FormatError::inconsistent(F, "the shard index overflows"))?;
    let checksum = sharding.index_codecs.iter().filter(|c| matches!(c, Codec::Crc32c)).count().saturating_mul(4);
    let encoded = index_bytes.saturating_add(checksum);
    if encoded > shard.len() {
        return Err(FormatError::truncated(F, format!("the index of shard `{key}`"), encoded, shard.len()));
    }
    let (index, _) = if sharding.index_at_end {
        let (body, index) = shard.split_at(shard.len().saturating_sub(encoded));
        (index, body)
    } else {
        shard.split_at(encoded)
    };
    let p = array_to_bytes(&sharding.index_codecs);
    let (_, rest) = sharding.index_codecs.split_at(p);
    let (a2b, index_bytes_codecs) = rest
        .split_first()
        .ok_or_else(|| FormatError::inconsistent(F, "the shard index has no array-to-bytes codec"))?;
    let Codec::Bytes(endian) = a2b else {
        return Err(FormatError::unsupported(F, "shard index codec", "sharding".to_owned()));
    };
    let mut index = undo_bytes(index_bytes_codecs, index.to_vec(), Some(index_bytes), cap, &limits.inflation)?;
    to_little_endian(&mut index, 8, *endian);
    let mut inner_index = vec![0u64; grid.len()];
    let zeros = vec![0u64; grid.len()];
    let last: Vec<u64> = grid.iter().map(|g| g.saturating_sub(1)).collect();
    for entry in index.chunks_exact(16) {
        let (a, b) = entry.split_at(8);
        let offset = a.try_into().map(u64::from_le_bytes).unwrap_or(u64::MAX);
        let nbytes = b.try_into().map(u64::from_le_bytes).unwrap_or(u64::MAX);
        let inner_origin: Vec<u64> = origin
            .iter()
            .zip(&inner_index)
            .zip(inner)
            .map(|((&o, &i), &c)| o.saturating_add(i.saturating_mul(c)))
            .collect();
        if offset == u64::MAX && nbytes == u64::MAX {
            counts.missing = counts.missing.saturating_add(1);
        } else if meets(out.sel, &inner_origin, inner) {
            let end = offset.checked_add(nbytes).filter(|&e| e <= widen(shard.len()));
            let range = end.and_then(|e| Some(usize::try_from(offset).ok()?..usize::try_from(e).ok()?));
            let bytes = range.and_then(|r| shard.get(r)).ok_or_else(|| {
                FormatError::inconsistent(
                    F,
                    format!(
                        "`{key}`: an inner chunk at {offset} of {nbytes} bytes lies outside the shard of {} bytes",
                        shard.len()
                    ),
                )
            })?;
            place(&sharding.codecs, bytes.to_vec(), &inner_origin, inner, out, cap, limits, counts, key)?;
        }
        advance(&mut inner_index, &zeros, &last);
    }
    Ok(())
}

/// Whether the box at `origin` of `shape` meets the selection.
fn meets(sel: &Selection, origin: &[u64], shape: &[u64]) -> bool {
    sel.start
        .iter()
        .zip(&sel.shape)
        .zip(origin.iter().zip(shape))
        .all(|((&s, &n), (&o, &c))| o < s.saturating_add(n) && s < o.saturating_add(c))
}

/// Copies the part of a decoded chunk (C order over `shape`, at array index `origin`) that lies
/// in the selection.
fn copy_into(out: &mut Out<'_>, chunk: &[u8], origin: &[u64], shape: &[u64]) {
    let sel = out.sel;
    let rank = shape.len();
    // The intersection, in array indices.
    let mut lo = Vec::with_capacity(rank);
    let mut hi = Vec::with_capacity(rank);
    for ((&s, &n), (&o, &c)) in sel.start.iter().zip(&sel.shape).zip(origin.iter().zip(shape)) {
        let a = s.max(o);
        let b = s.saturating_add(n).min(o.saturating_add(c));
        if a >= b {
            return;
        }
        lo.push(a);
        hi.push(b);
    }
    let cst = c_strides(shape);
    let ost = c_strides(&sel.shape);
    let size = widen(out.size);
    let (Some(&lo_last), Some(&hi_last)) = (lo.last(), hi.last()) else {
        return;
    };
    let run = hi_last.saturating_sub(lo_last).saturating_mul(size);
    let run = usize::try_from(run).unwrap_or(0);
    // Over every index of the intersection but the last axis.
    let mut index = lo.clone();
    let outer_last: Vec<u64> = hi.iter().map(|h| h.saturating_sub(1)).collect();
    loop {
        let mut c = 0u64;
        let mut o = 0u64;
        for k in 0..rank {
            let i = index.get(k).copied().unwrap_or(0);
            c = c.saturating_add(
                i.saturating_sub(origin.get(k).copied().unwrap_or(0)).saturating_mul(cst.get(k).copied().unwrap_or(0)),
            );
            o = o.saturating_add(
                i.saturating_sub(sel.start.get(k).copied().unwrap_or(0))
                    .saturating_mul(ost.get(k).copied().unwrap_or(0)),
            );
        }
        let (c, o) = (
            usize::try_from(c.saturating_mul(size)).unwrap_or(usize::MAX),
            usize::try_from(o.saturating_mul(size)).unwrap_or(usize::MAX),
        );
        if let (Some(src), Some(dst)) =
            (chunk.get(c..c.saturating_add(run)), out.data.get_mut(o..o.saturating_add(run)))
        {
            dst.copy_from_slice(src);
        }
        // Advance every axis but the last.
        let Some(split) = rank.checked_sub(1) else { break };
        let (head, _) = index.split_at_mut(split);
        if !advance(head, lo.get(..split).unwrap_or_default(), outer_last.get(..split).unwrap_or_default()) {
            break;
        }
    }
}
