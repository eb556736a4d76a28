//! Zarr and OME-Zarr stores written by an independent writer (zarr-python 3.1.6 and numcodecs:
//! `scripts/zarr-fixtures.py`, zipped and committed): every codec and layout decodes to the
//! pattern's exact values, with the geometry the NGFF metadata states; our own writer's pyramid
//! reads back exactly; bad stores are refused with the reason, never a panic. Runs natively and
//! on wasm32 (the stores are compiled in).

use voxcast_core::{Volume, VoxelData};
use voxcast_formats::{
    Format, FormatError, Limits, ZarrOptions, ZarrWriteOptions, ZipStore, detect_and_parse, detect_format, parse_zarr,
    write_ome_zarr,
};

macro_rules! fixture {
    ($name:literal) => {
        include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/zarr/", $name))
    };
}

/// The fixture script's `pattern`: C order over `shape` (..., z, y, x).
fn pattern(shape: &[usize], offset: i64) -> Vec<i64> {
    let rank = shape.len();
    let count: usize = shape.iter().product();
    let mut out = Vec::with_capacity(count);
    let mut index = vec![0usize; rank];
    for _ in 0..count {
        let (x, y, z) = (index[rank - 1] as i64, index[rank - 2] as i64, index[rank - 3] as i64);
        let lead: i64 = index[..rank - 3].iter().map(|&i| i as i64 * 101).sum();
        out.push((x * 7 + y * 13 + z * 29 + (x * y * z) % 11 + lead) % 4096 + offset);
        for k in (0..rank).rev() {
            index[k] += 1;
            if index[k] < shape[k] {
                break;
            }
            index[k] = 0;
        }
    }
    out
}

fn values(v: &Volume) -> Vec<f64> {
    match v.data() {
        VoxelData::U8(d) => d.iter().map(|&x| f64::from(x)).collect(),
        VoxelData::U16(d) => d.iter().map(|&x| f64::from(x)).collect(),
        VoxelData::F32(d) => d.iter().map(|&x| f64::from(x)).collect(),
    }
}

fn open(bytes: &[u8]) -> voxcast_formats::Loaded {
    let mut store = ZipStore::new(bytes, &Limits::default()).expect("a zipped store");
    parse_zarr(&mut store, ZarrOptions::default(), &Limits::default()).expect("parses")
}

/// Each bare array: the exact pattern, dims as x, y, z.
#[allow(clippy::type_complexity)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[test]
fn every_codec_and_layout_decodes_to_the_exact_values() {
    let cases: [(&str, &[u8], [usize; 3], i64, f64); 10] = [
        ("blosclz bitshuffle f4, F order", fixture!("v2-blosc-blosclz-bitshuffle-f4-forder.zip"), [9, 10, 11], 0, 0.25),
        ("zstd noshuffle >i2, `/`", fixture!("v2-blosc-zstd-noshuffle-i2be-slash.zip"), [10, 12, 14], -1024, 1.0),
        ("blosc zlib shuffle, several blocks", fixture!("v2-blosc-zlib-shuffle-u2-big.zip"), [24, 24, 24], 0, 1.0),
        ("gzip u1", fixture!("v2-gzip-u1.zip"), [6, 7, 8], 0, 1.0),
        ("zlib i4", fixture!("v2-zlib-i4.zip"), [6, 7, 8], -5, 1.0),
        ("numcodecs lz4 f8", fixture!("v2-lz4-f8.zip"), [5, 6, 7], 0, 0.25),
        ("zstd u2", fixture!("v2-zstd-u2-raw.zip"), [5, 6, 7], 0, 1.0),
        ("uncompressed u2", fixture!("v2-uncompressed-u2.zip"), [5, 6, 7], 0, 1.0),
        ("v3 transpose, big endian, gzip, crc32c", fixture!("v3-transpose-bigendian-gzip-crc.zip"), [7, 9, 11], 0, 1.0),
        ("v3 blosc lz4 bitshuffle f4", fixture!("v3-blosc-bitshuffle-f4.zip"), [8, 8, 16], 0, 0.25),
    ];
    for (what, bytes, shape, offset, step) in cases {
        let l = open(bytes);
        assert_eq!(l.format, Format::Zarr, "{what}");
        assert_eq!(l.volume.dims(), [shape[2], shape[1], shape[0]], "{what}");
        // uint8 stores the pattern modulo 256, as numpy's cast does.
        let wrap = if what.contains("u1") { 256 } else { i64::MAX };
        let want: Vec<f64> = pattern(&shape, 0).iter().map(|&v| ((v % wrap) as f64) * step + offset as f64).collect();
        let got = values(&l.volume);
        assert_eq!(got.len(), want.len(), "{what}");
        let bad = got.iter().zip(&want).position(|(a, b)| a != b);
        assert_eq!(bad, None, "{what}: first wrong voxel (of {}) {:?}", want.len(), bad.map(|i| (got[i], want[i])));
        assert!(l.notes.iter().any(|n| n.contains("without OME-NGFF")), "{what}: {:?}", l.notes);
    }
}

/// NGFF 0.4 on Zarr v2: level 0 with spacing (µm to mm) and origin; level 1 when asked for; the
/// finest level that fits a smaller budget.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[test]
fn an_ngff_04_pyramid_gives_its_levels_with_their_geometry() {
    let bytes = fixture!("v2-ngff04-blosc-lz4-shuffle.zip");
    let l = open(bytes);
    assert_eq!(l.name, "fixture");
    assert_eq!(l.volume.dims(), [20, 17, 13]);
    assert_eq!(l.volume.spacing().to_array(), [0.0005, 0.0005, 0.002]);
    let want: Vec<f64> = pattern(&[13, 17, 20], 0).iter().map(|&v| v as f64).collect();
    assert_eq!(values(&l.volume), want);
    assert_eq!(l.volume.orientation().origin().to_array(), [0.003, 0.002, 0.001], "translation z y x, µm to mm");
    assert!(
        l.notes.iter().any(|n| n.contains("level 0 read") && n.contains("0: 13x17x20, 1: 7x9x10")),
        "{:?}",
        l.notes
    );

    let mut store = ZipStore::new(bytes, &Limits::default()).unwrap();
    let l1 = parse_zarr(&mut store, ZarrOptions { level: Some(1) }, &Limits::default()).unwrap();
    assert_eq!(l1.volume.dims(), [10, 9, 7]);
    assert_eq!(l1.volume.spacing().to_array(), [0.001, 0.001, 0.004]);
    // Level 1 is level 0 sliced [::2] by the fixture script.
    let full = pattern(&[13, 17, 20], 0);
    let mut sliced = Vec::new();
    for z in (0..13).step_by(2) {
        for y in (0..17).step_by(2) {
            for x in (0..20).step_by(2) {
                sliced.push(full[(z * 17 + y) * 20 + x] as f64);
            }
        }
    }
    assert_eq!(values(&l1.volume), sliced);

    // A budget below level 0 (13*17*20*2 bytes) but above level 1: level 1, with the reason.
    let small = Limits::with_max_bytes(4000);
    let mut store = ZipStore::new(bytes, &small).unwrap();
    let l = parse_zarr(&mut store, ZarrOptions::default(), &small).unwrap();
    assert_eq!(l.volume.dims(), [10, 9, 7]);
    assert!(l.notes.iter().any(|n| n.contains("level 1 read (the finest that fits")), "{:?}", l.notes);
    let mut store = ZipStore::new(bytes, &Limits::default()).unwrap();
    let e = parse_zarr(&mut store, ZarrOptions { level: Some(2) }, &Limits::default()).unwrap_err();
    assert!(e.to_string().contains("levels 0 to 1"), "{e}");
}

/// NGFF 0.5 on Zarr v3: shards of inner chunks (zstd with frame checksums, a crc32c index), one
/// inner chunk never written (the fill value), a partial shard at the edge, time and channel
/// axes read at index 0, the axes' anatomical orientation.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[test]
fn an_ngff_05_sharded_image_reads_with_its_fill_and_orientation() {
    let l = open(fixture!("v3-ngff05-sharded-zstd.zip"));
    assert_eq!(l.name, "sharded");
    assert_eq!(l.volume.dims(), [24, 16, 16]);
    assert_eq!(l.volume.spacing().to_array(), [0.5, 0.75, 1.5]);
    let mut want: Vec<f64> = pattern(&[1, 2, 16, 16, 24], 0).iter().take(16 * 16 * 24).map(|&v| v as f64).collect();
    for z in 8..16 {
        for y in 0..8 {
            for x in 0..8 {
                want[(z * 16 + y) * 24 + x] = 7.0;
            }
        }
    }
    assert_eq!(values(&l.volume), want);
    assert!(l.notes.iter().any(|n| n.contains("axis `c` (2 long) read at index 0")), "{:?}", l.notes);
    assert!(l.notes.iter().any(|n| n.contains("not stored: the fill value")), "{:?}", l.notes);
    // x increases to the patient's right, y to posterior, z to superior: axes RPS.
    let o = l.volume.orientation();
    assert_eq!(o.code(), "RPS");
    // Voxel (0,0,0) at x = 5 along R (LPS -5), y = 20 along P, z = -10 along S.
    assert_eq!(o.origin().to_array(), [-5.0, 20.0, -10.0]);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[test]
fn a_zipped_store_is_told_from_an_npz_and_parsed_by_detection() {
    let bytes = fixture!("v2-ngff04-blosc-lz4-shuffle.zip");
    assert_eq!(detect_format("scan.zip", bytes), Some(Format::Zarr));
    let l = detect_and_parse("scan.ome.zarr.zip", bytes, voxcast_formats::NoDataFiles).unwrap();
    assert_eq!(l.volume.dims(), [20, 17, 13]);
    // A zip of one top folder holding the store is one too.
    let mut nested = Vec::new();
    {
        let mut w = zip::ZipWriter::new(std::io::Cursor::new(&mut nested));
        let mut inner = zip::ZipArchive::new(std::io::Cursor::new(&bytes[..])).unwrap();
        for i in 0..inner.len() {
            let mut f = inner.by_index(i).unwrap();
            let name = format!("image.zarr/{}", f.name());
            w.start_file(name, zip::write::SimpleFileOptions::default()).unwrap();
            std::io::copy(&mut f, &mut w).unwrap();
        }
        w.finish().unwrap();
    }
    assert_eq!(detect_format("x.zip", &nested), Some(Format::Zarr));
    let l = detect_and_parse("x.zip", &nested, voxcast_formats::NoDataFiles).unwrap();
    assert_eq!(l.volume.dims(), [20, 17, 13]);
}

/// Our writer's pyramid: level 0 reads back exactly (values, spacing, orientation), each level
/// halves the axes that are not already coarse and holds the mean of its voxels.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[test]
fn the_writers_pyramid_reads_back_exactly() {
    let dims = [70, 33, 20];
    let data: Vec<u16> = (0..dims[0] * dims[1] * dims[2]).map(|i| ((i * 37) % 1000) as u16).collect();
    let o = voxcast_core::Orientation::from_code("RAI", [10.0, -20.0, 30.0]).unwrap();
    let volume = Volume::new(dims, [0.5, 0.5, 2.0], VoxelData::U16(data.clone())).unwrap().with_orientation(o);
    let mut files = std::collections::HashMap::<String, Vec<u8>>::new();
    let written = write_ome_zarr(&volume, "test", ZarrWriteOptions { chunk: 16, max_levels: 8 }, &mut |k, b| {
        files.insert(k.to_owned(), b.to_vec());
        Ok(())
    })
    .unwrap();
    // x, y halve until they are as coarse as z (0.5 mm against 2 mm), then all three, until a
    // level fits in one chunk.
    assert_eq!(written.levels, vec![[70, 33, 20], [35, 17, 20], [18, 9, 20], [9, 5, 10]]);
    let mut store = |k: &str| -> Result<Option<Vec<u8>>, String> { Ok(files.get(k).cloned()) };
    let l = parse_zarr(&mut store, ZarrOptions::default(), &Limits::default()).unwrap();
    assert_eq!(l.volume.dims(), dims);
    assert_eq!(l.volume.data(), &VoxelData::U16(data.clone()));
    assert_eq!(l.volume.spacing().to_array(), [0.5, 0.5, 2.0]);
    assert_eq!(l.volume.orientation().code(), "RAI");
    assert_eq!(l.volume.orientation().origin().to_array(), [10.0, -20.0, 30.0]);
    let l1 = parse_zarr(&mut store, ZarrOptions { level: Some(1) }, &Limits::default()).unwrap();
    assert_eq!(l1.volume.dims(), [35, 17, 20]);
    assert_eq!(l1.volume.spacing().to_array(), [1.0, 1.0, 2.0]);
    // Voxel (1, 16, 3) of level 1: the mean of x 2..4, y 32 (the odd edge), z 3, rounded.
    let at = |x: usize, y: usize, z: usize| f64::from(data[(z * dims[1] + y) * dims[0] + x]);
    let mean = (at(2, 32, 3) + at(3, 32, 3)) / 2.0;
    let VoxelData::U16(d1) = l1.volume.data() else { panic!("u16") };
    assert_eq!(f64::from(d1[(3 * 17 + 16) * 35 + 1]), (mean + 0.5).floor());
    // Level 1's voxel (0,0,0) is the centre of level 0's first 2x2 voxels: 0.25 mm further
    // along i (towards R) and j (towards A).
    let origin1 = l1.volume.orientation().origin().to_array();
    assert_eq!(origin1, [10.0 - 0.25, -20.0 - 0.25, 30.0]);
}

/// Bad stores: each refused with what is wrong.
#[allow(clippy::type_complexity)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[test]
fn bad_stores_are_refused_with_the_reason() {
    let array = |shape: &str, chunks: &str, extra: &str| {
        format!(
            r#"{{"zarr_format":2,"shape":{shape},"chunks":{chunks},"dtype":"<u2","compressor":null,"fill_value":0,"order":"C","filters":null{extra}}}"#
        )
    };
    let run = |files: Vec<(&str, Vec<u8>)>, limits: &Limits| -> Result<voxcast_formats::Loaded, FormatError> {
        let map: std::collections::HashMap<String, Vec<u8>> =
            files.into_iter().map(|(k, v)| (k.to_owned(), v)).collect();
        let mut store = move |k: &str| -> Result<Option<Vec<u8>>, String> { Ok(map.get(k).cloned()) };
        parse_zarr(&mut store, ZarrOptions::default(), limits)
    };
    let d = Limits::default();
    let cases: Vec<(&str, Vec<(&str, Vec<u8>)>, &str)> = vec![
        ("nothing", vec![], "holds no Zarr metadata"),
        ("not JSON", vec![(".zarray", b"{".to_vec())], "not valid JSON"),
        ("rank mismatch", vec![(".zarray", array("[4,4,4]", "[2,2]", "").into_bytes())], "shape has 3 dimensions, chunks 2"),
        ("zero chunk", vec![(".zarray", array("[4,4,4]", "[2,0,2]", "").into_bytes())], "contains a zero"),
        ("huge shape", vec![(".zarray", array("[100000,100000,100000]", "[64,64,64]", "").into_bytes())], "need"),
        ("huge chunk", vec![(".zarray", array("[4,4,4]", "[100000,100000,100000]", "").into_bytes()), ("0.0.0", vec![0; 8])], "a chunk of shape"),
        ("short chunk", vec![(".zarray", array("[4,4,4]", "[4,4,4]", "").into_bytes()), ("0.0.0", vec![0; 10])], "holds 10 bytes, its shape implies 128"),
        (
            "filters",
            vec![(".zarray", array("[4,4,4]", "[4,4,4]", "").replace(r#""filters":null"#, r#""filters":[{"id":"delta"}]"#).into_bytes())],
            "unsupported Zarr filter",
        ),
        (
            "unknown compressor",
            vec![(".zarray", array("[4,4,4]", "[4,4,4]", "").replace(r#""compressor":null"#, r#""compressor":{"id":"bz2"}"#).into_bytes())],
            "unsupported Zarr compressor",
        ),
        ("float16", vec![(".zarray", array("[4,4,4]", "[4,4,4]", "").replace("<u2", "<f2").into_bytes())], "unsupported Zarr dtype"),
        ("fill out of range", vec![(".zarray", array("[4,4,4]", "[4,4,4]", "").replace(r#""fill_value":0"#, r#""fill_value":70000"#).into_bytes())], "out of range"),
        ("group without image", vec![(".zgroup", br#"{"zarr_format":2}"#.to_vec())], "without OME-NGFF"),
        (
            "level path escapes",
            vec![(".zattrs", br#"{"multiscales":[{"version":"0.4","datasets":[{"path":"../x"}]}]}"#.to_vec())],
            "refusing data file `../x`",
        ),
        (
            "four space axes",
            vec![
                (".zattrs", br#"{"multiscales":[{"version":"0.4","axes":[{"name":"a","type":"space"},{"name":"z","type":"space"},{"name":"y","type":"space"},{"name":"x","type":"space"}],"datasets":[{"path":"0"}]}]}"#.to_vec()),
                ("0/.zarray", array("[1,4,4,4]", "[1,4,4,4]", "").into_bytes()),
            ],
            "4 space axes",
        ),
        (
            "v3 codec out of order",
            vec![("zarr.json", br#"{"zarr_format":3,"node_type":"array","shape":[4,4,4],"data_type":"uint8","chunk_grid":{"name":"regular","configuration":{"chunk_shape":[4,4,4]}},"fill_value":0,"codecs":[{"name":"gzip"},{"name":"bytes"}]}"#.to_vec())],
            "before the array-to-bytes codec",
        ),
        (
            "bad crc",
            vec![
                ("zarr.json", br#"{"zarr_format":3,"node_type":"array","shape":[2,2,2],"data_type":"uint8","chunk_grid":{"name":"regular","configuration":{"chunk_shape":[2,2,2]}},"fill_value":0,"codecs":[{"name":"bytes"},{"name":"crc32c"}]}"#.to_vec()),
                ("c/0/0/0", vec![1, 2, 3, 4, 5, 6, 7, 8, 0, 0, 0, 0]),
            ],
            "the chunk is corrupt",
        ),
        (
            "a shard index pointing outside",
            vec![
                ("zarr.json", br#"{"zarr_format":3,"node_type":"array","shape":[2,2,2],"data_type":"uint8","chunk_grid":{"name":"regular","configuration":{"chunk_shape":[2,2,2]}},"fill_value":0,"codecs":[{"name":"sharding_indexed","configuration":{"chunk_shape":[2,2,2],"codecs":[{"name":"bytes"}],"index_codecs":[{"name":"bytes"}]}}]}"#.to_vec()),
                ("c/0/0/0", [1000u64.to_le_bytes(), 8u64.to_le_bytes()].concat()),
            ],
            "lies outside the shard",
        ),
        (
            "a blosc frame lying about its size",
            vec![
                (".zarray", array("[4,4,4]", "[4,4,4]", "").replace(r#""compressor":null"#, r#""compressor":{"id":"blosc"}"#).into_bytes()),
                ("0.0.0", [vec![2, 1, 0x21, 2], 1_000_000u32.to_le_bytes().to_vec(), 65536u32.to_le_bytes().to_vec(), 32u32.to_le_bytes().to_vec(), vec![0; 16]].concat()),
            ],
            "decodes to 1000000 bytes, the chunk holds 128",
        ),
    ];
    for (what, files, expected) in cases {
        let e = run(files, &d).err().unwrap_or_else(|| panic!("{what}: accepted"));
        assert!(e.to_string().contains(expected), "{what}: {e}");
    }
    // A zstd bomb: a frame that inflates far past its chunk is stopped at the chunk's size.
    let bomb = ruzstd::encoding::compress_to_vec(&vec![0u8; 1 << 20][..], ruzstd::encoding::CompressionLevel::Fastest);
    let files = vec![
        (
            ".zarray",
            array("[4,4,4]", "[4,4,4]", "")
                .replace(r#""compressor":null"#, r#""compressor":{"id":"zstd"}"#)
                .into_bytes(),
        ),
        ("0.0.0", bomb),
    ];
    let e = run(files, &d).unwrap_err();
    assert!(e.to_string().contains("inflates past"), "{e}");
}

/// A box of a level reads the voxels of the whole level's box, placed where they lie (its voxel
/// (0,0,0) at the box's first voxel); a chunk cache serves a second read without the store;
/// sharded stores too.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
#[test]
fn a_box_of_a_level_is_the_levels_box_and_a_cache_serves_it_again() {
    use std::collections::HashMap;
    use std::sync::Arc;
    #[derive(Default)]
    struct Cache(HashMap<String, Arc<Vec<u8>>>);
    impl voxcast_formats::ZarrChunkCache for Cache {
        fn get(&mut self, key: &str) -> Option<Arc<Vec<u8>>> {
            self.0.get(key).cloned()
        }
        fn put(&mut self, key: &str, bytes: Arc<Vec<u8>>) {
            self.0.insert(key.to_owned(), bytes);
        }
    }
    for name in ["v2-ngff04", "v3-sharded"] {
        let bytes: &[u8] = if name == "v2-ngff04" {
            fixture!("v2-ngff04-blosc-lz4-shuffle.zip")
        } else {
            fixture!("v3-ngff05-sharded-zstd.zip")
        };
        let limits = Limits::default();
        let mut zipped = ZipStore::new(bytes, &limits).unwrap();
        let pyramid = voxcast_formats::ZarrPyramid::open(&mut zipped).unwrap();
        let dims = pyramid.levels()[0].dims;
        let full = pyramid.read_box(&mut zipped, 0, [0; 3], dims, &limits, None).unwrap();
        let (lo, hi) = ([3, 2, 5], [dims[0] - 1, dims[1] - 4, dims[2] - 2]);
        let gets = std::cell::Cell::new(0usize);
        let mut counted = |k: &str| -> Result<Option<Vec<u8>>, String> {
            gets.set(gets.get() + 1);
            let mut z = ZipStore::new(bytes, &Limits::default()).unwrap();
            voxcast_formats::ZarrStore::get(&mut z, k).map_err(|e| e.to_string())
        };
        let mut cache = Cache::default();
        let part = pyramid.read_box(&mut counted, 0, lo, hi, &limits, Some(&mut cache)).unwrap();
        assert_eq!(part.volume.dims(), [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]], "{name}");
        let mut want = Vec::new();
        for k in lo[2]..hi[2] {
            for j in lo[1]..hi[1] {
                for i in lo[0]..hi[0] {
                    want.push(full.volume.voxel(i, j, k));
                }
            }
        }
        let got: Vec<f32> = values(&part.volume).iter().map(|&v| v as f32).collect();
        assert_eq!(got, want, "{name}");
        // Placed where it lies: its first voxel is the full volume's voxel `lo`.
        let at = |v: &Volume, p: [f32; 3]| v.patient_from_voxel(glam::Vec3::from_array(p));
        let d = at(&part.volume, [0.0; 3]) - at(&full.volume, lo.map(|x| x as f32));
        assert!(d.length() < 1e-4, "{name}: {d}");
        let first = gets.get();
        assert!(first > 0);
        let again = pyramid.read_box(&mut counted, 0, lo, hi, &limits, Some(&mut cache)).unwrap();
        assert_eq!(again.volume.data(), part.volume.data(), "{name}");
        assert_eq!(gets.get(), first, "{name}: the second read is served by the cache");
    }
}
