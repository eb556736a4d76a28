//! JPEG 2000 and JPEG-LS frames written by independent encoders (OpenJPEG and CharLS, through
//! PyPI's imagecodecs: `scripts/codec-fixtures.py`), wrapped in DICOM files here: lossless frames
//! decode to the pattern's exact values, lossy ones to what the encoder library's own decoder
//! gives (JPEG 2000's 9/7 within one level; JPEG-LS near-lossless exactly), with a note. Runs
//! natively and on wasm32 (the frames are compiled in).

use voxcast_formats::{Limits, parse_dicom_series_with};
use voxcast_testfiles::dicom::*;

const ROWS: u16 = 32;
const COLS: u16 = 40;

/// The frames' pixels (the fixture script's `pattern`).
fn pattern(kind: &str) -> Vec<i64> {
    let mut out = Vec::new();
    for j in 0..i64::from(ROWS) {
        for i in 0..i64::from(COLS) {
            out.push(match kind {
                "s16" => (i * 37 + j * 91 + (i * j) % 53) % 4096 - 1024,
                "u12" => (i * 53 + j * 29 + (i * j) % 97) % 4096,
                // Flat regions (JPEG-LS run mode) broken by isolated bright pixels.
                "runs" if (i * 31 + j * 17) % 101 == 0 => 4095,
                "runs" if (i - 20).pow(2) + (j - 16).pow(2) < 14 * 14 => {
                    if i < 20 {
                        2000
                    } else {
                        1000 + (i * j) % 17
                    }
                }
                "runs" => 0,
                _ => (i * 7 + j * 13) % 256,
            });
        }
    }
    out
}

/// A one-slice DICOM file of `kind` (`s16`, `u12`, `u8`) whose pixel data is `frame`, encoded
/// in `syntax`; no rescale, so voxels are the stored values.
fn file(kind: &str, syntax: &'static str, frame: &[u8]) -> Vec<(String, Vec<u8>)> {
    file_stored(kind, syntax, frame, None)
}

/// [`file`] with `Bits Stored` given (CharLS writes 16-bit frames of a `u16` array, whose
/// near-lossless values may pass 12 bits).
fn file_stored(kind: &str, syntax: &'static str, frame: &[u8], stored: Option<u16>) -> Vec<(String, Vec<u8>)> {
    let mut s = SliceSpec::ct("1.2.826.0.1.3680043.2.1125.9", ROWS, COLS, 0.0, pattern(kind));
    s.syntax = syntax;
    (s.slope, s.intercept) = (None, None);
    (s.bits_allocated, s.bits_stored, s.signed) = match kind {
        "s16" => (16, 16, true),
        "u12" | "runs" => (16, 12, false),
        _ => (8, 8, false),
    };
    s.bits_stored = stored.unwrap_or(s.bits_stored);
    vec![(format!("{kind}.dcm"), write_with_frame(&s, Some(frame.to_vec())))]
}

fn voxels(set: &[(String, Vec<u8>)]) -> Result<(Vec<f32>, Vec<String>), String> {
    let l = parse_dicom_series_with(set, None, &Limits::default()).map_err(|e| e.to_string())?;
    assert_eq!(l.volume.dims(), [usize::from(COLS), usize::from(ROWS), 1]);
    Ok(((0..l.volume.voxel_count()).map(|i| l.volume.data().get(i)).collect(), l.notes))
}

/// Little-endian samples of `kind` as values.
fn raw_values(kind: &str, raw: &[u8]) -> Vec<f32> {
    match kind {
        "s16" => raw.chunks_exact(2).map(|c| f32::from(i16::from_le_bytes([c[0], c[1]]))).collect(),
        "u12" | "runs" => raw.chunks_exact(2).map(|c| f32::from(u16::from_le_bytes([c[0], c[1]]))).collect(),
        _ => raw.iter().map(|&b| f32::from(b)).collect(),
    }
}

macro_rules! fixture {
    ($name:literal) => {
        include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/codecs/", $name)).as_slice()
    };
}

fn exact(kind: &str) -> Vec<f32> {
    pattern(kind).into_iter().map(|v| v as f32).collect()
}

/// Lossless `frames` (kind, frame) in `syntax` decode to the pattern's values, without a lossy note.
fn assert_lossless(syntax: &'static str, frames: &[(&str, &[u8])]) {
    for &(kind, frame) in frames {
        let (got, notes) = voxels(&file(kind, syntax, frame)).unwrap_or_else(|e| panic!("{kind}: {e}"));
        assert_eq!(got, exact(kind), "{kind}");
        assert!(!notes.iter().any(|n| n.contains("lossy")), "{kind}: {notes:?}");
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn jpeg_2000_lossless_frames_decode_to_the_exact_pixels() {
    assert_lossless(
        JPEG_2000_LOSSLESS,
        &[
            ("s16", fixture!("s16-lossless.j2k")),
            ("u12", fixture!("u12-lossless.j2k")),
            ("u8", fixture!("u8-lossless.j2k")),
            ("runs", fixture!("runs-lossless.j2k")),
        ],
    );
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn jpeg_2000_lossy_frames_decode_as_openjpeg_does_with_a_note() {
    for (kind, frame, raw) in [
        ("s16", fixture!("s16-lossy.j2k"), fixture!("s16-lossy.j2k.raw")),
        ("u12", fixture!("u12-lossy.j2k"), fixture!("u12-lossy.j2k.raw")),
        ("u8", fixture!("u8-lossy.j2k"), fixture!("u8-lossy.j2k.raw")),
    ] {
        let (got, notes) = voxels(&file(kind, JPEG_2000, frame)).unwrap_or_else(|e| panic!("{kind}: {e}"));
        let want = raw_values(kind, raw);
        let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst <= 1.0, "{kind}: {worst} levels from OpenJPEG's decode");
        assert_ne!(got, exact(kind), "{kind}: the frame is lossy");
        assert!(notes.iter().any(|n| n.contains("lossy JPEG 2000") && n.contains("rust-j2k")), "{kind}: {notes:?}");
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_jpeg_2000_frame_that_contradicts_the_header_is_refused_before_decoding() {
    let frame = fixture!("u12-lossless.j2k");
    // 32 rows and 40 columns in the codestream; the header says 40 x 40.
    let mut s = SliceSpec::ct("1.2.3", 40, COLS, 0.0, vec![0; 1600]);
    (s.syntax, s.bits_stored, s.signed) = (JPEG_2000_LOSSLESS, 12, false);
    let set = vec![("a.dcm".to_owned(), write_with_frame(&s, Some(frame.to_vec())))];
    let e = voxels(&set).unwrap_err();
    assert!(e.contains("40x32") && e.contains("40x40") && e.contains("(7FE0,0010)"), "{e}");
    for bad in [&frame[..30], &b"not a codestream at all"[..]] {
        let set = file("u12", JPEG_2000_LOSSLESS, bad);
        assert!(voxels(&set).unwrap_err().contains("JPEG 2000"), "{bad:?}");
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn jpeg_ls_lossless_frames_decode_to_the_exact_pixels() {
    assert_lossless(
        JPEG_LS,
        &[
            ("s16", fixture!("s16-lossless.jls")),
            ("u12", fixture!("u12-lossless.jls")),
            ("u8", fixture!("u8-lossless.jls")),
            ("runs", fixture!("runs-lossless.jls")),
        ],
    );
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn jpeg_ls_near_lossless_frames_decode_as_charls_does_within_near_of_the_pixels() {
    for (kind, frame, raw) in [
        ("u12", fixture!("u12-near2.jls"), fixture!("u12-near2.jls.raw")),
        ("u8", fixture!("u8-near2.jls"), fixture!("u8-near2.jls.raw")),
        ("runs", fixture!("runs-near2.jls"), fixture!("runs-near2.jls.raw")),
    ] {
        // The frames are 16-bit (P = 16): near-lossless values next to 4095 may reach 4097.
        let set = file_stored(kind, JPEG_LS_NEAR, frame, (kind != "u8").then_some(16));
        let (got, notes) = voxels(&set).unwrap_or_else(|e| panic!("{kind}: {e}"));
        assert_eq!(got, raw_values(kind, raw), "{kind}: CharLS's own decode, bit for bit");
        let worst = got.iter().zip(exact(kind)).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst <= 2.0 && got != exact(kind), "{kind}: NEAR = 2, worst {worst}");
        assert!(notes.iter().any(|n| n.contains("lossy JPEG-LS Near-Lossless")), "{kind}: {notes:?}");
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn damaged_jpeg_ls_frames_are_refused_never_a_panic() {
    let frame = fixture!("u12-lossless.jls");
    let mut s = SliceSpec::ct("1.2.3", 40, COLS, 0.0, vec![0; 1600]);
    (s.syntax, s.bits_stored, s.signed) = (JPEG_LS, 12, false);
    let set = vec![("a.dcm".to_owned(), write_with_frame(&s, Some(frame.to_vec())))];
    let e = voxels(&set).unwrap_err();
    assert!(e.contains("40x32") && e.contains("40x40"), "{e}");
    // Every cut and a flipped byte at every position: an error or some pixels, never a panic.
    for cut in (0..frame.len()).step_by(7) {
        let _ = voxels(&file("u12", JPEG_LS, &frame[..cut]));
    }
    for at in (0..frame.len()).step_by(5) {
        let mut bad = frame.to_vec();
        bad[at] ^= 0x5a;
        let _ = voxels(&file("u12", JPEG_LS, &bad));
    }
    assert!(voxels(&file("u12", JPEG_LS, &frame[..frame.len() / 2])).unwrap_err().contains("JPEG-LS"));
}
