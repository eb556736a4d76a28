//! The content-addressed volume store (`--store DIR`): restart survival, concurrent writers
//! sharing one folder, corruption, the size limit, DELETE, and replicas sharing a store.

use crate::common::{config, get, post, send, small_phantom};
use crate::upload::nrrd;
use axum::body::Body;
use axum::http::{Request, StatusCode};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Barrier};
use voxcast_core::{Orientation, Preset, Volume, VoxelData};
use voxcast_server::entry::{Source, VolumeEntry};
use voxcast_server::store::{Store, StoreError};
use voxcast_server::{AppState, app};

/// A fresh store folder under the system temp dir, removed when dropped.
pub(crate) struct TempDir(pub(crate) PathBuf);

impl TempDir {
    pub(crate) fn new(tag: &str) -> Self {
        Self::under(&std::env::temp_dir(), tag)
    }

    /// In `/dev/shm` when there is one (a memory filesystem, where `fsync` is free), for tests
    /// that write thousands of volumes; the system temp dir otherwise.
    pub(crate) fn in_memory(tag: &str) -> Self {
        let shm = Path::new("/dev/shm");
        if shm.is_dir() { Self::under(shm, tag) } else { Self::new(tag) }
    }

    fn under(parent: &Path, tag: &str) -> Self {
        static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = parent.join(format!("voxcast-store-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn open(dir: &Path) -> Store {
    Store::open(dir, u64::MAX).unwrap()
}

/// A replica: the small phantom embedded, the store at `dir`, what was stored loaded.
fn replica(dir: &Path) -> AppState {
    let s = AppState::with_store(config(), Some(open(dir)));
    s.volumes.insert(small_phantom()).unwrap();
    let (_, skipped) = s.volumes.load_store();
    assert!(skipped.is_empty(), "{skipped:?}");
    s
}

/// A volume of `dims` u16 voxels seeded by `seed`, with a non-identity orientation.
fn entry(name: &str, dims: [usize; 3], seed: u16) -> VolumeEntry {
    let n: usize = dims.iter().product();
    let data: Vec<u16> = (0..n).map(|i| (i as u16).wrapping_mul(31).wrapping_add(seed)).collect();
    let o = Orientation::new([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.3, 0.95]], [-10.5, 3.25, 7.0]).unwrap();
    let volume = Volume::new(dims, [0.5, 0.75, 2.0], VoxelData::U16(data)).unwrap().with_orientation(o);
    let mut e = VolumeEntry::new(name.into(), Source::Upload, "NRRD".into(), volume, vec!["stored as u16".into()]);
    e.default_preset = voxcast_core::presets::NamedPreset::Range(Preset::CtSkin);
    e
}

fn objects(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir.join("objects"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_restart_serves_every_stored_volume_with_its_id_and_metadata() {
    let tmp = TempDir::new("restart");
    let before = replica(&tmp.0);
    let a = before.volumes.insert(entry("Head CT", [9, 7, 5], 1)).unwrap().entry().clone();
    let b = before.volumes.insert(entry("Head CT", [9, 7, 5], 2)).unwrap().entry().clone();
    assert_eq!((a.id.as_str(), b.id.as_str()), ("head-ct", "head-ct-2"));
    let listing = |s: &AppState| {
        let mut l: Vec<String> = s.volumes.list().iter().map(|e| serde_json::to_string(&e.info()).unwrap()).collect();
        l.sort();
        l
    };
    let was = listing(&before);
    drop(before);
    let after = replica(&tmp.0);
    assert_eq!(listing(&after), was, "same ids, names, metadata and content hashes after a restart");
    for old in [&a, &b] {
        let new = after.volumes.get(&old.id).unwrap();
        assert_eq!(new.volume, old.volume, "voxels, dims, spacing and orientation");
        assert_eq!(new.volume.orientation(), old.volume.orientation());
        assert_eq!((new.hash, new.default_preset, &new.notes), (old.hash, old.default_preset, &old.notes));
        assert_eq!(new.source, Source::Upload);
    }
    // The embedded phantom is not written to the store; the two volumes are, once each.
    assert_eq!(objects(&tmp.0).len(), 2, "{:?}", objects(&tmp.0));
}

#[test]
fn two_writers_of_the_same_volume_store_it_once_under_one_id() {
    let tmp = TempDir::new("same");
    for round in 0..4 {
        let barrier = Arc::new(Barrier::new(2));
        let handles: Vec<_> = (0..2)
            .map(|_| {
                let (dir, barrier) = (tmp.0.clone(), barrier.clone());
                // Each writer opens its own store handle (its own lock file descriptor), as a
                // separate process does.
                std::thread::spawn(move || {
                    let store = open(&dir);
                    let e = entry("twin", [16, 16, 8], 100 + round);
                    barrier.wait();
                    store.put(&e, "twin", |_| false).unwrap()
                })
            })
            .collect();
        let puts: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
        assert_eq!(puts[0].id, puts[1].id, "one id for one content");
        assert_eq!(puts.iter().filter(|p| p.new).count(), 1, "exactly one writer created it: {puts:?}");
    }
    let store = open(&tmp.0);
    let names = store.names().unwrap();
    assert_eq!(names.len(), 4);
    assert_eq!(objects(&tmp.0).len(), 4, "no temporary file left, one object per content");
    for (id, _) in names {
        store.load(&id).unwrap();
    }
}

#[test]
fn two_writers_of_different_volumes_with_one_name_get_distinct_ids() {
    let tmp = TempDir::new("different");
    let writers = 6u16;
    let barrier = Arc::new(Barrier::new(usize::from(writers)));
    let handles: Vec<_> = (0..writers)
        .map(|w| {
            let (dir, barrier) = (tmp.0.clone(), barrier.clone());
            std::thread::spawn(move || {
                let store = open(&dir);
                let e = entry("scan", [12, 10, 6], w);
                barrier.wait();
                (store.put(&e, "scan", |_| false).unwrap(), e)
            })
        })
        .collect();
    let results: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    let mut ids: Vec<&str> = results.iter().map(|(p, _)| p.id.as_str()).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), usize::from(writers), "{ids:?}");
    assert!(results.iter().all(|(p, _)| p.new));
    let store = open(&tmp.0);
    for (put, e) in &results {
        let (loaded, _) = store.load(&put.id).unwrap();
        assert_eq!(loaded.volume, e.volume, "`{}` holds its own writer's voxels", put.id);
    }
}

#[test]
fn writer_processes_share_one_store() {
    // Real processes: the `voxcast` binary loading the same file and different files into one
    // store at once.
    let tmp = TempDir::new("procs");
    let data = TempDir::new("procs-data");
    for (i, v) in [3u8, 5, 7].iter().enumerate() {
        std::fs::write(data.0.join(format!("cube{i}_6x5x4_uint8.raw")), vec![*v; 120]).unwrap();
    }
    let spawn = |file: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_voxcast"))
            .args(["serve", "--addr", "127.0.0.1:0", "--web-dir", "/nonexistent", "--store"])
            .arg(&tmp.0)
            .arg("--volume")
            .arg(data.0.join(file))
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let files = ["cube0_6x5x4_uint8.raw", "cube0_6x5x4_uint8.raw", "cube1_6x5x4_uint8.raw", "cube2_6x5x4_uint8.raw"];
    let mut children: Vec<_> = files.iter().map(|f| spawn(f)).collect();
    for c in &mut children {
        // Each serves once its volume is stored: wait for the listening line, then stop it.
        use std::io::BufRead;
        let mut lines = std::io::BufReader::new(c.stderr.take().unwrap()).lines();
        assert!(lines.any(|l| l.unwrap().contains("listening on")), "a writer did not start");
        c.kill().unwrap();
        c.wait().unwrap();
    }
    let store = open(&tmp.0);
    let mut ids: Vec<String> = store.names().unwrap().into_iter().map(|(id, _)| id).collect();
    ids.sort();
    assert_eq!(
        ids,
        ["cube0-6x5x4-uint8", "cube1-6x5x4-uint8", "cube2-6x5x4-uint8"],
        "the same file twice is one volume"
    );
    assert_eq!(objects(&tmp.0).len(), 3);
    for id in &ids {
        store.load(id).unwrap();
    }
}

#[test]
fn a_corrupt_file_is_reported_set_aside_and_not_served() {
    // A voxel, the metadata, the header's dims, and a truncated file.
    for case in ["voxel", "metadata", "dims", "truncated"] {
        let tmp = TempDir::new("corrupt");
        {
            let s = replica(&tmp.0);
            s.volumes.insert(entry("good", [8, 8, 8], 1)).unwrap();
            s.volumes.insert(entry("bad", [8, 8, 4], 2)).unwrap();
        }
        let store = open(&tmp.0);
        let bad_key = store.key_of("bad").unwrap();
        let path = tmp.0.join("objects").join(format!("{}.vxcv", voxcast_server::hash::hex(bad_key)));
        let mut bytes = std::fs::read(&path).unwrap();
        match case {
            "voxel" => *bytes.last_mut().unwrap() ^= 1,
            "metadata" => bytes[70] ^= 0x20,
            "dims" => bytes[12] ^= 1,
            _ => bytes.truncate(bytes.len() - 3),
        }
        std::fs::write(&path, &bytes).unwrap();
        let s = AppState::with_store(config(), Some(open(&tmp.0)));
        let (loaded, skipped) = s.volumes.load_store();
        assert_eq!(loaded, 1, "{case}: the good volume still loads");
        assert_eq!(skipped.len(), 1, "{case}: {skipped:?}");
        assert!(skipped[0].contains("bad"), "{case}: reported by id: {skipped:?}");
        assert!(s.volumes.get("bad").is_none(), "{case}: not served");
        assert!(!path.exists() && tmp.0.join("corrupt").join(path.file_name().unwrap()).exists(), "{case}: set aside");
        assert_eq!(s.volumes.store().unwrap().corrupt_count(), 1);
        // Nor listed, nor rendered, afterwards.
        let app = app(s);
        let j = get(&app, "/api/volumes").await_blocking();
        let ids: Vec<&str> = j["volumes"].as_array().unwrap().iter().map(|v| v["id"].as_str().unwrap()).collect();
        assert_eq!(ids, ["good"], "{case}");
        let metrics = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap()
            .block_on(get(&app, "/metrics"))
            .body;
        let metrics = String::from_utf8(metrics).unwrap();
        for line in ["voxcast_store_corrupt_total 1", "voxcast_store_loads_total 1", "voxcast_store_volumes 2"] {
            assert!(metrics.lines().any(|l| l == line), "{case}: no `{line}` in\n{metrics}");
        }
    }
}

/// Runs a request future to completion on a fresh runtime (for the synchronous tests).
trait Blocking {
    fn await_blocking(self) -> serde_json::Value;
}

impl<F: std::future::Future<Output = crate::common::Reply>> Blocking for F {
    fn await_blocking(self) -> serde_json::Value {
        tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap().block_on(self).json()
    }
}

#[tokio::test]
async fn uploads_past_the_store_limit_get_507_and_change_nothing() {
    let tmp = TempDir::new("full");
    let store = Store::open(&tmp.0, 5000).unwrap();
    let s = AppState::with_store(config(), Some(store));
    s.volumes.insert(small_phantom()).unwrap();
    let app = app(s.clone());
    let (small, _) = nrrd([10, 10, 10]);
    let r = post(&app, "/api/volumes?name=a.nrrd", "application/octet-stream", small).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    let (big, _) = nrrd([12, 10, 10]);
    let r = post(&app, "/api/volumes?name=b.nrrd", "application/octet-stream", big).await;
    assert_eq!(r.status, StatusCode::INSUFFICIENT_STORAGE, "{}", String::from_utf8_lossy(&r.body));
    let (code, field) = r.error();
    assert_eq!((code.as_str(), field.as_deref()), ("store_full", Some("body")));
    assert!(r.json()["error"]["message"].as_str().unwrap().contains("at most 5000"), "{}", r.json());
    assert_eq!(objects(&tmp.0).len(), 1, "no second object, no temporary file");
    assert!(s.volumes.get("b").is_none());
    assert_eq!(
        s.volumes.store().unwrap().bytes().unwrap(),
        std::fs::metadata(tmp.0.join("objects").join(&objects(&tmp.0)[0])).unwrap().len()
    );
}

#[test]
fn the_store_refuses_past_its_limit_before_linking() {
    let tmp = TempDir::new("limit");
    let store = Store::open(&tmp.0, 1000).unwrap();
    let err = store.put(&entry("big", [10, 10, 10], 0), "big", |_| false).unwrap_err();
    assert!(matches!(err, StoreError::Full { max: 1000, .. }), "{err}");
    assert!(objects(&tmp.0).is_empty() && store.names().unwrap().is_empty());
}

#[tokio::test]
async fn replicas_sharing_a_store_serve_each_others_uploads_and_deletes() {
    let tmp = TempDir::new("replicas");
    let config = voxcast_server::Config { delete: voxcast_server::DeletePolicy::Anyone, ..config() };
    let mk = || {
        let s = AppState::with_store(config.clone(), Some(open(&tmp.0)));
        s.volumes.insert(small_phantom()).unwrap();
        app(s)
    };
    let (a, b) = (mk(), mk());
    let (bytes, volume) = nrrd([12, 10, 8]);
    let r = post(&a, "/api/volumes?name=shared.nrrd", "application/octet-stream", bytes.clone()).await;
    assert_eq!(r.status, StatusCode::CREATED);
    // B lists it (from the stored header) and renders it (loading it from the store).
    let j = get(&b, "/api/volumes").await.json();
    let listed = j["volumes"].as_array().unwrap().iter().find(|v| v["id"] == "shared").cloned().unwrap();
    let from_a = get(&a, "/api/volumes/shared").await.json();
    assert_eq!(listed, from_a, "the same description from the header as from the loaded volume");
    let ra = get(&a, "/api/render?volume=shared&width=32&height=32").await;
    let rb = get(&b, "/api/render?volume=shared&width=32&height=32").await;
    assert_eq!((ra.status, rb.status), (StatusCode::OK, StatusCode::OK));
    assert_eq!(ra.header("etag"), rb.header("etag"));
    assert_eq!(ra.body, rb.body, "the same PNG from both replicas");
    let data = get(&b, "/api/volumes/shared/data").await;
    assert_eq!(voxcast_formats::vxcv::decode(&data.body).unwrap(), volume);
    // The same upload on B is the same volume.
    let r = post(&b, "/api/volumes?name=shared.nrrd", "application/octet-stream", bytes).await;
    assert_eq!((r.status, r.json()["id"].as_str()), (StatusCode::OK, Some("shared")));
    // Deleted on B: gone from the store, and A (which holds it in memory) stops serving it.
    let r = send(&b, Request::delete("/api/volumes/shared").body(Body::empty()).unwrap()).await;
    assert_eq!(r.status, StatusCode::NO_CONTENT);
    assert!(objects(&tmp.0).is_empty(), "its object is removed: {:?}", objects(&tmp.0));
    let r = get(&a, "/api/render?volume=shared&width=32&height=32").await;
    assert_eq!(r.status, StatusCode::NOT_FOUND);
    let j = get(&a, "/api/volumes").await.json();
    assert!(j["volumes"].as_array().unwrap().iter().all(|v| v["id"] != "shared"), "{j}");
    let r = send(&a, Request::delete("/api/volumes/head-phantom").body(Body::empty()).unwrap()).await;
    assert_eq!(r.status, StatusCode::FORBIDDEN, "the embedded volume is still protected");
}

#[test]
fn the_embedded_volume_is_not_stored_and_its_id_is_never_handed_out() {
    let tmp = TempDir::new("embedded");
    let s = replica(&tmp.0);
    let e = s.volumes.insert(entry("head-phantom", [4, 4, 4], 9)).unwrap();
    assert_eq!(e.entry().id, "head-phantom-2");
    assert_eq!(open(&tmp.0).names().unwrap().len(), 1);
}

#[tokio::test]
async fn a_replica_holds_what_fits_and_reads_the_rest_from_the_store_on_demand() {
    let tmp = TempDir::new("evict");
    let writer = open(&tmp.0);
    let ids: Vec<String> =
        (0..4u16).map(|i| writer.put(&entry("vol", [32, 32, 16], i), "vol", |_| false).unwrap().id).collect();
    // Room for the phantom and two of the four 32 KiB volumes.
    let each = voxcast_server::volumes::charged_bytes(&entry("vol", [32, 32, 16], 0).volume);
    let phantom = voxcast_server::volumes::charged_bytes(&small_phantom().volume);
    let config = voxcast_server::Config { max_volume_bytes: phantom + 2 * each, ..config() };
    let s = AppState::with_store(config, Some(open(&tmp.0)));
    s.volumes.insert(small_phantom()).unwrap();
    let (loaded, skipped) = s.volumes.load_store();
    assert_eq!((loaded, skipped.len()), (2, 2), "start-up loads what fits, evicts nothing: {skipped:?}");
    let app = app(s.clone());
    for round in 0..2 {
        for id in &ids {
            let r = get(&app, &format!("/api/render?volume={id}&width=16&height=16")).await;
            assert_eq!(r.status, StatusCode::OK, "round {round}, {id}: {}", String::from_utf8_lossy(&r.body));
            assert!(s.volumes.bytes() <= s.volumes.max_bytes());
            assert!(s.volumes.get(id).is_some(), "the volume just rendered is held");
        }
    }
    // The least recently used went first: the last two rendered are held, the phantom too.
    let held: Vec<String> = s.volumes.list().iter().map(|e| e.id.clone()).collect();
    assert_eq!(held, ["head-phantom", ids[2].as_str(), ids[3].as_str()]);
    let j = get(&app, "/api/volumes").await.json();
    assert_eq!(j["volumes"].as_array().unwrap().len(), 5, "every stored volume is listed: {j}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn concurrent_requests_for_an_unloaded_volume_read_it_once() {
    let tmp = TempDir::new("once");
    let id = open(&tmp.0).put(&entry("big", [256, 256, 64], 3), "big", |_| false).unwrap().id;
    let s = AppState::with_store(config(), Some(open(&tmp.0)));
    let app = app(s.clone());
    let replies = futures_join(&app, &format!("/api/render?volume={id}&width=16&height=16"), 8).await;
    assert!(replies.iter().all(|r| r.status == StatusCode::OK));
    assert_eq!(s.volumes.store().unwrap().load_count(), 1, "one read of the file for eight requests");
    assert_eq!(s.volumes.list().len(), 1);
    assert_eq!(s.volumes.bytes(), voxcast_server::volumes::charged_bytes(&s.volumes.get(&id).unwrap().volume));
}

async fn futures_join(app: &axum::Router, uri: &str, n: usize) -> Vec<crate::common::Reply> {
    let tasks: Vec<_> = (0..n)
        .map(|_| {
            let (app, uri) = (app.clone(), uri.to_owned());
            tokio::spawn(async move { get(&app, &uri).await })
        })
        .collect();
    let mut out = Vec::new();
    for t in tasks {
        out.push(t.await.unwrap());
    }
    out
}

#[test]
fn other_voxels_planted_under_a_key_are_set_aside_and_the_upload_stored() {
    // Keys are cryptographic, so other voxels under a key are a damaged or planted file, never
    // a collision: plant A's object under B's key and store B. B must be stored (not refused,
    // not taken for A), the planted file set aside.
    let tmp = TempDir::new("planted");
    let store = open(&tmp.0);
    let (a, b) = (entry("a", [8, 8, 8], 1), entry("b", [8, 8, 8], 2));
    let b_key = voxcast_server::store::store_key(&b);
    let mut bytes = Vec::new();
    voxcast_server::store::write_object(&mut bytes, &a).unwrap();
    let obj = tmp.0.join("objects").join(format!("{}.vxcv", voxcast_server::hash::hex(b_key)));
    std::fs::write(&obj, bytes).unwrap();
    let first = store.put(&b, "b", |_| false).unwrap();
    assert_eq!((first.new, first.id.as_str()), (true, "b"));
    assert_eq!(store.corrupt_count(), 1, "the planted file was found out");
    assert!(tmp.0.join("corrupt").join(obj.file_name().unwrap()).exists());
    let (loaded, _) = store.load("b").unwrap();
    assert_eq!(loaded.volume, b.volume, "B's own voxels");
    let again = store.put(&b, "b", |_| false).unwrap();
    assert_eq!((again.new, again.id.as_str()), (false, "b"));
}

#[test]
fn the_default_store_is_under_the_data_folder_and_none_keeps_memory_only() {
    let data = TempDir::new("xdg");
    std::fs::write(data.0.join("cube_4x4x4_uint8.raw"), [9u8; 64]).unwrap();
    let run = |store: Option<&str>| {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_voxcast"));
        cmd.args(["serve", "--addr", "127.0.0.1:0", "--web-dir", "/nonexistent", "--volume"])
            .arg(data.0.join("cube_4x4x4_uint8.raw"))
            .env("XDG_DATA_HOME", data.0.join("xdg"))
            .stderr(std::process::Stdio::piped());
        if let Some(s) = store {
            cmd.args(["--store", s]);
        }
        let mut child = cmd.spawn().unwrap();
        use std::io::BufRead;
        let lines: Vec<String> = std::io::BufReader::new(child.stderr.take().unwrap())
            .lines()
            .map(Result::unwrap)
            .take_while(|l| !l.contains("listening on"))
            .collect();
        child.kill().unwrap();
        child.wait().unwrap();
        lines
    };
    let lines = run(Some("none"));
    assert!(!data.0.join("xdg").exists(), "--store none writes nothing: {lines:?}");
    let lines = run(None);
    let store = data.0.join("xdg/voxcast/store");
    assert!(lines.iter().any(|l| l.contains(&format!("volume store {}", store.display()))), "{lines:?}");
    assert_eq!(open(&store).names().unwrap().len(), 1, "the --volume file was stored");
    // A restart loads it from the store (its --volume then finds the same voxels held).
    let lines = run(None);
    assert!(lines.iter().any(|l| l.contains("1 volumes loaded")), "{lines:?}");
}
