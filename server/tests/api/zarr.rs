//! OME-Zarr in the service: `voxcast convert` writes a pyramid, `--volume DIR.zarr` (and
//! `DIR.zarr#LEVEL`) reads it back with the same voxels, a zipped store uploads as the same
//! volume (the same id), and bad or escaping stores are refused with the reason.

use crate::common::{get, post};
use crate::upload::nrrd;
use axum::http::StatusCode;
use std::path::{Path, PathBuf};
use std::process::Command;
use voxcast_server::load::load_path;
use voxcast_server::{AppState, app};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("voxcast-zarr-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn convert(input: &Path, output: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_voxcast")).arg("convert").arg(input).arg(output).args(extra).output().unwrap()
}

/// A zip of the folder `dir`'s files, keys relative to it.
fn zip_folder(dir: &Path) -> Vec<u8> {
    let mut out = Vec::new();
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(&mut out));
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let key = p.strip_prefix(dir).unwrap().to_string_lossy().replace('\\', "/");
                w.start_file(key, zip::write::SimpleFileOptions::default()).unwrap();
                std::io::Write::write_all(&mut w, &std::fs::read(&p).unwrap()).unwrap();
            }
        }
    }
    w.finish().unwrap();
    out
}

#[test]
fn convert_writes_a_pyramid_that_loads_back_with_the_same_voxels() {
    let dir = temp_dir("convert");
    let (bytes, volume) = nrrd([40, 30, 20]);
    std::fs::write(dir.join("scan.nrrd"), &bytes).unwrap();
    let out = dir.join("scan.ome.zarr");
    let run = convert(&dir.join("scan.nrrd"), &out, &["--chunk", "16"]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    // x halves first (0.5 mm against 1 and 2), then x and y, then all three.
    assert!(err.contains("levels: 40x30x20, 20x30x20, 10x15x20, 5x8x10"), "{err}");
    let e = load_path(&out).unwrap();
    assert_eq!(e.name, "scan");
    assert_eq!(e.format, "Zarr");
    assert_eq!(e.volume.data(), volume.data());
    assert_eq!(e.volume.spacing(), volume.spacing());
    let original = load_path(&dir.join("scan.nrrd")).unwrap();
    assert_eq!(e.hash, original.hash, "the same voxels and geometry: the same volume");
    // One level of the pyramid by `#LEVEL`.
    let l1 = load_path(Path::new(&format!("{}#1", out.display()))).unwrap();
    assert_eq!(l1.volume.dims(), [20, 30, 20]);
    assert!(l1.notes.iter().any(|n| n.contains("level 1 read (as asked)")), "{:?}", l1.notes);
    // A folder that exists and is not empty is never written into.
    let again = convert(&dir.join("scan.nrrd"), &out, &[]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("not an empty folder"));
    std::fs::remove_dir_all(dir).unwrap();
}

#[tokio::test]
async fn a_zipped_store_uploads_as_the_same_volume_and_renders() {
    let dir = temp_dir("upload");
    let (bytes, _) = nrrd([24, 20, 16]);
    std::fs::write(dir.join("v.nrrd"), &bytes).unwrap();
    let out = dir.join("v.zarr");
    assert!(convert(&dir.join("v.nrrd"), &out, &["--chunk", "8"]).status.success());
    let zipped = zip_folder(&out);
    let app = app(AppState::with_default_volume(crate::common::config()));
    let first = post(&app, "/api/volumes?name=v.zarr.zip", "application/zip", zipped.clone()).await;
    assert_eq!(first.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&first.body));
    let body: serde_json::Value = serde_json::from_slice(&first.body).unwrap();
    assert_eq!(body["format"], "Zarr", "{body}");
    assert_eq!(body["dims"], serde_json::json!([24, 20, 16]));
    let id = body["id"].as_str().unwrap().to_owned();
    // The NRRD of the same voxels is the same volume.
    let same = post(&app, "/api/volumes?name=v.nrrd", "application/octet-stream", bytes).await;
    assert_eq!(same.status, StatusCode::OK, "{}", String::from_utf8_lossy(&same.body));
    let same: serde_json::Value = serde_json::from_slice(&same.body).unwrap();
    assert_eq!(same["id"], id.as_str());
    let r = get(&app, &format!("/api/render?volume={id}&width=48&height=40")).await;
    assert_eq!(r.status, StatusCode::OK);
    // A store whose chunk is cut short is refused, naming the problem.
    let mut files = zip::ZipArchive::new(std::io::Cursor::new(&zipped[..])).unwrap();
    let mut cut = Vec::new();
    {
        let mut w = zip::ZipWriter::new(std::io::Cursor::new(&mut cut));
        for i in 0..files.len() {
            let mut f = files.by_index(i).unwrap();
            let name = f.name().to_owned();
            let mut data = Vec::new();
            std::io::Read::read_to_end(&mut f, &mut data).unwrap();
            if name == "0/c/0/0/0" {
                data.truncate(data.len() / 2);
            }
            w.start_file(name, zip::write::SimpleFileOptions::default()).unwrap();
            std::io::Write::write_all(&mut w, &data).unwrap();
        }
        w.finish().unwrap();
    }
    let r = post(&app, "/api/volumes?name=cut.zip", "application/zip", cut).await;
    let text = String::from_utf8_lossy(&r.body).into_owned();
    assert_eq!(r.status, StatusCode::BAD_REQUEST, "{text}");
    assert!(text.contains("Zarr") && text.contains("gzip"), "{text}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[cfg(unix)]
#[test]
fn a_store_folder_never_reads_outside_itself() {
    let dir = temp_dir("escape");
    let (bytes, _) = nrrd([8, 8, 8]);
    std::fs::write(dir.join("v.nrrd"), &bytes).unwrap();
    let out = dir.join("v.zarr");
    assert!(convert(&dir.join("v.nrrd"), &out, &[]).status.success());
    // Level 0's metadata replaced by a link to a file outside the store.
    std::fs::write(dir.join("outside.json"), std::fs::read(out.join("0/zarr.json")).unwrap()).unwrap();
    std::fs::remove_file(out.join("0/zarr.json")).unwrap();
    std::os::unix::fs::symlink(dir.join("outside.json"), out.join("0/zarr.json")).unwrap();
    let err = load_path(&out).unwrap_err().to_string();
    assert!(err.contains("outside the store's folder"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}
