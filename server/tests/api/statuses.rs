//! Every status `server/openapi.json` documents is produced: for each documented (method, path,
//! status) at least one request below, against a service started as the other tests start
//! theirs, answers exactly that status (and, for an error, the code the case names). The test
//! fails when the document lists a (method, path, status) that no request produces, when a
//! request's answer differs from its case, when an answer carries an `X-`, `ETag`, `Location` or
//! `Retry-After` header its response does not document, and when a documented response header
//! comes with none of the answers of its status.
//!
//! The hard ones use the service's seams: budgets in `Config` (413, 503), held slots and work
//! reservations (503), the cost model with a short deadline (422), a stalled request body (408),
//! a routing hint naming another volume (400 `misrouted`), the store's fault seam
//! (`voxcast_server::store_faults`: a full disk and a read-only folder, 507; a read-only store
//! of version 2, 503), store files damaged on disk (500) and a lock file that cannot be opened
//! (500 on writes). Every documented
//! status is produced; none is left out.

use crate::common::{Reply, config, send, small_phantom, state_with};
use crate::openapi::{deref, document, documented_statuses, operation, operations};
use crate::store::TempDir;
use crate::upload::nrrd;
use axum::body::{Body, Bytes};
use axum::http::Request;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Duration;
use tower::ServiceExt;
use voxcast_core::{Volume, VoxelData};
use voxcast_server::entry::{Source, VolumeEntry};
use voxcast_server::store::Store;
use voxcast_server::store_faults::Faults;
use voxcast_server::{AppState, Config, DeletePolicy, app};

/// A documented (method, path pattern, status).
type Triple = (String, String, u16);

/// One request's answer and what its case expects of it.
struct Answer {
    method: &'static str,
    /// The route's path pattern (`/api/volumes/{id}`).
    path: &'static str,
    status: u16,
    /// The error code expected, for an error.
    code: Option<&'static str>,
    reply: Reply,
}

/// A request body that never sends a byte.
struct Stalled;

impl http_body::Body for Stalled {
    type Data = Bytes;
    type Error = std::convert::Infallible;
    fn poll_frame(
        self: Pin<&mut Self>,
        _: &mut Context<'_>,
    ) -> Poll<Option<Result<http_body::Frame<Bytes>, Self::Error>>> {
        Poll::Pending
    }
}

fn request(method: &str, uri: &str, headers: &[(&str, &str)], body: Body) -> Request<Body> {
    let mut r = Request::builder().method(method).uri(uri);
    for (k, v) in headers {
        r = r.header(*k, *v);
    }
    r.body(body).unwrap()
}

/// Collects the answers of one service.
struct Cases<'a> {
    app: axum::Router,
    out: &'a mut Vec<Answer>,
}

impl Cases<'_> {
    /// Sends `method uri` (with `headers` and `body`), expected to answer `status` (and `code`)
    /// as the route `path` of the document; the reply.
    async fn expect(
        &mut self,
        (method, path): (&'static str, &'static str),
        uri: &str,
        headers: &[(&str, &str)],
        body: Body,
        (status, code): (u16, Option<&'static str>),
    ) -> &Reply {
        let reply = send(&self.app, request(method, uri, headers, body)).await;
        self.out.push(Answer { method, path, status, code, reply });
        &self.out.last().unwrap().reply
    }

    async fn get(&mut self, path: &'static str, uri: &str, status: u16, code: Option<&'static str>) -> &Reply {
        self.expect(("GET", path), uri, &[], Body::empty(), (status, code)).await
    }

    async fn post_json(&mut self, uri: &str, json: &str, status: u16, code: Option<&'static str>) -> &Reply {
        let headers = [("content-type", "application/json")];
        self.expect(("POST", "/api/render"), uri, &headers, Body::from(json.to_owned()), (status, code)).await
    }
}

const VOLUMES: &str = "/api/volumes";
const VOLUME: &str = "/api/volumes/{id}";
const DATA: &str = "/api/volumes/{id}/data";
const RENDER: &str = "/api/render";
const PRESETS: &str = "/api/presets";
const SLICE: &str = "/api/slice";

/// A volume of 8 x 8 x 8 u8 voxels distinct per `seed`, named `name`, as an upload.
fn cube(name: &str, seed: u8) -> VolumeEntry {
    let voxels = (0..512u32).map(|i| (i as u8).wrapping_mul(13).wrapping_add(seed)).collect();
    let volume = Volume::new([8, 8, 8], [1.0; 3], VoxelData::U8(voxels)).unwrap();
    VolumeEntry::new(name.into(), Source::Upload, "raw".into(), volume, vec![])
}

/// A store at `dir` holding `cube(id, seed)` for each id, written by its own service.
fn store_holding(dir: &std::path::Path, ids: &[&str]) {
    let writer = AppState::with_store(config(), Some(Store::open(dir, u64::MAX).unwrap()));
    for (seed, id) in ids.iter().enumerate() {
        let put = writer.volumes.insert(cube(id, seed as u8 + 1)).unwrap();
        assert_eq!(put.entry().id, *id);
    }
}

/// A service on the store at `dir` (nothing of it loaded yet) holding the small phantom.
fn replica(dir: &std::path::Path, config: Config, faults: Faults) -> AppState {
    let s = AppState::with_store(config, Some(Store::open_with(dir, u64::MAX, faults).unwrap()));
    s.volumes.insert(small_phantom()).unwrap();
    s
}

/// Bytes a volume of the small phantom's size and a cube are charged in the volume budget.
const PHANTOM_CHARGE: usize = 32 * 32 * 16 + 4096;
const CUBE_CHARGE: usize = 512 + 4096;

/// The successes, 304s and the errors any service gives: a plain service and a few settings.
async fn plain(out: &mut Vec<Answer>) {
    let s = state_with(Config { delete: DeletePolicy::Anyone, ..config() });
    s.volumes.insert(cube("mine", 1)).unwrap();
    let mut c = Cases { app: app(s), out };
    c.get(VOLUMES, "/api/volumes", 200, None).await;
    c.get(VOLUMES, "/api/volumes?limit=0", 400, Some("invalid_parameter")).await;
    c.get(VOLUME, "/api/volumes/head-phantom", 200, None).await;
    c.get(VOLUME, "/api/volumes/nope", 404, Some("unknown_volume")).await;
    let hint = [("x-voxcast-volume", "other")];
    for (path, uri) in [(VOLUME, "/api/volumes/head-phantom"), (DATA, "/api/volumes/head-phantom/data")] {
        c.expect(("GET", path), uri, &hint, Body::empty(), (400, Some("misrouted"))).await;
    }
    c.expect(("DELETE", VOLUME), "/api/volumes/mine", &hint, Body::empty(), (400, Some("misrouted"))).await;
    c.expect(("DELETE", VOLUME), "/api/volumes/nope", &[], Body::empty(), (404, Some("unknown_volume"))).await;
    c.expect(("DELETE", VOLUME), "/api/volumes/head-phantom", &[], Body::empty(), (403, Some("embedded_volume"))).await;
    c.expect(("DELETE", VOLUME), "/api/volumes/mine", &[], Body::empty(), (204, None)).await;
    let tag = c.get(DATA, "/api/volumes/head-phantom/data", 200, None).await.header("etag").to_owned();
    let cached = [("if-none-match", tag.as_str())];
    c.expect(("GET", DATA), "/api/volumes/head-phantom/data", &cached, Body::empty(), (304, None)).await;
    c.get(DATA, "/api/volumes/nope/data", 404, Some("unknown_volume")).await;
    // Renders: plain, by Levoy's pipeline, and with quality=auto (its X-Auto-* headers).
    let tag = c.get(RENDER, "/api/render?width=16&height=16", 200, None).await.header("etag").to_owned();
    c.get(RENDER, "/api/render?width=16&height=16&pipeline=levoy", 200, None).await;
    c.get(RENDER, "/api/render?width=16&height=16&quality=auto", 200, None).await;
    let low = c.get(RENDER, "/api/render?width=16&height=16&quality=auto&budget_db=60", 200, None).await;
    // The highest budget: met or not, the shortfall is what the measured PSNR lacks.
    let shortfall: f64 = low.header("x-auto-shortfall-db").parse().unwrap();
    let predicted: f64 = low.header("x-auto-predicted-psnr").parse().unwrap();
    assert!(((60.0 - predicted).max(0.0) - shortfall).abs() < 0.011, "{shortfall} {predicted}");
    assert_eq!(low.header("x-auto-meets-budget"), (shortfall == 0.0).to_string());
    let cached = [("if-none-match", tag.as_str())];
    c.expect(("GET", RENDER), "/api/render?width=16&height=16", &cached, Body::empty(), (304, None)).await;
    c.get(RENDER, "/api/render?zoom=0", 400, Some("out_of_range")).await;
    c.get(RENDER, "/api/render?volume=nope", 404, Some("unknown_volume")).await;
    let tag = c.post_json("/api/render", r#"{"width": 16, "height": 16}"#, 200, None).await.header("etag").to_owned();
    c.post_json("/api/render", r#"{"width": 16, "height": 16, "quality": "auto"}"#, 200, None).await;
    let headers = [("content-type", "application/json"), ("if-none-match", tag.as_str())];
    let body = Body::from(r#"{"width": 16, "height": 16}"#);
    c.expect(("POST", RENDER), "/api/render", &headers, body, (304, None)).await;
    c.post_json("/api/render", r#"{"zoom": 0}"#, 400, Some("out_of_range")).await;
    c.post_json("/api/render", r#"{"volume": "nope"}"#, 404, Some("unknown_volume")).await;
    let text = [("content-type", "text/plain")];
    c.expect(("POST", RENDER), "/api/render", &text, Body::from("width=16"), (415, Some("unsupported_format"))).await;
    c.get(PRESETS, "/api/presets", 200, None).await;
    c.get(PRESETS, "/api/presets?volume=head-phantom&page=2", 400, Some("unknown_parameter")).await;
    c.get(PRESETS, "/api/presets?volume=nope", 404, Some("unknown_volume")).await;
    let tag = c.get(SLICE, "/api/slice", 200, None).await.header("etag").to_owned();
    let cached = [("if-none-match", tag.as_str())];
    c.expect(("GET", SLICE), "/api/slice", &cached, Body::empty(), (304, None)).await;
    c.get(SLICE, "/api/slice?axis=q", 400, Some("invalid_parameter")).await;
    c.get(SLICE, "/api/slice?volume=nope", 404, Some("unknown_volume")).await;
    c.get("/api/openapi.json", "/api/openapi.json", 200, None).await;
    c.get("/healthz", "/healthz", 200, None).await;
    c.get("/metrics", "/metrics", 200, None).await;
    c.get("/", "/", 200, None).await;
    // Uploads: new, the same content again, and refusals.
    let (bytes, _) = nrrd([6, 5, 4]);
    let octets = [("content-type", "application/octet-stream")];
    let upload = "/api/volumes?name=up.nrrd";
    c.expect(("POST", VOLUMES), upload, &octets, Body::from(bytes.clone()), (201, None)).await;
    c.expect(("POST", VOLUMES), upload, &octets, Body::from(bytes), (200, None)).await;
    c.expect(("POST", VOLUMES), upload, &octets, Body::empty(), (400, Some("empty_body"))).await;
    let multipart = [("content-type", "multipart/form-data; boundary=x")];
    c.expect(("POST", VOLUMES), upload, &multipart, Body::from("--x--"), (415, Some("unsupported_format"))).await;
    let huge = "/api/volumes?name=huge.raw&dims=100000,100000,100&type=uint8";
    c.expect(("POST", VOLUMES), huge, &octets, Body::from("x"), (413, Some("too_large"))).await;
    // Every route: a request target and a header block past the server's limits.
    for r in &voxcast_server::routes::ROUTES {
        let path = r.path.replace("{id}", "head-phantom");
        let long = format!("{path}?pad={}", "a".repeat(9000));
        c.expect((r.method.name(), r.path), &long, &[], Body::empty(), (414, Some("uri_too_long"))).await;
        let names: Vec<String> = (0..101).map(|i| format!("x-filler-{i}")).collect();
        let many: Vec<(&str, &str)> = names.iter().map(|n| (n.as_str(), "1")).collect();
        c.expect((r.method.name(), r.path), &path, &many, Body::empty(), (431, Some("headers_too_large"))).await;
    }
}

/// `DELETE` as the server's policy allows it.
async fn deletion(out: &mut Vec<Answer>) {
    let mut c = Cases { app: app(state_with(config())), out };
    c.expect(("DELETE", VOLUME), "/api/volumes/head-phantom", &[], Body::empty(), (403, Some("deletion_disabled")))
        .await;
    let s = state_with(Config { delete: DeletePolicy::Token("secret".into()), ..config() });
    s.volumes.insert(cube("mine", 1)).unwrap();
    let mut c = Cases { app: app(s), out: c.out };
    let wrong = [("authorization", "Bearer guess")];
    c.expect(("DELETE", VOLUME), "/api/volumes/mine", &wrong, Body::empty(), (401, Some("unauthorized"))).await;
    let right = [("authorization", "Bearer secret")];
    c.expect(("DELETE", VOLUME), "/api/volumes/mine", &right, Body::empty(), (204, None)).await;
}

/// Budgets past which requests are refused before any work (413), and held slots and work
/// reservations that leave none for them (503).
async fn budgets(out: &mut Vec<Answer>) {
    let s = state_with(Config { rgbo_cache_bytes: 100, max_slice_pixels: 600, max_json_bytes: 64, ..config() });
    let mut c = Cases { app: app(s), out };
    c.get(RENDER, "/api/render?width=16&height=16&pipeline=levoy", 413, Some("too_large")).await;
    c.post_json("/api/render", r#"{"pipeline": "levoy", "width": 16, "height": 16}"#, 413, Some("too_large")).await;
    let long = format!(r#"{{"width": 16, "height": 16, "background": "{}"}}"#, " ".repeat(100));
    c.post_json("/api/render", &long, 413, Some("too_large")).await;
    c.get(SLICE, "/api/slice?axis=k", 413, Some("too_large")).await;
    // The work budget held by work in flight: no room for a render's or a slice's buffers.
    let s = state_with(Config { max_work_bytes: 4096, ..config() });
    let held = s.work.reserve(4000, "the test's held work", "width").unwrap();
    let mut c = Cases { app: app(s.clone()), out: c.out };
    c.get(RENDER, "/api/render?width=16&height=16", 503, Some("overloaded")).await;
    c.post_json("/api/render", r#"{"width": 16, "height": 16}"#, 503, Some("overloaded")).await;
    c.get(SLICE, "/api/slice", 503, Some("overloaded")).await;
    drop(held);
    // Every download slot and every upload slot held.
    let s = state_with(Config { max_concurrent_downloads: 1, max_concurrent_uploads: 1, ..config() });
    let (download, upload) = (s.downloads.acquire().await.unwrap(), s.uploads.acquire().await.unwrap());
    let mut c = Cases { app: app(s.clone()), out: c.out };
    c.get(DATA, "/api/volumes/head-phantom/data", 503, Some("overloaded")).await;
    let (bytes, _) = nrrd([6, 5, 4]);
    let octets = [("content-type", "application/octet-stream")];
    c.expect(("POST", VOLUMES), "/api/volumes?name=a.nrrd", &octets, Body::from(bytes), (503, Some("overloaded")))
        .await;
    drop((download, upload));
}

/// The cost model refuses a render it predicts past a 50 ms deadline (422).
async fn deadline(out: &mut Vec<Answer>) {
    let s = state_with(Config { render_timeout: Duration::from_millis(50), max_pixels: 2048 * 2048, ..config() });
    let mut c = Cases { app: app(s), out };
    let big = "width=2048&height=2048&reconstruction=catmull-rom&step=0.05&passes=8";
    c.get(RENDER, &format!("/api/render?{big}"), 422, Some("deadline_unreachable")).await;
    let json = r#"{"width": 2048, "height": 2048, "reconstruction": "catmull-rom", "step": 0.05, "passes": 8}"#;
    c.post_json("/api/render", json, 422, Some("deadline_unreachable")).await;
}

/// Request bodies that stall past the pace (408).
async fn slow_bodies(out: &mut Vec<Answer>) {
    let s = state_with(Config { body_grace: Duration::from_millis(50), ..config() });
    let mut c = Cases { app: app(s), out };
    let octets = [("content-type", "application/octet-stream")];
    let stalled = || Body::new(Stalled);
    c.expect(("POST", VOLUMES), "/api/volumes?name=a.nrrd", &octets, stalled(), (408, Some("body_too_slow"))).await;
    let json = [("content-type", "application/json")];
    c.expect(("POST", RENDER), "/api/render", &json, stalled(), (408, Some("body_too_slow"))).await;
}

/// Volumes read from a shared store: too large for this server's budget (413), held back by
/// work in flight on deleted volumes (503), damaged on disk (500).
async fn stored_volumes(out: &mut Vec<Answer>) {
    let tmp = TempDir::new("statuses-large");
    store_holding(&tmp.0, &["big"]);
    let s = replica(&tmp.0, Config { max_volume_bytes: PHANTOM_CHARGE + 1000, ..config() }, Faults::default());
    let mut c = Cases { app: app(s), out };
    c.get(VOLUME, "/api/volumes/big", 413, Some("too_large")).await;
    c.get(DATA, "/api/volumes/big/data", 413, Some("too_large")).await;
    c.get(PRESETS, "/api/presets?volume=big", 413, Some("too_large")).await;

    // A download holds volume `a` after it was deleted: `b` from the store fits only once it ends.
    let tmp = TempDir::new("statuses-busy");
    store_holding(&tmp.0, &["a", "b"]);
    let cfg =
        Config { max_volume_bytes: PHANTOM_CHARGE + CUBE_CHARGE + 1000, delete: DeletePolicy::Anyone, ..config() };
    let s = replica(&tmp.0, cfg, Faults::default());
    let app = app(s.clone());
    let held = app.clone().oneshot(request("GET", "/api/volumes/a/data", &[], Body::empty())).await.unwrap();
    assert_eq!(held.status(), 200);
    assert_eq!(send(&app, request("DELETE", "/api/volumes/a", &[], Body::empty())).await.status, 204);
    let mut c = Cases { app, out: c.out };
    let busy = Some("memory_busy");
    c.get(VOLUME, "/api/volumes/b", 503, busy).await;
    c.get(DATA, "/api/volumes/b/data", 503, busy).await;
    c.get(RENDER, "/api/render?volume=b&width=16&height=16", 503, busy).await;
    c.post_json("/api/render", r#"{"volume": "b", "width": 16, "height": 16}"#, 503, busy).await;
    c.get(PRESETS, "/api/presets?volume=b", 503, busy).await;
    c.get(SLICE, "/api/slice?volume=b", 503, busy).await;
    drop(held);

    // A volume of store version 2 on a store opened read-only (not migrated).
    let tmp = TempDir::new("statuses-v2");
    crate::store_identity::write_v2(&tmp.0, &cube("old", 1), "old");
    let mut c = Cases { app: voxcast_server::app(replica(&tmp.0, config(), Faults::read_only())), out: c.out };
    c.get(VOLUME, "/api/volumes/old", 503, Some("stored_volume_old_version")).await;

    // One damaged volume for each route that reads one (a damaged file is set aside when found).
    let tmp = TempDir::new("statuses-corrupt");
    let ids = ["c-volume", "c-data", "c-render", "c-post", "c-presets", "c-slice"];
    store_holding(&tmp.0, &ids);
    let store = Store::open(&tmp.0, u64::MAX).unwrap();
    for id in ids {
        let key = store.key_of(id).unwrap();
        let path = tmp.0.join("objects").join(format!("{}.vxcv", voxcast_server::hash::hex(key)));
        let mut bytes = std::fs::read(&path).unwrap();
        *bytes.last_mut().unwrap() ^= 1;
        std::fs::write(&path, bytes).unwrap();
    }
    let mut c = Cases { app: voxcast_server::app(replica(&tmp.0, config(), Faults::default())), out: c.out };
    let corrupt = Some("stored_volume_corrupt");
    c.get(VOLUME, "/api/volumes/c-volume", 500, corrupt).await;
    c.get(DATA, "/api/volumes/c-data/data", 500, corrupt).await;
    c.get(RENDER, "/api/render?volume=c-render&width=16&height=16", 500, corrupt).await;
    c.post_json("/api/render", r#"{"volume": "c-post", "width": 16, "height": 16}"#, 500, corrupt).await;
    c.get(PRESETS, "/api/presets?volume=c-presets", 500, corrupt).await;
    c.get(SLICE, "/api/slice?volume=c-slice", 500, corrupt).await;
}

/// Writes to a store that fails: a full disk and a read-only folder (the store's fault seam,
/// 507), and a store whose lock file cannot be opened (an I/O error, 500).
async fn failing_stores(out: &mut Vec<Answer>) {
    let (bytes, _) = nrrd([6, 5, 4]);
    let octets = [("content-type", "application/octet-stream")];
    let tmp = TempDir::new("statuses-full");
    let mut c = Cases { app: app(replica(&tmp.0, config(), Faults::disk_full_after(0))), out };
    let upload = "/api/volumes?name=a.nrrd";
    c.expect(("POST", VOLUMES), upload, &octets, Body::from(bytes.clone()), (507, Some("store_no_space"))).await;
    let tmp = TempDir::new("statuses-ro");
    store_holding(&tmp.0, &["kept"]);
    let cfg = Config { delete: DeletePolicy::Anyone, ..config() };
    let mut c = Cases { app: app(replica(&tmp.0, cfg.clone(), Faults::read_only())), out: c.out };
    c.expect(("DELETE", VOLUME), "/api/volumes/kept", &[], Body::empty(), (507, Some("store_read_only"))).await;
    let tmp = TempDir::new("statuses-io");
    store_holding(&tmp.0, &["kept"]);
    let s = replica(&tmp.0, cfg, Faults::default());
    std::fs::remove_file(tmp.0.join("lock")).unwrap();
    std::fs::create_dir(tmp.0.join("lock")).unwrap();
    let mut c = Cases { app: app(s), out: c.out };
    c.expect(("POST", VOLUMES), upload, &octets, Body::from(bytes), (500, Some("internal"))).await;
    c.expect(("DELETE", VOLUME), "/api/volumes/kept", &[], Body::empty(), (500, Some("internal"))).await;
}

/// DICOMweb searches and retrievals against a small archive served in the test (and a port with
/// nothing on it): every way it fails, held upload slots (503), failing stores (507, 500).
async fn dicomweb(out: &mut Vec<Answer>) {
    use crate::dicomweb::{Archive, GARBLED, HANGS, HUGE, MISSING, SERIES, STUDY, closed_port, serve, slices};
    use voxcast_server::dicomweb::DicomWebSource;
    const SERVERS: &str = "/api/dicomweb";
    const STUDIES: &str = "/api/dicomweb/{server}/studies";
    const SERIES_OF: &str = "/api/dicomweb/{server}/studies/{study}/series";
    const RETRIEVE: &str = "/api/dicomweb/{server}/studies/{study}/series/{series}";
    let instances = crate::dicom::writer::files("slice", &slices()).into_iter().map(|f| f.1).collect();
    let archive = std::sync::Arc::new(Archive { instances, transcodes: true, asked: std::sync::Mutex::default() });
    let root = serve(archive).await;
    let down = format!("http://127.0.0.1:{}/dicom-web", closed_port());
    let sources = vec![DicomWebSource::new(&root, None).unwrap(), DicomWebSource::new(&down, None).unwrap()];
    // The default timeout (120 s) for every request but the ones to the archive that never
    // answers, which go to a service that waits 300 ms: no outcome depends on the machine's speed.
    let cfg = Config { dicomweb: sources, max_body_bytes: 1 << 20, max_concurrent_uploads: 1, ..config() };
    let impatient = app(state_with(Config { dicomweb_timeout: Duration::from_millis(300), ..cfg.clone() }));
    let s = state_with(cfg.clone());
    let mut c = Cases { app: impatient, out };
    c.get(STUDIES, "/api/dicomweb/0/studies?PatientID=hang", 504, Some("dicomweb_timeout")).await;
    c.get(SERIES_OF, &format!("/api/dicomweb/0/studies/{HANGS}/series"), 504, Some("dicomweb_timeout")).await;
    let post = |series: &str, server: &str| format!("/api/dicomweb/{server}/studies/{STUDY}/series/{series}");
    c.expect(("POST", RETRIEVE), &post(HANGS, "0"), &[], Body::empty(), (504, Some("dicomweb_timeout"))).await;
    let mut c = Cases { app: app(s.clone()), out: c.out };
    c.get(SERVERS, "/api/dicomweb", 200, None).await;
    c.get(STUDIES, "/api/dicomweb/0/studies?PatientName=Doe*", 200, None).await;
    c.get(STUDIES, "/api/dicomweb/0/studies?limit=501", 400, Some("invalid_parameter")).await;
    c.get(STUDIES, "/api/dicomweb/9/studies", 404, Some("unknown_dicomweb_server")).await;
    c.get(STUDIES, "/api/dicomweb/0/studies?PatientID=huge", 413, Some("too_large")).await;
    c.get(STUDIES, "/api/dicomweb/1/studies", 502, Some("dicomweb_unreachable")).await;
    c.get(SERIES_OF, &format!("/api/dicomweb/0/studies/{STUDY}/series"), 200, None).await;
    c.get(SERIES_OF, "/api/dicomweb/0/studies/x/series", 400, Some("invalid_parameter")).await;
    c.get(SERIES_OF, &format!("/api/dicomweb/0/studies/{MISSING}/series"), 404, Some("not_found")).await;
    c.get(SERIES_OF, &format!("/api/dicomweb/0/studies/{HUGE}/series"), 413, Some("too_large")).await;
    c.get(SERIES_OF, &format!("/api/dicomweb/1/studies/{STUDY}/series"), 502, Some("dicomweb_unreachable")).await;
    for (uri, status, code) in [
        (post(SERIES, "0"), 201, None),
        (post(SERIES, "0"), 200, None),
        (post("x", "0"), 400, Some("invalid_parameter")),
        (post(MISSING, "0"), 404, Some("not_found")),
        (post(HUGE, "0"), 413, Some("too_large")),
        (post(GARBLED, "0"), 502, Some("dicomweb_refused")),
    ] {
        c.expect(("POST", RETRIEVE), &uri, &[], Body::empty(), (status, code)).await;
    }
    let slot = s.uploads.acquire().await.unwrap();
    c.expect(("POST", RETRIEVE), &post(SERIES, "0"), &[], Body::empty(), (503, Some("overloaded"))).await;
    drop(slot);
    // Stores that fail: a full disk (507), a lock file that cannot be opened (500).
    let tmp = TempDir::new("statuses-dicomweb-full");
    let mut c = Cases { app: app(replica(&tmp.0, cfg.clone(), Faults::disk_full_after(0))), out: c.out };
    c.expect(("POST", RETRIEVE), &post(SERIES, "0"), &[], Body::empty(), (507, Some("store_no_space"))).await;
    let tmp = TempDir::new("statuses-dicomweb-io");
    let s = replica(&tmp.0, cfg, Faults::default());
    std::fs::remove_file(tmp.0.join("lock")).unwrap();
    std::fs::create_dir(tmp.0.join("lock")).unwrap();
    let mut c = Cases { app: app(s), out: c.out };
    c.expect(("POST", RETRIEVE), &post(SERIES, "0"), &[], Body::empty(), (500, Some("internal"))).await;
}

/// A multiscale volume renders with its level headers; once its store went away, a render that
/// needs a box it has not read gets 502.
async fn multiscale(out: &mut Vec<Answer>) {
    let tmp = TempDir::new("statuses-multiscale");
    let (bytes, _) = nrrd([40, 32, 24]);
    std::fs::write(tmp.0.join("v.nrrd"), bytes).unwrap();
    let store = tmp.0.join("v.zarr");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_voxcast"))
        .arg("convert")
        .arg(tmp.0.join("v.nrrd"))
        .arg(&store)
        .args(["--chunk", "8"])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let entry = voxcast_server::load::load_path_within(&store, 40_000).unwrap();
    let s = state_with(config());
    let id = s.volumes.insert(entry).unwrap().entry().id.clone();
    let mut c = Cases { app: app(s), out };
    // Read while the store is there: the level headers.
    c.get(RENDER, &format!("/api/render?volume={id}&width=256&height=256"), 200, None).await;
    c.post_json("/api/render", &format!(r#"{{"volume": "{id}", "width": 200, "height": 200}}"#), 200, None).await;
    std::fs::remove_dir_all(&store).unwrap();
    c.get(RENDER, &format!("/api/render?volume={id}&width=256&height=256&zoom=2"), 502, Some("multiscale_read_failed"))
        .await;
    let json = format!(r#"{{"volume": "{id}", "width": 256, "height": 256, "zoom": 2}}"#);
    c.post_json("/api/render", &json, 502, Some("multiscale_read_failed")).await;
}

/// Every answer of every case.
async fn answers() -> Vec<Answer> {
    let mut out = Vec::new();
    plain(&mut out).await;
    deletion(&mut out).await;
    budgets(&mut out).await;
    deadline(&mut out).await;
    slow_bodies(&mut out).await;
    stored_volumes(&mut out).await;
    failing_stores(&mut out).await;
    dicomweb(&mut out).await;
    multiscale(&mut out).await;
    out
}

/// Every documented (method, path, status).
fn documented(doc: &Value) -> BTreeSet<Triple> {
    let mut out = BTreeSet::new();
    for (method, path) in operations(doc) {
        for status in documented_statuses(operation(doc, &method, &path)) {
            out.insert((method.clone(), path.clone(), status.parse().unwrap()));
        }
    }
    out
}

/// The response headers checked against the document: `X-...`, `ETag`, `Location`,
/// `Retry-After`, lower-case.
fn checked_headers(reply: &Reply) -> BTreeSet<String> {
    reply
        .headers
        .keys()
        .map(|k| k.as_str().to_ascii_lowercase())
        .filter(|k| k.starts_with("x-") || ["etag", "location", "retry-after"].contains(&k.as_str()))
        .collect()
}

/// Where `answers` fall short of `doc`: a documented triple no answer produces, an answer that
/// is not what its case expects (or not documented), an undocumented header on an answer, a
/// documented header no answer of its status carries.
fn problems(doc: &Value, answers: &[Answer]) -> Vec<String> {
    let mut out = Vec::new();
    let documented = documented(doc);
    let mut headers_sent: BTreeMap<Triple, BTreeSet<String>> = BTreeMap::new();
    for a in answers {
        let triple: Triple = (a.method.to_owned(), a.path.to_owned(), a.status);
        let name = format!("{} {} {}", a.method, a.path, a.status);
        let got = a.reply.status.as_u16();
        let code = serde_json::from_slice::<Value>(&a.reply.body)
            .ok()
            .and_then(|j| j["error"]["code"].as_str().map(str::to_owned));
        if got != a.status || code.as_deref() != a.code {
            out.push(format!(
                "{name}: the request was answered {got} {code:?}, not {} {:?}: {}",
                a.status,
                a.code,
                String::from_utf8_lossy(&a.reply.body).chars().take(300).collect::<String>()
            ));
            continue;
        }
        if !documented.contains(&triple) {
            out.push(format!("{name}: a request produces it, the document does not list it"));
            continue;
        }
        let response = deref(doc, &operation(doc, a.method, a.path)["responses"][a.status.to_string()]);
        let listed: BTreeSet<String> =
            response["headers"].as_object().into_iter().flatten().map(|(k, _)| k.to_ascii_lowercase()).collect();
        for h in checked_headers(&a.reply) {
            if !listed.contains(&h) {
                out.push(format!("{name}: the answer has header {h}, which the document does not list"));
            }
        }
        headers_sent.entry(triple).or_default().extend(checked_headers(&a.reply));
    }
    for triple in &documented {
        let Some(sent) = headers_sent.get(triple) else {
            out.push(format!("{} {} {}: documented, but no request produces it", triple.0, triple.1, triple.2));
            continue;
        };
        let response = deref(doc, &operation(doc, &triple.0, &triple.1)["responses"][triple.2.to_string()]);
        for (h, _) in response["headers"].as_object().into_iter().flatten() {
            if !sent.contains(&h.to_ascii_lowercase()) {
                out.push(format!(
                    "{} {} {}: header {h} is documented, no answer carries it",
                    triple.0, triple.1, triple.2
                ));
            }
        }
    }
    out
}

#[tokio::test]
async fn every_documented_status_is_produced_by_a_request() {
    let answers = answers().await;
    let problems = problems(&document(), &answers);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The check on a synthetic document and synthetic answers: what it must report, it reports.
#[test]
fn the_check_reports_missing_wrong_and_undocumented_answers() {
    let doc = serde_json::json!({"paths": {"/healthz": {"get": {"responses": {
        "200": {"headers": {"X-Volume": {}}},
        "414": {"$ref": "#/components/responses/Long"}
    }}}}, "components": {"responses": {"Long": {"description": "`uri_too_long`"}}}});
    let reply = |status: u16, headers: &[&str], code: Option<&str>| Reply {
        status: axum::http::StatusCode::from_u16(status).unwrap(),
        headers: headers
            .iter()
            .map(|h| (axum::http::HeaderName::from_bytes(h.as_bytes()).unwrap(), "v".parse().unwrap()))
            .collect(),
        body: code.map_or_else(Vec::new, |c| format!(r#"{{"error": {{"code": "{c}"}}}}"#).into_bytes()),
    };
    let answer = |status, code, reply| Answer { method: "GET", path: "/healthz", status, code, reply };
    let all = [
        answer(200, None, reply(200, &["x-volume"], None)),
        answer(414, Some("uri_too_long"), reply(414, &[], Some("uri_too_long"))),
    ];
    assert_eq!(problems(&doc, &all), Vec::<String>::new());
    let expect = |answers: Vec<Answer>, says: &str| {
        let found = problems(&doc, &answers);
        assert!(found.iter().any(|p| p.contains(says)), "expected `{says}` in {found:#?}");
    };
    expect(
        vec![answer(200, None, reply(200, &["x-volume"], None))],
        "GET /healthz 414: documented, but no request produces it",
    );
    expect(
        vec![answer(414, Some("uri_too_long"), reply(400, &[], Some("malformed_query")))],
        "answered 400 Some(\"malformed_query\"), not 414",
    );
    expect(vec![answer(503, Some("overloaded"), reply(503, &[], Some("overloaded")))], "the document does not list it");
    expect(
        vec![answer(200, None, reply(200, &["x-volume", "x-extra"], None))],
        "header x-extra, which the document does not list",
    );
    expect(vec![answer(200, None, reply(200, &[], None))], "header X-Volume is documented, no answer carries it");
}

/// Every test request's answer is checked against its route (`common::send`): an answer the
/// route table does not list for the route is an error.
#[test]
fn an_answer_its_route_does_not_list_is_found() {
    use crate::common::answer_of_its_route;
    let reply = |status: u16, code: &str| Reply {
        status: axum::http::StatusCode::from_u16(status).unwrap(),
        headers: axum::http::HeaderMap::new(),
        body: format!(r#"{{"error": {{"code": "{code}"}}}}"#).into_bytes(),
    };
    assert!(answer_of_its_route("GET", "/api/slice", &reply(200, "")).is_ok());
    assert!(answer_of_its_route("HEAD", "/api/volumes/x/data", &reply(304, "")).is_ok());
    assert!(answer_of_its_route("GET", "/api/volumes/x", &reply(503, "memory_busy")).is_ok());
    // Not this route's: a status, a code, a code under another status.
    assert!(answer_of_its_route("DELETE", "/api/volumes/x", &reply(200, "")).is_err());
    assert!(answer_of_its_route("GET", "/api/volumes", &reply(400, "misrouted")).is_err());
    assert!(answer_of_its_route("GET", "/healthz", &reply(503, "overloaded")).is_err());
    assert!(answer_of_its_route("GET", "/api/slice", &reply(400, "too_large")).is_err());
    // No route: not checked.
    assert!(answer_of_its_route("PUT", "/api/slice", &reply(405, "method_not_allowed")).is_ok());
}
