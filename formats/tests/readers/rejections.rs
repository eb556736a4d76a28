//! Broken, lying, hostile and unsupported inputs fail with the right error, fast, and without
//! touching files outside the header's folder.

use std::time::{Duration, Instant};

use crate::common::*;
use voxcast_formats::{
    Endian, FormatError, NoDataFiles, RawSpec, ScalarType, detect_and_parse, parse_metaimage, parse_nifti, parse_npy,
    parse_npz, parse_nrrd, parse_raw, parse_vtk_legacy, parse_vtkjs, safe_relative_path,
};

const U8_333: &str = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 3 3 3\nencoding: raw\n\n";

/// Megabytes of zeros, gzipped to a few kB: a decompression bomb for a tiny header.
fn bomb() -> Vec<u8> {
    vec![0u8; 8 << 20]
}

// ---- truncated data ----------------------------------------------------------------------------

#[test]
fn truncated_data_in_every_format() {
    let msg = assert_err!(parse_nrrd(&cat(U8_333, &[1; 20]), NoDataFiles), FormatError::Truncated { .. }, "27", "20");
    assert!(msg.contains("expected 27 bytes, got 20"), "{msg}");

    let gz = gzip(&[1; 20]);
    assert_err!(
        parse_nrrd(&cat(&U8_333.replace("raw", "gzip"), &gz), NoDataFiles),
        FormatError::Truncated { .. },
        "gzip"
    );
    assert_err!(
        parse_nrrd(&cat(&U8_333.replace("raw", "ascii"), b"1 2 3"), NoDataFiles),
        FormatError::Truncated { .. }
    );
    assert_err!(
        parse_nrrd(&cat(&U8_333.replace("raw", "ascii"), &ascii(&[100.0; 20])), NoDataFiles),
        FormatError::Inconsistent { .. },
        "20 values, expected 27"
    );

    let n = Nifti::new([3, 3, 3], ScalarType::U8);
    assert_err!(parse_nifti(&n.write(&[0; 26])), FormatError::Truncated { .. }, "379", "378");
    assert_err!(parse_nifti(&gzip(&n.write(&[0; 26]))), FormatError::Truncated { .. });
    assert_err!(parse_nifti(&n.write(&[])[..200]), FormatError::Truncated { .. }, "header");

    let mha = "NDims = 3\nDimSize = 3 3 3\nElementType = MET_USHORT\nElementDataFile = LOCAL\n";
    assert_err!(parse_metaimage(&cat(mha, &[0; 53]), NoDataFiles), FormatError::Truncated { .. }, "54", "53");

    let vtk = "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 3 3 3\nPOINT_DATA 27\nSCALARS s float\nLOOKUP_TABLE default\n";
    assert_err!(parse_vtk_legacy(&cat(vtk, &[0; 100])), FormatError::Truncated { .. }, "108", "100");

    assert_err!(parse_raw(&[0; 26], &RawSpec::new([3, 3, 3], ScalarType::U8)), FormatError::Truncated { .. });

    let np = npy("<u2", false, &[3, 3, 3], &[0; 50], 1);
    assert_err!(parse_npy(&np), FormatError::Truncated { .. }, "54", "50");
    assert_err!(parse_npz(&zip(&[("arr_0.npy", &np)], true)), FormatError::Truncated { .. });
    assert_err!(parse_npy(b"\x93NUMPY\x01"), FormatError::Truncated { .. });
}

// ---- wrong magic -------------------------------------------------------------------------------

#[test]
fn wrong_magic_in_every_format() {
    assert_err!(parse_nrrd(b"NRRD0009\ntype: uchar\n", NoDataFiles), FormatError::BadMagic { .. }, "NRRD0009");
    assert_err!(parse_nrrd(b"P5 3 3 255\n", NoDataFiles), FormatError::BadMagic { .. });
    assert_err!(parse_nrrd(b"", NoDataFiles), FormatError::BadMagic { .. });

    let mut n = Nifti::new([3, 3, 3], ScalarType::U8).write(&[0; 27]);
    n[344..348].copy_from_slice(b"\0\0\0\0");
    assert_err!(parse_nifti(&n), FormatError::BadMagic { .. }, "Analyze");
    assert_err!(parse_nifti(&[0x55; 400]), FormatError::BadMagic { .. }, "n+1");

    assert_err!(parse_metaimage(&[0xff, 0xfe, 0, 1, 2], NoDataFiles), FormatError::BadMagic { .. });
    assert_err!(parse_metaimage(b"hello world\n", NoDataFiles), FormatError::BadMagic { .. });

    assert_err!(parse_vtk_legacy(b"# not vtk\n"), FormatError::BadMagic { .. });
    assert_err!(parse_npy(b"\x93NUMPZ\x01\x00\x00\x00"), FormatError::BadMagic { .. });
    assert_err!(parse_npz(b"not a zip"), FormatError::BadMagic { .. });
    assert_err!(
        parse_npz(b"PK\x03\x04garbage garbage"),
        FormatError::Decompress { .. } | FormatError::Unsupported { .. }
    );
    assert_err!(parse_vtkjs(b"{\"extent\": [0, 1", NoDataFiles), FormatError::BadField { .. }, "index.json");

    assert_err!(detect_and_parse("x.bin", b"\x00\x01\x02", NoDataFiles), FormatError::UnknownFormat { .. });
    assert_err!(detect_and_parse("x.gz", &gzip(b"plain text"), NoDataFiles), FormatError::UnknownFormat { .. }, "gzip");
    let msg = assert_err!(
        detect_and_parse("x.raw", &[0; 10], NoDataFiles),
        FormatError::UnknownFormat { .. },
        "raw data needs its layout: dims and voxel type"
    );
    assert!(!msg.contains("RawSpec") && !msg.contains("parse_raw"), "library internals in `{msg}`");
}

// ---- lying headers -----------------------------------------------------------------------------

#[test]
fn lying_headers() {
    // Sizes promise more voxels than there are bytes.
    let big = "NRRD0004\ntype: float\ndimension: 3\nsizes: 64 64 64\nendian: little\nencoding: raw\n\n";
    assert_err!(parse_nrrd(&cat(big, &[0; 4096]), NoDataFiles), FormatError::Truncated { .. }, "1048576");
    assert_err!(
        parse_nrrd(b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 3 3\nencoding: raw\n\n", NoDataFiles),
        FormatError::BadField { .. },
        "line 4",
        "sizes"
    );
    // No data at all, and no data file.
    assert_err!(
        parse_nrrd(b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 3 3 3\nencoding: raw\n", NoDataFiles),
        FormatError::Inconsistent { .. },
        "data file"
    );

    let vtk = "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 3 3 3\nPOINT_DATA 28\nSCALARS s unsigned_char\n";
    assert_err!(parse_vtk_legacy(&cat(vtk, &[0; 28])), FormatError::Inconsistent { .. }, "POINT_DATA 28");

    let index = r#"{"extent": [0, 2, 0, 2, 0, 2], "spacing": [1, 1, 1],
        "pointData": {"arrays": [{"data": {"dataType": "Uint8Array", "size": 30, "ref": {"id": "a", "basepath": "d"}}}]}}"#;
    let mut files = Files::new(&[("d/a", vec![0; 30])]);
    assert_err!(parse_vtkjs(index.as_bytes(), files.resolver()), FormatError::Inconsistent { .. }, "size 30");
    let index = index.replace("30", "27");
    let mut files = Files::new(&[("d/a", vec![0; 28])]);
    assert_err!(parse_vtkjs(index.as_bytes(), files.resolver()), FormatError::Inconsistent { .. }, "28 bytes");

    assert_err!(parse_raw(&[0; 28], &RawSpec::new([3, 3, 3], ScalarType::U8)), FormatError::Inconsistent { .. }, "28");
    assert_err!(parse_npy(&npy("|u1", false, &[3, 3, 3], &[0; 28], 1)), FormatError::Inconsistent { .. });

    let mut n = Nifti::new([3, 3, 3], ScalarType::U8);
    n.vox_offset = 100.0;
    assert_err!(parse_nifti(&n.write(&[0; 27])), FormatError::BadField { .. }, "vox_offset");

    // Gzip data longer than the header implies (beyond the slack) is refused.
    let long = gzip(&vec![1u8; 27 + 10_000]);
    assert_err!(
        parse_nrrd(&cat(&U8_333.replace("raw", "gzip"), &long), NoDataFiles),
        FormatError::DecompressedTooLarge { .. }
    );
}

// ---- unsupported -------------------------------------------------------------------------------

#[test]
fn unsupported_types_encodings_and_layouts() {
    let h = |s: &str| cat(s, &[0; 64]);
    assert_err!(
        parse_nrrd(&h(&U8_333.replace("uchar", "block")), NoDataFiles),
        FormatError::Unsupported { .. },
        "block"
    );
    assert_err!(parse_nrrd(&h(&U8_333.replace("raw", "bzip2")), NoDataFiles), FormatError::Unsupported { .. }, "bzip2");
    assert_err!(
        parse_nrrd(&h("NRRD0004\ntype: uchar\ndimension: 2\nsizes: 8 8\nencoding: raw\n\n"), NoDataFiles),
        FormatError::Unsupported { .. },
        "dimension"
    );
    assert_err!(
        parse_nrrd(&h("NRRD0004\ntype: uchar\ndimension: 4\nsizes: 2 2 2 2\nencoding: raw\n\n"), NoDataFiles),
        FormatError::Unsupported { .. }
    );

    for (code, name) in [(32, "complex64"), (128, "RGB24"), (7, "code 7")] {
        let mut n = Nifti::new([2, 2, 2], ScalarType::U8);
        n.datatype = code;
        assert_err!(parse_nifti(&n.write(&[0; 64])), FormatError::Unsupported { .. }, name);
    }
    let mut n = Nifti::new([2, 2, 2], ScalarType::U8);
    n.magic = *b"ni1\0";
    assert_err!(parse_nifti(&n.write(&[0; 8])), FormatError::Unsupported { .. }, "pair");
    let mut n2 = vec![0u8; 600];
    n2[..4].copy_from_slice(&540i32.to_le_bytes());
    n2[4..8].copy_from_slice(b"n+2\0");
    assert_err!(parse_nifti(&n2), FormatError::Unsupported { .. }, "NIfTI-2");

    let mha = |extra: &str, ty: &str| {
        cat(&format!("NDims = 3\nDimSize = 2 2 2\n{extra}ElementType = {ty}\nElementDataFile = LOCAL\n"), &[0; 64])
    };
    assert_err!(
        parse_metaimage(&mha("", "MET_FLOAT_ARRAY"), NoDataFiles),
        FormatError::Unsupported { .. },
        "MET_FLOAT_ARRAY"
    );
    assert_err!(
        parse_metaimage(&mha("ElementNumberOfChannels = 3\n", "MET_UCHAR"), NoDataFiles),
        FormatError::Unsupported { .. }
    );
    assert_err!(
        parse_metaimage(&mha("", "MET_UCHAR").replace_slice("NDims = 3", "NDims = 2"), NoDataFiles),
        FormatError::Unsupported { .. },
        "NDims"
    );
    assert_err!(
        parse_metaimage(&mha("", "MET_UCHAR").replace_slice("LOCAL", "LIST"), NoDataFiles),
        FormatError::Unsupported { .. },
        "LIST"
    );

    let vtk = |ds: &str, scalars: &str| {
        cat(
            &format!(
                "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET {ds}\nDIMENSIONS 2 2 2\nPOINT_DATA 8\n{scalars}\n"
            ),
            &[0; 64],
        )
    };
    assert_err!(parse_vtk_legacy(&vtk("STRUCTURED_POINTS", "SCALARS s bit")), FormatError::Unsupported { .. }, "bit");
    assert_err!(parse_vtk_legacy(&vtk("STRUCTURED_POINTS", "SCALARS s long")), FormatError::Unsupported { .. }, "long");
    assert_err!(parse_vtk_legacy(&vtk("STRUCTURED_POINTS", "SCALARS s float 3")), FormatError::Unsupported { .. });
    assert_err!(
        parse_vtk_legacy(&vtk("STRUCTURED_POINTS", "VECTORS v float")),
        FormatError::Unsupported { .. },
        "VECTORS"
    );
    assert_err!(
        parse_vtk_legacy(&vtk("UNSTRUCTURED_GRID", "SCALARS s float")),
        FormatError::Unsupported { .. },
        "UNSTRUCTURED_GRID"
    );

    let index = |dt: &str, comps: u32| {
        format!(
            r#"{{"extent": [0, 1, 0, 1, 0, 1], "pointData": {{"arrays": [{{"data": {{"dataType": "{dt}", "numberOfComponents": {comps}, "size": 8, "ref": {{"id": "a"}}}}}}]}}}}"#
        )
    };
    assert_err!(
        parse_vtkjs(index("Float16Array", 1).as_bytes(), NoDataFiles),
        FormatError::Unsupported { .. },
        "Float16Array"
    );
    assert_err!(parse_vtkjs(index("Uint8Array", 3).as_bytes(), NoDataFiles), FormatError::Unsupported { .. });
    assert_err!(
        parse_vtkjs(br#"{"vtkClass": "vtkPolyData", "extent": [0, 1, 0, 1, 0, 1]}"#, NoDataFiles),
        FormatError::Unsupported { .. },
        "vtkPolyData"
    );

    for descr in ["<c8", "<f2", "|S4", "|O", "<M8"] {
        assert_err!(parse_npy(&npy(descr, false, &[2, 2, 2], &[0; 128], 1)), FormatError::Unsupported { .. }, descr);
    }
    assert_err!(parse_npy(&npy("|u1", false, &[8, 8], &[0; 64], 1)), FormatError::Unsupported { .. }, "3-D");
    let structured = npy("|u1", false, &[2, 2, 2], &[0; 8], 1);
    let structured = structured.replace_slice("'|u1'", "[('a', '<u1')]");
    assert_err!(parse_npy(&structured), FormatError::Unsupported { .. }, "structured");
    assert_err!(parse_npz(&zip(&[("notes.txt", b"x")], true)), FormatError::Inconsistent { .. }, ".npy");
}

/// `replace` for byte vectors holding text headers.
trait ReplaceSlice {
    fn replace_slice(&self, from: &str, to: &str) -> Vec<u8>;
}

impl ReplaceSlice for Vec<u8> {
    fn replace_slice(&self, from: &str, to: &str) -> Vec<u8> {
        let at = self.windows(from.len()).position(|w| w == from.as_bytes()).expect("pattern present");
        let mut out = self[..at].to_vec();
        out.extend_from_slice(to.as_bytes());
        out.extend_from_slice(&self[at + from.len()..]);
        out
    }
}

// ---- absurd dims ------------------------------------------------------------------------------

#[test]
fn absurd_dims_fail_fast_without_allocating() {
    let start = Instant::now();
    let huge = "NRRD0004\ntype: float\ndimension: 3\nsizes: 100000 100000 100000\nendian: little\nencoding: raw\n\n";
    assert_err!(parse_nrrd(&cat(huge, &[0; 16]), NoDataFiles), FormatError::TooLarge { .. }, "100000");
    assert_err!(
        parse_nrrd(&cat(&huge.replace("100000 100000 100000", "18446744073709551615 2 2"), &[0; 16]), NoDataFiles),
        FormatError::TooLarge { .. }
    );
    let mha = "NDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    assert_err!(parse_metaimage(mha.as_bytes(), NoDataFiles), FormatError::TooLarge { .. });
    let vtk = "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 100000 100000 100000\nPOINT_DATA 1\n";
    assert_err!(parse_vtk_legacy(vtk.as_bytes()), FormatError::TooLarge { .. });
    let index = r#"{"extent": [0, 99999, 0, 99999, 0, 99999], "pointData": {"arrays": []}}"#;
    assert_err!(parse_vtkjs(index.as_bytes(), NoDataFiles), FormatError::TooLarge { .. });
    assert_err!(parse_raw(&[0; 8], &RawSpec::new([100_000; 3], ScalarType::F64)), FormatError::TooLarge { .. });
    assert_err!(parse_npy(&npy("<f8", false, &[100_000; 3], &[0; 8], 1)), FormatError::TooLarge { .. });
    let n = Nifti { dims: vec![3, 32767, 32767, 32767], ..Nifti::new([1, 1, 1], ScalarType::U8) };
    assert_err!(parse_nifti(&n.write(&[0; 8])), FormatError::TooLarge { .. });
    let n = Nifti { dims: vec![3, -5, 2, 2], ..Nifti::new([1, 1, 1], ScalarType::U8) };
    assert_err!(parse_nifti(&n.write(&[0; 8])), FormatError::BadField { .. }, "dim[1]");

    // Under the voxel cap but gigabytes, over a few bytes of data: refused before allocating.
    let gib = "NRRD0004\ntype: float\ndimension: 3\nsizes: 1024 1024 512\nendian: little\nencoding: ENC\n\n";
    assert_err!(parse_nrrd(&cat(&gib.replace("ENC", "raw"), &[0; 64]), NoDataFiles), FormatError::Truncated { .. });
    assert_err!(parse_nrrd(&cat(&gib.replace("ENC", "ascii"), b"1 2 3"), NoDataFiles), FormatError::Truncated { .. });
    assert_err!(parse_nrrd(&cat(&gib.replace("ENC", "hex"), b"00ff"), NoDataFiles), FormatError::Truncated { .. });
    assert_err!(
        parse_nrrd(&cat(&gib.replace("ENC", "gzip"), &gzip(&[0; 64])), NoDataFiles),
        FormatError::Truncated { .. }
    );
    assert!(start.elapsed() < Duration::from_secs(5), "took {:?}", start.elapsed());
}

// ---- bad gzip and bombs -----------------------------------------------------------------------

#[test]
fn bad_gzip_and_zlib() {
    let payload: Vec<u8> = (0..27u8).collect();
    let mut corrupt = gzip(&payload);
    let mid = corrupt.len() / 2;
    corrupt[mid] ^= 0xff;
    corrupt[mid + 1] ^= 0x55;
    let mut bad_crc = gzip(&payload);
    let n = bad_crc.len();
    bad_crc[n - 8] ^= 0xff; // CRC32 in the trailer
    let cut = gzip(&payload)[..12].to_vec();
    let gz_header = U8_333.replace("raw", "gzip");
    for (what, data) in
        [("corrupt", corrupt.clone()), ("bad crc", bad_crc.clone()), ("cut", cut), ("not gzip", vec![0x42; 40])]
    {
        let r = parse_nrrd(&cat(&gz_header, &data), NoDataFiles);
        assert!(matches!(r, Err(FormatError::Decompress { .. } | FormatError::Truncated { .. })), "{what}: {r:?}");
    }
    assert_err!(parse_nrrd(&cat(&gz_header, &bad_crc), NoDataFiles), FormatError::Decompress { .. }, "gzip");

    let nii = gzip(&Nifti::new([3, 3, 3], ScalarType::U8).write(&payload));
    let mut bad = nii.clone();
    let n = bad.len();
    bad[n - 8] ^= 0xff;
    assert_err!(parse_nifti(&bad), FormatError::Decompress { .. });

    let mha = "NDims = 3\nDimSize = 3 3 3\nElementType = MET_UCHAR\nCompressedData = True\nElementDataFile = LOCAL\n";
    let mut z = zlib(&payload);
    let n = z.len();
    z[n - 1] ^= 0xff; // Adler-32
    assert_err!(parse_metaimage(&cat(mha, &z), NoDataFiles), FormatError::Decompress { .. }, "zlib");
}

#[test]
fn decompression_bombs_stop_at_the_header_size() {
    let big = gzip(&bomb());
    let msg = assert_err!(
        parse_nrrd(&cat(&U8_333.replace("raw", "gzip"), &big), NoDataFiles),
        FormatError::DecompressedTooLarge { .. }
    );
    assert!(msg.contains(&format!("{}", 27 + voxcast_formats::compress::SLACK)), "{msg}");

    let n = Nifti::new([3, 3, 3], ScalarType::U8);
    let mut file = n.write(&[0; 27]);
    file.extend_from_slice(&bomb());
    assert_err!(parse_nifti(&gzip(&file)), FormatError::DecompressedTooLarge { .. });

    let mha = "NDims = 3\nDimSize = 3 3 3\nElementType = MET_UCHAR\nCompressedData = True\nElementDataFile = LOCAL\n";
    assert_err!(parse_metaimage(&cat(mha, &zlib(&bomb())), NoDataFiles), FormatError::DecompressedTooLarge { .. });

    let index = r#"{"extent": [0, 2, 0, 2, 0, 2], "pointData": {"arrays": [{"data": {"dataType": "Uint8Array", "size": 27, "ref": {"id": "a", "basepath": "d"}}}]}}"#;
    let mut files = Files::new(&[("d/a.gz", big.clone())]);
    assert_err!(parse_vtkjs(index.as_bytes(), files.resolver()), FormatError::DecompressedTooLarge { .. });

    assert_err!(parse_raw(&big, &RawSpec::new([3, 3, 3], ScalarType::U8)), FormatError::DecompressedTooLarge { .. });

    let mut np = npy("|u1", false, &[3, 3, 3], &[0; 27], 1);
    np.extend_from_slice(&bomb());
    assert_err!(parse_npz(&zip(&[("arr_0.npy", &np)], true)), FormatError::DecompressedTooLarge { .. });
}

// ---- non-finite floats ------------------------------------------------------------------------

#[test]
fn non_finite_floats_are_errors() {
    let h = "NRRD0004\ntype: TYPE\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\n\n";
    let mut vals = vec![1.0f64; 8];
    vals[5] = f64::NAN;
    let msg = assert_err!(
        parse_nrrd(&cat(&h.replace("TYPE", "float"), &encode(ScalarType::F32, &vals, Endian::Little)), NoDataFiles),
        FormatError::NonFinite { index: 5, .. },
        "voxel 5",
        "finite"
    );
    assert!(msg.contains("NaN"), "{msg}");
    vals[5] = f64::INFINITY;
    assert_err!(
        parse_nrrd(&cat(&h.replace("TYPE", "double"), &encode(ScalarType::F64, &vals, Endian::Little)), NoDataFiles),
        FormatError::NonFinite { index: 5, .. }
    );
    vals[5] = 1e300; // finite as f64, overflows f32
    assert_err!(
        parse_nrrd(&cat(&h.replace("TYPE", "double"), &encode(ScalarType::F64, &vals, Endian::Little)), NoDataFiles),
        FormatError::NonFinite { index: 5, .. }
    );
    let ascii_nan = cat(&h.replace("TYPE", "float").replace("raw", "ascii"), b"1 2 3 nan 5 6 7 8");
    assert_err!(parse_nrrd(&ascii_nan, NoDataFiles), FormatError::NonFinite { index: 3, .. });

    let mut n = Nifti::new([2, 2, 2], ScalarType::I16);
    n.slope = 3.0e38;
    let file = n.write(&encode(ScalarType::I16, &[0.0, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0], Endian::Little));
    // 3e38 fits in f32; 2 * 3e38 does not.
    assert_err!(parse_nifti(&file), FormatError::NonFinite { index: 2, .. });
}

// ---- header mistakes --------------------------------------------------------------------------

#[test]
fn header_mistakes_name_the_field_and_line() {
    let missing = "NRRD0004\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n";
    assert_err!(
        parse_nrrd(&cat(missing, &[0; 8]), NoDataFiles),
        FormatError::MissingField { field: "type", .. },
        "type"
    );
    let no_endian = "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n";
    assert_err!(parse_nrrd(&cat(no_endian, &[0; 16]), NoDataFiles), FormatError::MissingField { field: "endian", .. });
    let twice = "NRRD0004\ntype: uchar\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n";
    assert_err!(
        parse_nrrd(&cat(twice, &[0; 8]), NoDataFiles),
        FormatError::BadField { line: 3, .. },
        "twice",
        "line 3"
    );
    let garbage = "NRRD0004\ntype: uchar\nthis line has no colon\n\n";
    assert_err!(parse_nrrd(&cat(garbage, &[0; 8]), NoDataFiles), FormatError::BadField { line: 3, .. });
    let bad_size = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 two 2\nencoding: raw\n\n";
    assert_err!(parse_nrrd(&cat(bad_size, &[0; 8]), NoDataFiles), FormatError::BadField { line: 4, .. }, "`two`");
    let zero_spacing = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nspacings: 1 0 1\nencoding: raw\n\n";
    assert_err!(
        parse_nrrd(&cat(zero_spacing, &[0; 8]), NoDataFiles),
        FormatError::BadField { line: 5, .. },
        "spacings"
    );
    let zero_dim = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 0 2\nencoding: raw\n\n";
    assert_err!(parse_nrrd(&cat(zero_dim, &[0; 8]), NoDataFiles), FormatError::Inconsistent { .. }, "zero");

    assert_err!(
        parse_metaimage(b"NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n", NoDataFiles),
        FormatError::MissingField { field: "ElementDataFile", .. }
    );
    assert_err!(
        parse_metaimage(b"NDims = 3\nDimSize = 2 2 2\nElementByteOrderMSB = Maybe\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n", NoDataFiles),
        FormatError::BadField { line: 3, .. },
        "Maybe"
    );
}

// ---- paths ------------------------------------------------------------------------------------

#[test]
fn safe_relative_path_rules() {
    assert_eq!(safe_relative_path("a.raw").as_deref(), Ok("a.raw"));
    assert_eq!(safe_relative_path("./data//a.raw").as_deref(), Ok("data/a.raw"));
    assert_eq!(safe_relative_path("data\\a.raw").as_deref(), Ok("data/a.raw"));
    assert_eq!(safe_relative_path("a..b.raw").as_deref(), Ok("a..b.raw"));
    for bad in [
        "",
        " ",
        ".",
        "./",
        "/etc/passwd",
        "\\\\server\\share",
        "../x.raw",
        "a/../../x",
        "a\\..\\x",
        "C:x.raw",
        "c:\\x",
        "file:///etc/passwd",
        "a\0b",
        "a\nb",
    ] {
        assert!(safe_relative_path(bad).is_err(), "{bad:?} accepted");
    }
}

#[test]
fn escaping_data_files_are_refused_before_the_resolver_runs() {
    let mut files = Files::new(&[("x.raw", vec![0; 8])]);
    for name in ["../x.raw", "/x.raw", "sub/../../x.raw", "C:\\x.raw"] {
        let h = format!("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: {name}\n");
        assert_err!(parse_nrrd(h.as_bytes(), files.resolver()), FormatError::UnsafePath { .. }, name);
        let h = format!("NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = {name}\n");
        assert_err!(parse_metaimage(h.as_bytes(), files.resolver()), FormatError::UnsafePath { .. });
    }
    let h = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: LIST\nok.raw\n../x.raw\n";
    assert_err!(
        parse_nrrd(h.as_bytes(), files.resolver()),
        FormatError::Resolve { .. } | FormatError::UnsafePath { .. }
    );
    let index = r#"{"extent": [0, 1, 0, 1, 0, 1], "pointData": {"arrays": [{"data": {"dataType": "Uint8Array", "size": 8, "ref": {"id": "x.raw", "basepath": ".."}}}]}}"#;
    assert_err!(parse_vtkjs(index.as_bytes(), files.resolver()), FormatError::UnsafePath { .. });
    assert!(files.asked.iter().all(|n| !n.contains("..")), "resolver saw {:?}", files.asked);

    // A missing file names the file and carries the resolver's reason.
    let h = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: nothere.raw\n";
    assert_err!(parse_nrrd(h.as_bytes(), files.resolver()), FormatError::Resolve { .. }, "nothere.raw", "no file");
    assert_err!(parse_nrrd(h.as_bytes(), NoDataFiles), FormatError::Resolve { .. }, "self-contained");
}
