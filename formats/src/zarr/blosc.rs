//! Blosc frames (the format of c-blosc 1.x, which numcodecs and Zarr's `blosc` codec write):
//! a 16-byte header, block offsets, each block's streams compressed by BloscLZ, LZ4, zlib or
//! Zstandard, then byte- or bit-unshuffled.
//!
//! Decoding only, bounded: the header's decoded size must be the size the array's metadata
//! implies before anything is allocated, every stream decodes into its block's share of the
//! output and no further, and every offset is checked against the frame.

use crate::compress;
use crate::error::widen;
use crate::{Format, FormatError, Inflation};

const F: Format = Format::Zarr;
const HEADER: usize = 16;
const DOSHUFFLE: u8 = 0x1;
const MEMCPYED: u8 = 0x2;
const DOBITSHUFFLE: u8 = 0x4;
const DONT_SPLIT: u8 = 0x10;
/// A block is split into one stream per byte of its elements only for types up to this size.
const MAX_SPLITS: usize = 16;
/// ... and only when a stream holds at least this many bytes.
const MIN_BUFFERSIZE: usize = 128;
/// BloscLZ's far-match base distance.
const MAX_DISTANCE: usize = 8191;

fn corrupt(detail: impl Into<String>) -> FormatError {
    FormatError::Decompress { format: F, codec: "blosc", detail: detail.into() }
}

fn le32(b: &[u8], at: usize) -> Result<usize, FormatError> {
    let end = at.checked_add(4).ok_or_else(|| corrupt("offset overflows"))?;
    let s = b.get(at..end).ok_or_else(|| corrupt(format!("the frame ends inside a 4-byte field at {at}")))?;
    let mut a = [0u8; 4];
    a.copy_from_slice(s);
    usize::try_from(u32::from_le_bytes(a)).map_err(|_| corrupt("a size does not fit this machine"))
}

/// Decodes a blosc frame that must hold exactly `expected` bytes.
pub(crate) fn decode(frame: &[u8], expected: usize, budget: &Inflation) -> Result<Vec<u8>, FormatError> {
    let header =
        frame.get(..HEADER).ok_or_else(|| corrupt(format!("{} bytes, shorter than the header", frame.len())))?;
    let &[version, _, flags, typesize, ..] = header else {
        return Err(corrupt("no header"));
    };
    if !(1..=2).contains(&version) {
        return Err(FormatError::unsupported(F, "blosc format version", version.to_string()));
    }
    if flags & 0x08 != 0 {
        return Err(FormatError::unsupported(F, "blosc flag", "0x08 (a filter of a later blosc)".to_owned()));
    }
    let nbytes = le32(frame, 4)?;
    let blocksize = le32(frame, 8)?;
    let cbytes = le32(frame, 12)?;
    if nbytes != expected {
        return Err(FormatError::inconsistent(
            F,
            format!("a blosc frame decodes to {nbytes} bytes, the chunk holds {expected}"),
        ));
    }
    if cbytes > frame.len() {
        return Err(FormatError::truncated(F, "blosc frame", cbytes, frame.len()));
    }
    let frame = frame.get(..cbytes).unwrap_or(frame);
    budget.charge(F, "blosc", "a chunk", widen(nbytes))?;
    if nbytes == 0 {
        return Ok(Vec::new());
    }
    if flags & MEMCPYED != 0 {
        let end = HEADER.checked_add(nbytes).ok_or_else(|| corrupt("size overflows"))?;
        return frame
            .get(HEADER..end)
            .map(<[u8]>::to_vec)
            .ok_or_else(|| FormatError::truncated(F, "blosc frame", end, frame.len()));
    }
    if blocksize == 0 || blocksize > nbytes.max(1 << 30) {
        return Err(corrupt(format!("block size {blocksize}")));
    }
    let typesize = usize::from(typesize).max(1);
    let nblocks = nbytes.div_ceil(blocksize);
    let codec = Internal::from_flags(flags)?;
    let starts_end =
        nblocks.checked_mul(4).and_then(|n| n.checked_add(HEADER)).ok_or_else(|| corrupt("too many blocks"))?;
    if starts_end > frame.len() {
        return Err(FormatError::truncated(F, "blosc block offsets", starts_end, frame.len()));
    }
    let mut out = vec![0u8; nbytes];
    let mut tmp = vec![0u8; blocksize];
    for (b, dest) in out.chunks_mut(blocksize).enumerate() {
        let start =
            le32(frame, b.checked_mul(4).and_then(|x| x.checked_add(HEADER)).ok_or_else(|| corrupt("offset"))?)?;
        let leftover = dest.len() < blocksize;
        let bsize = dest.len();
        let split = flags & DONT_SPLIT == 0
            && typesize <= MAX_SPLITS
            && bsize.checked_div(typesize).unwrap_or(0) >= MIN_BUFFERSIZE
            && !leftover;
        let shuffle = flags & DOSHUFFLE != 0 && typesize > 1;
        let bitshuffle = flags & DOBITSHUFFLE != 0 && bsize >= typesize;
        let target: &mut [u8] =
            if shuffle || bitshuffle { tmp.get_mut(..bsize).ok_or_else(|| corrupt("block"))? } else { dest };
        let nsplits = if split { typesize } else { 1 };
        let neblock = bsize.checked_div(nsplits).unwrap_or(bsize);
        let mut at = start;
        for stream in target.chunks_mut(neblock.max(1)).take(nsplits) {
            let csize = le32(frame, at)?;
            at = at.checked_add(4).ok_or_else(|| corrupt("offset"))?;
            let end = at.checked_add(csize).ok_or_else(|| corrupt("offset"))?;
            let src = frame.get(at..end).ok_or_else(|| FormatError::truncated(F, "blosc stream", end, frame.len()))?;
            if csize == stream.len() {
                stream.copy_from_slice(src);
            } else {
                codec.decode(src, stream)?;
            }
            at = end;
        }
        if shuffle {
            unshuffle(typesize, target_of(&tmp, bsize)?, dest);
        } else if bitshuffle {
            bitunshuffle(typesize, target_of(&tmp, bsize)?, dest);
        }
    }
    Ok(out)
}

fn target_of(tmp: &[u8], n: usize) -> Result<&[u8], FormatError> {
    tmp.get(..n).ok_or_else(|| corrupt("block"))
}

/// The compressor of a frame's streams.
#[derive(Clone, Copy)]
enum Internal {
    BloscLz,
    Lz4,
    Zlib,
    Zstd,
}

impl Internal {
    fn from_flags(flags: u8) -> Result<Self, FormatError> {
        Ok(match flags >> 5 {
            0 => Self::BloscLz,
            1 => Self::Lz4,
            3 => Self::Zlib,
            4 => Self::Zstd,
            2 => return Err(FormatError::unsupported(F, "blosc compressor", "snappy".to_owned())),
            other => return Err(FormatError::unsupported(F, "blosc compressor", format!("code {other}"))),
        })
    }

    /// Decodes `src` into exactly `out`.
    fn decode(self, src: &[u8], out: &mut [u8]) -> Result<(), FormatError> {
        let n = out.len();
        let short = |got: usize| corrupt(format!("a stream decoded to {got} bytes, its block holds {n}"));
        match self {
            Self::BloscLz => {
                let got = blosclz(src, out)?;
                if got != n {
                    return Err(short(got));
                }
            }
            Self::Lz4 => {
                let got = lz4_flex::block::decompress_into(src, out).map_err(|e| corrupt(format!("LZ4: {e}")))?;
                if got != n {
                    return Err(short(got));
                }
            }
            Self::Zlib | Self::Zstd => {
                // The stream's bytes were charged with the frame's: a budget of their own here.
                let budget = Inflation::new(widen(n).saturating_add(widen(compress::SLACK)), "the blosc block");
                let v = if let Self::Zlib = self {
                    let mut z = compress::zlib(F, src, &budget);
                    let v = z.read_exact_vec(n, "blosc stream")?;
                    z.finish()?;
                    v
                } else {
                    let decoder =
                        ruzstd::decoding::StreamingDecoder::new(src).map_err(|e| corrupt(format!("Zstandard: {e}")))?;
                    let mut z = compress::wrap(F, "zstd", src.len(), decoder, &budget);
                    let v = z.read_exact_vec(n, "blosc stream")?;
                    z.finish()?;
                    v
                };
                out.copy_from_slice(&v);
            }
        }
        Ok(())
    }
}

/// BloscLZ (a FastLZ variant): literal runs and back references, decoded into exactly `out`;
/// returns the bytes written. Any reference before the output's start, or past its end, is an
/// error.
fn blosclz(src: &[u8], out: &mut [u8]) -> Result<usize, FormatError> {
    let err = |what: &str| corrupt(format!("BloscLZ: {what}"));
    let mut ip = 0usize;
    let mut op = 0usize;
    let next = |ip: &mut usize| -> Result<usize, FormatError> {
        let b = src.get(*ip).copied().ok_or_else(|| err("the stream ends inside a code"))?;
        *ip = ip.saturating_add(1);
        Ok(usize::from(b))
    };
    let mut ctrl = next(&mut ip)? & 31;
    loop {
        if ctrl >= 32 {
            let mut len = (ctrl >> 5).saturating_sub(1);
            let mut ofs = (ctrl & 31) << 8;
            if len == 6 {
                loop {
                    let code = next(&mut ip)?;
                    len = len.saturating_add(code);
                    if code != 255 {
                        break;
                    }
                }
            }
            let code = next(&mut ip)?;
            // The distance back from `op` to one past the reference.
            let mut back = ofs.saturating_add(code);
            if code == 255 && ofs == 31 << 8 {
                ofs = next(&mut ip)? << 8;
                ofs = ofs.saturating_add(next(&mut ip)?);
                back = ofs.saturating_add(MAX_DISTANCE);
            }
            let len = len.saturating_add(3);
            let end =
                op.checked_add(len).filter(|&e| e <= out.len()).ok_or_else(|| err("a match runs past the block"))?;
            let from = op.checked_sub(back.saturating_add(1)).ok_or_else(|| err("a match refers before the block"))?;
            // Byte by byte: a reference may overlap what it writes (a run).
            for k in 0..len {
                let s = out.get(from.saturating_add(k)).copied().ok_or_else(|| err("a match"))?;
                if let Some(d) = out.get_mut(op.saturating_add(k)) {
                    *d = s;
                }
            }
            op = end;
        } else {
            let run = ctrl.saturating_add(1);
            let end =
                op.checked_add(run).filter(|&e| e <= out.len()).ok_or_else(|| err("literals run past the block"))?;
            let lit_end = ip.checked_add(run).ok_or_else(|| err("literals"))?;
            let lits = src.get(ip..lit_end).ok_or_else(|| err("the stream ends inside literals"))?;
            out.get_mut(op..end).ok_or_else(|| err("literals"))?.copy_from_slice(lits);
            ip = lit_end;
            op = end;
        }
        if ip >= src.len() {
            return Ok(op);
        }
        ctrl = next(&mut ip)?;
    }
}

/// Byte unshuffle: the block holds byte 0 of every element, then byte 1, ...; the bytes past the
/// last whole element are stored as they are.
fn unshuffle(typesize: usize, src: &[u8], dest: &mut [u8]) {
    let n = src.len().checked_div(typesize).unwrap_or(0);
    for (e, element) in dest.chunks_exact_mut(typesize).take(n).enumerate() {
        for (b, d) in element.iter_mut().enumerate() {
            if let Some(&s) = src.get(b.saturating_mul(n).saturating_add(e)) {
                *d = s;
            }
        }
    }
    let whole = n.saturating_mul(typesize);
    if let (Some(d), Some(s)) = (dest.get_mut(whole..), src.get(whole..)) {
        d.copy_from_slice(s);
    }
}

/// Bit unshuffle (bitshuffle's transpose): for each bit `i` of byte `b` of the elements, a row of
/// one bit per element, packed least significant bit first. Only a whole multiple of 8 elements
/// is shuffled; otherwise the block is stored as it is. Bytes past the last element are stored
/// as they are.
fn bitunshuffle(typesize: usize, src: &[u8], dest: &mut [u8]) {
    let n = src.len().checked_div(typesize).unwrap_or(0);
    if n.checked_rem(8) != Some(0) {
        dest.copy_from_slice(src);
        return;
    }
    let row = n.checked_div(8).unwrap_or(0);
    dest.fill(0);
    for b in 0..typesize {
        for bit in 0..8 {
            let r = b.saturating_mul(8).saturating_add(bit);
            let bits = src.get(r.saturating_mul(row)..r.saturating_add(1).saturating_mul(row)).unwrap_or_default();
            for (byte_index, &byte) in bits.iter().enumerate() {
                for k in 0..8 {
                    if byte >> k & 1 == 1 {
                        let e = byte_index.saturating_mul(8).saturating_add(k);
                        if let Some(d) = dest.get_mut(e.saturating_mul(typesize).saturating_add(b)) {
                            *d |= 1 << bit;
                        }
                    }
                }
            }
        }
    }
    let whole = n.saturating_mul(typesize);
    if let (Some(d), Some(s)) = (dest.get_mut(whole..), src.get(whole..)) {
        d.copy_from_slice(s);
    }
}
