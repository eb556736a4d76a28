//! DICOM series: synthetic series written by `voxcast_testfiles::dicom`, in every supported transfer
//! syntax, sorted, spaced and rescaled; several series in one set; and every bad series refused
//! with the file and the attribute named. Runs natively and on wasm32 (Node, wasm-bindgen-test:
//! `scripts/test.sh`), where the viewer parses dropped series.

use voxcast_core::{Modality, VoxelData};
use voxcast_formats::{
    Format, FormatError, Limits, detect_and_parse, list_dicom_series, parse_dicom_series, parse_dicom_series_with,
};
use voxcast_testfiles::dicom::*;

const UID: &str = "1.2.826.0.1.3680043.2.1125.1";
const ROWS: u16 = 3;
const COLS: u16 = 5;
const N: usize = 4;

/// Stored value of voxel (i, j, k): spans negative HU after the -1024 intercept.
fn stored(i: usize, j: usize, k: usize) -> i64 {
    (i * 300 + j * 70 + k * 11) as i64
}

fn ct_series() -> Vec<SliceSpec> {
    series(UID, ROWS, COLS, N, 40.0, 2.5, stored)
}

/// Deterministic shuffle: odd positions descending, then even positions ascending.
fn shuffled<T: Clone>(v: &[T]) -> Vec<T> {
    let odd = v.iter().skip(1).step_by(2).rev();
    let even = v.iter().step_by(2);
    odd.chain(even).cloned().collect()
}

fn f32s(l: &voxcast_formats::Loaded) -> Vec<f32> {
    match l.volume.data() {
        VoxelData::F32(v) => v.clone(),
        other => panic!("expected f32 voxels, got {:?}", other.voxel_type()),
    }
}

fn expected_hu(slope: f64, intercept: f64) -> Vec<f32> {
    let mut out = Vec::new();
    for k in 0..N {
        for j in 0..ROWS as usize {
            for i in 0..COLS as usize {
                out.push((stored(i, j, k) as f64 * slope + intercept) as f32);
            }
        }
    }
    out
}

fn err_text(r: Result<voxcast_formats::Loaded, FormatError>) -> String {
    match r {
        Ok(l) => panic!("expected an error, loaded {:?}", l.volume.dims()),
        Err(e) => e.to_string(),
    }
}

fn assert_names(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "`{msg}` should contain `{p}`");
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn shuffled_files_sort_along_the_normal_with_spacing_from_positions_and_hu() {
    // Slice thickness says 5 mm; the positions say 2.5 mm: the positions win.
    let files = shuffled(&files("s", &ct_series()));
    assert_ne!(files[0].0, "s000.dcm");
    let l = parse_dicom_series(&files, None).unwrap();
    assert_eq!(l.format, Format::Dicom);
    assert_eq!(l.volume.dims(), [COLS as usize, ROWS as usize, N]);
    // Pixel Spacing is row spacing \ column spacing: i (along a row) gets the second value.
    assert_eq!(l.volume.spacing().to_array(), [0.75, 0.5, 2.5]);
    assert_eq!(f32s(&l), expected_hu(1.0, -1024.0));
    assert!(l.volume.value_range().0 < 0.0, "HU must be signed");
    assert_eq!(l.modality, Some(Modality::Ct));
    assert_eq!(l.name, "synthetic CT");
    let o = l.volume.orientation();
    assert!(o.is_identity_direction());
    assert_eq!(o.origin().to_array(), [-10.0, -20.0, 40.0]);
    assert!(l.notes.iter().any(|n| n.contains("Rescale") && n.contains("HU")), "{:?}", l.notes);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn descending_positions_and_an_oblique_orientation() {
    // Rows along (cos, sin, 0), columns along (0, 0, -1) (a coronal-ish oblique plane); the
    // normal is row x col; positions stacked along it, written in reverse order.
    let (c, s) = (0.6f64, 0.8f64);
    let row = [c, s, 0.0];
    let col = [0.0, 0.0, -1.0];
    let normal =
        [row[1] * col[2] - row[2] * col[1], row[2] * col[0] - row[0] * col[2], row[0] * col[1] - row[1] * col[0]];
    let base = [5.0, -3.0, 12.0];
    let mut specs = ct_series();
    for (k, sp) in specs.iter_mut().enumerate() {
        let d = 1.25 * k as f64;
        sp.position = Some([base[0] + normal[0] * d, base[1] + normal[1] * d, base[2] + normal[2] * d]);
        sp.orientation = Some([row[0], row[1], row[2], col[0], col[1], col[2]]);
        sp.instance = (N - k) as i64;
    }
    specs.reverse();
    let l = parse_dicom_series(&files("o", &specs), None).unwrap();
    let o = l.volume.orientation();
    let d = o.direction();
    let close = |a: [f32; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (f64::from(*x) - y).abs() < 1e-5);
    assert!(
        close(d.x_axis.to_array(), row) && close(d.y_axis.to_array(), col) && close(d.z_axis.to_array(), normal),
        "{d:?}"
    );
    assert!(close(o.origin().to_array(), base));
    assert!((l.volume.spacing().z - 1.25).abs() < 1e-6);
    assert_eq!(f32s(&l), expected_hu(1.0, -1024.0), "slice k=0 must be the one at the base position");
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn every_supported_transfer_syntax_reads_the_same_volume() {
    let reference = f32s(&parse_dicom_series(&files("a", &ct_series()), None).unwrap());
    for (syntax, preamble) in [
        (IMPLICIT_LE, true),
        (EXPLICIT_BE, true),
        (DEFLATED, true),
        (RLE, true),
        (IMPLICIT_LE, false),
        (EXPLICIT_LE, false),
    ] {
        let mut specs = ct_series();
        for s in &mut specs {
            s.syntax = syntax;
            s.preamble = preamble;
        }
        let l = parse_dicom_series(&shuffled(&files("t", &specs)), None)
            .unwrap_or_else(|e| panic!("{syntax} preamble {preamble}: {e}"));
        assert_eq!(f32s(&l), reference, "{syntax} preamble {preamble}");
        assert_eq!(l.volume.spacing().to_array(), [0.75, 0.5, 2.5]);
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn rle_with_8_and_16_bit_unsigned_and_runs() {
    for bits in [8u16, 16] {
        let mut specs = series(UID, 4, 6, 3, 0.0, 1.0, |i, j, k| if j == 1 { 7 } else { (i + 2 * j + 5 * k) as i64 });
        for s in &mut specs {
            s.syntax = RLE;
            s.bits_allocated = bits;
            s.bits_stored = bits;
            s.signed = false;
            s.slope = None;
            s.intercept = None;
        }
        let l = parse_dicom_series(&files("r", &specs), None).unwrap();
        let native: Vec<f32> = specs.iter().flat_map(|s| s.pixels.iter().map(|&v| v as f32)).collect();
        let got: Vec<f32> = (0..l.volume.voxel_count()).map(|i| l.volume.data().get(i)).collect();
        assert_eq!(got, native, "{bits} bit");
        let want = if bits == 8 { voxcast_core::VoxelType::U8 } else { voxcast_core::VoxelType::U16 };
        assert_eq!(l.volume.voxel_type(), want);
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn jpeg_lossless_frames_decode_to_the_native_volume() {
    let reference = parse_dicom_series(&files("a", &ct_series()), None).unwrap();
    for bits in [16u16, 8] {
        let mut specs = ct_series();
        if bits == 8 {
            specs = series(UID, ROWS, COLS, N, 40.0, 2.5, |i, j, k| (i * 40 + j * 9 + k) as i64);
            for s in &mut specs {
                s.bits_allocated = 8;
                s.bits_stored = 8;
                s.signed = false;
            }
        }
        let native = parse_dicom_series(&files("a", &specs), None).unwrap();
        let set: Vec<(String, Vec<u8>)> = specs
            .iter()
            .map(|s| {
                let mut s = s.clone();
                s.syntax = JPEG_LOSSLESS_SV1;
                (format!("j{}.dcm", s.instance), write_with_frame(&s, Some(jpeg_lossless(&s))))
            })
            .collect();
        let l = parse_dicom_series(&shuffled(&set), None).unwrap_or_else(|e| panic!("{bits} bit: {e}"));
        let got: Vec<f32> = (0..l.volume.voxel_count()).map(|i| l.volume.data().get(i)).collect();
        let want: Vec<f32> = (0..native.volume.voxel_count()).map(|i| native.volume.data().get(i)).collect();
        assert_eq!(got, want, "{bits} bit");
        if bits == 16 {
            assert_eq!(f32s(&l), f32s(&reference));
        }
    }
    // A frame whose size contradicts Rows/Columns is refused before decoding.
    let mut specs = ct_series();
    let set: Vec<(String, Vec<u8>)> = specs
        .iter_mut()
        .map(|s| {
            s.syntax = JPEG_LOSSLESS_SV1;
            let mut other = s.clone();
            other.columns = 4;
            other.pixels.truncate(4 * ROWS as usize);
            (format!("j{}.dcm", s.instance), write_with_frame(s, Some(jpeg_lossless(&other))))
        })
        .collect();
    let msg = err_text(parse_dicom_series(&set, None));
    assert_names(&msg, &["(7FE0,0010) Pixel Data", "JPEG frame is 4x3", "5x3"]);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn lossy_jpeg_baseline_and_extended_decode_at_8_bits_with_a_note() {
    // 8-bit unsigned, 20 x 12 (partial blocks at the right and bottom), constant per 8x8 block.
    let (rows, cols, n) = (12u16, 20u16, 3usize);
    let value = |i: usize, j: usize, k: usize| (20 + 90 * (i / 8) + 40 * (j / 8) + 5 * k) as i64;
    let mut specs = series(UID, rows, cols, n, 0.0, 2.0, value);
    for s in &mut specs {
        (s.bits_allocated, s.bits_stored, s.signed) = (8, 8, false);
        (s.slope, s.intercept) = (None, None);
    }
    let native = parse_dicom_series(&files("n", &specs), None).unwrap();
    assert!(!native.notes.iter().any(|m| m.contains("lossy")), "{:?}", native.notes);
    let want: Vec<u8> = (0..n)
        .flat_map(|k| (0..rows as usize).flat_map(move |j| (0..cols as usize).map(move |i| value(i, j, k) as u8)))
        .collect();
    assert_eq!(native.volume.data(), &VoxelData::U8(want.clone()));
    for (syntax, sof, name) in [
        (JPEG_BASELINE, 0xC0, "JPEG Baseline (1.2.840.10008.1.2.4.50)"),
        (JPEG_EXTENDED, 0xC1, "JPEG Extended (1.2.840.10008.1.2.4.51)"),
    ] {
        let set: Vec<(String, Vec<u8>)> = specs
            .iter()
            .map(|s| {
                let mut s = s.clone();
                s.syntax = syntax;
                (format!("j{}.dcm", s.instance), write_with_frame(&s, Some(jpeg_dct(&s, sof, 8))))
            })
            .collect();
        let l = parse_dicom_series(&shuffled(&set), None).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(l.volume.data(), &VoxelData::U8(want.clone()), "{name}");
        assert_eq!(l.volume.orientation(), native.volume.orientation(), "{name}");
        let note = format!("3 of 3 slices decoded from lossy {name}");
        assert!(l.notes.iter().any(|m| m.contains(&note)), "{name}: {:?}", l.notes);
    }
    // 12-bit DCT JPEG (Extended only) is refused, naming the file, the syntax and why.
    let mut specs = ct_series();
    for s in &mut specs {
        s.syntax = JPEG_EXTENDED;
        s.pixels.fill(1000);
    }
    let set: Vec<(String, Vec<u8>)> = specs
        .iter()
        .map(|s| (format!("x{}.dcm", s.instance), write_with_frame(s, Some(jpeg_dct(s, 0xC1, 12)))))
        .collect();
    let msg = err_text(parse_dicom_series(&set, None));
    assert_names(
        &msg,
        &[
            "`x1.dcm`",
            "(7FE0,0010) Pixel Data",
            "JPEG Extended (1.2.840.10008.1.2.4.51)",
            "Bits Allocated 16",
            "8 bits only",
        ],
    );
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn rescale_slope_and_the_type_policy_without_rescale() {
    let mut specs = ct_series();
    for s in &mut specs {
        s.slope = Some(2.0);
        s.intercept = Some(-1000.5);
    }
    assert_eq!(f32s(&parse_dicom_series(&files("m", &specs), None).unwrap()), expected_hu(2.0, -1000.5));

    // No rescale, signed, no negative voxel: u16 with a note.
    let mut specs = ct_series();
    for s in &mut specs {
        s.slope = None;
        s.intercept = None;
    }
    let l = parse_dicom_series(&files("u", &specs), None).unwrap();
    assert_eq!(l.volume.voxel_type(), voxcast_core::VoxelType::U16);
    assert!(l.notes.iter().any(|n| n.contains("int16 voxels are all >= 0")));

    // No rescale, signed with negatives (12 bits stored, sign-extended): f32, exact.
    for s in &mut specs {
        s.pixels.iter_mut().for_each(|v| *v -= 1500);
    }
    let l = parse_dicom_series(&files("n", &specs), None).unwrap();
    let want: Vec<f32> = expected_hu(1.0, -1500.0);
    assert_eq!(f32s(&l), want);
    assert_eq!(l.volume.value_range().0, -1500.0);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn several_series_are_listed_and_chosen_by_uid() {
    let big = ct_series();
    let mut small = series("1.2.3.999", 2, 2, 2, 0.0, 3.0, |i, _, _| i as i64);
    for s in &mut small {
        s.modality = Some("MR".into());
        s.description = "T1 small".into();
        s.series_number = 7;
        s.slope = None;
        s.intercept = None;
        s.signed = false;
    }
    let mut set = files("big", &big);
    set.extend(files("small", &small));
    set.push(("README.txt".into(), b"not dicom at all".to_vec()));
    let set = shuffled(&set);
    let listing = list_dicom_series(&set, &Limits::default()).unwrap();
    assert_eq!(listing.skipped, vec!["README.txt".to_owned()]);
    assert_eq!(listing.series.len(), 2);
    let first = &listing.series[0];
    assert_eq!((first.uid.as_str(), first.slices, first.modality.as_str()), (UID, N, "CT"));
    assert_eq!(first.dims, Some([COLS as usize, ROWS as usize, N]));
    let second = &listing.series[1];
    assert_eq!(
        (second.uid.as_str(), second.slices, second.modality.as_str(), second.description.as_str(), second.number),
        ("1.2.3.999", 2, "MR", "T1 small", Some(7))
    );
    assert_eq!(second.dims, Some([2, 2, 2]));

    let default = parse_dicom_series(&set, None).unwrap();
    assert_eq!(default.volume.dims(), [COLS as usize, ROWS as usize, N]);
    assert!(
        default.notes.iter().any(|n| n.contains("the set holds 2 series; loaded ")
            && n.contains("not #7 \"T1 small\" (MR, 2 images; UID 1.2.3.999)")),
        "the other series named by number, description, modality and count: {:?}",
        default.notes
    );
    assert_eq!(second.label(), "#7 \"T1 small\" (MR, 2 images; UID 1.2.3.999)");
    let mut bare = second.clone();
    (bare.uid, bare.description, bare.modality, bare.number, bare.slices) =
        (String::new(), " ".into(), String::new(), None, 1);
    assert_eq!(bare.label(), "(modality not stated, 1 image; no UID)");
    assert!(default.notes.iter().any(|n| n.contains("README.txt") && n.contains("skipped")));
    let mr = parse_dicom_series(&set, Some("1.2.3.999")).unwrap();
    assert_eq!(mr.volume.dims(), [2, 2, 2]);
    assert_eq!(mr.modality, Some(Modality::Mr));
    assert_eq!(mr.volume.spacing().z, 3.0);
    let msg = err_text(parse_dicom_series(&set, Some("9.9")));
    assert_names(&msg, &["(0020,000E) Series Instance UID", "9.9", UID, "1.2.3.999"]);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn one_file_is_a_one_slice_volume_via_detect() {
    let mut s = ct_series().remove(0);
    s.thickness = Some(3.0);
    let bytes = write(&s);
    let l = detect_and_parse("scans/one.dcm", &bytes, voxcast_formats::NoDataFiles).unwrap();
    assert_eq!(l.volume.dims(), [COLS as usize, ROWS as usize, 1]);
    assert_eq!(l.volume.spacing().z, 3.0);
    assert_eq!(l.name, "one");
}

// ---- bad series --------------------------------------------------------------------------------

fn bad(edit: impl Fn(&mut Vec<SliceSpec>)) -> String {
    let mut specs = ct_series();
    edit(&mut specs);
    err_text(parse_dicom_series(&shuffled(&files("b", &specs)), None))
}

/// The file a bad series' error names, and the message. The files come shuffled; the named file
/// must not depend on that order.
fn bad_file(edit: impl Fn(&mut Vec<SliceSpec>)) -> (String, String) {
    let mut specs = ct_series();
    edit(&mut specs);
    let set = files("b", &specs);
    let mut reversed = set.clone();
    reversed.reverse();
    let named = |files: &[(String, Vec<u8>)]| match parse_dicom_series(files, None) {
        Err(e) => match &e {
            FormatError::Dicom { file, .. } => (file.clone(), e.to_string()),
            _ => panic!("expected a DICOM error, got {e}"),
        },
        Ok(l) => panic!("expected an error, loaded {:?}", l.volume.dims()),
    };
    let first = named(&shuffled(&set));
    assert_eq!(named(&reversed), first, "the error must not depend on the order of the files");
    first
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn mixed_sizes_orientations_and_types_name_the_file_and_tag() {
    // The file named is the first by name that differs from the first by name (the reference,
    // named in the message too), whatever order the files come in.
    let (file, msg) = bad_file(|s| {
        s[2].rows = 4;
        s[2].pixels.extend([0; COLS as usize]);
    });
    assert_eq!(file, "b002.dcm", "{msg}");
    assert_names(&msg, &["(0028,0010) Rows", "mixes image sizes", "4 differs from the 3 of `b000.dcm`"]);
    let (file, msg) = bad_file(|s| {
        for x in &mut s[1..] {
            x.columns = 6;
            x.pixels = vec![0; ROWS as usize * 6];
        }
    });
    assert_eq!(file, "b001.dcm", "{msg}");
    assert_names(&msg, &["(0028,0011) Columns", "6 differs from the 5 of `b000.dcm`"]);
    let (file, msg) = bad_file(|s| s[1].orientation = Some([0.0, 1.0, 0.0, 1.0, 0.0, 0.0]));
    assert_eq!(file, "b001.dcm", "{msg}");
    assert_names(&msg, &["(0020,0037) Image Orientation (Patient)", "mixes orientations", "`b000.dcm`"]);
    let (file, msg) = bad_file(|s| s[3].pixel_spacing = Some([0.5, 0.8]));
    assert_eq!(file, "b003.dcm", "{msg}");
    assert_names(&msg, &["(0028,0030) Pixel Spacing", "`b000.dcm`"]);
    // The odd one out is the reference: the next file by name is the first to differ from it.
    let (file, msg) = bad_file(|s| s[0].bits_stored = 16);
    assert_eq!(file, "b001.dcm", "{msg}");
    assert_names(&msg, &["(0028,0101) Bits Stored", "12 differs from the 16 of `b000.dcm`"]);
    let (file, msg) = bad_file(|s| s[2].bits_stored = 10);
    assert_eq!(file, "b002.dcm", "{msg}");
    assert_names(&msg, &["(0028,0101) Bits Stored", "10 differs from the 12 of `b000.dcm`"]);
    let msg = bad(|s| s.iter_mut().for_each(|x| x.samples_per_pixel = 3));
    assert_names(&msg, &["(0028,0002) Samples per Pixel", "one sample"]);
    let msg = bad(|s| s.iter_mut().for_each(|x| x.photometric = "PALETTE COLOR".into()));
    assert_names(&msg, &["(0028,0004) Photometric Interpretation", "PALETTE COLOR"]);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn missing_slices_duplicates_and_off_line_positions() {
    let msg = bad(|s| {
        s.remove(2);
    });
    assert_names(
        &msg,
        &["b001.dcm and b002.dcm", "(0020,0032) Image Position (Patient)", "uneven slice spacing", "1 missing slice"],
    );
    let msg = bad(|s| s[2].position = s[1].position);
    assert_names(&msg, &["duplicate slice position", "b001.dcm", "b002.dcm", "(0020,0032)"]);
    let msg = bad(|s| s[2].position = Some([-9.0, -20.0, 45.0]));
    assert_names(&msg, &["b002.dcm", "off the line", "(0020,0032)"]);
    // Within the tolerance (1 % of the spacing): accepted.
    let mut specs = ct_series();
    specs[2].position = Some([-10.0, -20.0, 45.0 + 0.01]);
    parse_dicom_series(&files("ok", &specs), None).unwrap();
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn missing_required_attributes_name_file_and_tag() {
    for (tag, name) in [
        (0x0028_0010u32, "(0028,0010) Rows"),
        (0x0028_0011, "(0028,0011) Columns"),
        (0x0028_0100, "(0028,0100) Bits Allocated"),
        (0x0028_0103, "(0028,0103) Pixel Representation"),
        (0x0028_0002, "(0028,0002) Samples per Pixel"),
        (0x0028_0004, "(0028,0004) Photometric Interpretation"),
        (0x0020_0032, "(0020,0032) Image Position (Patient)"),
        (0x0020_0037, "(0020,0037) Image Orientation (Patient)"),
    ] {
        let (file, msg) = bad_file(|s| {
            for x in s.iter_mut() {
                x.omit.push(tag);
            }
        });
        assert_names(&msg, &[name, "missing"]);
        assert_eq!(file, "b000.dcm", "{msg}");
        let (file, msg) = bad_file(|s| s[1].omit.push(tag));
        assert_names(&msg, &[name]);
        assert_eq!(file, "b001.dcm", "{msg}");
    }
    // No Series Instance UID: the file is its own group; loading it by the empty UID names it.
    let mut specs = ct_series();
    specs[0].series_uid = None;
    let set = files("b", &specs);
    let listing = list_dicom_series(&set, &Limits::default()).unwrap();
    assert_eq!(listing.series.len(), 2);
    let msg = err_text(parse_dicom_series(&set, Some("")));
    assert_names(&msg, &["b000.dcm", "(0020,000E) Series Instance UID", "missing"]);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_non_image_file_in_the_series_and_wrong_pixel_lengths() {
    let msg = bad(|s| s[1].with_pixels = false);
    assert_names(&msg, &["b001.dcm", "(7FE0,0010) Pixel Data", "not an image"]);
    let msg = bad(|s| s[2].pixel_len_delta = -2);
    assert_names(&msg, &["b002.dcm", "(7FE0,0010) Pixel Data", "28 bytes", "need 30"]);
    let msg = bad(|s| s[2].pixel_len_delta = 4);
    assert_names(&msg, &["b002.dcm", "(7FE0,0010) Pixel Data", "34 bytes"]);
    let msg = bad(|s| {
        for x in s.iter_mut() {
            x.syntax = RLE;
        }
        x_truncate_rle(&mut s[1]);
    });
    assert_names(&msg, &["(7FE0,0010) Pixel Data", "RLE"]);
}

/// Makes the RLE frame of `s` decode short: fewer pixels in the spec than rows x columns.
fn x_truncate_rle(s: &mut SliceSpec) {
    s.pixels.truncate(s.pixels.len() - 3);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn non_dicom_files_are_skipped_but_broken_dicom_files_are_errors() {
    let mut set = files("b", &ct_series());
    set.push((".DS_Store".into(), vec![0, 0, 0, 1, b'B', b'u', b'd', b'1']));
    let l = parse_dicom_series(&set, None).unwrap();
    assert!(l.notes.iter().any(|n| n.contains(".DS_Store")));

    // Bytes that start like a bare data set (group 0008) but do not walk as one: not DICOM.
    let mut set = files("b", &ct_series());
    set.push(("thumbs.db".into(), vec![0x08, 0x00, 0x05, 0x00, 0xFF, 0xFF, 0xFF, 0x7F, 1, 2]));
    let l = parse_dicom_series(&set, None).unwrap();
    assert!(l.notes.iter().any(|n| n.contains("thumbs.db")), "{:?}", l.notes);

    let only: Vec<(String, Vec<u8>)> = vec![("a.txt".into(), b"hello".to_vec())];
    let e = parse_dicom_series(&only, None).unwrap_err();
    assert!(matches!(e, FormatError::BadMagic { format: Format::Dicom, .. }), "{e}");

    let mut set = files("b", &ct_series());
    let cut = set[2].1.len() - 7;
    set[2].1.truncate(cut);
    let msg = err_text(parse_dicom_series(&set, None));
    assert_names(&msg, &["b002.dcm", "(7FE0,0010)", "truncated"]);

    let mut set = files("b", &ct_series());
    set[1].1.truncate(140);
    let msg = err_text(parse_dicom_series(&set, None));
    assert_names(&msg, &["b001.dcm", "truncated"]);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn unsupported_compression_and_multi_frame_are_clear_errors() {
    let msg = bad(|s| {
        for x in s.iter_mut() {
            x.syntax = JPEG_LS;
        }
    });
    // Written natively under a JPEG-LS UID: the reader sees native pixels where fragments belong.
    assert_names(&msg, &["(7FE0,0010) Pixel Data", "JPEG-LS"]);
    // The series with four bytes of garbage as each slice's one fragment, under `syntax`.
    let garbage = |syntax: &'static str| -> Vec<(String, Vec<u8>)> {
        ct_series()
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let s = SliceSpec { syntax, ..s.clone() };
                (format!("j{i}.dcm"), write_with_frame(&s, Some(vec![1, 2, 3, 4])))
            })
            .collect()
    };
    let msg = err_text(parse_dicom_series(&garbage(JPEG_LS), None));
    assert_names(&msg, &["(7FE0,0010) Pixel Data", "JPEG-LS Lossless", "not a JPEG-LS stream"]);
    // A syntax the reader does not decode (High-Throughput JPEG 2000) is named.
    let msg = err_text(parse_dicom_series(&garbage("1.2.840.10008.1.2.4.201"), None));
    assert_names(&msg, &["(0002,0010) Transfer Syntax UID", "1.2.840.10008.1.2.4.201", "cannot be decoded"]);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_volume_budget_is_checked_before_allocation() {
    let set = files("b", &ct_series());
    let e = parse_dicom_series_with(&set, None, &Limits::with_max_bytes(100)).unwrap_err();
    assert!(matches!(e, FormatError::TooLarge { format: Format::Dicom, .. }), "{e}");
    parse_dicom_series_with(&set, None, &Limits::with_max_bytes(4 * 60)).unwrap();
    // A deflated data set inflates no further than the budget.
    let mut specs = ct_series();
    specs.iter_mut().for_each(|s| s.syntax = DEFLATED);
    let e = parse_dicom_series_with(&files("d", &specs), None, &Limits::with_max_bytes(200)).unwrap_err();
    assert!(matches!(e, FormatError::DecompressedTooLarge { format: Format::Dicom, .. }), "{e}");
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_zip_of_the_series_unpacks_within_twice_the_budget() {
    use std::io::Write;
    let set = files("study/IM", &ct_series());
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    z.add_directory("study/", opts).unwrap();
    for (name, bytes) in &set {
        z.start_file(name.as_str(), opts).unwrap();
        z.write_all(bytes).unwrap();
    }
    let archive = z.finish().unwrap().into_inner();
    let unzipped = voxcast_formats::unzip_files(&archive, &Limits::default()).unwrap();
    assert_eq!(unzipped, set, "directories are left out, files kept in order");
    let total: usize = set.iter().map(|(_, b)| b.len()).sum();
    let e = voxcast_formats::unzip_files(&archive, &Limits::with_max_bytes((total / 2 - 1) as u64)).unwrap_err();
    assert!(matches!(e, FormatError::InflationBudget { format: Format::Dicom, codec: "zip", .. }), "{e}");
    voxcast_formats::unzip_files(&archive, &Limits::with_max_bytes(total.div_ceil(2) as u64)).unwrap();
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn hostile_bytes_never_panic() {
    // Every prefix and a sweep of single-byte corruptions of a valid file (each syntax).
    for syntax in [EXPLICIT_LE, IMPLICIT_LE, EXPLICIT_BE, DEFLATED, RLE] {
        let mut s = ct_series().remove(0);
        s.syntax = syntax;
        let good = write(&s);
        for cut in 0..good.len() {
            let _ = parse_dicom_series(&[("x.dcm", &good[..cut])], None);
        }
        for at in (0..good.len()).step_by(3) {
            for v in [0x00, 0xFF, 0x7F, 0x80] {
                let mut b = good.clone();
                b[at] = v;
                let _ = parse_dicom_series(&[("x.dcm", b.as_slice())], None);
            }
        }
    }
}

/// Found at 7560a40: a zip of deflated files, each within the volume limit, was held inflated
/// all at once. Every inflating path now charges one budget for the whole parse.
#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn deflated_rle_and_zip_inflation_share_one_budget_per_parse() {
    use voxcast_formats::Inflation;
    for syntax in [DEFLATED, RLE] {
        let mut specs = ct_series();
        specs.iter_mut().for_each(|s| s.syntax = syntax);
        let set = files("s", &specs);
        // Each file alone is far below the volume limit; together they pass the budget.
        let limits = Limits::default().with_inflation(Inflation::new(70, "--max-inflate-mb"));
        let e = parse_dicom_series_with(&set, None, &limits).unwrap_err();
        assert!(matches!(e, FormatError::InflationBudget { format: Format::Dicom, .. }), "{syntax}: {e}");
        let msg = e.to_string();
        assert_names(&msg, &["inflation budget of 70 bytes", "raise it with --max-inflate-mb"]);
        assert!(limits.inflation.used() <= 70, "{syntax}: the count stops at the limit");
        // A budget that holds the series reads the same volume as without one.
        let roomy = Limits::default().with_inflation(Inflation::new(1 << 20, "--max-inflate-mb"));
        let a = parse_dicom_series_with(&set, None, &roomy).unwrap();
        assert_eq!(a.volume, parse_dicom_series(&set, None).unwrap().volume, "{syntax}");
        assert!(roomy.inflation.used() >= (N * usize::from(ROWS) * usize::from(COLS) * 2) as u64, "{syntax}: counted");
    }
    // The entries of a zip and the data sets inside them draw on the same budget.
    use std::io::Write;
    let mut specs = ct_series();
    specs.iter_mut().for_each(|s| s.syntax = DEFLATED);
    let set = files("z/IM", &specs);
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes) in &set {
        z.start_file(name.as_str(), opts).unwrap();
        z.write_all(bytes).unwrap();
    }
    let archive = z.finish().unwrap().into_inner();
    let total: u64 = set.iter().map(|(_, b)| b.len() as u64).sum();
    let limits = Limits::default().with_inflation(Inflation::new(total + 10, "--max-inflate-mb"));
    let files = voxcast_formats::unzip_files(&archive, &limits).unwrap();
    let e = parse_dicom_series_with(&files, None, &limits).unwrap_err();
    assert!(matches!(e, FormatError::InflationBudget { codec: "deflate", .. }), "{e}");
}

/// A series of axial slices of `rows` x [`COLS`] at distances `t` (mm) along `dir` from
/// `origin`, voxel values `f(world position)` stored in thousandths (slope 0.001, signed 16 bit),
/// files in shuffled order.
fn stacked_along(
    rows: u16,
    t: &[f64],
    dir: [f64; 3],
    origin: [f64; 3],
    f: impl Fn([f64; 3]) -> f64,
) -> Vec<(String, Vec<u8>)> {
    let specs: Vec<SliceSpec> = t
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let at = [origin[0] + t * dir[0], origin[1] + t * dir[1], origin[2] + t * dir[2]];
            // Pixel Spacing [0.5, 0.75]: columns 0.75 mm apart along x, rows 0.5 mm along y.
            let pixels = (0..rows as usize)
                .flat_map(|j| (0..COLS as usize).map(move |i| (i, j)))
                .map(|(i, j)| (1000.0 * f([at[0] + 0.75 * i as f64, at[1] + 0.5 * j as f64, at[2]])).round() as i64)
                .collect();
            let mut s = SliceSpec::ct(UID, rows, COLS, 0.0, pixels);
            s.position = Some(at);
            s.instance = k as i64 + 1;
            s.slope = Some(0.001);
            s.intercept = Some(0.0);
            s.bits_stored = 16;
            s
        })
        .collect();
    shuffled(&files("u", &specs))
}

/// Every voxel of `l` whose patient position `covered` says a slice covered against `f` there
/// (the volume's orientation and spacing): the largest difference, and how many were compared.
fn worst_against(
    l: &voxcast_formats::Loaded,
    covered: impl Fn([f64; 3]) -> bool,
    f: impl Fn([f64; 3]) -> f64,
) -> (f64, usize) {
    let v = f32s(l);
    let [nx, ny, nz] = l.volume.dims();
    let o = l.volume.orientation();
    let (mut worst, mut compared) = (0.0f64, 0);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let p = o.patient_from_voxel(glam::Vec3::new(i as f32, j as f32, k as f32), l.volume.spacing());
                let p = [f64::from(p.x), f64::from(p.y), f64::from(p.z)];
                if covered(p) {
                    worst = worst.max((f64::from(v[i + nx * (j + ny * k)]) - f(p)).abs());
                    compared += 1;
                }
            }
        }
    }
    (worst, compared)
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn unevenly_spaced_slices_are_resampled_onto_the_smallest_step() {
    // Gaps of 1, 1, 2, 3 and 1 mm: a run of larger gaps, not a missing slice.
    let t = [0.0, 1.0, 2.0, 4.0, 7.0, 8.0];
    // Small enough for 16-bit thousandths.
    let field = |p: [f64; 3]| 2.0 * (p[0] + 10.0) - 3.0 * (p[1] + 20.0) + 2.0 * (p[2] - 40.0);
    let set = stacked_along(ROWS, &t, [0.0, 0.0, 1.0], [-10.0, -20.0, 40.0], field);
    let l = parse_dicom_series(&set, None).unwrap();
    assert_eq!(l.volume.dims(), [COLS as usize, ROWS as usize, 9], "8 mm at the smallest step, 1 mm");
    assert_eq!(l.volume.spacing().to_array(), [0.75, 0.5, 1.0]);
    let note = l.notes.iter().find(|n| n.contains("resampled")).expect("a note says the slices were resampled");
    assert!(note.contains("1.0000 to 3.0000 mm apart") && note.contains("9 slices 1.0000 mm apart"), "{note}");
    // A linear field is interpolated exactly (to the thousandths it is stored in), everywhere.
    let (worst, compared) = worst_against(&l, |_| true, field);
    assert!(worst <= 1e-3, "worst difference {worst}");
    assert_eq!(compared, COLS as usize * ROWS as usize * 9);
    // The slices at their own positions are kept as they are: slice 4 is the file at 4 mm.
    let v = f32s(&l);
    let slice = COLS as usize * ROWS as usize;
    assert_eq!(v[4 * slice], ((1000.0 * field([-10.0, -20.0, 44.0])).round() * 0.001) as f32);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_tilted_series_is_resampled_onto_a_grid_along_its_normal() {
    // Slices stacked 15 degrees off their normal (a gantry tilt about x), evenly and unevenly.
    let (s, c) = 15f64.to_radians().sin_cos();
    let dir = [0.0, s, c];
    let origin = [5.0, -30.0, 12.0];
    let rows = 24;
    for t in [vec![0.0, 1.25, 2.5, 3.75, 5.0], vec![0.0, 1.25, 2.5, 5.0, 7.5, 10.0]] {
        let last = t.last().copied().unwrap();
        // A point is covered when both slices around its height along the normal cover its y
        // (each displaced by its height times the tilt's tangent; rows 0.5 mm apart).
        let covered = |p: [f64; 3]| {
            let h = p[2] - origin[2];
            let within = |t: f64| {
                let y0 = origin[1] + t * s;
                p[1] >= y0 - 1e-6 && p[1] <= y0 + 0.5 * f64::from(rows - 1) + 1e-6
            };
            let below = t.iter().rev().find(|&&t| t * c <= h + 1e-6);
            let above = t.iter().find(|&&t| t * c >= h - 1e-6);
            (-1e-6..=last * c + 1e-6).contains(&h)
                && below.is_some_and(|&t| within(t))
                && above.is_some_and(|&t| within(t))
        };
        let field = |p: [f64; 3]| 0.5 * (p[0] - 5.0) + (p[1] + 30.0) + (p[2] - 12.0);
        let l = parse_dicom_series(&stacked_along(rows, &t, dir, origin, field), None).unwrap();
        let steps = if t.len() == 5 { 4 } else { 8 };
        assert_eq!(l.volume.dims()[2], steps + 1, "{t:?}: the height at the smallest step");
        assert!((f64::from(l.volume.spacing().z) - 1.25 * c).abs() < 1e-5, "{:?}", l.volume.spacing());
        let k = l.volume.orientation().direction().z_axis;
        assert!(k.abs_diff_eq(glam::Vec3::Z, 1e-6), "the grid's third axis is the slices' normal: {k}");
        assert!(
            l.notes.iter().any(|n| n.contains("15.00 degrees off their normal") && n.contains("resampled")),
            "{:?}",
            l.notes
        );
        // Every covered voxel where the orientation puts it: a linear field, exactly (bilinear
        // within a slice and linear between slices reproduce it).
        let (worst, compared) = worst_against(&l, covered, field);
        assert!(worst <= 2e-3, "{t:?}: worst difference {worst}");
        assert!(compared * 2 > COLS as usize * rows as usize * (steps + 1), "{t:?}: most voxels covered: {compared}");
        // A sphere scanned so stays a sphere: its distance field is a distance field in patient
        // space, within the error of interpolating it linearly between slices.
        let centre = [origin[0] + 1.5, origin[1] + 5.0 + 5.0 * s, origin[2] + 2.5 * c];
        let sphere =
            |p: [f64; 3]| ((p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2) + (p[2] - centre[2]).powi(2)).sqrt();
        let l = parse_dicom_series(&stacked_along(rows, &t, dir, origin, sphere), None).unwrap();
        let (worst, _) = worst_against(&l, covered, sphere);
        assert!(worst <= 0.35, "{t:?}: worst difference from the distance field {worst} mm");
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn resampling_past_the_byte_budget_is_refused_before_decoding() {
    // A smallest gap of 0.01 mm over 100 mm asks for 10001 slices of 15 voxels (600 KB of f32).
    let t = [0.0, 0.01, 0.025, 100.0];
    let set = stacked_along(ROWS, &t, [0.0, 0.0, 1.0], [0.0; 3], |p| p[2] * 0.1);
    let e = parse_dicom_series_with(&set, None, &Limits::with_max_bytes(400_000)).unwrap_err();
    assert!(matches!(e, FormatError::TooLarge { .. }), "{e}");
    assert!(e.to_string().contains("10001"), "the error names the resampled size: {e}");
    parse_dicom_series_with(&set, None, &Limits::with_max_bytes(1 << 20)).unwrap();
}

/// An enhanced (multi-frame) CT object, its frames stored out of order with their geometry in
/// the functional groups, reads as the series of single-frame files of the same slices: the same
/// voxels in HU, spacing and orientation; natively and as RLE, one fragment a frame.
#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn an_enhanced_multi_frame_object_reads_as_its_single_frame_series() {
    let specs = ct_series();
    let single = parse_dicom_series(&files("s", &specs), None).unwrap();
    for syntax in [EXPLICIT_LE, RLE] {
        let mut s = specs.clone();
        for x in &mut s {
            x.syntax = syntax;
        }
        let file = enhanced(&s, &[2, 0, 3, 1]);
        let l = parse_dicom_series(&[("enhanced.dcm", file.clone())], None).unwrap();
        assert_eq!(l.volume.dims(), [COLS as usize, ROWS as usize, N], "{syntax}");
        assert_eq!(l.volume.spacing(), single.volume.spacing(), "{syntax}");
        assert_eq!(f32s(&l), expected_hu(1.0, -1024.0), "{syntax}");
        assert_eq!(l.volume.orientation(), single.volume.orientation(), "{syntax}");
        assert!(l.notes.iter().any(|n| n.contains("multi-frame object of 4 frames")), "{:?}", l.notes);
        // Detection takes the one file as the series it is.
        let d = detect_and_parse("enhanced.dcm", &file, voxcast_formats::NoDataFiles).unwrap();
        assert_eq!(d.volume.dims(), [COLS as usize, ROWS as usize, N]);
        let listing = list_dicom_series(&[("enhanced.dcm", file)], &Limits::default()).unwrap();
        assert_eq!(listing.series[0].slices, N);
    }
}

/// A multi-frame file whose pixels or per-frame groups do not cover its frames is refused,
/// naming the attribute.
#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_multi_frame_file_that_lacks_frames_is_refused() {
    let specs = ct_series();
    // Frame count 4 in the file, pixels of 3 frames: the native pixel data is short.
    let mut file = enhanced(&specs, &[0, 1, 2, 3]);
    let cut = ROWS as usize * COLS as usize * 2;
    // The pixel data element's length field and the bytes of one frame cut off its end.
    let len_at = file.len() - ROWS as usize * COLS as usize * 2 * N - 4;
    let len = u32::from_le_bytes(file[len_at..len_at + 4].try_into().unwrap()) - cut as u32;
    file[len_at..len_at + 4].copy_from_slice(&len.to_le_bytes());
    file.truncate(file.len() - cut);
    let e = err_text(parse_dicom_series(&[("short.dcm", file)], None));
    assert_names(&e, &["short.dcm", "(7FE0,0010)", "for 4 frames"]);
    // RLE with one fragment fewer than frames.
    let mut s = specs.clone();
    for x in &mut s {
        x.syntax = RLE;
    }
    let mut frames = enhanced(&s, &[0, 1, 2, 3]);
    let count = b"4 ";
    let at = frames.windows(2).position(|w| w == count).unwrap();
    frames[at] = b'5';
    let e = err_text(parse_dicom_series(&[("rle.dcm", frames)], None));
    assert_names(&e, &["rle.dcm", "fragments for 5 frames"]);
}

/// A Siemens mosaic reads as the series of its tiles: the same voxels, spacing and orientation,
/// and the first slice where the single-frame series puts it; the tile count from the CSA header
/// or from the private (0019,100A). Of several mosaics (time points) the first is read.
#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_siemens_mosaic_reads_as_the_series_of_its_tiles() {
    // Five slices: a 3 x 3 grid with four tiles empty.
    let specs = series(UID, ROWS, COLS, 5, 40.0, 2.5, stored);
    let single = parse_dicom_series(&files("s", &specs), None).unwrap();
    for csa in [true, false] {
        let file = mosaic(&specs, 2.5, csa);
        let l = parse_dicom_series(&[("mosaic.dcm", file.clone())], None).unwrap();
        assert_eq!(l.volume.dims(), [COLS as usize, ROWS as usize, 5], "csa {csa}");
        assert_eq!(l.volume.spacing(), single.volume.spacing(), "csa {csa}");
        assert_eq!(f32s(&l), f32s(&single), "csa {csa}");
        assert_eq!(l.volume.orientation(), single.volume.orientation(), "csa {csa}");
        assert!(
            l.notes.iter().any(|n| n.contains("a Siemens mosaic of 5 slices (3 x 3 tiles of 5 x 3)")),
            "{:?}",
            l.notes
        );
        // Two time points: the first by instance number.
        let mut later = specs.clone();
        for s in &mut later {
            s.instance = 9;
            s.pixels.iter_mut().for_each(|p| *p += 1);
        }
        let run = [("b.dcm", mosaic(&later, 2.5, csa)), ("a.dcm", file)];
        let l = parse_dicom_series(&run, None).unwrap();
        assert_eq!(f32s(&l), f32s(&single), "the first time point");
        assert!(l.notes.iter().any(|n| n.contains("2 mosaic volumes")), "{:?}", l.notes);
    }
}
