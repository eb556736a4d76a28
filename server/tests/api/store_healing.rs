//! A store that heals (issue 27, item 3): writers killed at random moments lose nothing they
//! acknowledged and leave nothing behind after a restart; a full disk answers 507 and leaves
//! nothing; a read-only folder serves reads; re-uploads racing DELETEs never answer 500.

use crate::common::{config, get, post, send, small_phantom};
use crate::store::TempDir;
use crate::upload::nrrd;
use axum::body::Body;
use axum::http::{Request, StatusCode};
use std::io::BufRead;
use std::path::Path;
use voxcast_core::{Orientation, Volume, VoxelData};
use voxcast_server::entry::{Source, VolumeEntry};
use voxcast_server::store::Store;
use voxcast_server::store_faults::Faults;
use voxcast_server::{AppState, app};

/// Names of `dir/sub`, sorted.
fn files(dir: &Path, sub: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir.join(sub))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The volume the writer child stores for `seed`: 40x40x40 u16, oblique, distinct per seed.
fn seeded(seed: usize) -> VolumeEntry {
    let n = 40 * 40 * 40;
    let data: Vec<u16> =
        (0..n).map(|i| (i as u16).wrapping_mul(13).wrapping_add((seed as u16).wrapping_mul(7919))).collect();
    let o = Orientation::new([[0.8, 0.6, 0.0], [-0.6, 0.8, 0.0], [0.0, 0.0, 1.0]], [seed as f32, 0.0, -5.0]).unwrap();
    let volume = Volume::new([40, 40, 40], [0.5, 0.5, 1.0], VoxelData::U16(data)).unwrap().with_orientation(o);
    VolumeEntry::new(format!("w{seed}"), Source::Upload, "NRRD".into(), volume, Vec::new())
}

const CHILD_DIR: &str = "VOXCAST_TEST_STORE_WRITER_DIR";
const CHILD_FROM: &str = "VOXCAST_TEST_STORE_WRITER_FROM";

/// The writer process of the kill test (run by it with the two variables set; nothing to do
/// otherwise): stores `seeded(from)`, `seeded(from + 1)`, ..., printing `writer: start <seed>`
/// before and `writer: ack <seed> <id>` after each write returns.
#[test]
#[ignore = "a child process of killed_writers_lose_nothing_acknowledged_and_leave_nothing_else"]
fn store_writer_child() {
    let (Some(dir), Some(from)) = (std::env::var_os(CHILD_DIR), std::env::var(CHILD_FROM).ok()) else { return };
    let store = Store::open(dir, u64::MAX).unwrap();
    for seed in from.parse::<usize>().unwrap().. {
        let e = seeded(seed);
        println!("writer: start {seed}");
        let put = store.put(&e, &format!("w{seed}"), |_| false).unwrap();
        println!("writer: ack {seed} {}", put.id);
    }
}

#[test]
fn killed_writers_lose_nothing_acknowledged_and_leave_nothing_else() {
    // Found at 7560a40: kill -9 during writes left unnamed objects (counted against
    // --store-max-mb) and temporary files, never removed by restarts.
    const WRITES: usize = 50;
    let tmp = TempDir::new("kill");
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut next = 0usize;
    let mut acked = Vec::new();
    let mut in_flight = Vec::new();
    let mut rounds = 0;
    while next < WRITES {
        rounds += 1;
        assert!(rounds <= WRITES, "{next} writes started in {rounds} rounds");
        let mut child = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "store_healing::store_writer_child", "--ignored", "--nocapture", "--test-threads=1"])
            .env(CHILD_DIR, &tmp.0)
            .env(CHILD_FROM, next.to_string())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let out = child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let reader = std::thread::spawn(move || {
            for line in std::io::BufReader::new(out).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        // A random moment of its writes: once it has said its first word, within a few writes.
        let mut lines = Vec::new();
        for line in rx.iter() {
            let first = line.contains("writer: ");
            lines.push(line);
            if first {
                break;
            }
        }
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        std::thread::sleep(std::time::Duration::from_micros(rng % 40_000));
        child.kill().unwrap();
        child.wait().unwrap();
        reader.join().unwrap();
        lines.extend(rx.try_iter());
        let mut started = None;
        for line in lines {
            // libtest's own words may share the first line.
            let Some((_, said)) = line.rsplit_once("writer: ") else { continue };
            let words: Vec<&str> = said.split_whitespace().collect();
            match words.as_slice() {
                ["start", seed] => started = Some(seed.parse::<usize>().unwrap()),
                ["ack", seed, id] => {
                    let seed: usize = seed.parse().unwrap();
                    assert_eq!(Some(seed), started);
                    acked.push((seed, (*id).to_owned()));
                    started = None;
                    next = seed + 1;
                }
                _ => {}
            }
        }
        if let Some(seed) = started {
            // Killed during this write: it may or may not have completed; the next round
            // writes it again.
            in_flight.push(seed);
            next = seed + 1;
        }
    }
    // The restart.
    let store = Store::open(&tmp.0, u64::MAX).unwrap();
    println!(
        "kill test: {rounds} writer processes killed, {} writes acknowledged, {} killed in flight; the last open healed {:?}",
        acked.len(),
        in_flight.len(),
        store.healed()
    );
    for (seed, id) in &acked {
        let (got, _) = store.load(id).unwrap_or_else(|e| panic!("acknowledged `{id}` lost: {e}"));
        assert_eq!(got.volume, seeded(*seed).volume, "acknowledged `{id}` intact");
    }
    let names = store.names().unwrap();
    for (id, _) in &names {
        if acked.iter().any(|(_, a)| a == id) {
            continue;
        }
        // Only a write that was in flight when its writer died, and then whole.
        let seed: usize = id.strip_prefix('w').and_then(|s| s.parse().ok()).unwrap_or(usize::MAX);
        assert!(in_flight.contains(&seed), "`{id}` was never written");
        let (got, _) = store.load(id).unwrap_or_else(|e| panic!("unacknowledged `{id}` is not whole: {e}"));
        assert_eq!(got.volume, seeded(seed).volume);
    }
    let tmp_files: Vec<String> =
        ["objects", "names"].iter().flat_map(|s| files(&tmp.0, s)).filter(|f| f.starts_with(".tmp-")).collect();
    assert!(tmp_files.is_empty(), "temporary files left: {tmp_files:?}");
    let objects = files(&tmp.0, "objects");
    assert_eq!(objects.len(), names.len(), "one object per name, none unnamed: {objects:?}");
    let named_bytes: u64 = names.iter().map(|(_, k)| store.meta(*k).unwrap().file_bytes).sum();
    assert_eq!(store.bytes().unwrap(), named_bytes, "the byte count is the named objects'");
    assert!(files(&tmp.0, "corrupt").is_empty());
}

#[tokio::test]
async fn a_full_disk_answers_507_and_leaves_nothing_behind() {
    // Found at 7560a40: a full disk answered 500 and could leave an unnamed object.
    let (bytes, _) = nrrd([12, 10, 8]);
    let size = {
        let tmp = TempDir::new("nospace-size");
        let s = AppState::with_store(config(), Some(Store::open(&tmp.0, u64::MAX).unwrap()));
        let r = post(&app(s.clone()), "/api/volumes?name=a.nrrd", "application/octet-stream", bytes.clone()).await;
        assert_eq!(r.status, StatusCode::CREATED);
        s.volumes.store().unwrap().bytes().unwrap()
    };
    // Full before, during and exactly at the end of the object, and during its name.
    for space in [0, 64, size / 2, size - 1, size, size + 10] {
        let tmp = TempDir::new("nospace");
        let faults = Faults::disk_full_after(space);
        let s = AppState::with_store(config(), Some(Store::open_with(&tmp.0, u64::MAX, faults.clone()).unwrap()));
        s.volumes.insert(small_phantom()).unwrap();
        let app = app(s.clone());
        let r = post(&app, "/api/volumes?name=a.nrrd", "application/octet-stream", bytes.clone()).await;
        assert_eq!(r.status, StatusCode::INSUFFICIENT_STORAGE, "space {space}: {}", String::from_utf8_lossy(&r.body));
        assert_eq!(r.error().0, "store_no_space", "space {space}");
        assert!(files(&tmp.0, "objects").is_empty(), "space {space}: {:?}", files(&tmp.0, "objects"));
        assert!(files(&tmp.0, "names").is_empty(), "space {space}: {:?}", files(&tmp.0, "names"));
        assert_eq!(s.volumes.store().unwrap().bytes().unwrap(), 0);
        assert_eq!(get(&app, "/api/volumes/a").await.status, StatusCode::NOT_FOUND, "space {space}: not served");
        // Room again: the same upload is stored.
        faults.set_space(u64::MAX);
        let r = post(&app, "/api/volumes?name=a.nrrd", "application/octet-stream", bytes.clone()).await;
        assert_eq!(r.status, StatusCode::CREATED, "space {space}");
        assert_eq!(
            (files(&tmp.0, "objects").len(), files(&tmp.0, "names"), s.volumes.store().unwrap().bytes().unwrap()),
            (1, vec!["a".to_owned()], size)
        );
    }
}

/// A store in `dir` holding one volume, `kept`.
fn store_with_one(dir: &Path) -> VolumeEntry {
    let s = AppState::with_store(config(), Some(Store::open(dir, u64::MAX).unwrap()));
    let e = seeded(1);
    let put = s.volumes.store().unwrap().put(&e, "kept", |_| false).unwrap();
    assert_eq!(put.id, "kept");
    e
}

#[tokio::test]
async fn a_read_only_store_starts_serves_reads_and_refuses_writes_with_507() {
    // Found at 7560a40: a read-only store refused to start.
    let tmp = TempDir::new("ro");
    let kept = store_with_one(&tmp.0);
    let before = (files(&tmp.0, "objects"), files(&tmp.0, "names"));
    let store = Store::open_with(&tmp.0, u64::MAX, Faults::read_only()).unwrap();
    assert!(store.is_read_only());
    let config = voxcast_server::Config { delete: voxcast_server::DeletePolicy::Anyone, ..config() };
    let s = AppState::with_store(config, Some(store));
    s.volumes.insert(small_phantom()).unwrap();
    assert_eq!(s.volumes.load_store(), (1, Vec::new()));
    let app = app(s.clone());
    let r = get(&app, "/api/render?volume=kept&width=16&height=16").await;
    assert_eq!(r.status, StatusCode::OK);
    assert_eq!(get(&app, "/api/volumes/kept").await.json()["content_hash"], voxcast_server::hash::hex(kept.hash));
    let health = get(&app, "/healthz").await.json();
    assert_eq!(health["store"]["writable"], false, "{health}");
    assert!(health["store"]["note"].as_str().unwrap().contains("not writable"), "{health}");
    let (bytes, _) = nrrd([12, 10, 8]);
    let r = post(&app, "/api/volumes?name=b.nrrd", "application/octet-stream", bytes).await;
    assert_eq!((r.status, r.error().0.as_str()), (StatusCode::INSUFFICIENT_STORAGE, "store_read_only"));
    assert!(r.json()["error"]["message"].as_str().unwrap().contains("read-only"), "{}", r.json());
    let r = send(&app, Request::delete("/api/volumes/kept").body(Body::empty()).unwrap()).await;
    assert_eq!((r.status, r.error().0.as_str()), (StatusCode::INSUFFICIENT_STORAGE, "store_read_only"));
    assert_eq!(get(&app, "/api/render?volume=kept&width=16&height=16").await.status, StatusCode::OK, "still served");
    assert_eq!((files(&tmp.0, "objects"), files(&tmp.0, "names")), before, "nothing changed on disk");
}

#[test]
fn a_store_folder_without_write_permission_opens_read_only() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = TempDir::new("ro-perm");
    let kept = store_with_one(&tmp.0);
    let set = |mode: u32| {
        for sub in ["", "objects", "names", "corrupt"] {
            std::fs::set_permissions(tmp.0.join(sub), std::fs::Permissions::from_mode(mode)).unwrap();
        }
        std::fs::set_permissions(tmp.0.join("lock"), std::fs::Permissions::from_mode(mode & 0o444)).unwrap();
    };
    set(0o555);
    let probe = tmp.0.join("probe");
    if std::fs::write(&probe, b"").is_ok() {
        let _ = std::fs::remove_file(&probe);
        set(0o755);
        println!(
            "SKIP a_store_folder_without_write_permission_opens_read_only: this user writes through permissions (root); \
             a_read_only_mount_opens_read_only covers it as root"
        );
        return;
    }
    let opened = Store::open(&tmp.0, u64::MAX);
    let loaded = opened.as_ref().map(|s| (s.is_read_only(), s.load("kept").map(|(e, _)| e.hash).ok()));
    set(0o755);
    assert_eq!(loaded.unwrap(), (true, Some(kept.hash)));
}

#[test]
fn reuploads_racing_deletes_never_answer_500() {
    // Found at 7560a40: a re-upload racing a DELETE of the same content got 500 in 4 of 100.
    let tmp = TempDir::new("race");
    let config = voxcast_server::Config { delete: voxcast_server::DeletePolicy::Anyone, ..config() };
    let mk = || {
        let s = AppState::with_store(config.clone(), Some(Store::open(&tmp.0, u64::MAX).unwrap()));
        s.volumes.insert(small_phantom()).unwrap();
        app(s)
    };
    let (a, b) = (mk(), mk());
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let (bytes, volume) = nrrd([12, 10, 8]);
    let mut seen = std::collections::BTreeMap::new();
    for round in 0..100 {
        // Uploads on both replicas, the DELETE on one of them, all at once.
        let (deleter, uploader) = if round % 2 == 0 { (&a, &b) } else { (&b, &a) };
        let (up, up2, del) = rt.block_on(async {
            tokio::join!(
                post(uploader, "/api/volumes?name=race.nrrd", "application/octet-stream", bytes.clone()),
                post(deleter, "/api/volumes?name=race.nrrd", "application/octet-stream", bytes.clone()),
                send(deleter, Request::delete("/api/volumes/race").body(Body::empty()).unwrap()),
            )
        });
        for (what, r, allowed) in [
            ("upload", &up, &[StatusCode::OK, StatusCode::CREATED][..]),
            ("upload", &up2, &[StatusCode::OK, StatusCode::CREATED][..]),
            ("delete", &del, &[StatusCode::NO_CONTENT, StatusCode::NOT_FOUND][..]),
        ] {
            assert!(
                allowed.contains(&r.status),
                "round {round}: {what} got {}: {}",
                r.status,
                String::from_utf8_lossy(&r.body)
            );
            *seen.entry(format!("{what} {}", r.status.as_u16())).or_insert(0) += 1;
        }
        // An acknowledged upload after the DELETE's answer is served; one before may be gone.
        let after =
            rt.block_on(post(uploader, "/api/volumes?name=race.nrrd", "application/octet-stream", bytes.clone()));
        assert!(after.status.is_success(), "round {round}: {}", after.status);
        let id = after.json()["id"].as_str().unwrap().to_owned();
        for replica in [&a, &b] {
            let data = rt.block_on(get(replica, &format!("/api/volumes/{id}/data")));
            assert_eq!(
                data.status,
                StatusCode::OK,
                "round {round}: the acknowledged `{id}` is served by both replicas"
            );
            assert_eq!(voxcast_formats::vxcv::decode(&data.body).unwrap(), volume);
        }
    }
    println!("race test answers: {seen:?}");
    let r = rt.block_on(send(&a, Request::delete("/api/volumes/race").body(Body::empty()).unwrap()));
    assert_eq!(r.status, StatusCode::NO_CONTENT);
    assert!(
        files(&tmp.0, "objects").is_empty() && files(&tmp.0, "names").is_empty(),
        "nothing left after the last DELETE"
    );
}

#[tokio::test]
async fn a_real_full_disk_answers_507_and_leaves_nothing_behind() {
    // The seam's disk is simulated; this one is a 1 MiB tmpfs, which needs root (mount). The
    // volume (1.5 MiB of voxels) cannot fit.
    let tmp = TempDir::new("tmpfs");
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
        .arg(&tmp.0)
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        println!(
            "SKIP a_real_full_disk_answers_507_and_leaves_nothing_behind: cannot mount a tmpfs (needs root); \
             a_full_disk_answers_507_and_leaves_nothing_behind covers the behaviour with a simulated disk"
        );
        return;
    }
    struct Unmount<'a>(&'a Path);
    impl Drop for Unmount<'_> {
        fn drop(&mut self) {
            let _ = std::process::Command::new("umount").arg(self.0).status();
        }
    }
    let _unmount = Unmount(&tmp.0);
    let s = AppState::with_store(config(), Some(Store::open(&tmp.0, u64::MAX).unwrap()));
    let app = app(s.clone());
    let (bytes, _) = nrrd([128, 96, 64]);
    let r = post(&app, "/api/volumes?name=big.nrrd", "application/octet-stream", bytes).await;
    assert_eq!(r.status, StatusCode::INSUFFICIENT_STORAGE, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.error().0, "store_no_space");
    assert!(files(&tmp.0, "objects").is_empty() && files(&tmp.0, "names").is_empty());
    // A small one still fits afterwards.
    let (small, _) = nrrd([12, 10, 8]);
    let r = post(&app, "/api/volumes?name=small.nrrd", "application/octet-stream", small).await;
    assert_eq!(r.status, StatusCode::CREATED);
}

#[test]
fn a_read_only_mount_opens_read_only() {
    // A store on a tmpfs remounted read-only (needs root: mount), which stops root too.
    let tmp = TempDir::new("ro-mount");
    let mount = |args: &[&str]| {
        std::process::Command::new("mount")
            .args(args)
            .arg(&tmp.0)
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if !mount(&["-t", "tmpfs", "-o", "size=4m", "tmpfs"]) {
        println!(
            "SKIP a_read_only_mount_opens_read_only: cannot mount a tmpfs (needs root); \
             a_store_folder_without_write_permission_opens_read_only covers it for other users"
        );
        return;
    }
    struct Unmount<'a>(&'a Path);
    impl Drop for Unmount<'_> {
        fn drop(&mut self) {
            let _ = std::process::Command::new("umount").arg(self.0).status();
        }
    }
    let _unmount = Unmount(&tmp.0);
    let kept = store_with_one(&tmp.0);
    assert!(mount(&["-o", "remount,ro"]), "remount read-only");
    let store = Store::open(&tmp.0, u64::MAX).unwrap();
    assert!(store.is_read_only());
    assert_eq!(store.load("kept").unwrap().0.hash, kept.hash);
    let err = store.put(&seeded(2), "other", |_| false).unwrap_err();
    assert!(matches!(err, voxcast_server::store::StoreError::ReadOnly { .. }), "{err}");
}
