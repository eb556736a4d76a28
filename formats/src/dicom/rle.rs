//! RLE Lossless (DICOM PS3.5 annex G): a 64-byte header of segment offsets, then one PackBits
//! segment per byte plane, most significant plane first.

/// Decodes one frame of `pixels` pixels of `bytes_per_sample` bytes (one sample a pixel) into
/// little-endian samples. The output is exactly `pixels * bytes_per_sample` bytes, allocated
/// once; a segment that decodes short is an error, extra decoded bytes are ignored.
pub(crate) fn decode(frame: &[u8], pixels: usize, bytes_per_sample: usize) -> Result<Vec<u8>, String> {
    let word = |i: usize| -> Option<usize> {
        let start = i.checked_mul(4)?;
        let b: [u8; 4] = frame.get(start..start.checked_add(4)?)?.try_into().ok()?;
        usize::try_from(u32::from_le_bytes(b)).ok()
    };
    let segments = word(0).ok_or("the RLE header is shorter than 64 bytes")?;
    if frame.len() < 64 {
        return Err("the RLE header is shorter than 64 bytes".into());
    }
    if segments != bytes_per_sample {
        return Err(format!("{segments} RLE segments where {bytes_per_sample} (one per byte of a sample) belong"));
    }
    let len = pixels.checked_mul(bytes_per_sample).ok_or("frame size overflows")?;
    let mut out = vec![0u8; len];
    for s in 0..segments {
        let start = word(s.saturating_add(1)).ok_or("bad RLE header")?;
        let end = if s.saturating_add(1) < segments {
            word(s.saturating_add(2)).ok_or("bad RLE header")?
        } else {
            frame.len()
        };
        let seg = frame
            .get(start..end)
            .ok_or_else(|| format!("RLE segment {s} at {start}..{end} lies outside the {}-byte frame", frame.len()))?;
        // Segment 0 is the most significant byte: little-endian position bytes-1-s.
        let lane = bytes_per_sample.saturating_sub(1).saturating_sub(s);
        let got = packbits(seg, out.iter_mut().skip(lane).step_by(bytes_per_sample.max(1)), pixels);
        if got < pixels {
            return Err(format!("RLE segment {s} decodes to {got} bytes, the frame needs {pixels}"));
        }
    }
    Ok(out)
}

/// PackBits into `out` (at most `limit` bytes); returns how many bytes were written.
fn packbits<'a>(seg: &[u8], mut out: impl Iterator<Item = &'a mut u8>, limit: usize) -> usize {
    let mut written = 0usize;
    let mut it = seg.iter();
    while written < limit {
        let Some(&n) = it.next() else { break };
        let n = i8::from_ne_bytes([n]);
        if n >= 0 {
            for _ in 0..=n.unsigned_abs() {
                let Some(&b) = it.next() else { return written };
                let Some(o) = out.next() else { return written };
                *o = b;
                written = written.saturating_add(1);
            }
        } else if n != -128 {
            let Some(&b) = it.next() else { return written };
            let count = 1usize.saturating_add(usize::from(n.unsigned_abs()));
            for _ in 0..count {
                let Some(o) = out.next() else { return written };
                *o = b;
                written = written.saturating_add(1);
            }
        }
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(offsets: &[u32]) -> Vec<u8> {
        let mut h = vec![0u8; 64];
        h[0..4].copy_from_slice(&(offsets.len() as u32).to_le_bytes());
        for (i, o) in offsets.iter().enumerate() {
            h[4 + 4 * i..8 + 4 * i].copy_from_slice(&o.to_le_bytes());
        }
        h
    }

    #[test]
    fn decodes_literals_and_runs_in_two_planes() {
        // 4 pixels of u16: 0x0102, 0x0102, 0x0304, 0x0005.
        let mut f = header(&[64, 64 + 4]);
        f.extend([(-1i8) as u8, 0x01, 1, 0x03, 0x00]); // msb: run 2 of 1, literal 3, 0
        let lsb_at = f.len() as u32;
        f[8..12].copy_from_slice(&lsb_at.to_le_bytes());
        f.extend([3, 0x02, 0x02, 0x04, 0x05]);
        let out = decode(&f, 4, 2).unwrap();
        assert_eq!(out, [0x02, 0x01, 0x02, 0x01, 0x04, 0x03, 0x05, 0x00]);
    }

    #[test]
    fn refuses_short_segments_and_bad_headers() {
        let mut f = header(&[64]);
        f.extend([1, 7, 7]);
        assert!(decode(&f, 3, 1).unwrap_err().contains("decodes to 2 bytes"));
        assert!(decode(&f, 2, 2).unwrap_err().contains("1 RLE segments"));
        assert!(decode(&f[..30], 2, 1).is_err());
        let bad = header(&[9999]);
        assert!(decode(&bad, 1, 1).unwrap_err().contains("outside"));
    }
}
