//! The real volumes in `../shared/data` (see its MANIFEST.md) load with their stated dims, types
//! and value ranges. Where that folder is absent each test prints a `SKIPPED` line (not captured
//! by the harness) and passes, unless `CI` is set: then it fails.

use std::path::{Path, PathBuf};

use voxcast_core::VoxelType;
use voxcast_formats::{Format, Loaded, RawSpec, ScalarType, detect_and_parse, parse_raw, safe_relative_path};

/// `../shared/data`, or `None` after a visible skip line. With `CI` set (non-empty) a missing
/// folder fails the test instead: CI must run these.
///
/// The skip line goes to the process's stderr directly (`io::stderr().write_all`), which the
/// test harness does not capture (it captures only the `print!`/`eprint!` macros), so it shows
/// in a plain `cargo test` run.
fn data_dir() -> Option<PathBuf> {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data"));
    if dir.is_dir() {
        return Some(dir.to_path_buf());
    }
    let test = std::thread::current().name().unwrap_or("a real-data test").to_owned();
    if std::env::var_os("CI").is_some_and(|v| !v.is_empty()) {
        panic!("{test}: CI is set but the real volumes are missing (looked in {})", dir.display());
    }
    let line = format!("SKIPPED {test}: ../shared/data not found (looked in {})\n", dir.display());
    let _ = std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes());
    None
}

/// Loads `folder/file` through `detect_and_parse`, resolving data files in the same folder the
/// way a server would: the crate's path check, then a join.
fn load(dir: &Path, folder: &str, file: &str) -> Loaded {
    let folder = dir.join(folder);
    let bytes = std::fs::read(folder.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
    let resolve = |name: &str| -> Result<Vec<u8>, std::io::Error> {
        let safe = safe_relative_path(name).map_err(std::io::Error::other)?;
        std::fs::read(folder.join(safe))
    };
    detect_and_parse(&format!("{}/{file}", folder.file_name().unwrap().to_string_lossy()), &bytes, resolve)
        .unwrap_or_else(|e| panic!("{file}: {e}"))
}

#[track_caller]
fn check(l: &Loaded, format: Format, dims: [usize; 3], ty: VoxelType, source: ScalarType, range: (f32, f32)) {
    let v = &l.volume;
    assert_eq!(l.format, format, "{}: format", l.name);
    assert_eq!(v.dims(), dims, "{}: dims", l.name);
    assert_eq!(v.voxel_type(), ty, "{}: voxel type; notes {:?}", l.name, l.notes);
    assert_eq!(l.source_type, source, "{}: source type", l.name);
    assert_eq!(v.value_range(), range, "{}: value range", l.name);
    eprintln!(
        "{}: {:?} {} spacing {:?} range {:?} notes {:?}",
        l.name,
        v.dims(),
        v.voxel_type().name(),
        v.spacing().to_array(),
        v.value_range(),
        l.notes
    );
}

#[track_caller]
fn spacing_near(l: &Loaded, want: [f32; 3], tol: f32) {
    let s = l.volume.spacing().to_array();
    for a in 0..3 {
        assert!((s[a] - want[a]).abs() <= tol, "{}: spacing {s:?}, want {want:?}", l.name);
    }
}

#[test]
fn ct_head_detached_nrrd_big_endian_u16() {
    let Some(dir) = data_dir() else { return };
    let l = load(&dir, "ct-head", "CThead.nhdr");
    check(&l, Format::Nrrd, [256, 256, 113], VoxelType::U16, ScalarType::U16, (0.0, 3272.0));
    assert_eq!(l.name, "CThead");
    spacing_near(&l, [1.0, 1.0, 2.0], 0.0);
}

#[test]
fn mri_head_t1_nifti_gz_u8() {
    let Some(dir) = data_dir() else { return };
    let l = load(&dir, "mri-head-t1", "chris_t1.nii.gz");
    check(&l, Format::Nifti, [188, 256, 190], VoxelType::U8, ScalarType::U8, (0.0, 255.0));
    assert_eq!(l.name, "chris_t1");
    let s = l.volume.spacing().to_array();
    assert!(s.iter().all(|&x| (0.8..1.1).contains(&x)), "spacing {s:?}");
    // sform_code 2, a scaled identity in RAS with origin (-83.12, -118.12, -77.12): LPS axes R, A, S.
    let o = l.volume.orientation();
    assert_eq!(o.code(), "RAS");
    assert!((o.origin() - glam::Vec3::new(83.12, 118.12, -77.12)).abs().max_element() < 1e-3, "{:?}", o.origin());
}

#[test]
fn mri_flair_gzip_nrrd_oblique() {
    let Some(dir) = data_dir() else { return };
    let l = load(&dir, "mri-flair", "FLAIR.nrrd");
    check(&l, Format::Nrrd, [124, 160, 140], VoxelType::U8, ScalarType::U8, (0.0, 255.0));
    spacing_near(&l, [1.0, 1.0, 1.0], 0.01);
    assert!(l.notes.iter().any(|n| n.contains("oblique")), "notes {:?}", l.notes);
    // LPS `space directions` (-0.994, 0.050, -0.102) (-0.016, -0.951, -0.309) (-0.112, -0.305, 0.946).
    let o = l.volume.orientation();
    assert_eq!(o.code(), "RAS");
    assert!(!o.is_axis_aligned());
    let i = o.direction().x_axis;
    assert!((i - glam::Vec3::new(-0.993_592, 0.049_705, -0.101_510)).abs().max_element() < 1e-3, "{i}");
    assert!(o.shear() < 1e-3, "nearly orthonormal: {}", o.shear());
}

#[test]
fn ct_headsq_vtkjs_int16() {
    let Some(dir) = data_dir() else { return };
    let l = load(&dir, "ct-headsq-vtkjs", "index.json");
    check(&l, Format::VtkJs, [64, 64, 93], VoxelType::U16, ScalarType::I16, (0.0, 3926.0));
    assert_eq!(l.name, "ct-headsq-vtkjs");
    spacing_near(&l, [3.2, 3.2, 1.5], 1e-6);
    assert!(l.notes.iter().any(|n| n.contains("int16") && n.contains("u16")), "notes {:?}", l.notes);
    assert!(l.notes.iter().any(|n| n.contains("orientation")), "notes {:?}", l.notes);
}

#[test]
fn ironprot_legacy_vtk_binary_u8() {
    let Some(dir) = data_dir() else { return };
    let l = load(&dir, "ironprot", "ironProt.vtk");
    check(&l, Format::VtkLegacy, [68, 68, 68], VoxelType::U8, ScalarType::U8, (0.0, 255.0));
    spacing_near(&l, [1.0, 1.0, 1.0], 0.0);
    assert!(l.notes.iter().any(|n| n.contains("Iron protein")), "notes {:?}", l.notes);
}

#[test]
fn neghip_raw_u8() {
    let Some(dir) = data_dir() else { return };
    // Through the file-name convention…
    let l = load(&dir, "neghip", "neghip_66x66x66_uint8.raw");
    check(&l, Format::Raw, [66, 66, 66], VoxelType::U8, ScalarType::U8, (0.0, 255.0));
    // …and through an explicit spec.
    let bytes = std::fs::read(dir.join("neghip/neghip_66x66x66_uint8.raw")).unwrap();
    let l2 = parse_raw(&bytes, &RawSpec::new([66, 66, 66], ScalarType::U8)).unwrap();
    assert_eq!(l2.volume, l.volume);
}

#[test]
fn mri_head_small_metaimage_u8_spacing_4() {
    let Some(dir) = data_dir() else { return };
    let l = load(&dir, "mri-head-small", "HeadMRVolume.mhd");
    check(&l, Format::MetaImage, [48, 62, 42], VoxelType::U8, ScalarType::U8, (0.0, 255.0));
    spacing_near(&l, [4.0, 4.0, 4.0], 0.0);
}

#[test]
fn ct_stent_npz_int16() {
    let Some(dir) = data_dir() else { return };
    let l = load(&dir, "ct-stent", "stent.npz");
    check(&l, Format::Npz, [128, 128, 256], VoxelType::U16, ScalarType::I16, (0.0, 2000.0));
    assert_eq!(l.name, "stent");
}

#[test]
fn ct_head_raw_matches_nhdr() {
    let Some(dir) = data_dir() else { return };
    let nhdr = load(&dir, "ct-head", "CThead.nhdr");
    let raw = load(&dir, "ct-head", "CThead_256x256x113_uint16_be.raw");
    assert_eq!(raw.volume.data(), nhdr.volume.data());
}
