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

/// A static file server for `dir` on a free port (404 for what it does not hold; 500 for the
/// chunks of a store asked for below `/broken/`), counting requests.
fn serve_folder(dir: PathBuf) -> (String, std::sync::Arc<std::sync::atomic::AtomicUsize>) {
    use std::io::{BufRead, BufReader, Write};
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let count = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let counted = count.clone();
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(mut stream) = stream else { continue };
            counted.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let mut reader = BufReader::new(stream.try_clone().unwrap());
            let mut line = String::new();
            let _ = reader.read_line(&mut line);
            loop {
                let mut h = String::new();
                if reader.read_line(&mut h).unwrap_or(0) <= 2 {
                    break;
                }
            }
            let path = line.split_whitespace().nth(1).unwrap_or("/").to_owned();
            let (broken, rel) = match path.strip_prefix("/broken/") {
                Some(rest) => (true, rest.to_owned()),
                None => (false, path.trim_start_matches('/').to_owned()),
            };
            let file = dir.join(&rel);
            let reply = if broken && rel.contains("/c/") {
                b"HTTP/1.1 500 Internal Server Error\r\ncontent-length: 0\r\nconnection: close\r\n\r\n".to_vec()
            } else if let Ok(body) =
                std::fs::read(&file).map_err(|_| ()).and_then(|b| if file.is_file() { Ok(b) } else { Err(()) })
            {
                let mut r = format!("HTTP/1.1 200 OK\r\ncontent-length: {}\r\nconnection: close\r\n\r\n", body.len())
                    .into_bytes();
                r.extend(body);
                r
            } else {
                b"HTTP/1.1 404 Not Found\r\ncontent-length: 0\r\nconnection: close\r\n\r\n".to_vec()
            };
            let _ = stream.write_all(&reply);
        }
    });
    (format!("http://{addr}"), count)
}

#[test]
fn a_store_over_http_loads_as_the_same_volume() {
    let dir = temp_dir("http");
    let (bytes, _) = nrrd([20, 18, 12]);
    std::fs::write(dir.join("v.nrrd"), &bytes).unwrap();
    assert!(convert(&dir.join("v.nrrd"), &dir.join("v.ome.zarr"), &["--chunk", "8"]).status.success());
    let (base, requests) = serve_folder(dir.clone());
    let e = load_path(Path::new(&format!("{base}/v.ome.zarr"))).unwrap();
    assert_eq!(e.name, "v");
    assert_eq!(e.hash, load_path(&dir.join("v.nrrd")).unwrap().hash, "the same voxels and geometry");
    assert!(requests.load(std::sync::atomic::Ordering::Relaxed) > 3);
    assert!(e.notes.iter().any(|n| n.contains("read over HTTP")), "{:?}", e.notes);
    let l1 = load_path(Path::new(&format!("{base}/v.ome.zarr#1"))).unwrap();
    assert_eq!(l1.volume.dims(), [10, 18, 12]);
    let err = load_path(Path::new(&format!("{base}/nothing.zarr"))).unwrap_err().to_string();
    assert!(err.contains("holds no Zarr metadata"), "{err}");
    let err = load_path(Path::new(&format!("{base}/broken/v.ome.zarr"))).unwrap_err().to_string();
    assert!(err.contains("500") && err.contains("/c/"), "a chunk the server fails on is named: {err}");
    let err = load_path(Path::new("https://example.org/x.zarr")).unwrap_err().to_string();
    assert!(err.contains("https is not supported"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// A uint16 NRRD of a smooth ball in a ramp, `dims`, spacing 1.
fn ball_nrrd(dims: [usize; 3]) -> Vec<u8> {
    let mut bytes = format!(
        "NRRD0004\ntype: uint16\ndimension: 3\nsizes: {} {} {}\nspacings: 1 1 1\nendian: little\nencoding: raw\n\n",
        dims[0], dims[1], dims[2]
    )
    .into_bytes();
    let c = dims.map(|d| d as f32 / 2.0);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let r2 = (i as f32 - c[0]).powi(2) + (j as f32 - c[1]).powi(2) + (k as f32 - c[2]).powi(2);
                let v = 3000.0 * (-r2 / 150.0).exp() + i as f32 * 4.0;
                bytes.extend_from_slice(&(v.round() as u16).to_le_bytes());
            }
        }
    }
    bytes
}

fn render_body(width: u32, zoom: f32, target: [f32; 3]) -> String {
    let (azimuth, elevation) = if zoom > 1.0 { (0, 0) } else { (30, 20) };
    serde_json::json!({
        "width": width, "height": width, "azimuth": azimuth, "elevation": elevation, "zoom": zoom, "target": target,
        "projection": "orthographic",
        "transfer_function": {
            "colour": [{"x": 0.0, "rgb": [0.1, 0.2, 0.9]}, {"x": 1.0, "rgb": [1.0, 0.9, 0.3]}],
            "opacity": [{"x": 0.2, "alpha": 0.0}, {"x": 0.6, "alpha": 0.4}]
        }
    })
    .to_string()
}

/// A multiscale store whose finest level does not fit the volume budget: the service holds a
/// coarser level and renders each view from the level and box it needs, under the brick budget;
/// a render of the whole finest level equals the render of the same volume held in memory, bit
/// for bit; a zoomed view reads a box of it and matches the in-memory render closely; a small
/// view renders from a coarse level; a brick budget too small for the box renders coarser, and
/// says which level it wanted.
#[tokio::test]
async fn a_pyramid_renders_each_view_from_the_level_and_box_it_needs() {
    let dir = temp_dir("pyramid");
    let dims = [64, 48, 32];
    std::fs::write(dir.join("ball.nrrd"), ball_nrrd(dims)).unwrap();
    let out = dir.join("ball.zarr");
    let run = convert(&dir.join("ball.nrrd"), &out, &["--chunk", "16"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    // Level 0 is 196,608 bytes, level 1 24,576: a budget of 100,000 holds level 1.
    let entry = voxcast_server::load::load_path_within(&out, 100_000).unwrap();
    assert_eq!(entry.volume.dims(), [32, 24, 16]);
    assert_eq!(entry.pyramid.as_ref().map(|p| p.held), Some(1));
    let state = AppState::with_default_volume(crate::common::config());
    let id = state.volumes.insert(entry).unwrap().entry().id.clone();
    let memory = voxcast_server::load::load_path(&dir.join("ball.nrrd")).unwrap();
    let memory_id = state.volumes.insert(memory).unwrap().entry().id.clone();
    let app = app(state);
    let render = |volume: &str, body: String| {
        let mut v: serde_json::Value = serde_json::from_str(&body).unwrap();
        v["volume"] = serde_json::Value::String(volume.to_owned());
        let app = app.clone();
        async move { post(&app, "/api/render", "application/json", v.to_string()).await }
    };
    // 256 pixels over the whole ball: a pixel is 0.4 voxels, level 0 whole.
    let fine = render(&id, render_body(256, 1.0, [0.0; 3])).await;
    assert_eq!(fine.status, StatusCode::OK, "{}", String::from_utf8_lossy(&fine.body));
    assert_eq!((fine.header("x-level"), fine.header("x-level-box")), ("0", "0-64,0-48,0-32"));
    // 4 x 3 x 2 chunks of 16, all read from the store.
    assert_eq!(fine.header("x-level-bricks"), "24 read, 0 cached");
    let held = render(&memory_id, render_body(256, 1.0, [0.0; 3])).await;
    assert!(fine.rgba().2 == held.rgba().2, "level 0 whole renders as the volume in memory");
    // Zoomed in on a corner, looking along an axis: a box of level 0 (the view's column through
    // the volume), close to the in-memory render.
    let target = [12.0, -8.0, 5.0];
    let zoomed = render(&id, render_body(96, 4.0, target)).await;
    assert_eq!(zoomed.header("x-level"), "0");
    // Level 0 was read whole by the first render: its chunks serve this box.
    assert!(zoomed.header("x-level-bricks").starts_with("0 read, "), "{}", zoomed.header("x-level-bricks"));
    let boxed = zoomed.header("x-level-box").to_owned();
    assert_ne!(boxed, "0-64,0-48,0-32", "only what the view sees");
    let reference = render(&memory_id, render_body(96, 4.0, target)).await;
    let (a, b) = (zoomed.rgba().2, reference.rgba().2);
    let diff: Vec<i32> = a.iter().zip(&b).map(|(x, y)| (*x as i32 - *y as i32).abs()).collect();
    let mean = diff.iter().sum::<i32>() as f64 / diff.len() as f64;
    assert!(mean < 1.0 && a.iter().filter(|&&v| v > 20).count() > 500, "box {boxed}: mean difference {mean}");
    // 20 pixels: a pixel is 4.7 voxels of level 0, level 2 (voxels of 4).
    let small = render(&id, render_body(20, 1.0, [0.0; 3])).await;
    assert_eq!((small.header("x-level"), small.header("x-level-wanted")), ("2", "2"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[tokio::test]
async fn a_brick_budget_too_small_for_the_box_renders_coarser() {
    let dir = temp_dir("bricks");
    std::fs::write(dir.join("ball.nrrd"), ball_nrrd([64, 48, 32])).unwrap();
    let out = dir.join("ball.zarr");
    assert!(convert(&dir.join("ball.nrrd"), &out, &["--chunk", "16"]).status.success());
    // Bricks under 100,000 bytes: level 0 whole (196,608 bytes as f32 or u16 of 2) does not fit.
    let entry = voxcast_server::load::load_path_with_bricks(&out, 100_000, 100_000).unwrap();
    let state = AppState::with_default_volume(crate::common::config());
    let id = state.volumes.insert(entry).unwrap().entry().id.clone();
    let app = app(state);
    let mut body: serde_json::Value = serde_json::from_str(&render_body(256, 1.0, [0.0; 3])).unwrap();
    body["volume"] = serde_json::Value::String(id);
    let r = post(&app, "/api/render", "application/json", body.to_string()).await;
    assert_eq!(r.status, StatusCode::OK);
    assert_eq!((r.header("x-level"), r.header("x-level-wanted")), ("1", "0"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Renders in flight hold their boxes' bytes: while others hold most of the budget, a render reads
/// a coarser level instead of more memory; once they are done, the level its view needs again.
#[tokio::test]
async fn boxes_in_flight_share_the_brick_budget() {
    let dir = temp_dir("leases");
    std::fs::write(dir.join("ball.nrrd"), ball_nrrd([64, 48, 32])).unwrap();
    let out = dir.join("ball.zarr");
    assert!(convert(&dir.join("ball.nrrd"), &out, &["--chunk", "16"]).status.success());
    let entry = voxcast_server::load::load_path_with_bricks(&out, 100_000, 1_000_000).unwrap();
    let pyramid = entry.pyramid.clone().unwrap();
    let state = AppState::with_default_volume(crate::common::config());
    let id = state.volumes.insert(entry).unwrap().entry().id.clone();
    let app = app(state);
    let mut body: serde_json::Value = serde_json::from_str(&render_body(256, 1.0, [0.0; 3])).unwrap();
    body["volume"] = serde_json::Value::String(id);
    let level = |r: &crate::common::Reply| (r.header("x-level").to_owned(), r.header("x-level-wanted").to_owned());
    // Others hold 400,000 of the 500,000 bytes boxes may take: level 0 (196,608) does not fit.
    let held = voxcast_server::pyramid::lease(&pyramid, 400_000).unwrap();
    assert!(voxcast_server::pyramid::lease(&pyramid, 200_000).is_none());
    let r = post(&app, "/api/render", "application/json", body.to_string()).await;
    assert_eq!(level(&r), ("1".to_owned(), "0".to_owned()));
    drop(held);
    let r = post(&app, "/api/render", "application/json", body.to_string()).await;
    assert_eq!(level(&r), ("0".to_owned(), "0".to_owned()));
    // The render's own lease was given back with its answer.
    let all = voxcast_server::pyramid::lease(&pyramid, 500_000);
    assert!(all.is_some(), "every lease given back");
    std::fs::remove_dir_all(&dir).unwrap();
}
