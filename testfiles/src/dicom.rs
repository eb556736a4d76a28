//! A small DICOM writer for tests: single-frame grey-scale slices in any transfer syntax the
//! reader supports, with the attributes a series needs, plus a nested sequence of undefined
//! length and a private element that the reader must skip.

use std::io::Write;

pub const IMPLICIT_LE: &str = "1.2.840.10008.1.2";
pub const EXPLICIT_LE: &str = "1.2.840.10008.1.2.1";
pub const DEFLATED: &str = "1.2.840.10008.1.2.1.99";
pub const EXPLICIT_BE: &str = "1.2.840.10008.1.2.2";
pub const RLE: &str = "1.2.840.10008.1.2.5";
pub const JPEG_BASELINE: &str = "1.2.840.10008.1.2.4.50";
pub const JPEG_EXTENDED: &str = "1.2.840.10008.1.2.4.51";
pub const JPEG_LOSSLESS_SV1: &str = "1.2.840.10008.1.2.4.70";
pub const JPEG_LS: &str = "1.2.840.10008.1.2.4.80";
pub const JPEG_LS_NEAR: &str = "1.2.840.10008.1.2.4.81";
pub const JPEG_2000_LOSSLESS: &str = "1.2.840.10008.1.2.4.90";
pub const JPEG_2000: &str = "1.2.840.10008.1.2.4.91";

/// One slice to write.
#[derive(Clone, Debug)]
pub struct SliceSpec {
    pub syntax: &'static str,
    pub preamble: bool,
    pub series_uid: Option<String>,
    pub description: String,
    pub modality: Option<String>,
    pub series_number: i64,
    pub instance: i64,
    pub rows: u16,
    pub columns: u16,
    pub bits_allocated: u16,
    pub bits_stored: u16,
    pub signed: bool,
    pub photometric: String,
    pub samples_per_pixel: u16,
    pub position: Option<[f64; 3]>,
    pub orientation: Option<[f64; 6]>,
    pub pixel_spacing: Option<[f64; 2]>,
    pub thickness: Option<f64>,
    pub slope: Option<f64>,
    pub intercept: Option<f64>,
    /// Stored values, row by row (column index fastest).
    pub pixels: Vec<i64>,
    /// Write Pixel Data at all.
    pub with_pixels: bool,
    /// Bytes added to (positive) or cut from (negative) the native Pixel Data.
    pub pixel_len_delta: isize,
    /// Drop these tags.
    pub omit: Vec<u32>,
    /// The study and patient (an archive needs them): with them the SOP Instance UID is the
    /// series UID and the instance number, unique across series.
    pub study: Option<Study>,
    /// More elements, written after the series description: `(tag, value)`.
    pub extra: Vec<(u32, Vec<u8>)>,
}

/// The study and patient attributes of a slice.
#[derive(Clone, Debug)]
pub struct Study {
    pub uid: String,
    /// `YYYYMMDD`.
    pub date: String,
    pub description: String,
    pub patient_name: String,
    pub patient_id: String,
}

impl SliceSpec {
    /// An axial CT slice `rows x columns` at height `z`, signed 16 bit, slope 1, intercept -1024.
    pub fn ct(uid: &str, rows: u16, columns: u16, z: f64, pixels: Vec<i64>) -> Self {
        Self {
            syntax: EXPLICIT_LE,
            preamble: true,
            series_uid: Some(uid.to_owned()),
            description: "synthetic CT".into(),
            modality: Some("CT".into()),
            series_number: 1,
            instance: 1,
            rows,
            columns,
            bits_allocated: 16,
            bits_stored: 12,
            signed: true,
            photometric: "MONOCHROME2".into(),
            samples_per_pixel: 1,
            position: Some([-10.0, -20.0, z]),
            orientation: Some([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
            pixel_spacing: Some([0.5, 0.75]),
            thickness: Some(5.0),
            slope: Some(1.0),
            intercept: Some(-1024.0),
            pixels,
            with_pixels: true,
            pixel_len_delta: 0,
            omit: Vec::new(),
            study: None,
            extra: Vec::new(),
        }
    }
}

struct Enc {
    explicit: bool,
    big: bool,
}

fn vr_of(tag: u32) -> &'static [u8; 2] {
    match tag {
        0x0002_0001 => b"OB",
        0x0002_0000 => b"UL",
        0x0002_0002 | 0x0002_0003 | 0x0002_0010 | 0x0002_0012 | 0x0008_0016 | 0x0008_0018 | 0x0020_000D
        | 0x0020_000E => b"UI",
        0x0008_0060 | 0x0028_0004 => b"CS",
        0x0008_0020 => b"DA",
        0x0010_0010 => b"PN",
        0x0008_1030 | 0x0008_103E | 0x0009_1001 | 0x0010_0020 => b"LO",
        0x0008_1140 | 0x5200_9229 | 0x5200_9230 | 0x0020_9111 | 0x0020_9113 | 0x0020_9116 | 0x0028_9110
        | 0x0028_9145 => b"SQ",
        0x0028_1054 | 0x0019_0010 => b"LO",
        0x0008_0008 => b"CS",
        0x0019_100A => b"US",
        0x0029_1010 => b"OB",
        0x0018_0088 => b"DS",
        0x0020_9157 => b"UL",
        0x0020_0011 | 0x0020_0013 | 0x0028_0008 => b"IS",
        0x0018_0050 | 0x0020_0032 | 0x0020_0037 | 0x0028_0030 | 0x0028_1052 | 0x0028_1053 => b"DS",
        0x0028_0002 | 0x0028_0010 | 0x0028_0011 | 0x0028_0100 | 0x0028_0101 | 0x0028_0102 | 0x0028_0103 => b"US",
        0x7FE0_0010 => b"OW",
        _ => b"UN",
    }
}

fn long_vr(vr: &[u8; 2]) -> bool {
    matches!(vr, b"OB" | b"OW" | b"SQ" | b"UN" | b"UT")
}

fn put16(out: &mut Vec<u8>, v: u16, big: bool) {
    out.extend(if big { v.to_be_bytes() } else { v.to_le_bytes() });
}
fn put32(out: &mut Vec<u8>, v: u32, big: bool) {
    out.extend(if big { v.to_be_bytes() } else { v.to_le_bytes() });
}

fn element(out: &mut Vec<u8>, enc: &Enc, tag: u32, value: &[u8]) {
    element_len(out, enc, tag, value, value.len() as u32);
}

fn element_len(out: &mut Vec<u8>, enc: &Enc, tag: u32, value: &[u8], len: u32) {
    put16(out, (tag >> 16) as u16, enc.big);
    put16(out, tag as u16, enc.big);
    if enc.explicit {
        let vr = vr_of(tag);
        out.extend(vr);
        if long_vr(vr) {
            out.extend([0, 0]);
            put32(out, len, enc.big);
        } else {
            put16(out, len as u16, enc.big);
        }
    } else {
        put32(out, len, enc.big);
    }
    out.extend(value);
}

/// Pads a string value to even length (spaces; NUL for UIDs).
fn text(s: &str, uid: bool) -> Vec<u8> {
    let mut v = s.as_bytes().to_vec();
    if v.len() % 2 == 1 {
        v.push(if uid { 0 } else { b' ' });
    }
    v
}

fn ds(values: &[f64]) -> Vec<u8> {
    text(&values.iter().map(|v| format!("{v}")).collect::<Vec<_>>().join("\\"), false)
}

/// The stored samples as little-endian bytes of `bits_allocated`.
pub fn sample_bytes(s: &SliceSpec, big: bool) -> Vec<u8> {
    let mut out = Vec::new();
    let mask: u64 = if s.bits_allocated == 64 { u64::MAX } else { (1u64 << s.bits_stored) - 1 };
    for &v in &s.pixels {
        let raw = (v as u64) & mask;
        match s.bits_allocated {
            8 => out.push(raw as u8),
            16 => put16(&mut out, raw as u16, big),
            32 => put32(&mut out, raw as u32, big),
            b => panic!("bits {b}"),
        }
    }
    out
}

/// RLE Lossless encoding of one frame (literal runs only, plus one replicate run when a byte
/// repeats, to exercise both packet kinds).
pub fn rle_frame(s: &SliceSpec) -> Vec<u8> {
    let bps = (s.bits_allocated / 8) as usize;
    let le = sample_bytes(s, false);
    let mut segments = Vec::new();
    for plane in 0..bps {
        let lane = bps - 1 - plane;
        let bytes: Vec<u8> = le.iter().skip(lane).step_by(bps).copied().collect();
        let mut seg = Vec::new();
        let mut i = 0;
        while i < bytes.len() {
            let mut run = 1;
            while i + run < bytes.len() && bytes[i + run] == bytes[i] && run < 128 {
                run += 1;
            }
            if run >= 2 {
                seg.push((1i16 - run as i16) as i8 as u8);
                seg.push(bytes[i]);
                i += run;
            } else {
                let n = (bytes.len() - i).min(128).min(1);
                seg.push((n - 1) as u8);
                seg.extend(&bytes[i..i + n]);
                i += n;
            }
        }
        if seg.len() % 2 == 1 {
            seg.push(0x80); // no-op packet as padding
        }
        segments.push(seg);
    }
    let mut header = vec![0u8; 64];
    header[0..4].copy_from_slice(&(bps as u32).to_le_bytes());
    let mut offset = 64u32;
    for (i, seg) in segments.iter().enumerate() {
        header[4 + 4 * i..8 + 4 * i].copy_from_slice(&offset.to_le_bytes());
        offset += seg.len() as u32;
    }
    let mut out = header;
    for seg in segments {
        out.extend(seg);
    }
    out
}

/// The file for `s`.
pub fn write(s: &SliceSpec) -> Vec<u8> {
    write_with_frame(s, None)
}

/// The file for `s`, with `frame` as the single encapsulated fragment when given (JPEG tests).
pub fn write_with_frame(s: &SliceSpec, frame: Option<Vec<u8>>) -> Vec<u8> {
    let enc = match s.syntax {
        IMPLICIT_LE => Enc { explicit: false, big: false },
        EXPLICIT_BE => Enc { explicit: true, big: true },
        _ => Enc { explicit: true, big: false },
    };
    let mut ds_bytes = Vec::new();
    let add = |out: &mut Vec<u8>, tag: u32, value: Vec<u8>| {
        if !s.omit.contains(&tag) {
            element(out, &enc, tag, &value);
        }
    };
    let us = |v: u16| if enc.big { v.to_be_bytes().to_vec() } else { v.to_le_bytes().to_vec() };
    add(&mut ds_bytes, 0x0008_0016, text("1.2.840.10008.5.1.4.1.1.2", true));
    add(&mut ds_bytes, 0x0008_0018, text(&sop_uid(s), true));
    if let Some(st) = &s.study {
        add(&mut ds_bytes, 0x0008_0020, text(&st.date, false));
    }
    if let Some(m) = &s.modality {
        add(&mut ds_bytes, 0x0008_0060, text(m, false));
    }
    if let Some(st) = &s.study {
        add(&mut ds_bytes, 0x0008_1030, text(&st.description, false));
    }
    add(&mut ds_bytes, 0x0008_103E, text(&s.description, false));
    for (tag, value) in &s.extra {
        add(&mut ds_bytes, *tag, value.clone());
    }
    // A sequence of undefined length with one item of undefined length, holding an element with
    // a tag the reader keeps at top level (it must not be picked up from inside the sequence).
    if !s.omit.contains(&0x0008_1140) {
        element_len(&mut ds_bytes, &enc, 0x0008_1140, &[], u32::MAX);
        put16(&mut ds_bytes, 0xFFFE, enc.big);
        put16(&mut ds_bytes, 0xE000, enc.big);
        put32(&mut ds_bytes, u32::MAX, enc.big);
        element(&mut ds_bytes, &enc, 0x0028_0010, &us(9999));
        put16(&mut ds_bytes, 0xFFFE, enc.big);
        put16(&mut ds_bytes, 0xE00D, enc.big);
        put32(&mut ds_bytes, 0, enc.big);
        put16(&mut ds_bytes, 0xFFFE, enc.big);
        put16(&mut ds_bytes, 0xE0DD, enc.big);
        put32(&mut ds_bytes, 0, enc.big);
    }
    add(&mut ds_bytes, 0x0009_1001, text("private", false));
    if let Some(st) = &s.study {
        add(&mut ds_bytes, 0x0010_0010, text(&st.patient_name, false));
        add(&mut ds_bytes, 0x0010_0020, text(&st.patient_id, false));
    }
    if let Some(t) = s.thickness {
        add(&mut ds_bytes, 0x0018_0050, ds(&[t]));
    }
    if let Some(st) = &s.study {
        add(&mut ds_bytes, 0x0020_000D, text(&st.uid, true));
    }
    if let Some(u) = &s.series_uid {
        add(&mut ds_bytes, 0x0020_000E, text(u, true));
    }
    add(&mut ds_bytes, 0x0020_0011, text(&s.series_number.to_string(), false));
    add(&mut ds_bytes, 0x0020_0013, text(&s.instance.to_string(), false));
    if let Some(p) = s.position {
        add(&mut ds_bytes, 0x0020_0032, ds(&p));
    }
    if let Some(o) = s.orientation {
        add(&mut ds_bytes, 0x0020_0037, ds(&o));
    }
    add(&mut ds_bytes, 0x0028_0002, us(s.samples_per_pixel));
    add(&mut ds_bytes, 0x0028_0004, text(&s.photometric, false));
    add(&mut ds_bytes, 0x0028_0010, us(s.rows));
    add(&mut ds_bytes, 0x0028_0011, us(s.columns));
    if let Some(p) = s.pixel_spacing {
        add(&mut ds_bytes, 0x0028_0030, ds(&p));
    }
    add(&mut ds_bytes, 0x0028_0100, us(s.bits_allocated));
    add(&mut ds_bytes, 0x0028_0101, us(s.bits_stored));
    add(&mut ds_bytes, 0x0028_0102, us(s.bits_stored - 1));
    add(&mut ds_bytes, 0x0028_0103, us(u16::from(s.signed)));
    if let Some(b) = s.intercept {
        add(&mut ds_bytes, 0x0028_1052, ds(&[b]));
    }
    if let Some(m) = s.slope {
        add(&mut ds_bytes, 0x0028_1053, ds(&[m]));
    }
    if s.with_pixels {
        let encapsulated = frame.clone().or_else(|| (s.syntax == RLE).then(|| rle_frame(s)));
        match encapsulated {
            Some(mut f) => {
                if f.len() % 2 == 1 {
                    f.push(0);
                }
                put16(&mut ds_bytes, 0x7FE0, enc.big);
                put16(&mut ds_bytes, 0x0010, enc.big);
                ds_bytes.extend(b"OB\0\0");
                put32(&mut ds_bytes, u32::MAX, enc.big);
                for item in [Vec::new(), f] {
                    put16(&mut ds_bytes, 0xFFFE, enc.big);
                    put16(&mut ds_bytes, 0xE000, enc.big);
                    put32(&mut ds_bytes, item.len() as u32, enc.big);
                    ds_bytes.extend(item);
                }
                put16(&mut ds_bytes, 0xFFFE, enc.big);
                put16(&mut ds_bytes, 0xE0DD, enc.big);
                put32(&mut ds_bytes, 0, enc.big);
            }
            None => {
                let mut px = sample_bytes(s, enc.big);
                if s.pixel_len_delta < 0 {
                    px.truncate(px.len() - (-s.pixel_len_delta) as usize);
                } else {
                    px.extend(std::iter::repeat_n(0, s.pixel_len_delta as usize));
                }
                add(&mut ds_bytes, 0x7FE0_0010, px);
            }
        }
    }
    if s.syntax == DEFLATED {
        let mut z = flate2::write::DeflateEncoder::new(Vec::new(), flate2::Compression::default());
        z.write_all(&ds_bytes).unwrap();
        ds_bytes = z.finish().unwrap();
    }
    if !s.preamble {
        return ds_bytes;
    }
    let meta_enc = Enc { explicit: true, big: false };
    let mut meta = Vec::new();
    element(&mut meta, &meta_enc, 0x0002_0001, &[0, 1]);
    element(&mut meta, &meta_enc, 0x0002_0002, &text("1.2.840.10008.5.1.4.1.1.2", true));
    element(&mut meta, &meta_enc, 0x0002_0003, &text(&sop_uid(s), true));
    element(&mut meta, &meta_enc, 0x0002_0010, &text(s.syntax, true));
    let mut out = vec![0u8; 128];
    out.extend(b"DICM");
    element(&mut out, &meta_enc, 0x0002_0000, &(meta.len() as u32).to_le_bytes());
    out.extend(meta);
    out.extend(ds_bytes);
    out
}

/// A sequence of defined length holding `items` (each of defined length).
fn sequence_defined(out: &mut Vec<u8>, enc: &Enc, tag: u32, items: &[Vec<u8>]) {
    let mut value = Vec::new();
    for item in items {
        put16(&mut value, 0xFFFE, enc.big);
        put16(&mut value, 0xE000, enc.big);
        put32(&mut value, item.len() as u32, enc.big);
        value.extend(item);
    }
    element(out, enc, tag, &value);
}

/// A sequence of undefined length holding `items` (each of undefined length).
fn sequence_undefined(out: &mut Vec<u8>, enc: &Enc, tag: u32, items: &[Vec<u8>]) {
    element_len(out, enc, tag, &[], u32::MAX);
    for item in items {
        put16(out, 0xFFFE, enc.big);
        put16(out, 0xE000, enc.big);
        put32(out, u32::MAX, enc.big);
        out.extend(item);
        put16(out, 0xFFFE, enc.big);
        put16(out, 0xE00D, enc.big);
        put32(out, 0, enc.big);
    }
    put16(out, 0xFFFE, enc.big);
    put16(out, 0xE0DD, enc.big);
    put32(out, 0, enc.big);
}

/// One enhanced (multi-frame) CT file of the slices `specs`, stored in the frame order `order`
/// (a permutation of their indices): the attributes every slice shares (orientation, pixel
/// spacing, thickness, rescale) in the Shared Functional Groups (defined lengths), each frame's
/// position in the Per-frame Functional Groups (undefined lengths, with a Frame Content item the
/// reader must skip), the pixels native or, for `RLE`, one fragment a frame. No top-level
/// position, orientation or rescale.
pub fn enhanced(specs: &[SliceSpec], order: &[usize]) -> Vec<u8> {
    let s0 = &specs[0];
    let enc = match s0.syntax {
        IMPLICIT_LE => Enc { explicit: false, big: false },
        _ => Enc { explicit: true, big: false },
    };
    let us = |v: u16| v.to_le_bytes().to_vec();
    let mut d = Vec::new();
    element(&mut d, &enc, 0x0008_0016, &text("1.2.840.10008.5.1.4.1.1.2.1", true));
    element(&mut d, &enc, 0x0008_0018, &text("1.2.3.4.99", true));
    if let Some(m) = &s0.modality {
        element(&mut d, &enc, 0x0008_0060, &text(m, false));
    }
    element(&mut d, &enc, 0x0008_103E, &text(&s0.description, false));
    if let Some(u) = &s0.series_uid {
        element(&mut d, &enc, 0x0020_000E, &text(u, true));
    }
    element(&mut d, &enc, 0x0020_0011, &text(&s0.series_number.to_string(), false));
    element(&mut d, &enc, 0x0020_0013, &text("1", false));
    element(&mut d, &enc, 0x0028_0002, &us(1));
    element(&mut d, &enc, 0x0028_0004, &text(&s0.photometric, false));
    element(&mut d, &enc, 0x0028_0008, &text(&order.len().to_string(), false));
    element(&mut d, &enc, 0x0028_0010, &us(s0.rows));
    element(&mut d, &enc, 0x0028_0011, &us(s0.columns));
    element(&mut d, &enc, 0x0028_0100, &us(s0.bits_allocated));
    element(&mut d, &enc, 0x0028_0101, &us(s0.bits_stored));
    element(&mut d, &enc, 0x0028_0102, &us(s0.bits_stored - 1));
    element(&mut d, &enc, 0x0028_0103, &us(u16::from(s0.signed)));
    let one = |tag: u32, value: Vec<u8>| {
        let mut v = Vec::new();
        element(&mut v, &enc, tag, &value);
        v
    };
    let mut shared = Vec::new();
    if let Some(o) = s0.orientation {
        sequence_defined(&mut shared, &enc, 0x0020_9116, &[one(0x0020_0037, ds(&o))]);
    }
    let mut measures = Vec::new();
    if let Some(p) = s0.pixel_spacing {
        element(&mut measures, &enc, 0x0018_0050, &ds(&[s0.thickness.unwrap_or(1.0)]));
        element(&mut measures, &enc, 0x0028_0030, &ds(&p));
    }
    sequence_defined(&mut shared, &enc, 0x0028_9110, &[measures]);
    let mut transform = Vec::new();
    element(&mut transform, &enc, 0x0028_1052, &ds(&[s0.intercept.unwrap_or(0.0)]));
    element(&mut transform, &enc, 0x0028_1053, &ds(&[s0.slope.unwrap_or(1.0)]));
    element(&mut transform, &enc, 0x0028_1054, &text("HU", false));
    sequence_defined(&mut shared, &enc, 0x0028_9145, &[transform]);
    sequence_defined(&mut d, &enc, 0x5200_9229, &[shared]);
    let per_frame: Vec<Vec<u8>> = order
        .iter()
        .map(|&k| {
            let mut item = Vec::new();
            let mut content = Vec::new();
            element(&mut content, &enc, 0x0020_9157, &(k as u32 + 1).to_le_bytes());
            sequence_undefined(&mut item, &enc, 0x0020_9111, &[content]);
            if let Some(p) = specs[k].position {
                sequence_undefined(&mut item, &enc, 0x0020_9113, &[one(0x0020_0032, ds(&p))]);
            }
            item
        })
        .collect();
    sequence_undefined(&mut d, &enc, 0x5200_9230, &per_frame);
    if s0.syntax == RLE {
        put16(&mut d, 0x7FE0, false);
        put16(&mut d, 0x0010, false);
        d.extend(b"OB\0\0");
        put32(&mut d, u32::MAX, false);
        let mut frames = vec![Vec::new()];
        frames.extend(order.iter().map(|&k| {
            let mut f = rle_frame(&specs[k]);
            if f.len() % 2 == 1 {
                f.push(0);
            }
            f
        }));
        for item in frames {
            put16(&mut d, 0xFFFE, false);
            put16(&mut d, 0xE000, false);
            put32(&mut d, item.len() as u32, false);
            d.extend(item);
        }
        put16(&mut d, 0xFFFE, false);
        put16(&mut d, 0xE0DD, false);
        put32(&mut d, 0, false);
    } else {
        let px: Vec<u8> = order.iter().flat_map(|&k| sample_bytes(&specs[k], false)).collect();
        element(&mut d, &enc, 0x7FE0_0010, &px);
    }
    let meta_enc = Enc { explicit: true, big: false };
    let mut meta = Vec::new();
    element(&mut meta, &meta_enc, 0x0002_0001, &[0, 1]);
    element(&mut meta, &meta_enc, 0x0002_0002, &text("1.2.840.10008.5.1.4.1.1.2.1", true));
    element(&mut meta, &meta_enc, 0x0002_0003, &text("1.2.3.4.99", true));
    element(&mut meta, &meta_enc, 0x0002_0010, &text(s0.syntax, true));
    let mut out = vec![0u8; 128];
    out.extend(b"DICM");
    element(&mut out, &meta_enc, 0x0002_0000, &(meta.len() as u32).to_le_bytes());
    out.extend(meta);
    out.extend(d);
    out
}

/// A CSA image header (`SV10` layout) holding `NumberOfImagesInMosaic` and, when given,
/// `SliceNormalVector`.
pub fn csa_header(images: usize, normal: Option<[f64; 3]>) -> Vec<u8> {
    let mut tags: Vec<(&str, Vec<String>)> = vec![("EchoLinePosition", vec!["32".into()])];
    tags.push(("NumberOfImagesInMosaic", vec![images.to_string()]));
    if let Some(n) = normal {
        tags.push(("SliceNormalVector", n.iter().map(|v| format!("{v:.8}")).collect()));
    }
    let mut out = b"SV10\x04\x03\x02\x01".to_vec();
    out.extend((tags.len() as u32).to_le_bytes());
    out.extend(77u32.to_le_bytes());
    for (name, values) in tags {
        let mut n = [0u8; 64];
        n[..name.len()].copy_from_slice(name.as_bytes());
        out.extend(n);
        out.extend((values.len() as i32).to_le_bytes()); // vm
        out.extend(b"IS\0\0"); // vr
        out.extend(6i32.to_le_bytes()); // syngodt
        out.extend((values.len() as i32).to_le_bytes()); // nitems
        out.extend(77i32.to_le_bytes());
        for v in values {
            let mut bytes = v.into_bytes();
            bytes.push(0);
            let len = bytes.len() as i32;
            for _ in 0..2 {
                out.extend(len.to_le_bytes());
            }
            out.extend(77i32.to_le_bytes());
            out.extend(len.to_le_bytes());
            while bytes.len() % 4 != 0 {
                bytes.push(0);
            }
            out.extend(bytes);
        }
    }
    out
}

/// One Siemens mosaic file of the axial slices `specs` (equal size, one `spacing` apart along
/// the normal): their tiles row by row in the smallest square grid, Image Position (Patient) the
/// mosaic's top-left corner as scanners write it, the tile count in the CSA header (`csa`) or
/// in the private (0019,100A).
pub fn mosaic(specs: &[SliceSpec], spacing: f64, csa: bool) -> Vec<u8> {
    let n = specs.len();
    let grid = (1..).find(|g: &usize| g * g >= n).unwrap();
    let (rows, cols) = (specs[0].rows as usize, specs[0].columns as usize);
    let (mr, mc) = (rows * grid, cols * grid);
    let mut pixels = vec![0i64; mr * mc];
    for (k, s) in specs.iter().enumerate() {
        let (r0, c0) = (k / grid * rows, k % grid * cols);
        for r in 0..rows {
            for c in 0..cols {
                pixels[(r0 + r) * mc + c0 + c] = s.pixels[r * cols + c];
            }
        }
    }
    let s0 = &specs[0];
    let mut m = s0.clone();
    m.rows = mr as u16;
    m.columns = mc as u16;
    m.pixels = pixels;
    let o = s0.orientation.unwrap();
    let ps = s0.pixel_spacing.unwrap();
    let p = s0.position.unwrap();
    let (dx, dy) = ((mc - cols) as f64 / 2.0 * ps[1], (mr - rows) as f64 / 2.0 * ps[0]);
    m.position = Some([0, 1, 2].map(|a| p[a] - o[a] * dx - o[3 + a] * dy));
    m.modality = Some("MR".into());
    m.extra = vec![
        (0x0008_0008, text("ORIGINAL\\PRIMARY\\M\\ND\\MOSAIC", false)),
        (0x0018_0088, ds(&[spacing])),
        (0x0019_0010, text("SIEMENS MR HEADER", false)),
    ];
    if csa {
        m.extra.push((0x0029_1010, csa_header(n, None)));
    } else {
        m.extra.push((0x0019_100A, (n as u16).to_le_bytes().to_vec()));
    }
    write(&m)
}

/// The SOP Instance UID of `s`: the series UID and instance number when it has a study.
fn sop_uid(s: &SliceSpec) -> String {
    match (&s.study, &s.series_uid) {
        (Some(_), Some(series)) => format!("{series}.{}", s.instance),
        _ => format!("1.2.3.4.{}", s.instance),
    }
}

/// A series of `n` axial slices `rows x columns`, `dz` mm apart from `z0`, voxel `(i, j, k)`
/// stored as `f(i, j, k)`.
pub fn series(
    uid: &str,
    rows: u16,
    columns: u16,
    n: usize,
    z0: f64,
    dz: f64,
    f: impl Fn(usize, usize, usize) -> i64,
) -> Vec<SliceSpec> {
    (0..n)
        .map(|k| {
            let pixels = (0..rows as usize)
                .flat_map(|j| (0..columns as usize).map(move |i| (i, j)))
                .map(|(i, j)| f(i, j, k))
                .collect();
            let mut s = SliceSpec::ct(uid, rows, columns, z0 + dz * k as f64, pixels);
            s.instance = k as i64 + 1;
            s
        })
        .collect()
}

/// Named files of `specs`, `slice-NNN.dcm`.
pub fn files(prefix: &str, specs: &[SliceSpec]) -> Vec<(String, Vec<u8>)> {
    specs.iter().enumerate().map(|(i, s)| (format!("{prefix}{i:03}.dcm"), write(s))).collect()
}

/// A lossless JPEG (process 14, selection value 1, one component) of `s`'s stored samples
/// (masked to Bits Stored), precision `bits_allocated`, with one Huffman table giving every
/// difference category a 5-bit code.
pub fn jpeg_lossless(s: &SliceSpec) -> Vec<u8> {
    let precision = s.bits_allocated as u32;
    let mask: i64 = (1i64 << s.bits_stored) - 1;
    let w = s.columns as usize;
    let h = s.rows as usize;
    let px: Vec<i64> = s.pixels.iter().map(|v| v & mask).collect();
    let mut out = vec![0xFF, 0xD8];
    // SOF3
    out.extend([0xFF, 0xC3, 0, 11, precision as u8]);
    out.extend((h as u16).to_be_bytes());
    out.extend((w as u16).to_be_bytes());
    out.extend([1, 1, 0x11, 0]);
    // DHT: 17 symbols (categories 0..=16), all 5 bits long.
    out.extend([0xFF, 0xC4, 0, 36, 0x00]);
    let mut bits = [0u8; 16];
    bits[4] = 17;
    out.extend(bits);
    out.extend(0..=16u8);
    // SOS: predictor 1, point transform 0.
    out.extend([0xFF, 0xDA, 0, 8, 1, 1, 0x00, 1, 0, 0]);
    let mut data = Vec::new();
    let mut state = (0u64, 0u32);
    let put = |v: u64, len: u32, data: &mut Vec<u8>, state: &mut (u64, u32)| {
        let (acc, n) = state;
        *acc = (*acc << len) | (v & ((1u64 << len) - 1));
        *n += len;
        while *n >= 8 {
            let b = (*acc >> (*n - 8)) as u8;
            data.push(b);
            if b == 0xFF {
                data.push(0);
            }
            *n -= 8;
        }
    };
    let modulus = 1i64 << precision;
    for y in 0..h {
        for x in 0..w {
            let pred = match (x, y) {
                (0, 0) => 1i64 << (precision - 1),
                (_, 0) => px[x - 1],
                (0, _) => px[(y - 1) * w],
                _ => px[y * w + x - 1],
            };
            let mut diff = (px[y * w + x] - pred).rem_euclid(modulus);
            if diff >= modulus / 2 {
                diff -= modulus;
            }
            let ssss = if diff == 0 { 0 } else { 64 - diff.unsigned_abs().leading_zeros() };
            put(u64::from(ssss), 5, &mut data, &mut state);
            if (1..16).contains(&ssss) {
                let extra = if diff > 0 { diff } else { diff + (1 << ssss) - 1 };
                put(extra as u64, ssss, &mut data, &mut state);
            }
        }
    }
    if state.1 > 0 {
        let pad = 8 - state.1;
        put((1u64 << pad) - 1, pad, &mut data, &mut state);
    }
    out.extend(data);
    out.extend([0xFF, 0xD9]);
    out
}

/// A DCT JPEG (marker `sof`: 0xC0 baseline, 0xC1 extended) of `s`'s samples at `precision`
/// bits, one component, every quantiser 1 and every 8x8 block coded by its DC coefficient alone
/// (all AC coefficients 0). That is exact for pixels constant over each 8x8 block of the image
/// (checked here), so the decoded values are known.
pub fn jpeg_dct(s: &SliceSpec, sof: u8, precision: u8) -> Vec<u8> {
    let (w, h) = (s.columns as usize, s.rows as usize);
    let mut out = vec![0xFF, 0xD8];
    // DQT: table 0, 8-bit, all ones.
    out.extend([0xFF, 0xDB, 0, 67, 0x00]);
    out.extend([1u8; 64]);
    out.extend([0xFF, sof, 0, 11, precision]);
    out.extend((h as u16).to_be_bytes());
    out.extend((w as u16).to_be_bytes());
    out.extend([1, 1, 0x11, 0]);
    // DHT DC 0: 17 categories, all 5 bits long. DHT AC 0: EOB alone, code `0`.
    out.extend([0xFF, 0xC4, 0, 36, 0x00]);
    let mut bits = [0u8; 16];
    bits[4] = 17;
    out.extend(bits);
    out.extend(0..=16u8);
    out.extend([0xFF, 0xC4, 0, 20, 0x10, 1]);
    out.extend([0u8; 15]);
    out.push(0x00);
    // SOS: one component, tables 0/0, spectral 0..63, no approximation.
    out.extend([0xFF, 0xDA, 0, 8, 1, 1, 0x00, 0, 63, 0]);
    let mut data = Vec::new();
    let mut state = (0u64, 0u32);
    let put = |v: u64, len: u32, data: &mut Vec<u8>, state: &mut (u64, u32)| {
        let (acc, n) = state;
        *acc = (*acc << len) | (v & ((1u64 << len) - 1));
        *n += len;
        while *n >= 8 {
            let b = (*acc >> (*n - 8)) as u8;
            data.push(b);
            if b == 0xFF {
                data.push(0);
            }
            *n -= 8;
        }
    };
    let level = 1i64 << (precision - 1);
    let mut previous = 0i64;
    for by in 0..h.div_ceil(8) {
        for bx in 0..w.div_ceil(8) {
            let v = s.pixels[by * 8 * w + bx * 8];
            for y in by * 8..(by * 8 + 8).min(h) {
                for x in bx * 8..(bx * 8 + 8).min(w) {
                    assert_eq!(s.pixels[y * w + x], v, "jpeg_dct: pixels must be constant over each 8x8 block");
                }
            }
            // The forward DCT of a constant block: DC = 8 (v - level).
            let dc = 8 * (v - level);
            let diff = dc - previous;
            previous = dc;
            let ssss = if diff == 0 { 0 } else { 64 - diff.unsigned_abs().leading_zeros() };
            put(u64::from(ssss), 5, &mut data, &mut state);
            if ssss > 0 {
                let extra = if diff > 0 { diff } else { diff + (1 << ssss) - 1 };
                put(extra as u64, ssss, &mut data, &mut state);
            }
            put(0, 1, &mut data, &mut state);
        }
    }
    if state.1 > 0 {
        let pad = 8 - state.1;
        put((1u64 << pad) - 1, pad, &mut data, &mut state);
    }
    out.extend(data);
    out.extend([0xFF, 0xD9]);
    out
}

/// A raw DEFLATE stream of `head` followed by `mib` MiB of zero bytes, built from one compressed
/// MiB repeated (a block after a sync flush is byte-aligned and, over zeros, the same wherever it
/// sits), so a test does not deflate gigabytes.
#[must_use]
pub fn deflate_zeros(head: &[u8], mib: usize) -> Vec<u8> {
    use flate2::write::DeflateEncoder;
    let zeros = vec![0u8; 1 << 20];
    let mut z = DeflateEncoder::new(Vec::new(), flate2::Compression::fast());
    let _ = z.write_all(head);
    let _ = z.write_all(&zeros);
    let _ = z.flush();
    let first = std::mem::take(z.get_mut());
    let _ = z.write_all(&zeros);
    let _ = z.flush();
    let repeated = std::mem::take(z.get_mut());
    let last = z.finish().unwrap_or_default();
    let mut out = first;
    for _ in 1..mib {
        out.extend_from_slice(&repeated);
    }
    out.extend(last);
    out
}

/// `spec` (16-bit, its pixels all zero, whatever `spec.pixels` holds) as a Deflated Explicit VR
/// Little Endian file, cheap to build at any size: an inflation bomb for the budget tests.
#[must_use]
pub fn deflated_zero_slice(mut spec: SliceSpec) -> Vec<u8> {
    let pixel_bytes = usize::from(spec.rows) * usize::from(spec.columns) * 2;
    spec.with_pixels = false;
    spec.preamble = false;
    let mut head = write(&spec);
    // Pixel Data (7FE0,0010), OW, explicit little endian; the zeros after whole MiB go with the
    // head, which is compressed once.
    head.extend([0xE0, 0x7F, 0x10, 0x00]);
    head.extend(b"OW\0\0");
    head.extend(u32::try_from(pixel_bytes).unwrap_or(u32::MAX).to_le_bytes());
    head.extend(std::iter::repeat_n(0u8, pixel_bytes % (1 << 20)));
    let stream = deflate_zeros(&head, pixel_bytes >> 20);
    // The meta information of a deflated file, from the writer (its own deflated data set cut off).
    spec.syntax = DEFLATED;
    spec.preamble = true;
    let whole = write(&spec);
    spec.preamble = false;
    let own = write(&spec).len();
    let mut file = whole.get(..whole.len().saturating_sub(own)).unwrap_or_default().to_vec();
    file.extend(stream);
    file
}
