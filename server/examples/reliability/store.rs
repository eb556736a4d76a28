//! The volume store under restarts and faults, each against servers of its own on a temporary
//! store folder: oblique volumes read back after a restart, kill -9 during uploads, uploads
//! when memory is full of evictable stored volumes, and names that try to leave the store.

use crate::http::{Row, get, nrrd_gzip_u8, nrrd_u8, nrrd_u8_with, post, row};
use crate::memory::zip_of;
use crate::spawn::{self, Spawned, store_files};
use crate::writer;
use std::collections::{BTreeMap, BTreeSet};
use std::net::SocketAddr;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn start(bin: &Path, scratch: &Path, store: &Path, flags: &[&str]) -> Result<Spawned, Row> {
    spawn::start(bin, &scratch.join("store-server.log"), &store.to_string_lossy(), flags)
        .map_err(|e| row("store", "start a server on a temporary store", "it starts", e, false))
}

/// Tilted and oblique volumes: NRRD rotated, sheared (a gantry tilt) and in RAS; DICOM series
/// with a gantry tilt and with an oblique orientation.
fn oblique_uploads() -> Vec<(String, Vec<u8>)> {
    let lps = "space: left-posterior-superior\n";
    let mut v = vec![
        (
            "rotz30.nrrd".to_owned(),
            nrrd_u8_with(
                [12, 10, 8],
                1,
                &format!("{lps}space directions: (0.866,0.5,0) (-0.5,0.866,0) (0,0,1)\nspace origin: (-3,4.5,7)\n"),
            ),
        ),
        (
            "oblique.nrrd".to_owned(),
            nrrd_u8_with(
                [9, 11, 7],
                2,
                &format!(
                    "{lps}space directions: (0.9076,0.3196,-0.2722) (-0.2722,0.9076,0.3196) (0.3196,-0.2722,0.9076)\n\
                     space origin: (10.25,-20.5,33.125)\n"
                ),
            ),
        ),
        (
            "sheared.nrrd".to_owned(),
            nrrd_u8_with(
                [8, 8, 8],
                3,
                &format!("{lps}space directions: (1,0,0) (0,1,0) (0,0.2679,1)\nspace origin: (0,0,-12)\n"),
            ),
        ),
        (
            "ras.nrrd".to_owned(),
            nrrd_u8_with(
                [8, 6, 5],
                4,
                "space: right-anterior-superior\nspace directions: (0.7,0,0) (0,0.7,0.1) (0,-0.3,2)\n\
                 space origin: (90,-126,-72)\n",
            ),
        ),
    ];
    // DICOM: eight 16 x 16 slices stacked with a 15° gantry tilt, and an oblique series.
    let tilted: Vec<writer::SliceSpec> =
        writer::series("1.2.3.27.1", 16, 16, 8, 0.0, 2.0, |i, j, k| ((i * 7 + j * 3 + k * 11) % 200) as i64)
            .into_iter()
            .enumerate()
            .map(|(k, mut s)| {
                s.position = Some([-10.0, -20.0 + 2.0 * k as f64 * 0.2679, 2.0 * k as f64]);
                s
            })
            .collect();
    v.push(("tilted.zip".to_owned(), zip_of(&writer::files("t/IM", &tilted))));
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let normal = [0.0, -s, c];
    let oblique: Vec<writer::SliceSpec> =
        writer::series("1.2.3.27.2", 16, 16, 8, 0.0, 2.0, |i, j, k| ((i * 5 + j * 13 + k * 3) % 180) as i64)
            .into_iter()
            .enumerate()
            .map(|(k, mut sl)| {
                let d = 2.5 * k as f64;
                sl.orientation = Some([1.0, 0.0, 0.0, 0.0, c, s]);
                sl.position = Some([5.0 + d * normal[0], -7.0 + d * normal[1], 3.0 + d * normal[2]]);
                sl
            })
            .collect();
    v.push(("oblique-dicom.zip".to_owned(), zip_of(&writer::files("o/IM", &oblique))));
    v
}

/// What a volume must read back as: its listing fields and its download.
async fn snapshot(addr: SocketAddr, id: &str) -> (String, String, Vec<u8>) {
    let v = get(addr, &format!("/api/volumes/{id}")).await.json();
    let geometry = format!("{} {} {} {}", v["dims"], v["spacing"], v["direction"], v["origin"]);
    let d = get(addr, &format!("/api/volumes/{id}/data")).await;
    (v["content_hash"].as_str().unwrap_or("").to_owned(), format!("{geometry} etag={}", d.header("etag")), d.body)
}

pub async fn oblique_restart(bin: &Path, scratch: &Path) -> Vec<Row> {
    let dir = scratch.join("store-oblique");
    let server = match start(bin, scratch, &dir, &[]) {
        Ok(s) => s,
        Err(r) => return vec![r],
    };
    let uploads = oblique_uploads();
    let mut before = Vec::new();
    let mut statuses = Vec::new();
    for (name, body) in &uploads {
        let r = post(server.addr, &format!("/api/volumes?name={name}"), body).await;
        statuses.push(r.status);
        let id = r.json()["id"].as_str().unwrap_or("").to_owned();
        let oblique = r.json()["oblique"].as_bool().unwrap_or(false);
        before.push((id.clone(), oblique, snapshot(server.addr, &id).await));
    }
    server.stop();
    let server = match start(bin, scratch, &dir, &[]) {
        Ok(s) => s,
        Err(r) => return vec![r],
    };
    let mut same = 0;
    let mut differ = Vec::new();
    for (id, _, snap) in &before {
        let now = snapshot(server.addr, id).await;
        if !snap.0.is_empty() && now == *snap {
            same += 1;
        } else {
            differ.push(id.clone());
        }
    }
    server.stop();
    let obliques = before.iter().filter(|b| b.1).count();
    vec![row(
        "store",
        format!(
            "{} tilted/oblique uploads (NRRD rotated, oblique, sheared, RAS; DICOM gantry tilt, oblique) to `--store DIR`, \
             then a restart",
            uploads.len()
        ),
        "all 201; each reads back with the same id, content_hash, geometry, ETag and bytes",
        format!(
            "statuses {statuses:?} ({obliques} oblique); {same} of {} identical after the restart{}",
            before.len(),
            if differ.is_empty() { String::new() } else { format!("; differ: {differ:?}") }
        ),
        statuses.iter().all(|s| *s == 201) && same == uploads.len(),
    )]
}

/// kill -9 while `clients` upload, `rounds` times; then a restart must serve every acknowledged
/// upload, and the store must hold nothing else but uploads that were in flight at the kill.
pub async fn kill_during_uploads(bin: &Path, scratch: &Path, rounds: usize, seconds: f64) -> Vec<Row> {
    let dir = scratch.join("store-kill");
    let clients = 4;
    // id -> content hash, acknowledged; ids (names) in flight at a kill.
    let acked: Arc<Mutex<BTreeMap<String, String>>> = Arc::default();
    let mut in_flight_at_kill = BTreeSet::new();
    let mut tmp_before = 0;
    let mut server = match start(bin, scratch, &dir, &[]) {
        Ok(s) => s,
        Err(r) => return vec![r],
    };
    for round in 0..rounds {
        let addr = server.addr;
        let in_flight: Arc<Mutex<BTreeSet<String>>> = Arc::default();
        let stop = Instant::now() + Duration::from_secs_f64(seconds);
        let mut tasks = Vec::new();
        for c in 0..clients {
            let (acked, in_flight) = (acked.clone(), in_flight.clone());
            tasks.push(tokio::spawn(async move {
                let mut i = 0u32;
                while Instant::now() < stop {
                    // The id of an upload is its name's stem (letters and digits only).
                    let name = format!("kill{round}c{c}n{i}");
                    // 1 to 2 MiB, each different content.
                    let body = nrrd_u8([128, 128, 64 + (i % 64) as usize], 1000 * round as u32 + 100 * c + i);
                    in_flight.lock().unwrap_or_else(|e| e.into_inner()).insert(name.clone());
                    let r = post(addr, &format!("/api/volumes?name={name}.nrrd"), &body).await;
                    if r.status == 201 || r.status == 200 {
                        let j = r.json();
                        let id = j["id"].as_str().unwrap_or("").to_owned();
                        let hash = j["content_hash"].as_str().unwrap_or("").to_owned();
                        acked.lock().unwrap_or_else(|e| e.into_inner()).insert(id, hash);
                        in_flight.lock().unwrap_or_else(|e| e.into_inner()).remove(&name);
                    } else if r.status != 0 {
                        in_flight.lock().unwrap_or_else(|e| e.into_inner()).remove(&name);
                        tokio::time::sleep(Duration::from_millis(50)).await;
                    } else {
                        // No answer: the server is gone; the upload stays "in flight".
                        break;
                    }
                    i += 1;
                }
            }));
        }
        tokio::time::sleep(Duration::from_secs_f64(seconds * 0.8)).await;
        server.kill9();
        for t in tasks {
            let _ = t.await;
        }
        in_flight_at_kill.extend(in_flight.lock().unwrap_or_else(|e| e.into_inner()).iter().cloned());
        tmp_before += store_files(&dir).0.len();
        server = match start(bin, scratch, &dir, &[]) {
            Ok(s) => s,
            Err(r) => return vec![r],
        };
    }
    // After the last restart: the listing, then the folder.
    let listing = get(server.addr, "/api/volumes").await.json();
    let listed: BTreeMap<String, String> = listing["volumes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|v| v["source"] == "upload")
        .map(|v| (v["id"].as_str().unwrap_or("").to_owned(), v["content_hash"].as_str().unwrap_or("").to_owned()))
        .collect();
    let acked = acked.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let missing = acked.iter().filter(|(id, hash)| listed.get(*id) != Some(hash)).count();
    let extra: Vec<&String> = listed.keys().filter(|id| !acked.contains_key(*id)).collect();
    let unexplained = extra.iter().filter(|id| !in_flight_at_kill.contains(**id)).count();
    // Every listed upload read back (its object is verified as it loads).
    let mut unreadable = 0;
    for id in listed.keys() {
        if get(server.addr, &format!("/api/volumes/{id}/data")).await.status != 200 {
            unreadable += 1;
        }
    }
    server.stop();
    let (tmp, objects, names) = store_files(&dir);
    let named: BTreeSet<&String> = names.iter().map(|(_, k)| k).collect();
    let unnamed = objects.iter().filter(|k| !named.contains(k)).count();
    let dangling = names.iter().filter(|(_, k)| !objects.contains(k)).count();
    vec![
        row(
            "store faults",
            format!("kill -9 of the server during uploads by {clients} clients, {rounds} time(s), restart"),
            "every acknowledged upload listed with its content_hash and readable",
            format!("{} acknowledged, {missing} missing or changed, {unreadable} unreadable", acked.len()),
            !acked.is_empty() && missing == 0 && unreadable == 0,
        ),
        row(
            "store faults",
            "the store folder after those restarts",
            "no temporary files, no object without a name, no name without an object; nothing listed that was \
             not acknowledged, except uploads in flight at the kill",
            format!(
                "{tmp_before} temporary files left by the kills, {} after the restart; {unnamed} unnamed objects, \
                 {dangling} dangling names; {} listed but unacknowledged ({} of them in flight at a kill)",
                tmp.len(),
                extra.len(),
                extra.len() - unexplained
            ),
            tmp.is_empty() && unnamed == 0 && dangling == 0 && unexplained == 0,
        ),
    ]
}

/// Memory full of stored (evictable) volumes must not refuse an upload, before or after a
/// restart; an evicted volume reloads from the store.
pub async fn full_of_evictable(bin: &Path, scratch: &Path) -> Vec<Row> {
    let dir = scratch.join("store-evict");
    let flags = ["--max-volume-mb", "48"];
    let server = match start(bin, scratch, &dir, &flags) {
        Ok(s) => s,
        Err(r) => return vec![r],
    };
    let mut statuses = Vec::new();
    let mut ids = Vec::new();
    for i in 0..8 {
        let r =
            post(server.addr, &format!("/api/volumes?name=evict{i}.nrrd"), &nrrd_gzip_u8([256, 256, 128], i, 5)).await;
        statuses.push(r.status);
        ids.push(r.json()["id"].as_str().unwrap_or("").to_owned());
    }
    server.stop();
    let server = match start(bin, scratch, &dir, &flags) {
        Ok(s) => s,
        Err(r) => return vec![r],
    };
    // Load four of them back into memory (a download each), then upload two more.
    for id in &ids[..4] {
        let _ = get(server.addr, &format!("/api/volumes/{id}/data")).await;
    }
    for i in 8..10 {
        let r =
            post(server.addr, &format!("/api/volumes?name=evict{i}.nrrd"), &nrrd_gzip_u8([256, 256, 128], i, 5)).await;
        statuses.push(r.status);
        ids.push(r.json()["id"].as_str().unwrap_or("").to_owned());
    }
    let first = get(server.addr, &format!("/api/volumes/{}/data", ids[0])).await;
    server.stop();
    vec![row(
        "memory",
        "`--max-volume-mb 48` and a store: 8 uploads of 8 MiB, restart, 4 read back, 2 more uploads",
        "all 201 (stored volumes are evicted, not a reason to refuse); the first reloads (200, 8 MiB)",
        format!("statuses {statuses:?}; first volume {} with {} bytes", first.status, first.body.len()),
        statuses.iter().all(|s| *s == 201) && first.status == 200 && first.body.len() >= 8 << 20,
    )]
}

/// Names that try to leave the store, or to collide with its own files.
pub async fn path_tricks(bin: &Path, scratch: &Path) -> Vec<Row> {
    let dir = scratch.join("store-names");
    let server = match start(bin, scratch, &dir, &[]) {
        Ok(s) => s,
        Err(r) => return vec![r],
    };
    let names = [
        "..%2F..%2Fescape1.nrrd",
        "%2Ftmp%2Fescape2.nrrd",
        "..%5C..%5Cescape3.nrrd",
        "lock",
        ".tmp-1-2-3-x.nrrd",
        "a%00b.nrrd",
        "%E2%80%AEdrrn.exe",
    ];
    let long = format!("{}.nrrd", "n".repeat(4000));
    let mut ids = Vec::new();
    let mut statuses = Vec::new();
    for (i, n) in names.iter().copied().chain([long.as_str()]).enumerate() {
        let r = post(server.addr, &format!("/api/volumes?name={n}"), &nrrd_u8([4, 4, 4], 500 + i as u32)).await;
        statuses.push(r.status);
        if let Some(id) = r.json()["id"].as_str() {
            ids.push(id.to_owned());
        }
    }
    let safe = |id: &str| !id.is_empty() && id.len() <= 64 && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-');
    let unsafe_ids: Vec<&String> = ids.iter().filter(|id| !safe(id)).collect();
    let traversal = [
        get(server.addr, "/api/volumes/..%2F..%2Fetc%2Fpasswd").await.status,
        get(server.addr, "/api/volumes/%2E%2E/data").await.status,
    ];
    server.stop();
    let escaped: Vec<String> = [scratch, scratch.parent().unwrap_or(scratch), Path::new("/tmp")]
        .iter()
        .flat_map(|d| std::fs::read_dir(d).into_iter().flatten().filter_map(Result::ok))
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("escape"))
        .collect();
    let (tmp, _, stored) = store_files(&dir);
    let odd: Vec<&String> = stored.iter().map(|(n, _)| n).filter(|n| !safe(n)).collect();
    vec![row(
        "operator",
        "upload names `../../escape1`, `/tmp/escape2`, `..\\..\\escape3`, `lock`, `.tmp-…`, NUL, RTL override, 4000 characters; \
         GET `/api/volumes/../../etc/passwd`, `/api/volumes/../data`",
        "each upload 201 with an id of [a-z0-9-] only, or 400; no file outside the store; the GETs 404",
        format!(
            "statuses {statuses:?}, ids {:?}; unsafe ids {}; files named escape* outside: {}; odd names in the store: {}, \
             temporary: {}; GETs {traversal:?}",
            ids.iter()
                .map(|i| if i.len() > 20 { format!("{}…({} chars)", &i[..12], i.len()) } else { i.clone() })
                .collect::<Vec<_>>(),
            unsafe_ids.len(),
            escaped.len(),
            odd.len(),
            tmp.len()
        ),
        statuses.iter().all(|s| *s == 201 || *s == 400)
            && statuses.contains(&201)
            && unsafe_ids.is_empty()
            && escaped.is_empty()
            && odd.is_empty()
            && traversal.iter().all(|s| *s == 404),
    )]
}
