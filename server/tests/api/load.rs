//! `--volume PATH`: detached headers read data files only inside their own folder; the real
//! volumes in `../shared/data` load with their MANIFEST's dims and ranges and render.

use crate::common::{config, get};
use axum::http::StatusCode;
use std::path::{Path, PathBuf};
use voxcast_server::load::load_path;
use voxcast_server::{AppState, app};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("voxcast-load-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn nhdr(data_file: &str) -> String {
    format!("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: {data_file}\n")
}

#[test]
fn a_detached_header_reads_its_data_file_from_its_folder() {
    let dir = temp_dir("ok");
    std::fs::write(dir.join("v.nhdr"), nhdr("v.raw")).unwrap();
    std::fs::write(dir.join("v.raw"), [1u8, 2, 3, 4, 5, 6, 7, 8]).unwrap();
    let e = load_path(&dir.join("v.nhdr")).unwrap();
    assert_eq!(e.volume.dims(), [2, 2, 2]);
    assert_eq!(e.volume.value_range(), (1.0, 8.0));
    assert_eq!(e.name, "v");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn data_files_outside_the_headers_folder_are_refused() {
    let dir = temp_dir("escape");
    let inner = dir.join("inner");
    std::fs::create_dir_all(&inner).unwrap();
    std::fs::write(dir.join("secret.raw"), [9u8; 8]).unwrap();
    for name in ["../secret.raw", "/etc/hostname", "inner/../../secret.raw"] {
        std::fs::write(inner.join("v.nhdr"), nhdr(name)).unwrap();
        let err = load_path(&inner.join("v.nhdr")).unwrap_err().to_string();
        assert!(err.contains("secret.raw") || err.contains("hostname"), "{name}: {err}");
    }
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(dir.join("secret.raw"), inner.join("link.raw")).unwrap();
        std::fs::write(inner.join("v.nhdr"), nhdr("link.raw")).unwrap();
        let err = load_path(&inner.join("v.nhdr")).unwrap_err().to_string();
        assert!(err.contains("outside"), "a symlink out of the folder: {err}");
    }
    assert!(load_path(&dir.join("missing.nrrd")).is_err());
    std::fs::remove_dir_all(dir).unwrap();
}

/// The shared data, or `None` after a visible skip (a failure when env `CI` is set).
fn data_dir(test: &str) -> Option<PathBuf> {
    voxcast_tests::data_or_skip(&format!("voxcast-server api {test}"))
}

/// `(path in ../shared/data, dims, value range)` from its MANIFEST.md.
const REAL: &[(&str, [usize; 3], (f32, f32))] = &[
    ("ct-head/CThead.nhdr", [256, 256, 113], (0.0, 3272.0)),
    ("mri-head-t1/chris_t1.nii.gz", [188, 256, 190], (0.0, 255.0)),
    ("mri-flair/FLAIR.nrrd", [124, 160, 140], (0.0, 255.0)),
    ("ct-headsq-vtkjs/index.json", [64, 64, 93], (0.0, 3926.0)),
    ("ironprot/ironProt.vtk", [68, 68, 68], (0.0, 255.0)),
    ("neghip/neghip_66x66x66_uint8.raw", [66, 66, 66], (0.0, 255.0)),
    ("mri-head-small/HeadMRVolume.mhd", [48, 62, 42], (0.0, 255.0)),
    ("ct-stent/stent.npz", [128, 128, 256], (0.0, 2000.0)),
];

#[tokio::test]
async fn the_real_volumes_load_and_render() {
    let Some(data) = data_dir("the_real_volumes_load_and_render") else { return };
    let state = AppState::new(config());
    for (path, dims, range) in REAL {
        let e = load_path(&data.join(path)).unwrap_or_else(|e| panic!("{path}: {e:#}"));
        assert_eq!(e.volume.dims(), *dims, "{path}");
        assert_eq!(e.volume.value_range(), *range, "{path}");
        state.volumes.insert(e).unwrap();
    }
    let app = app(state.clone());
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("renders");
    std::fs::create_dir_all(&out).unwrap();
    for e in state.volumes.list() {
        for pipeline in ["fused", "levoy"] {
            let r = get(&app, &format!("/api/render?volume={}&width=256&height=256&pipeline={pipeline}", e.id)).await;
            assert_eq!(r.status, StatusCode::OK, "{}", e.id);
            let (_, _, rgba) = r.rgba();
            let lit = rgba.chunks(4).filter(|p| p[..3].iter().any(|&c| c > 16)).count();
            assert!(lit > 256 * 256 / 50, "{} {pipeline}: only {lit} visible pixels", e.id);
            let file = out.join(format!("{}-{pipeline}.png", e.id));
            std::fs::write(&file, &r.body).unwrap();
            eprintln!("{}", file.display());
        }
    }
}
