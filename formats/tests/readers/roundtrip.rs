//! Files written in memory by small writers, parsed back: dims, spacing and every voxel, for each
//! stored type, byte order and encoding each format allows.

use crate::common::*;
use voxcast_core::{Modality, VoxelType};
use voxcast_formats::{
    Endian, Format, NoDataFiles, RawSpec, ScalarType, detect_and_parse, detect_format, parse_metaimage, parse_nifti,
    parse_npy, parse_npz, parse_nrrd, parse_raw, parse_vtk_legacy, parse_vtkjs,
};

const ENDIANS: [Endian; 2] = [Endian::Little, Endian::Big];

/// Value sets per type: with negatives, and for the signed types that narrow when non-negative,
/// without.
fn cases(ty: ScalarType) -> Vec<Vec<f64>> {
    let mut v = vec![values(ty, count(DIMS), false)];
    if matches!(ty, ScalarType::I8 | ScalarType::I16) {
        v.push(values(ty, count(DIMS), true));
    }
    v
}

// ---- NRRD ------------------------------------------------------------------------------------

fn nrrd_header(ty: ScalarType, e: Endian, encoding: &str, extra: &str) -> String {
    format!(
        "NRRD0004\n# a comment\ntype: {}\ndimension: 3\nsizes: {} {} {}\nspacings: 0.5 1.5 2\nendian: {}\nencoding: {encoding}\nkey:=value: with colon\n{extra}",
        nrrd_type(ty),
        DIMS[0],
        DIMS[1],
        DIMS[2],
        endian_name(e)
    )
}

#[test]
fn nrrd_attached_every_type_endian_encoding() {
    for ty in ALL_TYPES {
        for vals in cases(ty) {
            for e in ENDIANS {
                for encoding in ["raw", "gzip", "gz", "ascii", "hex"] {
                    let bin = encode(ty, &vals, e);
                    let data = match encoding {
                        "raw" => bin,
                        "gzip" | "gz" => gzip(&bin),
                        "ascii" => ascii(&vals),
                        _ => bin.iter().map(|b| format!("{b:02x}")).collect::<Vec<_>>().join("\n").into_bytes(),
                    };
                    let mut file = format!("{}\n", nrrd_header(ty, e, encoding, "")).into_bytes();
                    file.extend_from_slice(&data);
                    let ctx = format!("nrrd {} {e:?} {encoding}", ty.name());
                    let l = parse_nrrd(&file, NoDataFiles).unwrap_or_else(|err| panic!("{ctx}: {err}"));
                    assert_eq!(l.format, Format::Nrrd);
                    assert_volume(&l, DIMS, [0.5, 1.5, 2.0], ty, &vals, &ctx);
                }
            }
        }
    }
}

#[test]
fn nrrd_type_spellings() {
    for (name, ty) in [
        ("signed char", ScalarType::I8),
        ("unsigned char", ScalarType::U8),
        ("uint8_t", ScalarType::U8),
        ("short int", ScalarType::I16),
        ("signed short int", ScalarType::I16),
        ("unsigned short", ScalarType::U16),
        ("uint16", ScalarType::U16),
        ("signed int", ScalarType::I32),
        ("unsigned int", ScalarType::U32),
        ("long long", ScalarType::I64),
        ("unsigned long long int", ScalarType::U64),
    ] {
        let vals = values(ty, 8, true);
        let mut file = format!("NRRD0005\ntype: {name}\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\n\n")
            .into_bytes();
        file.extend_from_slice(&encode(ty, &vals, Endian::Little));
        let l = parse_nrrd(&file, NoDataFiles).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_volume(&l, [2, 2, 2], [1.0; 3], ty, &vals, name);
        assert!(l.notes.iter().any(|n| n.contains("no spacing")), "{name}: {:?}", l.notes);
    }
}

#[test]
fn nrrd_detached_with_skips() {
    let ty = ScalarType::U16;
    let vals = values(ty, count(DIMS), false);
    let bin = encode(ty, &vals, Endian::Big);
    // line skip + byte skip on a raw data file.
    let mut raw = b"junk line 1\njunk line 2\nXYZ".to_vec();
    raw.extend_from_slice(&bin);
    // byte skip -1: data at the end.
    let mut tail = vec![7u8; 33];
    tail.extend_from_slice(&bin);
    // gzip with byte skip (applied after decompression).
    let mut pre = vec![9u8; 5];
    pre.extend_from_slice(&bin);
    let gz = gzip(&pre);
    let mut files = Files::new(&[("sub/vol.raw", raw), ("tail.raw", tail), ("vol.raw.gz", gz)]);
    for (extra, enc) in [
        ("data file: ./sub//vol.raw\nline skip: 2\nbyte skip: 3\n", "raw"),
        ("data file: tail.raw\nbyte skip: -1\n", "raw"),
        ("datafile: vol.raw.gz\nbyte skip: 5\n", "gzip"),
    ] {
        let header = nrrd_header(ty, Endian::Big, enc, extra);
        let l = parse_nrrd(header.as_bytes(), files.resolver()).unwrap_or_else(|e| panic!("{extra}: {e}"));
        assert_volume(&l, DIMS, [0.5, 1.5, 2.0], ty, &vals, extra);
    }
    assert_eq!(files.asked, ["sub/vol.raw", "tail.raw", "vol.raw.gz"]);
}

#[test]
fn nrrd_detached_list_and_pattern() {
    let ty = ScalarType::F32;
    let vals = values(ty, count(DIMS), false);
    let bin = encode(ty, &vals, Endian::Little);
    let slice = bin.len() / DIMS[2];
    let slices: Vec<Vec<u8>> = bin.chunks(slice).map(<[u8]>::to_vec).collect();
    let named: Vec<(String, Vec<u8>)> =
        slices.iter().enumerate().map(|(i, s)| (format!("slice{:03}.raw", i * 2 + 1), s.clone())).collect();
    let refs: Vec<(&str, Vec<u8>)> = named.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
    let mut files = Files::new(&refs);

    let pattern = nrrd_header(ty, Endian::Little, "raw", "data file: slice%03d.raw 1 9 2 2\n");
    let l = parse_nrrd(pattern.as_bytes(), files.resolver()).unwrap();
    assert_volume(&l, DIMS, [0.5, 1.5, 2.0], ty, &vals, "pattern");

    let mut list = nrrd_header(ty, Endian::Little, "raw", "data file: LIST 2\n");
    for (n, _) in &named {
        list.push_str(n);
        list.push('\n');
    }
    let l = parse_nrrd(list.as_bytes(), files.resolver()).unwrap();
    assert_volume(&l, DIMS, [0.5, 1.5, 2.0], ty, &vals, "list");
}

#[test]
fn nrrd_space_directions_and_4d() {
    let ty = ScalarType::U8;
    let vals = values(ty, count(DIMS), false);
    let bin = encode(ty, &vals, Endian::Little);
    let oblique = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 3 4 5\nspace: left-posterior-superior\n\
                   space directions: (0,2,0) (0.6,0,0.8) (0,0,-3)\nencoding: raw\n\n";
    let mut file = oblique.as_bytes().to_vec();
    file.extend_from_slice(&bin);
    let l = parse_nrrd(&file, NoDataFiles).unwrap();
    assert_volume(&l, DIMS, [2.0, 1.0, 3.0], ty, &vals, "oblique");
    assert!(l.notes.iter().any(|n| n.contains("oblique")), "{:?}", l.notes);
    let d = l.volume.orientation().direction();
    assert_eq!(
        [d.x_axis, d.y_axis, d.z_axis].map(|c| c.to_array()),
        [[0.0, 1.0, 0.0], [0.6, 0.0, 0.8], [0.0, 0.0, -1.0]]
    );

    let flipped = oblique.replace("(0,2,0) (0.6,0,0.8) (0,0,-3)", "(-2,0,0) (0,1,0) (0,0,3)");
    let mut file = flipped.into_bytes();
    file.extend_from_slice(&bin);
    let l = parse_nrrd(&file, NoDataFiles).unwrap();
    assert!(l.notes.iter().any(|n| n.contains("voxel axes point RPS (axis-aligned")), "{:?}", l.notes);
    assert!(!l.notes.iter().any(|n| n.contains("oblique")), "{:?}", l.notes);
    assert_eq!(l.volume.orientation().code(), "RPS");

    let four = "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 1 3 4 5\nspace dimension: 3\n\
                space directions: none (1,0,0) (0,1,0) (0,0,1)\nkinds: list domain domain domain\nencoding: raw\n\n";
    let mut file = four.as_bytes().to_vec();
    file.extend_from_slice(&bin);
    let l = parse_nrrd(&file, NoDataFiles).unwrap();
    assert_volume(&l, DIMS, [1.0; 3], ty, &vals, "4-D");
    assert!(l.notes.iter().any(|n| n.contains("4-D")), "{:?}", l.notes);
}

#[test]
fn nrrd_crlf_header_and_content_name() {
    let vals = values(ScalarType::U8, 8, false);
    let mut file =
        b"NRRD0001\r\ncontent: tiny cube\r\ntype: uchar\r\ndimension: 3\r\nsizes: 2 2 2\r\nencoding: raw\r\n\r\n"
            .to_vec();
    file.extend_from_slice(&encode(ScalarType::U8, &vals, Endian::Little));
    let l = parse_nrrd(&file, NoDataFiles).unwrap();
    assert_eq!(l.name, "tiny cube");
    assert_volume(&l, [2, 2, 2], [1.0; 3], ScalarType::U8, &vals, "crlf");
}

// ---- NIfTI -----------------------------------------------------------------------------------

#[test]
fn nifti_every_type_endian_and_gzip() {
    for ty in ALL_TYPES {
        for vals in cases(ty) {
            for e in ENDIANS {
                for gz in [false, true] {
                    let mut n = Nifti::new(DIMS, ty);
                    n.endian = e;
                    n.pixdim = [0.5, 0.75, 2.5];
                    let mut file = n.write(&encode(ty, &vals, e));
                    if gz {
                        file = gzip(&file);
                    }
                    let ctx = format!("nifti {} {e:?} gz={gz}", ty.name());
                    let l = parse_nifti(&file).unwrap_or_else(|err| panic!("{ctx}: {err}"));
                    assert_volume(&l, DIMS, [0.5, 0.75, 2.5], ty, &vals, &ctx);
                    assert_eq!(l.name, "test data");
                }
            }
        }
    }
}

#[test]
fn nifti_scaling_offset_and_4d() {
    let ty = ScalarType::I16;
    let vals = values(ty, count(DIMS), false);
    let mut n = Nifti::new(DIMS, ty);
    n.slope = 2.0;
    n.inter = -10.0;
    n.vox_offset = 400.0;
    let file = n.write(&encode(ty, &vals, Endian::Little));
    let l = parse_nifti(&file).unwrap();
    assert_eq!(l.volume.voxel_type(), VoxelType::F32);
    for (i, v) in vals.iter().enumerate() {
        assert_eq!(l.volume.data().get(i), (v * 2.0 - 10.0) as f32);
    }
    assert!(l.notes.iter().any(|n| n.contains("slope")), "{:?}", l.notes);

    // slope 1, inter 0: no scaling, type kept.
    let mut n = Nifti::new(DIMS, ScalarType::U8);
    n.slope = 1.0;
    let u8s = values(ScalarType::U8, count(DIMS), false);
    let l = parse_nifti(&n.write(&encode(ScalarType::U8, &u8s, Endian::Little))).unwrap();
    assert_volume(&l, DIMS, [1.0; 3], ScalarType::U8, &u8s, "slope 1");

    // 4-D with three volumes: the first by default, any by its frame, plain and gzipped; a
    // frame past the last is refused, and so is a frame of a format that holds one volume.
    let mut n = Nifti::new(DIMS, ScalarType::U8);
    n.dims = vec![4, 3, 4, 5, 3];
    let mut three = encode(ScalarType::U8, &u8s, Endian::Little);
    three.extend(std::iter::repeat_n(255u8, count(DIMS)));
    three.extend(u8s.iter().map(|&v| 255 - v as u8));
    let third: Vec<f64> = u8s.iter().map(|&v| 255.0 - v).collect();
    for file in [n.write(&three), gzip(&n.write(&three))] {
        let l = parse_nifti(&file).unwrap();
        assert_volume(&l, DIMS, [1.0; 3], ScalarType::U8, &u8s, "4-D");
        assert_eq!(l.frames, 3);
        assert!(l.notes.iter().any(|n| n.contains("3 volumes: volume 0 loaded")), "{:?}", l.notes);
        let limits = voxcast_formats::Limits::default();
        let l = voxcast_formats::detect_and_parse_frame("fmri.nii", &file, voxcast_formats::NoDataFiles, &limits, 2)
            .unwrap();
        assert_volume(&l, DIMS, [1.0; 3], ScalarType::U8, &third, "4-D frame 2");
        let e = voxcast_formats::detect_and_parse_frame("fmri.nii", &file, voxcast_formats::NoDataFiles, &limits, 3)
            .unwrap_err();
        assert!(e.to_string().contains("frame 3 asked for; the file holds frames 0 to 2"), "{e}");
    }
    let nrrd = b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n\x07".to_vec();
    let e = voxcast_formats::detect_and_parse_frame(
        "v.nrrd",
        &nrrd,
        voxcast_formats::NoDataFiles,
        &voxcast_formats::Limits::default(),
        1,
    )
    .unwrap_err();
    assert!(e.to_string().contains("only 4-D NIfTI files hold several volumes"), "{e}");
}

#[test]
fn nifti_label_intents_state_a_label_map_and_other_intents_nothing() {
    let labels: Vec<f64> = (0..count(DIMS)).map(|i| (i % 4) as f64).collect();
    for (intent, stated) in
        [(1002, Some(Modality::Label)), (1003, Some(Modality::Label)), (0, None), (2, None), (1007, None)]
    {
        let mut n = Nifti::new(DIMS, ScalarType::U8);
        n.intent = intent;
        let file = n.write(&encode(ScalarType::U8, &labels, Endian::Little));
        for file in [file.clone(), gzip(&file)] {
            let l = parse_nifti(&file).unwrap();
            assert_eq!(l.modality, stated, "intent_code {intent}");
            assert_volume(&l, DIMS, [1.0; 3], ScalarType::U8, &labels, "labels");
        }
    }
}

// ---- MetaImage -------------------------------------------------------------------------------

fn mha_header(ty: ScalarType, e: Endian, extra: &str, data_file: &str) -> String {
    format!(
        "ObjectType = Image\nNDims = 3\nDimSize = {} {} {}\nElementSpacing = 0.5 1 4\nElementType = {}\nElementByteOrderMSB = {}\n{extra}ElementDataFile = {data_file}\n",
        DIMS[0],
        DIMS[1],
        DIMS[2],
        met_type(ty),
        if e == Endian::Big { "True" } else { "False" }
    )
}

#[test]
fn metaimage_every_type_endian_encoding() {
    for ty in ALL_TYPES {
        for vals in cases(ty) {
            for e in ENDIANS {
                for mode in ["raw", "zlib", "gzip", "ascii"] {
                    let bin = encode(ty, &vals, e);
                    let (extra, data) = match mode {
                        "raw" => (String::new(), bin),
                        "zlib" => {
                            let z = zlib(&bin);
                            (format!("CompressedData = True\nCompressedDataSize = {}\n", z.len()), z)
                        }
                        "gzip" => ("CompressedData = True\n".to_owned(), gzip(&bin)),
                        _ => ("BinaryData = False\n".to_owned(), ascii(&vals)),
                    };
                    let ctx = format!("mha {} {e:?} {mode}", ty.name());
                    let mut file = mha_header(ty, e, &extra, "LOCAL").into_bytes();
                    file.extend_from_slice(&data);
                    let l = parse_metaimage(&file, NoDataFiles).unwrap_or_else(|err| panic!("{ctx}: {err}"));
                    assert_volume(&l, DIMS, [0.5, 1.0, 4.0], ty, &vals, &ctx);
                }
            }
        }
    }
}

#[test]
fn metaimage_detached_header_size_and_element_size() {
    let ty = ScalarType::I16;
    let vals = values(ty, count(DIMS), false);
    let mut data = vec![0u8; 16];
    data.extend_from_slice(&encode(ty, &vals, Endian::Little));
    let mut files = Files::new(&[("vol.raw", data.clone()), ("end.raw", data)]);
    let header = mha_header(ty, Endian::Little, "HeaderSize = 16\n", "vol.raw");
    let l = parse_metaimage(header.as_bytes(), files.resolver()).unwrap();
    assert_volume(&l, DIMS, [0.5, 1.0, 4.0], ty, &vals, "mhd");
    let header = mha_header(ty, Endian::Little, "HeaderSize = -1\n", "end.raw");
    let l = parse_metaimage(header.as_bytes(), files.resolver()).unwrap();
    assert_volume(&l, DIMS, [0.5, 1.0, 4.0], ty, &vals, "mhd -1");

    let header = "NDims = 3\nDimSize = 3 4 5\nElementSize = 2 2 2\nBinaryDataByteOrderMSB = False\n\
                  TransformMatrix = 0 1 0 1 0 0 0 0 1\nElementType = MET_SHORT\nElementDataFile = vol.raw\n";
    let mut files = Files::new(&[("vol.raw", encode(ty, &vals, Endian::Little))]);
    let l = parse_metaimage(header.as_bytes(), files.resolver()).unwrap();
    assert_volume(&l, DIMS, [2.0; 3], ty, &vals, "ElementSize");
    assert!(l.notes.iter().any(|n| n.contains("voxel axes point PLS (axis-aligned")), "{:?}", l.notes);
    assert_eq!(l.volume.orientation().code(), "PLS");
}

// ---- legacy VTK ------------------------------------------------------------------------------

fn vtk(ty: ScalarType, binary: bool, data: &[u8], lookup: bool) -> Vec<u8> {
    let mut s = format!(
        "# vtk DataFile Version 3.0\nmy title\n{}\nDATASET STRUCTURED_POINTS\nDIMENSIONS {} {} {}\nORIGIN 0 0 0\nSPACING 0.5 1 3\nPOINT_DATA {}\nSCALARS density {} 1\n",
        if binary { "BINARY" } else { "ASCII" },
        DIMS[0],
        DIMS[1],
        DIMS[2],
        count(DIMS),
        vtk_type(ty)
    );
    if lookup {
        s.push_str("LOOKUP_TABLE default\n");
    }
    let mut out = s.into_bytes();
    out.extend_from_slice(data);
    out.push(b'\n');
    out
}

#[test]
fn vtk_legacy_every_type_binary_and_ascii() {
    for ty in ALL_TYPES {
        for vals in cases(ty) {
            for binary in [true, false] {
                for lookup in [true, false] {
                    let data = if binary { encode(ty, &vals, Endian::Big) } else { ascii(&vals) };
                    let ctx = format!("vtk {} binary={binary} lookup={lookup}", ty.name());
                    let l = parse_vtk_legacy(&vtk(ty, binary, &data, lookup)).unwrap_or_else(|e| panic!("{ctx}: {e}"));
                    assert_volume(&l, DIMS, [0.5, 1.0, 3.0], ty, &vals, &ctx);
                    assert_eq!(l.name, "my title");
                }
            }
        }
    }
}

#[test]
fn vtk_legacy_aspect_ratio() {
    let vals = values(ScalarType::U8, 8, false);
    let mut file = b"# vtk DataFile Version 1.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\ndimensions 2 2 2\naspect_ratio 2 2 2\norigin 0 0 0\n\npoint_data 8\nscalars s unsigned_char\nlookup_table default\n".to_vec();
    file.extend_from_slice(&encode(ScalarType::U8, &vals, Endian::Big));
    let l = parse_vtk_legacy(&file).unwrap();
    assert_volume(&l, [2, 2, 2], [2.0; 3], ScalarType::U8, &vals, "aspect");
}

// ---- vtk.js ----------------------------------------------------------------------------------

fn vtkjs_index(ty: ScalarType, encode: &str, size: usize) -> String {
    format!(
        r#"{{"vtkClass": "vtkImageData", "origin": [0, 0, 0], "spacing": [0.5, 1, 2],
            "extent": [0, {}, 10, {}, -2, {}], "direction": [1, 0, 0, 0, 1, 0, 0, 0, 1],
            "metadata": {{"name": "vol.vti"}},
            "pointData": {{"vtkClass": "vtkDataSetAttributes", "arrays": [
              {{"data": {{"numberOfComponents": 1, "name": "other", "vtkClass": "vtkDataArray",
                         "dataType": "Uint8Array", "ref": {{"encode": "LittleEndian", "basepath": "data", "id": "nothere"}}, "size": {size}}}}},
              {{"data": {{"numberOfComponents": 1, "name": "scalars", "vtkClass": "vtkDataArray",
                         "dataType": "{}", "ref": {{"registration": "setScalars", "encode": "{encode}", "basepath": "data", "id": "abc"}},
                         "size": {size}}}}}]}}}}"#,
        DIMS[0] - 1,
        10 + DIMS[1] - 1,
        -2 + DIMS[2] as i64 - 1,
        vtkjs_type(ty)
    )
}

#[test]
fn vtkjs_every_type_endian_gzip_or_raw() {
    for ty in ALL_TYPES {
        for vals in cases(ty) {
            for e in ENDIANS {
                for gz in [true, false] {
                    let bin = encode(ty, &vals, e);
                    let enc = if e == Endian::Little { "LittleEndian" } else { "BigEndian" };
                    let index = vtkjs_index(ty, enc, count(DIMS));
                    let mut files =
                        if gz { Files::new(&[("data/abc.gz", gzip(&bin))]) } else { Files::new(&[("data/abc", bin)]) };
                    let ctx = format!("vtkjs {} {e:?} gz={gz}", ty.name());
                    let l =
                        parse_vtkjs(index.as_bytes(), files.resolver()).unwrap_or_else(|err| panic!("{ctx}: {err}"));
                    assert_volume(&l, DIMS, [0.5, 1.0, 2.0], ty, &vals, &ctx);
                    assert_eq!(l.name, "vol.vti");
                    assert!(l.volume.orientation().is_identity_direction(), "{ctx}: {:?}", l.notes);
                }
            }
        }
    }
}

// ---- raw -------------------------------------------------------------------------------------

#[test]
fn raw_every_type_endian_gzip_and_header_bytes() {
    for ty in ALL_TYPES {
        for vals in cases(ty) {
            for e in ENDIANS {
                for gz in [false, true] {
                    let mut bin = vec![0xAA; 7];
                    bin.extend_from_slice(&encode(ty, &vals, e));
                    let file = if gz { gzip(&bin) } else { bin };
                    let spec =
                        RawSpec { endian: e, spacing: [1.0, 2.0, 3.0], header_bytes: 7, ..RawSpec::new(DIMS, ty) };
                    let ctx = format!("raw {} {e:?} gz={gz}", ty.name());
                    let l = parse_raw(&file, &spec).unwrap_or_else(|err| panic!("{ctx}: {err}"));
                    assert_volume(&l, DIMS, [1.0, 2.0, 3.0], ty, &vals, &ctx);
                }
            }
        }
    }
}

#[test]
fn raw_spec_from_file_name() {
    let s = RawSpec::from_file_name("dir/CThead_256x256x113_uint16_be.raw").unwrap();
    assert_eq!((s.dims, s.scalar, s.endian), ([256, 256, 113], ScalarType::U16, Endian::Big));
    let s = RawSpec::from_file_name("neghip_66x66x66_uint8.raw.gz").unwrap();
    assert_eq!((s.dims, s.scalar, s.endian), ([66, 66, 66], ScalarType::U8, Endian::Little));
    let s = RawSpec::from_file_name("vol-10x20x30-f32-le.raw").unwrap();
    assert_eq!((s.dims, s.scalar), ([10, 20, 30], ScalarType::F32));
    assert_eq!(RawSpec::from_file_name("head.raw"), None);
    assert_eq!(RawSpec::from_file_name("head_1x2x3.raw"), None);
}

// ---- NumPy -----------------------------------------------------------------------------------

#[test]
fn npy_every_type_endian_order_version() {
    for ty in ALL_TYPES {
        for vals in cases(ty) {
            for e in ENDIANS {
                for (fortran, version) in [(false, 1), (true, 1), (false, 2), (false, 3)] {
                    let descr = npy_descr(ty, e);
                    // x fastest is C order with shape (z, y, x), or Fortran order with (x, y, z):
                    // the same bytes either way.
                    let shape: Vec<usize> = if fortran { DIMS.to_vec() } else { DIMS.iter().rev().copied().collect() };
                    let file = npy(&descr, fortran, &shape, &encode(ty, &vals, e), version);
                    let ctx = format!("npy {descr} fortran={fortran} v{version}");
                    let l = parse_npy(&file).unwrap_or_else(|err| panic!("{ctx}: {err}"));
                    assert_volume(&l, DIMS, [1.0; 3], ty, &vals, &ctx);
                }
            }
        }
    }
}

#[test]
fn npy_bool() {
    let vals: Vec<f64> = (0..8).map(|i| f64::from(i % 2)).collect();
    let file = npy("|b1", false, &[2, 2, 2], &encode(ScalarType::U8, &vals, Endian::Little), 1);
    let l = parse_npy(&file).unwrap();
    assert_volume(&l, [2, 2, 2], [1.0; 3], ScalarType::U8, &vals, "bool");
}

#[test]
fn npz_stored_and_deflated() {
    let ty = ScalarType::I16;
    for vals in cases(ty) {
        let inner = npy("<i2", false, &[5, 4, 3], &encode(ty, &vals, Endian::Little), 1);
        for deflate in [false, true] {
            let other = npy("<f8", false, &[1], &[0; 8], 1);
            let file = zip(&[("readme.txt", b"hi"), ("arr_0.npy", &inner), ("arr_1.npy", &other)], deflate);
            let l = parse_npz(&file).unwrap_or_else(|e| panic!("deflate={deflate}: {e}"));
            assert_volume(&l, DIMS, [1.0; 3], ty, &vals, "npz");
            assert_eq!(l.name, "arr_0");
            assert!(l.notes.iter().any(|n| n.contains("2 arrays")), "{:?}", l.notes);
        }
    }
}

// ---- detection -------------------------------------------------------------------------------

#[test]
fn detect_by_magic_and_extension() {
    let ty = ScalarType::U8;
    let vals = values(ty, count(DIMS), false);
    let bin = encode(ty, &vals, Endian::Little);

    let mut nrrd = format!("{}\n", nrrd_header(ty, Endian::Little, "raw", "")).into_bytes();
    nrrd.extend_from_slice(&bin);
    let nii = Nifti::new(DIMS, ty).write(&bin);
    let mut mha = mha_header(ty, Endian::Little, "", "LOCAL").into_bytes();
    mha.extend_from_slice(&bin);
    let vtk = vtk(ty, true, &bin, true);
    let np = npy("|u1", false, &[5, 4, 3], &bin, 1);
    let npz = zip(&[("arr_0.npy", &np)], true);
    let index = vtkjs_index(ty, "LittleEndian", count(DIMS));

    let cases: Vec<(&str, Vec<u8>, Format, &str)> = vec![
        ("a/b/head.nrrd", nrrd.clone(), Format::Nrrd, "head"),
        ("HEAD.NHDR", nrrd.clone(), Format::Nrrd, "HEAD"),
        ("brain.nii", nii.clone(), Format::Nifti, "brain"),
        ("brain.nii.gz", gzip(&nii), Format::Nifti, "brain"),
        ("mystery.gz", gzip(&nii), Format::Nifti, "mystery"),
        ("vol.mha", mha.clone(), Format::MetaImage, "vol"),
        ("vol.vtk", vtk.clone(), Format::VtkLegacy, "vol"),
        ("vol.npy", np.clone(), Format::Npy, "vol"),
        ("vol.npz", npz.clone(), Format::Npz, "vol"),
        ("scan/index.json", index.into_bytes(), Format::VtkJs, "scan"),
        ("v_3x4x5_uint8.raw", bin.clone(), Format::Raw, "v_3x4x5_uint8"),
        ("v_3x4x5_uint8.raw.gz", gzip(&bin), Format::Raw, "v_3x4x5_uint8"),
        // The content wins over a wrong extension.
        ("wrong.vtk", nii.clone(), Format::Nifti, "wrong"),
        ("noext", mha.clone(), Format::MetaImage, "noext"),
    ];
    for (name, bytes, format, stem) in cases {
        assert_eq!(detect_format(name, &bytes), Some(format), "{name}");
        let mut files = Files::new(&[("data/abc.gz", gzip(&bin))]);
        let l = detect_and_parse(name, &bytes, files.resolver()).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(l.format, format, "{name}");
        assert_eq!(l.name, stem, "{name}");
        assert_eq!(l.volume.dims(), DIMS, "{name}");
        if name == "wrong.vtk" {
            assert!(l.notes.iter().any(|n| n.contains("extension")), "{:?}", l.notes);
        }
    }
    assert_eq!(detect_format("x.txt", b"hello"), None);
}
