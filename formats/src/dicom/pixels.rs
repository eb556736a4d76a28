//! The pixels of one slice: native, RLE or JPEG, to little-endian samples of `Bits Allocated`,
//! and the stored value of each sample (masked to `Bits Stored`, sign-extended when signed).

use std::borrow::Cow;

use super::element::PIXEL_DATA;
use super::header::{Slice, err};
use super::rle;
use super::syntax::Compression;
use crate::{Format, FormatError, Inflation};

/// How the samples of a slice are laid out; the same for every slice of a series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Layout {
    pub rows: usize,
    pub columns: usize,
    /// 1, 2 or 4.
    pub bytes_per_sample: usize,
    pub bits_stored: u32,
    pub signed: bool,
}

impl Layout {
    pub(crate) fn pixels(&self) -> usize {
        self.rows.saturating_mul(self.columns)
    }

    /// Bytes of one frame (checked by the caller against the limits first).
    pub(crate) fn frame_bytes(&self) -> usize {
        self.pixels().saturating_mul(self.bytes_per_sample)
    }

    /// The stored value of the little-endian sample `chunk`.
    pub(crate) fn value(&self, chunk: &[u8]) -> i64 {
        let mut b = [0u8; 8];
        for (d, s) in b.iter_mut().zip(chunk) {
            *d = *s;
        }
        let raw = u64::from_le_bytes(b);
        let bits = self.bits_stored.clamp(1, 32);
        let mask = (1u64 << bits).wrapping_sub(1);
        let v = raw & mask;
        let sign = 1u64 << bits.saturating_sub(1);
        let unsigned = i64::try_from(v).unwrap_or(0);
        if self.signed && v & sign != 0 {
            unsigned.wrapping_sub(i64::try_from(mask).unwrap_or(0)).wrapping_sub(1)
        } else {
            unsigned
        }
    }
}

/// The frame of `slice` as little-endian samples, exactly `layout.frame_bytes()` long. A frame
/// decoded from RLE or JPEG is counted against `budget` before it is decoded.
pub(crate) fn frame<'s>(
    slice: &'s Slice<'_>,
    layout: &Layout,
    budget: &Inflation,
) -> Result<Cow<'s, [u8]>, FormatError> {
    // A tile of a mosaic: the whole mosaic decoded, the tile cut out.
    if let Some(t) = slice.tile {
        let whole = Layout { rows: usize::from(t.rows), columns: usize::from(t.columns), ..*layout };
        let mut mosaic = slice.clone();
        mosaic.tile = None;
        let full = frame(&mosaic, &whole, budget)?;
        return Ok(Cow::Owned(super::mosaic::cut(&full, t, layout.rows, layout.columns, layout.bytes_per_sample)));
    }
    let want = layout.frame_bytes();
    let file = slice.file.as_str();
    let decoded = |codec: &'static str| {
        budget.charge(Format::Dicom, codec, &format!("the pixels of `{file}`"), crate::error::widen(want))
    };
    let pixel_err = |m: String| err(file, Some(PIXEL_DATA), m);
    let body = slice.body.bytes(file)?;
    // A frame of a multi-frame file: its own fragment, or its share of the native bytes.
    let frames = slice.frames_in_file.max(1);
    let own;
    let fragments = match &slice.dataset.fragments {
        Some(all) if frames > 1 => {
            own = all.get(slice.frame_index).cloned().map(|r| vec![r]).ok_or_else(|| {
                pixel_err(format!("no fragment for frame {} of {frames}", slice.frame_index.saturating_add(1)))
            })?;
            Some(&own)
        }
        other => other.as_ref(),
    };
    let whole = want.saturating_mul(frames);
    let skip = want.saturating_mul(slice.frame_index);
    match (&slice.syntax.compression, fragments) {
        (Compression::None | Compression::Deflate, None) => {
            let found = slice.dataset.get(PIXEL_DATA).ok_or_else(|| pixel_err("missing".into()))?;
            let found = found.value.clone();
            let len = body.get(found.clone()).map_or(0, <[u8]>::len);
            // One byte of padding to an even length is allowed.
            if len != whole && len != whole.saturating_add(1) {
                let of = if frames > 1 { format!(" x {frames} frames") } else { String::new() };
                return Err(pixel_err(format!(
                    "{len} bytes, but {} rows x {} columns x {} bytes a sample{of} need {whole}",
                    layout.rows, layout.columns, layout.bytes_per_sample
                )));
            }
            let first = found.start.saturating_add(skip);
            let pixels = first..first.saturating_add(want);
            let mut bytes = sub_range(body, pixels);
            if slice.syntax.encoding.big_endian && layout.bytes_per_sample > 1 {
                for c in bytes.to_mut().chunks_exact_mut(layout.bytes_per_sample) {
                    c.reverse();
                }
            }
            Ok(bytes)
        }
        (Compression::None | Compression::Deflate, Some(_)) => {
            Err(pixel_err(format!("encapsulated pixel data in a native transfer syntax, {}", slice.syntax.name())))
        }
        (_, None) => {
            Err(pixel_err(format!("native pixel data in an encapsulated transfer syntax, {}", slice.syntax.name())))
        }
        (Compression::Rle, Some(fragments)) => {
            let [one] = fragments.as_slice() else {
                return Err(pixel_err(format!("{} fragments; an RLE frame is one fragment", fragments.len())));
            };
            let data = body.get(one.clone()).unwrap_or_default();
            decoded("RLE")?;
            rle::decode(data, layout.pixels(), layout.bytes_per_sample).map(Cow::Owned).map_err(pixel_err)
        }
        (Compression::Jpeg, Some(_)) if slice.syntax.lossy() && layout.bytes_per_sample != 1 => {
            Err(pixel_err(format!(
                "{}: Bits Allocated {}: lossy JPEG is decoded at 8 bits only (jpeg-decoder does not decode \
                 12-bit DCT JPEG)",
                slice.syntax.name(),
                layout.bytes_per_sample.saturating_mul(8)
            )))
        }
        (Compression::Jpeg, Some(fragments)) => decoded("JPEG")
            .and_then(|()| {
                jpeg(&body, fragments, layout).map_err(|m| pixel_err(format!("{}: {m}", slice.syntax.name())))
            })
            .map(Cow::Owned),
        (Compression::Jpeg2000, Some(fragments)) => decoded("JPEG 2000")
            .and_then(|()| {
                jpeg2000(&body, fragments, layout).map_err(|m| pixel_err(format!("{}: {m}", slice.syntax.name())))
            })
            .map(Cow::Owned),
        (Compression::JpegLs, Some(fragments)) => decoded("JPEG-LS")
            .and_then(|()| {
                jpeg_ls(&body, fragments, layout).map_err(|m| pixel_err(format!("{}: {m}", slice.syntax.name())))
            })
            .map(Cow::Owned),
        (Compression::Unsupported, Some(_)) => Err(err(
            file,
            Some(super::element::TRANSFER_SYNTAX),
            format!(
                "pixels compressed as {} cannot be decoded (supported: native, deflated, RLE Lossless, JPEG \
                 Lossless, 8-bit JPEG Baseline and Extended, JPEG 2000, JPEG-LS)",
                slice.syntax.name()
            ),
        )),
    }
}

/// `range` of `bytes`, still borrowed where `bytes` is (a plain file), cut out of the owned
/// buffer where it is not (an inflated data set), so only the pixels stay held.
fn sub_range(bytes: Cow<'_, [u8]>, range: std::ops::Range<usize>) -> Cow<'_, [u8]> {
    match bytes {
        Cow::Borrowed(b) => Cow::Borrowed(b.get(range).unwrap_or_default()),
        Cow::Owned(mut v) => {
            v.truncate(range.end);
            v.drain(..range.start.min(v.len()));
            Cow::Owned(v)
        }
    }
}

/// A JPEG frame (fragments joined), checked against the layout before it is decoded.
fn jpeg(body: &[u8], fragments: &[std::ops::Range<usize>], layout: &Layout) -> Result<Vec<u8>, String> {
    let mut stream = Vec::new();
    for f in fragments {
        stream.extend_from_slice(body.get(f.clone()).unwrap_or_default());
    }
    let mut dec = jpeg_decoder::Decoder::new(stream.as_slice());
    dec.set_max_decoding_buffer_size(layout.frame_bytes().saturating_add(64));
    dec.read_info().map_err(|e| format!("JPEG header: {e}"))?;
    let info = dec.info().ok_or("JPEG stream without a frame header")?;
    let (w, h) = (usize::from(info.width), usize::from(info.height));
    if (w, h) != (layout.columns, layout.rows) {
        return Err(format!("JPEG frame is {w}x{h}, the header says {}x{}", layout.columns, layout.rows));
    }
    let bytes = match (info.pixel_format, layout.bytes_per_sample) {
        (jpeg_decoder::PixelFormat::L8, 1) => 1,
        (jpeg_decoder::PixelFormat::L16, 2) => 2,
        (f, b) => return Err(format!("JPEG pixels are {f:?}, Bits Allocated says {} bits", b.saturating_mul(8))),
    };
    let mut out = dec.decode().map_err(|e| format!("JPEG decoding failed: {e}"))?;
    if out.len() != layout.frame_bytes() {
        return Err(format!("JPEG decoded to {} bytes, the frame needs {}", out.len(), layout.frame_bytes()));
    }
    if bytes == 2 {
        // jpeg-decoder writes 16-bit samples in native byte order.
        for c in out.chunks_exact_mut(2) {
            let v = u16::from_ne_bytes([c.first().copied().unwrap_or(0), c.get(1).copied().unwrap_or(0)]);
            c.copy_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// The image size a JPEG 2000 codestream declares (its SIZ marker segment, which follows SOC),
/// read before anything is decoded: `(width, height, components)`.
fn j2k_size(stream: &[u8]) -> Result<(u32, u32, u16), String> {
    let be32 =
        |at: usize| -> Option<u32> { Some(u32::from_be_bytes(stream.get(at..at.checked_add(4)?)?.try_into().ok()?)) };
    let be16 =
        |at: usize| -> Option<u16> { Some(u16::from_be_bytes(stream.get(at..at.checked_add(2)?)?.try_into().ok()?)) };
    if stream.get(..4) != Some(&[0xFF, 0x4F, 0xFF, 0x51]) {
        return Err("not a JPEG 2000 codestream (no SOC and SIZ markers at its start)".into());
    }
    match (be32(8), be32(12), be32(16), be32(20), be16(40)) {
        (Some(x), Some(y), Some(x0), Some(y0), Some(c)) if x > x0 && y > y0 => {
            Ok((x.saturating_sub(x0), y.saturating_sub(y0), c))
        }
        _ => Err("the codestream's SIZ marker segment is truncated or declares an empty image".into()),
    }
}

/// A JPEG 2000 frame (fragments joined into one codestream), its declared size checked against
/// the layout before it is decoded; one grey-scale component, samples written as little-endian
/// values of `Bits Allocated` (the stored bits, as the native path reads them).
fn jpeg2000(body: &[u8], fragments: &[std::ops::Range<usize>], layout: &Layout) -> Result<Vec<u8>, String> {
    let mut stream = Vec::new();
    for f in fragments {
        stream.extend_from_slice(body.get(f.clone()).unwrap_or_default());
    }
    let (w, h, components) = j2k_size(&stream)?;
    if (usize::try_from(w).ok(), usize::try_from(h).ok()) != (Some(layout.columns), Some(layout.rows)) {
        return Err(format!("the codestream is {w}x{h}, the header says {}x{}", layout.columns, layout.rows));
    }
    if components != 1 {
        return Err(format!("{components} components; a grey-scale frame has one"));
    }
    let image = rust_j2k::decode(&stream).map_err(|e| format!("JPEG 2000 decoding failed: {e}"))?;
    let c = image.component(0).ok_or("the codestream decoded to no component")?;
    if (usize::try_from(c.width).ok(), usize::try_from(c.height).ok()) != (Some(layout.columns), Some(layout.rows))
        || c.samples.len() != layout.pixels()
    {
        return Err(format!(
            "the component is {}x{} (sub-sampled?), the frame {}x{}",
            c.width, c.height, layout.columns, layout.rows
        ));
    }
    let allocated = layout.bytes_per_sample.saturating_mul(8);
    if usize::from(c.bit_depth) > allocated {
        return Err(format!("{}-bit samples do not fit Bits Allocated {allocated}", c.bit_depth));
    }
    let mut out = Vec::with_capacity(layout.frame_bytes());
    for &v in &c.samples {
        out.extend(v.to_le_bytes().iter().take(layout.bytes_per_sample));
    }
    Ok(out)
}

/// A JPEG-LS frame (fragments joined), its size checked against the layout before any sample is
/// decoded ([`super::jpeg_ls::decode`]); samples written as little-endian values of `Bits
/// Allocated` (the stored bits, as the native path reads them).
fn jpeg_ls(body: &[u8], fragments: &[std::ops::Range<usize>], layout: &Layout) -> Result<Vec<u8>, String> {
    let mut stream = Vec::new();
    for f in fragments {
        stream.extend_from_slice(body.get(f.clone()).unwrap_or_default());
    }
    let allocated = u32::try_from(layout.bytes_per_sample.saturating_mul(8)).unwrap_or(32);
    let frame = super::jpeg_ls::decode(&stream, layout.columns, layout.rows, allocated.min(16))?;
    let mut out = Vec::with_capacity(layout.frame_bytes());
    for v in frame.samples {
        out.extend(u32::from(v).to_le_bytes().iter().take(layout.bytes_per_sample));
    }
    Ok(out)
}
