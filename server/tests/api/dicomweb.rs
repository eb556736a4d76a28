//! DICOMweb sources (`--dicomweb`): studies and series searched and a series retrieved through
//! the service, kept like an upload (the same series uploaded as a zip is the same volume), and
//! every way an archive can fail answered with the route's codes. First against a small archive
//! served here (which records what it was asked), then against a real one: Orthanc with its
//! DICOMweb plugin, started as the user on 127.0.0.1.

use crate::common::{config, get, post, send, state_with};
use crate::dicom::writer::{SliceSpec, Study, files, series};
use axum::Router;
use axum::body::Body;
use axum::extract::{Path, RawQuery, State};
use axum::http::{HeaderMap, Request, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get as route_get;
use serde_json::{Value, json};
use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use voxcast_server::Config;
use voxcast_server::dicomweb::DicomWebSource;

pub(crate) const STUDY: &str = "1.2.826.0.1.3680043.8.498.1";
pub(crate) const SERIES: &str = "1.2.826.0.1.3680043.8.498.1.7";
pub(crate) const MISSING: &str = "1.2.9.404";
pub(crate) const HANGS: &str = "1.2.9.1";
pub(crate) const GARBLED: &str = "1.2.9.2";
pub(crate) const HUGE: &str = "1.2.9.3";

pub(crate) fn slices() -> Vec<SliceSpec> {
    let mut s = series(SERIES, 12, 10, 5, -8.0, 2.5, |i, j, k| (i * 37 + j * 11 + k * 90) as i64 - 200);
    for (n, slice) in s.iter_mut().enumerate() {
        slice.description = "head, soft tissue".into();
        slice.series_number = 3;
        slice.instance = n as i64 + 1;
        slice.study = Some(Study {
            uid: STUDY.into(),
            date: "20240131".into(),
            description: "CT head".into(),
            patient_name: "Doe^Jane".into(),
            patient_id: "P-0042".into(),
        });
    }
    s
}

fn zip_of(set: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default();
    for (name, bytes) in set {
        z.start_file(name.as_str(), opts).unwrap();
        z.write_all(bytes).unwrap();
    }
    z.finish().unwrap().into_inner()
}

/// A small archive: one study with one series, and series that fail in each way.
pub(crate) struct Archive {
    pub(crate) instances: Vec<Vec<u8>>,
    /// Whether it answers a request for explicit VR little endian (else 406, as an archive that
    /// does not transcode).
    pub(crate) transcodes: bool,
    /// What it was asked: path and query, `Accept`, `Authorization`.
    pub(crate) asked: Mutex<Vec<(String, String, String)>>,
}

fn multipart(parts: &[Vec<u8>], boundary: &str) -> Vec<u8> {
    let mut out = Vec::new();
    for p in parts {
        out.extend(format!("--{boundary}\r\nContent-Type: application/dicom\r\n\r\n").as_bytes());
        out.extend(p);
        out.extend(b"\r\n");
    }
    out.extend(format!("--{boundary}--\r\n").as_bytes());
    out
}

fn note(a: &Archive, path: &str, query: Option<&str>, headers: &HeaderMap) {
    let h = |n: header::HeaderName| headers.get(n).and_then(|v| v.to_str().ok()).unwrap_or("").to_owned();
    let target = query.map_or_else(|| path.to_owned(), |q| format!("{path}?{q}"));
    a.asked.lock().unwrap().push((target, h(header::ACCEPT), h(header::AUTHORIZATION)));
}

async fn studies(State(a): State<Arc<Archive>>, RawQuery(q): RawQuery, headers: HeaderMap) -> Response {
    note(&a, "/studies", q.as_deref(), &headers);
    let q = q.unwrap_or_default();
    if q.contains("PatientID=hang") {
        return std::future::pending::<Response>().await;
    }
    if q.contains("PatientID=huge") {
        return ([(header::CONTENT_TYPE, "application/dicom+json")], vec![b' '; 17 << 20]).into_response();
    }
    let found = json!([{
        "0020000D": {"vr": "UI", "Value": [STUDY]},
        "00100010": {"vr": "PN", "Value": [{"Alphabetic": "Doe^Jane"}]},
        "00100020": {"vr": "LO", "Value": ["P-0042"]},
        "00080020": {"vr": "DA", "Value": ["20240131"]},
        "00081030": {"vr": "LO", "Value": ["CT head"]},
        "00080061": {"vr": "CS", "Value": ["CT"]},
        "00201206": {"vr": "IS", "Value": [1]},
        "00201208": {"vr": "IS", "Value": [5]}
    }]);
    ([(header::CONTENT_TYPE, "application/dicom+json")], found.to_string()).into_response()
}

async fn study_series(State(a): State<Arc<Archive>>, Path(study): Path<String>, headers: HeaderMap) -> Response {
    note(&a, &format!("/studies/{study}/series"), None, &headers);
    match study.as_str() {
        HANGS => return std::future::pending::<Response>().await,
        HUGE => return ([(header::CONTENT_TYPE, "application/dicom+json")], vec![b' '; 17 << 20]).into_response(),
        MISSING => return (StatusCode::NOT_FOUND, "Unknown resource").into_response(),
        _ => {}
    }
    if study != STUDY {
        return StatusCode::NO_CONTENT.into_response();
    }
    let found = json!([{
        "0020000E": {"vr": "UI", "Value": [SERIES]},
        "00080060": {"vr": "CS", "Value": ["CT"]},
        "0008103E": {"vr": "LO", "Value": ["head, soft tissue"]},
        "00200011": {"vr": "IS", "Value": [3]},
        "00201209": {"vr": "IS", "Value": [5]}
    }]);
    ([(header::CONTENT_TYPE, "application/dicom+json")], found.to_string()).into_response()
}

async fn retrieve(
    State(a): State<Arc<Archive>>,
    Path((study, series)): Path<(String, String)>,
    headers: HeaderMap,
) -> Response {
    note(&a, &format!("/studies/{study}/series/{series}"), None, &headers);
    let accept = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok()).unwrap_or("");
    let related = |body: Vec<u8>| {
        let ct = "multipart/related; type=\"application/dicom\"; boundary=\"bound ary\"";
        ([(header::CONTENT_TYPE, ct)], body).into_response()
    };
    match series.as_str() {
        SERIES if !a.transcodes && accept.contains("transfer-syntax=1.2.840.10008.1.2.1") => {
            (StatusCode::NOT_ACCEPTABLE, "no transcoding here").into_response()
        }
        SERIES => related(multipart(&a.instances, "bound ary")),
        HANGS => std::future::pending::<Response>().await,
        GARBLED => related(b"--bound ary\r\nContent-Type: application/dicom\r\n\r\nDICM and no end".to_vec()),
        HUGE => related(multipart(&[vec![7u8; 3 << 20]], "bound ary")),
        _ => (StatusCode::NOT_FOUND, "Unknown resource").into_response(),
    }
}

/// Serves `archive` on 127.0.0.1 (a port of its own) under `/dicom-web`; its root URL.
pub(crate) async fn serve(archive: Arc<Archive>) -> String {
    let app = Router::new()
        .route("/dicom-web/studies", route_get(studies))
        .route("/dicom-web/studies/{study}/series", route_get(study_series))
        .route("/dicom-web/studies/{study}/series/{series}", route_get(retrieve))
        .with_state(archive);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move { axum::serve(listener, app).await.unwrap() });
    format!("http://{addr}/dicom-web")
}

/// A port nothing listens on (bound, then closed).
pub(crate) fn closed_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// The service with `sources`, a 1 MiB answer limit and the default timeout (120 s): no answer
/// of a working archive comes near it, however loaded the machine.
fn service(sources: Vec<DicomWebSource>) -> Router {
    voxcast_server::app(state_with(Config { dicomweb: sources, max_body_bytes: 1 << 20, ..config() }))
}

/// The service with a 400 ms timeout, for the archive that never answers: only that request is
/// sent to it, so the timeout is the only outcome whatever the machine's load.
fn impatient(sources: Vec<DicomWebSource>) -> Router {
    voxcast_server::app(state_with(Config {
        dicomweb: sources,
        dicomweb_timeout: Duration::from_millis(400),
        ..config()
    }))
}

async fn retrieve_through(app: &Router, server: &str, study: &str, series: &str) -> crate::common::Reply {
    let uri = format!("/api/dicomweb/{server}/studies/{study}/series/{series}");
    send(app, Request::post(uri).body(Body::empty()).unwrap()).await
}

#[tokio::test]
async fn a_series_found_by_search_is_retrieved_and_kept_as_its_upload() {
    let set = files("slice", &slices());
    let archive = Arc::new(Archive {
        instances: set.iter().map(|f| f.1.clone()).collect(),
        transcodes: true,
        asked: Mutex::default(),
    });
    let root = serve(archive.clone()).await;
    let app = service(vec![DicomWebSource::new(&root, Some("Bearer t0ken\n")).unwrap()]);

    let listed = get(&app, "/api/dicomweb").await.json();
    assert_eq!(listed, json!({"servers": [{"id": "0", "url": root, "authorized": true}]}));

    let r = get(&app, "/api/dicomweb/0/studies?PatientName=Doe*&StudyDate=20240101-20241231&limit=20").await;
    assert_eq!(r.status, StatusCode::OK, "{}", String::from_utf8_lossy(&r.body));
    let study = &r.json()["studies"][0];
    assert_eq!(
        (&study["study_uid"], &study["patient_name"], &study["patient_id"], &study["modalities"], &study["instances"]),
        (&json!(STUDY), &json!("Doe Jane"), &json!("P-0042"), &json!(["CT"]), &json!(5))
    );
    let (target, accept, auth) = archive.asked.lock().unwrap()[0].clone();
    assert!(
        target.starts_with("/studies?PatientName=Doe*&StudyDate=20240101-20241231&limit=20&offset=0&includefield="),
        "{target}"
    );
    assert_eq!((accept.as_str(), auth.as_str()), ("application/dicom+json", "Bearer t0ken"));

    let r = get(&app, &format!("/api/dicomweb/0/studies/{STUDY}/series")).await;
    let found = &r.json()["series"][0];
    assert_eq!((&found["series_uid"], &found["modality"], &found["number"]), (&json!(SERIES), &json!("CT"), &json!(3)));
    let none = get(&app, "/api/dicomweb/0/studies/1.2.3.999/series").await;
    assert_eq!((none.status, none.json()["series"].clone()), (StatusCode::OK, json!([])));

    let r = retrieve_through(&app, "0", STUDY, SERIES).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    let kept = r.json();
    assert_eq!(
        (&kept["format"], &kept["modality"], &kept["dims"]),
        (&json!("DICOM"), &json!("ct"), &json!([10, 12, 5]))
    );
    assert!(kept["notes"].to_string().contains("retrieved from the DICOMweb server"), "{}", kept["notes"]);
    assert_eq!(r.header("location"), format!("/api/volumes/{}", kept["id"].as_str().unwrap()));
    let asked = archive.asked.lock().unwrap().last().cloned().unwrap();
    assert!(
        asked.1.contains("transfer-syntax=1.2.840.10008.1.2.1"),
        "asks for explicit little endian first: {}",
        asked.1
    );

    // Again: the same volume. And the same files uploaded as a zip: the same volume too.
    let again = retrieve_through(&app, "0", STUDY, SERIES).await;
    assert_eq!((again.status, &again.json()["id"]), (StatusCode::OK, &kept["id"]));
    let zip = post(&app, "/api/volumes?name=ct.zip", "application/zip", zip_of(&set)).await;
    assert_eq!(
        (zip.status, &zip.json()["id"]),
        (StatusCode::OK, &kept["id"]),
        "{}",
        String::from_utf8_lossy(&zip.body)
    );
    let png = get(&app, &format!("/api/render?volume={}&width=32&height=32", kept["id"].as_str().unwrap())).await;
    assert_eq!(png.status, StatusCode::OK);
}

#[tokio::test]
async fn an_archive_that_does_not_transcode_is_asked_for_what_it_holds() {
    let instances = files("slice", &slices()).into_iter().map(|f| f.1).collect();
    let archive = Arc::new(Archive { instances, transcodes: false, asked: Mutex::default() });
    let app = service(vec![DicomWebSource::new(&serve(archive.clone()).await, None).unwrap()]);
    let r = retrieve_through(&app, "0", STUDY, SERIES).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    assert!(r.json()["notes"].to_string().contains("the archive's own transfer syntax"));
    let asked = archive.asked.lock().unwrap().clone();
    assert_eq!(asked.len(), 2);
    assert!(!asked[1].1.contains("transfer-syntax") && asked[1].2.is_empty(), "{asked:?}");
}

#[tokio::test]
async fn every_failure_of_an_archive_is_a_clear_answer_and_keeps_nothing() {
    let archive = Arc::new(Archive { instances: Vec::new(), transcodes: true, asked: Mutex::default() });
    let root = serve(archive).await;
    let down = format!("http://127.0.0.1:{}/dicom-web", closed_port());
    let sources = vec![DicomWebSource::new(&root, None).unwrap(), DicomWebSource::new(&down, None).unwrap()];
    let (app, cut) = (service(sources.clone()), impatient(sources));
    let before = get(&app, "/api/volumes").await.json()["volumes"].as_array().unwrap().len();
    let error = |r: &crate::common::Reply| (r.status, r.json()["error"]["code"].as_str().unwrap_or("").to_owned());

    let cases: [(&str, &str, StatusCode, &str, &str); 7] = [
        ("0", MISSING, StatusCode::NOT_FOUND, "not_found", "Unknown resource"),
        ("0", HANGS, StatusCode::GATEWAY_TIMEOUT, "dicomweb_timeout", "within 400 ms"),
        ("0", GARBLED, StatusCode::BAD_GATEWAY, "dicomweb_refused", "closing delimiter"),
        ("0", HUGE, StatusCode::PAYLOAD_TOO_LARGE, "too_large", "more than 1048576 bytes"),
        ("1", SERIES, StatusCode::BAD_GATEWAY, "dicomweb_unreachable", "could not be reached"),
        ("2", SERIES, StatusCode::NOT_FOUND, "unknown_dicomweb_server", "ids 0 to 1"),
        ("0", "1.2.x", StatusCode::BAD_REQUEST, "invalid_parameter", "not a DICOM UID"),
    ];
    for (server, series, status, code, says) in cases {
        let r = retrieve_through(if series == HANGS { &cut } else { &app }, server, STUDY, series).await;
        let message = r.json()["error"]["message"].as_str().unwrap_or("").to_owned();
        assert_eq!(error(&r), (status, code.to_owned()), "{server} {series}: {message}");
        assert!(message.contains(says), "{server} {series}: {message}");
    }
    // An empty archive answers a retrieval with no parts.
    let r = retrieve_through(&app, "0", STUDY, SERIES).await;
    assert_eq!(error(&r), (StatusCode::BAD_GATEWAY, "dicomweb_refused".into()));
    for (uri, status, code) in [
        ("/api/dicomweb/0/studies?Patient=x", StatusCode::BAD_REQUEST, "unknown_parameter"),
        ("/api/dicomweb/0/studies?limit=0", StatusCode::BAD_REQUEST, "invalid_parameter"),
        ("/api/dicomweb/1/studies", StatusCode::BAD_GATEWAY, "dicomweb_unreachable"),
        ("/api/dicomweb/x/studies", StatusCode::NOT_FOUND, "unknown_dicomweb_server"),
        ("/api/dicomweb/0/studies/..%2Fx/series", StatusCode::BAD_REQUEST, "invalid_parameter"),
    ] {
        assert_eq!(error(&get(&app, uri).await), (status, code.to_owned()), "{uri}");
    }
    assert_eq!(get(&app, "/api/volumes").await.json()["volumes"].as_array().unwrap().len(), before);
}

/// Orthanc run as the user with a temporary configuration and storage; killed when dropped.
struct Orthanc {
    child: std::process::Child,
    dir: std::path::PathBuf,
    http: u16,
}

impl Drop for Orthanc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

const ORTHANC: &str = "/usr/sbin/Orthanc";
const DICOMWEB_PLUGIN: &str = "/usr/share/orthanc/plugins/libOrthancDicomWeb.so";

/// Orthanc started and answering, or `None` after announcing a skip (a failure under CI).
async fn orthanc(test: &str) -> Option<Orthanc> {
    if !std::path::Path::new(ORTHANC).is_file() || !std::path::Path::new(DICOMWEB_PLUGIN).is_file() {
        assert!(
            std::env::var_os("CI").is_none(),
            "{test}: Orthanc ({ORTHANC}, {DICOMWEB_PLUGIN}) is missing and CI is set: scripts/setup.sh installs it"
        );
        voxcast_tests::announce_skip(&format!(
            "SKIPPED {test}: Orthanc is not installed (scripts/setup.sh installs it)"
        ));
        return None;
    }
    let dir = std::env::temp_dir().join(format!("voxcast-orthanc-{}-{}", std::process::id(), closed_port()));
    std::fs::create_dir_all(&dir).unwrap();
    let (http, dicom) = (closed_port(), closed_port());
    let config = json!({
        "Name": "voxcast-test",
        "StorageDirectory": dir.join("storage"),
        "IndexDirectory": dir.join("index"),
        "HttpPort": http,
        "DicomPort": dicom,
        "RemoteAccessAllowed": false,
        "AuthenticationEnabled": false,
        "Plugins": [DICOMWEB_PLUGIN],
        "DicomWeb": {"Enable": true, "Root": "/dicom-web/"}
    });
    std::fs::write(dir.join("config.json"), config.to_string()).unwrap();
    let log = std::fs::File::create(dir.join("orthanc.log")).unwrap();
    let child = std::process::Command::new(ORTHANC)
        .arg(dir.join("config.json"))
        .stdout(log.try_clone().unwrap())
        .stderr(log)
        .spawn()
        .unwrap();
    let o = Orthanc { child, dir, http };
    // Readiness: it answers /system (a generous bound for a loaded machine; no timing asserted).
    for _ in 0..600 {
        if orthanc_get(o.http, "/system").await.is_some_and(|(s, _)| s == 200) {
            return Some(o);
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!(
        "{test}: Orthanc did not answer within 60 s: {}",
        std::fs::read_to_string(o.dir.join("orthanc.log")).unwrap_or_default()
    );
}

/// A plain HTTP/1.1 request to Orthanc's REST API: status and body.
async fn orthanc_request(port: u16, method: &str, path: &str, body: &[u8]) -> Option<(u16, Vec<u8>)> {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut s = tokio::net::TcpStream::connect(("127.0.0.1", port)).await.ok()?;
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\nContent-Type: application/dicom\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    s.write_all(head.as_bytes()).await.ok()?;
    s.write_all(body).await.ok()?;
    let mut answer = Vec::new();
    s.read_to_end(&mut answer).await.ok()?;
    let text = String::from_utf8_lossy(&answer);
    let status = text.split(' ').nth(1)?.parse().ok()?;
    let at = answer.windows(4).position(|w| w == b"\r\n\r\n")? + 4;
    Some((status, answer[at..].to_vec()))
}

async fn orthanc_get(port: u16, path: &str) -> Option<(u16, Vec<u8>)> {
    orthanc_request(port, "GET", path, &[]).await
}

#[tokio::test]
async fn a_real_orthanc_archive_is_searched_and_its_series_opens_as_its_upload() {
    let test = "dicomweb::a_real_orthanc_archive_is_searched_and_its_series_opens_as_its_upload";
    let Some(orthanc) = orthanc(test).await else { return };
    let set = files("slice", &slices());
    for (name, bytes) in &set {
        let stored = orthanc_request(orthanc.http, "POST", "/instances", bytes).await;
        let (status, body) = stored.unwrap_or_else(|| panic!("{name}: Orthanc did not answer its upload"));
        assert_eq!(status, 200, "{name}: Orthanc refused it: {}", String::from_utf8_lossy(&body));
    }
    let root = format!("http://127.0.0.1:{}/dicom-web", orthanc.http);
    let app = voxcast_server::app(state_with(Config {
        dicomweb: vec![DicomWebSource::new(&root, None).unwrap()],
        ..config()
    }));

    let r = get(&app, "/api/dicomweb/0/studies?PatientID=P-0042").await;
    assert_eq!(r.status, StatusCode::OK, "{}", String::from_utf8_lossy(&r.body));
    let studies = r.json()["studies"].clone();
    assert_eq!(studies.as_array().map(Vec::len), Some(1), "{studies}");
    assert_eq!((&studies[0]["study_uid"], &studies[0]["patient_name"]), (&json!(STUDY), &json!("Doe Jane")));
    assert_eq!((&studies[0]["study_date"], &studies[0]["description"]), (&json!("20240131"), &json!("CT head")));
    assert_eq!(
        (&studies[0]["series"], &studies[0]["instances"], &studies[0]["modalities"]),
        (&json!(1), &json!(5), &json!(["CT"]))
    );
    let nobody = get(&app, "/api/dicomweb/0/studies?PatientID=nobody").await.json();
    assert_eq!(nobody["studies"], json!([]));

    let r = get(&app, &format!("/api/dicomweb/0/studies/{STUDY}/series")).await;
    let series: Value = r.json()["series"].clone();
    assert_eq!((&series[0]["series_uid"], &series[0]["modality"]), (&json!(SERIES), &json!("CT")), "{series}");
    assert_eq!(series[0]["description"], "head, soft tissue");

    let r = retrieve_through(&app, "0", STUDY, SERIES).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    let kept = r.json();
    assert_eq!((&kept["dims"], &kept["modality"]), (&json!([10, 12, 5]), &json!("ct")));
    // The files Orthanc sent are the same voxels as the files it was given.
    let zip = post(&app, "/api/volumes?name=ct.zip", "application/zip", zip_of(&set)).await;
    assert_eq!((zip.status, &zip.json()["id"]), (StatusCode::OK, &kept["id"]));
    let r = retrieve_through(&app, "0", STUDY, "1.2.3.4.5.6").await;
    assert_eq!(r.status, StatusCode::NOT_FOUND, "{}", String::from_utf8_lossy(&r.body));
    drop(orthanc);
}
