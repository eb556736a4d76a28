//! JPEG-LS (ISO/IEC 14495-1, ITU-T T.87) decoding of one grey-scale frame: lossless and
//! near-lossless, 2 to 16 bits, default or signalled coding parameters (LSE type 1).
//!
//! Written here: the pure-Rust JPEG-LS decoders on crates.io come inside large DICOM or media
//! toolkits (a DICOM dictionary, logging, link-time registries) that would more than double this
//! crate's build for the browser; the decoding process is one annex of the standard. Checked
//! against frames written by CharLS (the reference implementation, through imagecodecs) in
//! `formats/tests/readers/codecs.rs`, bit for bit.
//!
//! Not decoded (refused with the reason): several components, mapping tables (LSE types 2 and
//! 3), restart intervals, a point transform.
//
// Arithmetic on i32 cannot overflow: samples and MAXVAL are below 2^16; a Golomb value is below
// 2^31 (a prefix under LIMIT <= 64 shifted by k <= 24) and one past 2 RANGE + 1 is refused, so an
// error is below 2^17; the bias correction keeps B in (-N, 0], and A is halved every RESET <= 255
// samples, so A < 2^26.
#![allow(clippy::arithmetic_side_effects)]

/// One decoded frame: its size, sample precision and samples.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Frame {
    pub width: usize,
    pub height: usize,
    pub bits: u32,
    pub samples: Vec<u16>,
}

/// The run lengths' orders (A.7.1.1).
const J: [u32; 32] =
    [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 9, 10, 11, 12, 13, 14, 15];

/// Coding parameters of a scan (C.2.4.1).
#[derive(Clone, Copy, Debug)]
struct Params {
    maxval: i32,
    t1: i32,
    t2: i32,
    t3: i32,
    reset: i32,
    near: i32,
}

impl Params {
    /// The defaults of C.2.4.1.1 for `bits`, over which an LSE segment's non-zero values win.
    fn new(bits: u32, near: i32, lse: Option<[i32; 5]>) -> Result<Self, String> {
        let [maxval, t1, t2, t3, reset] = lse.unwrap_or([0; 5]);
        let maxval = if maxval == 0 { (1i32 << bits) - 1 } else { maxval };
        if !(1..=65535).contains(&maxval) || near < 0 || near > (maxval / 2).min(255) {
            return Err(format!("MAXVAL {maxval} with NEAR {near} is out of range"));
        }
        let clamp = |v: i32, lo: i32| if v > maxval || v < lo { lo } else { v };
        let (d1, d2, d3) = if maxval >= 128 {
            let f = (maxval.min(4095) + 128) / 256;
            // BASIC_T1 = 3, BASIC_T2 = 7, BASIC_T3 = 21.
            (clamp(f + 2 + 3 * near, near + 1), f * 4 + 3 + 5 * near, f * 17 + 4 + 7 * near)
        } else {
            let f = 256 / (maxval + 1);
            (clamp((3 / f + 3 * near).max(2), near + 1), (7 / f + 5 * near).max(3), (21 / f + 7 * near).max(4))
        };
        let t1 = if t1 == 0 { d1 } else { t1 };
        let t2 = if t2 == 0 { clamp(d2, t1) } else { t2 };
        let t3 = if t3 == 0 { clamp(d3, t2) } else { t3 };
        let reset = if reset == 0 { 64 } else { reset };
        if !(near < t1 && t1 <= t2 && t2 <= t3 && t3 <= maxval.max(near + 1) && (3..=255).contains(&reset)) {
            return Err(format!(
                "thresholds T1 {t1}, T2 {t2}, T3 {t3}, RESET {reset} are not valid for MAXVAL {maxval}"
            ));
        }
        Ok(Self { maxval, t1, t2, t3, reset, near })
    }
}

/// The scan's bits, with the marker stuffing of the scan data (after an 0xFF byte, a 0 bit).
struct Bits<'a> {
    data: &'a [u8],
    at: usize,
    byte: u8,
    left: u32,
    after_ff: bool,
}

impl Bits<'_> {
    fn bit(&mut self) -> Result<u32, String> {
        if self.left == 0 {
            let b = *self.data.get(self.at).ok_or("the scan data ends before the frame does")?;
            self.at += 1;
            self.left = if self.after_ff {
                if b & 0x80 != 0 {
                    return Err("a marker in the middle of the scan data (the frame is truncated)".into());
                }
                7
            } else {
                8
            };
            self.after_ff = b == 0xFF;
            self.byte = b;
        }
        self.left -= 1;
        Ok(u32::from((self.byte >> self.left) & 1))
    }

    fn bits(&mut self, n: u32) -> Result<i32, String> {
        let mut v = 0i32;
        for _ in 0..n {
            v = (v << 1) | i32::try_from(self.bit()?).unwrap_or(0);
        }
        Ok(v)
    }

    /// A limited-length Golomb code of parameter `k` (A.5.3): `limit` bits at most, `qbpp` after
    /// the escape.
    fn golomb(&mut self, k: u32, limit: i32, qbpp: u32) -> Result<i32, String> {
        let mut zeros = 0i32;
        while self.bit()? == 0 {
            zeros += 1;
            if zeros > limit {
                return Err("a Golomb code longer than its limit".into());
            }
        }
        let escape = limit - i32::try_from(qbpp).unwrap_or(0) - 1;
        if zeros >= escape {
            return Ok(self.bits(qbpp)? + 1);
        }
        Ok((zeros << k) + self.bits(k)?)
    }
}

/// Context statistics (A.2.1): 729 regular contexts indexed by the three quantised gradients
/// (a one-to-one map, as the standard's, so the statistics are the same), then the two run
/// interruption contexts.
struct Contexts {
    a: Vec<i32>,
    b: Vec<i32>,
    c: Vec<i32>,
    n: Vec<i32>,
    nn: [i32; 2],
}

/// A context's slot, `None` out of range (never, by construction of the index).
fn slot(v: &mut [i32], q: usize) -> Result<&mut i32, String> {
    v.get_mut(q).ok_or_else(|| "a context index out of range".to_owned())
}

fn golomb_k(n: i32, a: i32) -> u32 {
    let mut k = 0;
    while k < 24 && (i64::from(n) << k) < i64::from(a) {
        k += 1;
    }
    k
}

struct Decoder<'a, 'b> {
    p: Params,
    range: i32,
    qbpp: u32,
    limit: i32,
    ctx: Contexts,
    run_index: usize,
    bits: &'a mut Bits<'b>,
}

impl Decoder<'_, '_> {
    /// A mapped error no valid stream has (past 2 RANGE + 1) is refused.
    fn checked(&self, m: i32) -> Result<i32, String> {
        if m > 2 * self.range + 1 {
            Err(format!("an error value {m} past the sample range (corrupt data)"))
        } else {
            Ok(m)
        }
    }

    fn quantise(&self, d: i32) -> i32 {
        let (near, p) = (self.p.near, &self.p);
        if d <= -p.t3 {
            -4
        } else if d <= -p.t2 {
            -3
        } else if d <= -p.t1 {
            -2
        } else if d < -near {
            -1
        } else if d <= near {
            0
        } else if d < p.t1 {
            1
        } else if d < p.t2 {
            2
        } else if d < p.t3 {
            3
        } else {
            4
        }
    }

    /// The reconstructed sample of prediction `px` and (sign-applied) error `e` (A.4.4, with the
    /// modulo reduction undone).
    fn reconstruct(&self, px: i32, e: i32) -> i32 {
        let step = 2 * self.p.near + 1;
        let mut v = px + e * step;
        if v < -self.p.near {
            v += self.range * step;
        } else if v > self.p.maxval + self.p.near {
            v -= self.range * step;
        }
        v.clamp(0, self.p.maxval)
    }

    /// A sample in regular mode (A.3 to A.6).
    fn regular(&mut self, a: i32, b: i32, c: i32, d: i32) -> Result<i32, String> {
        let mut q = [self.quantise(d - b), self.quantise(b - c), self.quantise(c - a)];
        let sign = if q.iter().find(|&&v| v != 0).is_some_and(|&v| v < 0) { -1 } else { 1 };
        if sign < 0 {
            q = q.map(|v| -v);
        }
        let qi = usize::try_from(81 * (q[0] + 4) + 9 * (q[1] + 4) + (q[2] + 4)).map_err(|e| e.to_string())?;
        let mut px = if c >= a.max(b) {
            a.min(b)
        } else if c <= a.min(b) {
            a.max(b)
        } else {
            a + b - c
        };
        let (ca, cb, cc, cn) = (
            *slot(&mut self.ctx.a, qi)?,
            *slot(&mut self.ctx.b, qi)?,
            *slot(&mut self.ctx.c, qi)?,
            *slot(&mut self.ctx.n, qi)?,
        );
        px = (px + sign * cc).clamp(0, self.p.maxval);
        let k = golomb_k(cn, ca);
        let m = self.bits.golomb(k, self.limit, self.qbpp)?;
        let m = self.checked(m)?;
        let mut e = if m & 1 == 0 { m >> 1 } else { -((m + 1) >> 1) };
        if self.p.near == 0 && k == 0 && 2 * cb + cn - 1 < 0 {
            e = -e - 1;
        }
        // Context update (A.6).
        let (mut na, mut nb, mut nc, mut nn) = (ca + e.abs(), cb + e * (2 * self.p.near + 1), cc, cn);
        if nn == self.p.reset {
            na >>= 1;
            nb >>= 1;
            nn >>= 1;
        }
        nn += 1;
        if nb <= -nn {
            nb += nn;
            if nc > -128 {
                nc -= 1;
            }
            if nb <= -nn {
                nb = -nn + 1;
            }
        } else if nb > 0 {
            nb -= nn;
            if nc < 127 {
                nc += 1;
            }
            if nb > 0 {
                nb = 0;
            }
        }
        *slot(&mut self.ctx.a, qi)? = na;
        *slot(&mut self.ctx.b, qi)? = nb;
        *slot(&mut self.ctx.c, qi)? = nc;
        *slot(&mut self.ctx.n, qi)? = nn;
        Ok(self.reconstruct(px, sign * e))
    }

    /// The sample interrupting a run (A.7.2).
    fn interruption(&mut self, a: i32, b: i32) -> Result<i32, String> {
        let ri = usize::from((a - b).abs() <= self.p.near);
        let q = 729 + ri;
        let (ca, cn) = (*slot(&mut self.ctx.a, q)?, *slot(&mut self.ctx.n, q)?);
        let cnn = *self.ctx.nn.get(ri).ok_or("a run context out of range")?;
        let ri32 = i32::from(ri == 1);
        let temp = if ri == 1 { ca + (cn >> 1) } else { ca };
        let k = golomb_k(cn, temp);
        let j = *J.get(self.run_index).ok_or("a run index out of range")?;
        let limit = self.limit - i32::try_from(j).unwrap_or(0) - 1;
        let m = self.bits.golomb(k, limit, self.qbpp)?;
        let m = self.checked(m)?;
        let t = m + ri32;
        let map = t & 1;
        let abs = (t + map) >> 1;
        let e = if (k != 0 || 2 * cnn >= cn) == (map == 1) { -abs } else { abs };
        let (px, sign) = if ri == 1 { (a, 1) } else { (b, if b < a { -1 } else { 1 }) };
        // Context update (A.7.2.3).
        let (mut na, mut nn, mut nnn) = (ca + ((m + 1 - ri32) >> 1), cn, cnn + i32::from(e < 0));
        if nn == self.p.reset {
            na >>= 1;
            nn >>= 1;
            nnn >>= 1;
        }
        nn += 1;
        *slot(&mut self.ctx.a, q)? = na;
        *slot(&mut self.ctx.n, q)? = nn;
        if let Some(s) = self.ctx.nn.get_mut(ri) {
            *s = nnn;
        }
        Ok(self.reconstruct(px, sign * e))
    }

    /// The run starting at `x` of a line of `width` (A.7.1): its length, up to the line's end.
    fn run(&mut self, x: usize, width: usize) -> Result<usize, String> {
        let mut len = 0usize;
        let left = width - x;
        while self.bits.bit()? == 1 {
            let seg = 1usize << J.get(self.run_index).copied().unwrap_or(0);
            let count = seg.min(left - len);
            len += count;
            if count == seg {
                self.run_index = (self.run_index + 1).min(31);
            }
            if len == left {
                return Ok(len);
            }
        }
        let j = J.get(self.run_index).copied().unwrap_or(0);
        if j > 0 {
            len += usize::try_from(self.bits.bits(j)?).map_err(|e| e.to_string())?;
        }
        if len > left {
            return Err("a run longer than the rest of its line".into());
        }
        Ok(len)
    }
}

fn be16(s: &[u8], at: usize) -> Result<usize, String> {
    s.get(at..at + 2)
        .and_then(|b| <[u8; 2]>::try_from(b).ok())
        .map(|b| usize::from(u16::from_be_bytes(b)))
        .ok_or_else(|| "a marker segment is truncated".into())
}

fn byte(s: &[u8], at: usize) -> Result<u8, String> {
    s.get(at).copied().ok_or_else(|| "a marker segment is truncated".into())
}

/// Decodes the JPEG-LS stream `s` (SOI to EOI), whose frame must be `width` x `height` with at
/// most `max_bits` bits a sample; the size is checked before any sample is decoded.
pub(crate) fn decode(s: &[u8], width: usize, height: usize, max_bits: u32) -> Result<Frame, String> {
    if s.get(..2) != Some(&[0xFF, 0xD8]) {
        return Err("not a JPEG-LS stream (no SOI marker at its start)".into());
    }
    let mut at = 2usize;
    let (mut frame, mut lse) = (None, None);
    loop {
        while s.get(at) == Some(&0xFF) && s.get(at + 1) == Some(&0xFF) {
            at += 1; // fill bytes
        }
        if byte(s, at)? != 0xFF {
            return Err(format!("a marker was expected at byte {at}"));
        }
        let marker = byte(s, at + 1)?;
        let len = be16(s, at + 2)?;
        let seg = s.get(at + 4..at + 2 + len).ok_or("a marker segment runs past the stream's end")?;
        match marker {
            0xF7 => {
                // SOF55: precision, lines, columns, components.
                let bits = u32::from(byte(seg, 0)?);
                let (h, w, n) = (be16(seg, 1)?, be16(seg, 3)?, byte(seg, 5)?);
                if (w, h) != (width, height) {
                    return Err(format!("the frame is {w}x{h}, the header says {width}x{height}"));
                }
                if n != 1 {
                    return Err(format!("{n} components; a grey-scale frame has one"));
                }
                if !(2..=16).contains(&bits) || bits > max_bits {
                    return Err(format!("{bits}-bit samples do not fit Bits Allocated {max_bits}"));
                }
                frame = Some(bits);
            }
            0xF8 => {
                // LSE: type 1 is the coding parameters; mapping tables are refused.
                let id = byte(seg, 0)?;
                if id != 1 {
                    return Err(format!("LSE segment of type {id} (mapping tables) is not supported"));
                }
                let v = |i: usize| be16(seg, 1 + 2 * i).map(|x| i32::from(u16::try_from(x).unwrap_or(0)));
                lse = Some([v(0)?, v(1)?, v(2)?, v(3)?, v(4)?]);
            }
            0xDD => return Err("restart intervals (DRI) are not supported".into()),
            0xDA => {
                let bits = frame.ok_or("a scan before the frame header (SOF55)")?;
                let (ns, near, ilv, pt) = (byte(seg, 0)?, byte(seg, 3)?, byte(seg, 4)?, byte(seg, 5)?);
                if ns != 1 || pt != 0 {
                    return Err(format!(
                        "a scan of {ns} components with point transform {pt}; one, without, is supported"
                    ));
                }
                let _ = ilv; // one component: the interleave mode does not apply
                let p = Params::new(bits, i32::from(near), lse)?;
                let data = s.get(at + 2 + len..).unwrap_or_default();
                let samples = scan(data, width, height, p)?;
                return Ok(Frame { width, height, bits, samples });
            }
            0xD9 => return Err("the stream ends (EOI) before its scan".into()),
            _ => {} // APPn, COM and the like
        }
        at += 2 + len;
    }
}

fn scan(data: &[u8], width: usize, height: usize, p: Params) -> Result<Vec<u16>, String> {
    let step = 2 * p.near + 1;
    let range = (p.maxval + 2 * p.near) / step + 1;
    let ceil_log2 = |v: i32| {
        let mut n = 0u32;
        while n < 31 && (1i64 << n) < i64::from(v) {
            n += 1;
        }
        n
    };
    let qbpp = ceil_log2(range);
    let bpp = ceil_log2(p.maxval + 1).max(2);
    let limit = 2 * i32::try_from(bpp + bpp.max(8)).unwrap_or(32);
    let a0 = ((range + 32) / 64).max(2);
    let ctx = Contexts { a: vec![a0; 731], b: vec![0; 729], c: vec![0; 729], n: vec![1; 731], nn: [0; 2] };
    let mut bits = Bits { data, at: 0, byte: 0, left: 0, after_ff: false };
    let mut dec = Decoder { p, range, qbpp, limit, ctx, run_index: 0, bits: &mut bits };
    let mut out = Vec::with_capacity(width.saturating_mul(height));
    // Two lines with a sample before and after: index 1 is the first column.
    let (mut prev, mut cur) = (vec![0i32; width + 2], vec![0i32; width + 2]);
    for _ in 0..height {
        let last = *prev.get(width).unwrap_or(&0);
        if let Some(e) = prev.get_mut(width + 1) {
            *e = last;
        }
        if let (Some(first), Some(&above)) = (cur.first_mut(), prev.get(1)) {
            *first = above;
        }
        let mut x = 0usize;
        while x < width {
            let get = |v: &[i32], i: usize| v.get(i).copied().unwrap_or(0);
            let (a, b, c, d) = (get(&cur, x), get(&prev, x + 1), get(&prev, x), get(&prev, x + 2));
            if (d - b).abs() <= p.near && (b - c).abs() <= p.near && (c - a).abs() <= p.near {
                let len = dec.run(x, width)?;
                for i in 0..len {
                    if let Some(v) = cur.get_mut(x + 1 + i) {
                        *v = a;
                    }
                }
                x += len;
                if x < width {
                    let rb = get(&prev, x + 1);
                    let v = dec.interruption(a, rb)?;
                    if let Some(s) = cur.get_mut(x + 1) {
                        *s = v;
                    }
                    dec.run_index = dec.run_index.saturating_sub(1);
                    x += 1;
                }
            } else {
                let v = dec.regular(a, b, c, d)?;
                if let Some(s) = cur.get_mut(x + 1) {
                    *s = v;
                }
                x += 1;
            }
        }
        out.extend(cur.iter().skip(1).take(width).map(|&v| u16::try_from(v).unwrap_or(0)));
        std::mem::swap(&mut prev, &mut cur);
    }
    Ok(out)
}
