//! Regression tests for the parser attacks of issue 12 (reliability and security): each test
//! feeds the exact input of the report, or the input class it stands for, and asserts a clear
//! error, fast, with no panic and no allocation of what the header declares.

use std::time::{Duration, Instant};

use crate::common::*;
use voxcast_formats::{
    FormatError, Limits, NoDataFiles, RawSpec, ScalarType, detect_and_parse, detect_and_parse_with, parse_metaimage,
    parse_nifti, parse_npy, parse_npz, parse_nrrd, parse_raw, parse_raw_with, parse_vtk_legacy, parse_vtkjs,
};

// ---- panics --------------------------------------------------------------------------------------

/// The report's input: `(max - min) / step` was `i64::MIN / -1`, "attempt to divide with overflow".
#[test]
fn nrrd_file_pattern_whose_range_overflows_i64_is_refused() {
    let header = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n";
    for range in [
        "0 -9223372036854775808 -1",
        "-9223372036854775808 9223372036854775807 1",
        "9223372036854775807 -9223372036854775808 -1",
        "0 9223372036854775807 1",
        "5 0 1",
    ] {
        let file = format!("{header}data file: s%d.raw {range}\n");
        let msg = assert_err!(parse_nrrd(file.as_bytes(), NoDataFiles), FormatError::BadField { .. }, "data file");
        assert!(msg.contains("files") || msg.contains("endless"), "{range}: {msg}");
    }
    // Patterns at the ends of i64 still work (two files of 4 voxels each).
    for (range, names) in [
        ("9223372036854775806 9223372036854775807 1", ["s9223372036854775806.raw", "s9223372036854775807.raw"]),
        ("0 9223372036854775807 9223372036854775807", ["s0.raw", "s9223372036854775807.raw"]),
        ("-9223372036854775807 -9223372036854775808 -1", ["s-9223372036854775807.raw", "s-9223372036854775808.raw"]),
    ] {
        let file = format!("{header}data file: s%d.raw {range}\n");
        let mut files = Files::new(&[(names[0], vec![1; 4]), (names[1], vec![2; 4])]);
        let l = parse_nrrd(file.as_bytes(), files.resolver()).unwrap_or_else(|e| panic!("{range}: {e}"));
        assert_eq!(l.volume.value_range(), (1.0, 2.0));
    }
}

/// The report's input: `descr` `'é4'` ("byte index 1 is not a char boundary"), in `.npy` and as an
/// `.npz` member; and other descrs that put a multi-byte character where a byte was sliced.
#[test]
fn npy_descr_starting_with_a_multibyte_character_is_refused() {
    for descr in ["é4", "<é", "é", "\u{1F600}f4", "<f\u{301}4", "|"] {
        let file = npy(descr, false, &[2, 2, 2], &[0; 8], 1);
        let msg = assert_err!(parse_npy(&file), FormatError::Unsupported { .. }, "dtype");
        assert!(msg.contains(descr), "{descr}: {msg}");
        let archive = zip(&[("arr_0.npy", &file)], true);
        assert_err!(parse_npz(&archive), FormatError::Unsupported { .. }, "dtype");
    }
    // An unterminated or empty descr.
    let raw = b"\x93NUMPY\x01\x00\x20\x00{'descr': '\xc3\xa9, 'shape': (2,2,2)}  \n";
    assert!(parse_npy(raw).is_err());
}

// ---- memory: budgets checked against the declared size before anything is allocated ----------------

/// A `.nii.gz` whose header declares 2^31 float32 voxels (8 GiB) and whose gzip stream really
/// inflates to that: 8193 gzip members (the header, then 8192 members of 1 MiB of zeros), 8 MB in
/// all. Before the fix the server aborted with "memory allocation of 8589934592 bytes failed".
/// Refused from the header alone, in well under a second, naming the budget; the same holds for a
/// server's smaller budget (`detect_and_parse_with`).
#[test]
fn nifti_gz_declaring_8_gib_that_really_inflates_to_it_is_refused_before_allocation() {
    let mut n = Nifti::new([2048, 1024, 1024], ScalarType::F32);
    n.vox_offset = 352.0;
    let header = n.write(&[]);
    assert_eq!(header.len(), 352);
    let zeros = gzip(&vec![0u8; 1 << 20]);
    let members = 8192usize;
    let mut file = gzip(&header);
    file.reserve(zeros.len() * members);
    for _ in 0..members {
        file.extend_from_slice(&zeros);
    }
    assert!(file.len() < 12 << 20, "the attack file is {} bytes", file.len());
    // Inflated, the stream is the header plus exactly the 8 GiB the header declares.
    assert_eq!(header.len() as u64 + ((members as u64) << 20), 352 + (1u64 << 33));

    let t = Instant::now();
    let msg = assert_err!(parse_nifti(&file), FormatError::TooLarge { .. }, "8589934592 bytes", "volume budget");
    assert!(msg.contains(&voxcast_formats::DEFAULT_MAX_BYTES.to_string()), "{msg}");
    let budget = Limits::with_max_bytes(512 << 20);
    let msg = assert_err!(
        detect_and_parse_with("attack.nii.gz", &file, NoDataFiles, &budget),
        FormatError::TooLarge { needed: Some(8_589_934_592), limit: 536_870_912, .. },
        "volume budget of 536870912 bytes"
    );
    assert!(msg.contains("[2048, 1024, 1024]"), "{msg}");
    assert!(t.elapsed() < Duration::from_secs(1), "took {:?}", t.elapsed());
}

/// The budget is exact: a volume of exactly `max_bytes` loads, one byte less refuses it, in every
/// format, before reading the data (the data here is absent: the budget error comes first).
#[test]
fn byte_budget_is_checked_from_the_header_in_every_format() {
    let dims = [4usize, 4, 4];
    let data = vec![7u8; 64 * 4];
    let ok = Limits::with_max_bytes(256);
    let short = Limits::with_max_bytes(255);
    let f32_raw = RawSpec::new(dims, ScalarType::F32);
    assert!(parse_raw_with(&data, &f32_raw, &ok).is_ok());
    assert_err!(parse_raw_with(&data, &f32_raw, &short), FormatError::TooLarge { .. }, "256 bytes", "255");

    // Headers only: each declares 4x4x4 float voxels and brings no data.
    let nrrd = "NRRD0004\ntype: float\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\nendian: little\n\n";
    let mha = "NDims = 3\nDimSize = 4 4 4\nElementType = MET_FLOAT\nCompressedData = True\nElementDataFile = LOCAL\n";
    let vtk = "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 4 4 4\nPOINT_DATA 64\nSCALARS s float\n";
    let nii = Nifti::new(dims, ScalarType::F32).write(&[]);
    let np = npy("<f4", false, &[4, 4, 4], &[], 1);
    let cases: [(&str, Vec<u8>); 6] = [
        ("a.nrrd", nrrd.as_bytes().to_vec()),
        ("a.mha", mha.as_bytes().to_vec()),
        ("a.vtk", vtk.as_bytes().to_vec()),
        ("a.nii", nii),
        ("a.npy", np.clone()),
        ("a.npz", zip(&[("a.npy", &np)], true)),
    ];
    for (name, bytes) in &cases {
        let msg = assert_err!(
            detect_and_parse_with(name, bytes, NoDataFiles, &short),
            FormatError::TooLarge { .. },
            "volume budget of 255 bytes"
        );
        assert!(msg.contains("256 bytes"), "{name}: {msg}");
        // Within budget the same file gets as far as its (missing) data.
        let e = detect_and_parse_with(name, bytes, NoDataFiles, &ok).unwrap_err();
        assert!(!matches!(e, FormatError::TooLarge { .. }), "{name}: {e}");
    }
    let index = r#"{"vtkClass":"vtkImageData","extent":[0,3,0,3,0,3],"pointData":{"arrays":[{"data":{"dataType":"Float32Array","size":64,"ref":{"id":"s"}}}]}}"#;
    assert_err!(
        detect_and_parse_with("v/index.json", index.as_bytes(), NoDataFiles, &short),
        FormatError::TooLarge { .. },
        "volume budget"
    );

    // int16 may become f32 (4 bytes a voxel): the decoded worst case counts.
    let i16_raw = RawSpec::new(dims, ScalarType::I16);
    let msg = assert_err!(
        parse_raw_with(&[0u8; 128], &i16_raw, &Limits::with_max_bytes(200)),
        FormatError::TooLarge { .. },
        "decoded from int16"
    );
    assert!(msg.contains("256 bytes"), "{msg}");
}

/// `header_bytes = 2^64 - 1` reported "dims exceed the limit"; it names `header_bytes` now,
/// for plain and gzipped raw data.
#[test]
fn raw_header_bytes_past_the_file_names_header_bytes() {
    let mut spec = RawSpec::new([2, 2, 2], ScalarType::U8);
    spec.header_bytes = usize::MAX;
    for bytes in [vec![0u8; 8], gzip(&[0u8; 8])] {
        let msg = assert_err!(parse_raw(&bytes, &spec), FormatError::BadField { .. }, "header_bytes");
        assert!(!msg.contains("dims"), "{msg}");
    }
    spec.header_bytes = 9;
    assert_err!(parse_raw(&[0u8; 8], &spec), FormatError::BadField { .. }, "header_bytes", "only 8");
}

// ---- silent wrongness: spacing that loads and renders blank --------------------------------------

/// Accepted spacing: finite, magnitude in 1e-6..=1e6 (both ends included).
#[test]
fn spacing_outside_1e_minus6_to_1e6_or_not_finite_is_refused_everywhere() {
    let data = [0u8; 8];
    // raw: the report's 1e-40 (a subnormal f32), and the range ends.
    for (s, ok) in [(1e-40f32, false), (1e-7, false), (1e-6, true), (1.0, true), (1e6, true), (2e6, false)] {
        let mut spec = RawSpec::new([2, 2, 2], ScalarType::U8);
        spec.spacing = [1.0, s, 1.0];
        let r = parse_raw(&data, &spec);
        assert_eq!(r.is_ok(), ok, "raw spacing {s}: {:?}", r.err());
        if !ok {
            let msg = r.unwrap_err().to_string();
            assert!(msg.contains("axis 1") && msg.contains("1e-6..=1e6"), "{msg}");
        }
    }
    // NIfTI: the report's 1e-30 and 1e30, and NaN / infinity (NaN was taken as "unknown").
    for p in [1e-30f32, 1e30, f32::NAN, f32::INFINITY, -1e30] {
        let mut n = Nifti::new([2, 2, 2], ScalarType::U8);
        n.pixdim = [1.0, 1.0, p];
        assert_err!(parse_nifti(&n.write(&data)), FormatError::BadField { .. }, "pixdim", "axis 2");
    }
    let mut n = Nifti::new([2, 2, 2], ScalarType::U8);
    n.pixdim = [0.0, 2.0, -3.0]; // zero: unknown (1, with a note); negative: its magnitude
    let l = parse_nifti(&n.write(&data)).unwrap();
    assert_eq!(l.volume.spacing().to_array(), [1.0, 2.0, 3.0]);

    // NRRD `space directions` with NaN or infinity was taken as spacing 1.
    let head = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n";
    for dirs in ["(nan,0,0) (0,1,0) (0,0,1)", "(1,0,0) (0,inf,0) (0,0,1)", "(1,0,0) (0,1,0) (0,0,-NaN)"] {
        let file = cat(&format!("{head}space directions: {dirs}\n\n"), &data);
        assert_err!(parse_nrrd(&file, NoDataFiles), FormatError::BadField { .. }, "space directions", "finite");
    }
    // A direction whose norm overflows, or is below the range.
    for dirs in ["(1e200,1e200,0) (0,1,0) (0,0,1)", "(1e-7,0,0) (0,1,0) (0,0,1)"] {
        let file = cat(&format!("{head}space directions: {dirs}\n\n"), &data);
        assert_err!(parse_nrrd(&file, NoDataFiles), FormatError::BadField { .. }, "space directions", "axis 0");
    }
    // `spacings: nan` is NRRD's "unknown": 1 with a note; 1e-40 is refused.
    let file = cat(&format!("{head}spacings: nan 2 3\n\n"), &data);
    assert_eq!(parse_nrrd(&file, NoDataFiles).unwrap().volume.spacing().to_array(), [1.0, 2.0, 3.0]);
    let file = cat(&format!("{head}spacings: 1e-40 2 3\n\n"), &data);
    assert_err!(parse_nrrd(&file, NoDataFiles), FormatError::BadField { .. }, "spacings", "axis 0");

    let mha =
        "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementSpacing = 1 1e30 1\nElementDataFile = LOCAL\n";
    assert_err!(parse_metaimage(&cat(mha, &data), NoDataFiles), FormatError::BadField { .. }, "ElementSpacing");
    let vtk = "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2 2 2\nSPACING 1 1 1e-9\nPOINT_DATA 8\nSCALARS s unsigned_char\n";
    assert_err!(parse_vtk_legacy(&cat(vtk, &data)), FormatError::BadField { .. }, "SPACING");
    let index = r#"{"extent":[0,1,0,1,0,1],"spacing":[1e-40,1,1],"pointData":{"arrays":[{"data":{"dataType":"Uint8Array","size":8,"ref":{"id":"s"}}}]}}"#;
    assert_err!(parse_vtkjs(index.as_bytes(), NoDataFiles), FormatError::BadField { .. }, "spacing");
}

// ---- messages --------------------------------------------------------------------------------------

/// NIfTI `dim[0] = 9` reported "sizeof_hdr 1543569408" (348 byte-swapped): it names dim[0].
#[test]
fn nifti_bad_dim0_names_dim0_not_sizeof_hdr() {
    for dim0 in [9i16, 0, -1, 8, 2304] {
        let mut n = Nifti::new([2, 2, 2], ScalarType::U8);
        n.dims[0] = dim0;
        let msg = assert_err!(parse_nifti(&n.write(&[0; 8])), FormatError::BadField { .. }, "dim[0]", "1..=7");
        assert!(!msg.contains("sizeof_hdr"), "{msg}");
    }
}

/// A `.mha` whose header never names its data file reported "field ``" (the binary data taken
/// as a field name); it says `ElementDataFile` is missing.
#[test]
fn metaimage_without_data_file_says_so() {
    let head = "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n";
    for data in [&[0u8; 8][..], &[0, 0, 0, 61, 0, 0, 0, 0], b"\x01\x02\x03\x04\x05\x06\x07\x08", &[0xff; 8], &[]] {
        let msg = assert_err!(parse_metaimage(&cat(head, data), NoDataFiles), _, "ElementDataFile");
        assert!(!msg.contains("``"), "{msg}");
    }
    // Through detection too (as an upload would be).
    let msg = assert_err!(detect_and_parse("x.mha", &cat(head, &[0; 8]), NoDataFiles), _, "ElementDataFile");
    assert!(!msg.contains("``"), "{msg}");
}

/// A raw upload without layout: the message says what the user must give, not library internals.
#[test]
fn raw_without_layout_says_what_to_give() {
    for name in ["scan.raw", "scan.raw.gz"] {
        let bytes = if name.ends_with(".gz") { gzip(&[0; 8]) } else { vec![0; 8] };
        let msg = assert_err!(
            detect_and_parse(name, &bytes, NoDataFiles),
            FormatError::UnknownFormat { .. },
            "raw data needs its layout: dims and voxel type"
        );
        assert!(!msg.contains("RawSpec") && !msg.contains("parse_raw"), "{msg}");
    }
}

/// Bytes inflated only to be skipped (NRRD `byte skip` with gzip, NIfTI `vox_offset` in a
/// `.nii.gz`, raw `header_bytes` in gzip) count against the budget: no CPU spent inflating
/// gigabytes a tiny file asks to skip.
#[test]
fn bytes_inflated_to_be_skipped_count_against_the_budget() {
    let t = Instant::now();
    let nrrd = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\nbyte skip: 1000000000000\n\n";
    assert_err!(parse_nrrd(&cat(nrrd, &gzip(&[0; 64])), NoDataFiles), FormatError::TooLarge { .. }, "volume budget");

    // A 352-byte header whose vox_offset says the voxels start near 1e9 (the writer would pad).
    let mut head = Nifti::new([2, 2, 2], ScalarType::U8).write(&[]);
    head[108..112].copy_from_slice(&999_999_488f32.to_le_bytes());
    let file = gzip(&head);
    let small = Limits::with_max_bytes(1 << 20);
    assert_err!(
        detect_and_parse_with("a.nii.gz", &file, NoDataFiles, &small),
        FormatError::TooLarge { .. },
        "vox_offset 999999488",
        "volume budget of 1048576 bytes"
    );

    let mut spec = RawSpec::new([2, 2, 2], ScalarType::U8);
    spec.header_bytes = 1 << 20;
    assert_err!(parse_raw_with(&gzip(&[0; 64]), &spec, &small), FormatError::BadField { .. }, "header_bytes");
    assert!(t.elapsed() < Duration::from_secs(1), "took {:?}", t.elapsed());
}

/// A gzip stream is counted against the parse's inflation budget as it inflates, whatever its
/// header declares: past the budget it stops with an error naming the budget and how to raise it.
#[test]
fn gzip_inflation_counts_against_the_inflation_budget() {
    let voxels = vec![7u8; 64 * 64 * 16];
    let spec = voxcast_formats::RawSpec::new([64, 64, 16], voxcast_formats::ScalarType::U8);
    let gz = gzip(&voxels);
    let tight = voxcast_formats::Limits::default().with_inflation(voxcast_formats::Inflation::new(60_000, "--flag"));
    let e = voxcast_formats::parse_raw_with(&gz, &spec, &tight).unwrap_err();
    assert!(matches!(e, FormatError::InflationBudget { codec: "gzip", limit: 60_000, .. }), "{e}");
    assert!(e.to_string().contains("raise it with --flag"), "{e}");
    assert_eq!(tight.inflation.used(), 0, "refused before inflating: the header declares more than is left");
    let roomy = voxcast_formats::Limits::default().with_inflation(voxcast_formats::Inflation::new(70_000, "--flag"));
    voxcast_formats::parse_raw_with(&gz, &spec, &roomy).unwrap();
    assert_eq!(roomy.inflation.used(), 65_536);
}
