//! DICOMweb sources (`--dicomweb URL`): the viewer searches an archive (a PACS) for studies and
//! series through the service (QIDO-RS), and a series it picks is retrieved (WADO-RS), read as a
//! DICOM series and kept like an upload: deduplicated by content, written to the store when the
//! service has one.
//!
//! Plain HTTP/1.1 only (`http://`): the service reaches the archive it was started with, every
//! request bounded in time ([`crate::Config::dicomweb_timeout`]) and in bytes (a search
//! [`MAX_SEARCH_BYTES`], a series the upload limit), with an `Authorization` header read from a
//! file when one is given. The archive's errors are the service's 502 (`dicomweb_refused`,
//! `dicomweb_unreachable`) or 504 (`dicomweb_timeout`), naming the archive and what it said.

use crate::AppState;
use crate::dicom_json::{self, SERIES_FIELDS, STUDY_FIELDS, is_uid};
pub use crate::dicomweb_source::DicomWebSource;
use crate::entry::Source;
use crate::error::AppError;
use crate::multipart;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::{Request, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use http_body_util::{BodyExt, Empty};
use hyper_util::client::legacy::Client;
use hyper_util::rt::TokioExecutor;
use serde_json::{Value, json};
use voxcast_formats::{MAX_ZIP_ENTRIES, parse_dicom_series_with};

/// Largest answer of a search, bytes.
pub const MAX_SEARCH_BYTES: usize = 16 << 20;
/// Studies a search answers by default, and at most.
pub const DEFAULT_LIMIT: u32 = 100;
pub const MAX_LIMIT: u32 = 500;
/// The QIDO-RS study attributes a search may match (wildcards `*` and `?` and date ranges
/// `YYYYMMDD-YYYYMMDD` as the archive supports them), then `limit` and `offset`.
pub const SEARCH_PARAMETERS: [&str; 8] = [
    "PatientName",
    "PatientID",
    "StudyDate",
    "AccessionNumber",
    "StudyDescription",
    "ModalitiesInStudy",
    "limit",
    "offset",
];
/// Longest value of a matching attribute.
const MAX_MATCH_CHARS: usize = 64;

/// What the archive answered: its status, media type and body.
struct Answer {
    status: StatusCode,
    content_type: String,
    body: Bytes,
}

/// `GET root + path` with `accept`, at most `max_bytes` of body, within the configured timeout.
async fn get(
    s: &AppState,
    src: &DicomWebSource,
    path: &str,
    accept: &str,
    max_bytes: usize,
) -> Result<Answer, AppError> {
    let url = format!("{}{path}", src.root);
    let mut request = Request::get(url.as_str()).header(header::ACCEPT, accept);
    if let Some(a) = src.authorization() {
        request = request.header(header::AUTHORIZATION, a.clone());
    }
    let request = request
        .body(Empty::<Bytes>::new())
        .map_err(|e| AppError::bad_request("invalid_parameter", format!("cannot ask {url}: {e}")))?;
    let client = Client::builder(TokioExecutor::new()).build_http::<Empty<Bytes>>();
    let limit = s.config.dicomweb_timeout;
    let exchange = async {
        let response = client.request(request).await.map_err(|e| unreachable(src, &e))?;
        let status = response.status();
        let content_type =
            response.headers().get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()).unwrap_or("").to_owned();
        if let Some(n) =
            response.headers().get(header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()?.parse::<u64>().ok())
        {
            if n > max_bytes as u64 {
                return Err(too_large(src, max_bytes));
            }
        }
        let mut body = response.into_body();
        let mut bytes = Vec::new();
        while let Some(frame) = body.frame().await {
            let frame = frame.map_err(|e| unreachable(src, &e))?;
            if let Ok(data) = frame.into_data() {
                if bytes.len() + data.len() > max_bytes {
                    return Err(too_large(src, max_bytes));
                }
                bytes.extend_from_slice(&data);
            }
        }
        Ok(Answer { status, content_type, body: Bytes::from(bytes) })
    };
    match tokio::time::timeout(limit, exchange).await {
        Ok(answer) => answer,
        Err(_) => Err(AppError::new_status(
            StatusCode::GATEWAY_TIMEOUT,
            "dicomweb_timeout",
            format!(
                "the DICOMweb server {} did not answer within {} ms (--dicomweb-timeout-ms)",
                src.root,
                limit.as_millis()
            ),
        )),
    }
}

fn unreachable(src: &DicomWebSource, e: &dyn std::error::Error) -> AppError {
    let mut why = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        why = format!("{why}: {c}");
        cause = c.source();
    }
    AppError::new_status(
        StatusCode::BAD_GATEWAY,
        "dicomweb_unreachable",
        format!("the DICOMweb server {} could not be reached: {why}", src.root),
    )
}

fn too_large(src: &DicomWebSource, max_bytes: usize) -> AppError {
    AppError::too_large(
        "series",
        format!("the answer of the DICOMweb server {} is more than {max_bytes} bytes", src.root),
        format!("at most {max_bytes} bytes (a series: --max-body-mb)"),
    )
}

/// The archive's error status as the service's: 404 stays 404 (`not_found`), anything else 502.
fn refused(src: &DicomWebSource, what: &str, a: &Answer) -> AppError {
    let said: String = String::from_utf8_lossy(&a.body).chars().filter(|c| !c.is_control()).take(200).collect();
    let message = format!(
        "the DICOMweb server {} answered {} to {what}{}",
        src.root,
        a.status,
        if said.is_empty() { String::new() } else { format!(": {said}") }
    );
    if a.status == StatusCode::NOT_FOUND {
        AppError::not_found("not_found", message)
    } else {
        AppError::new_status(StatusCode::BAD_GATEWAY, "dicomweb_refused", message)
    }
}

fn source<'a>(s: &'a AppState, id: &str) -> Result<&'a DicomWebSource, AppError> {
    let n = s.config.dicomweb.len();
    id.parse::<usize>().ok().and_then(|i| s.config.dicomweb.get(i)).ok_or_else(|| {
        AppError::not_found(
            "unknown_dicomweb_server",
            if n == 0 {
                format!("no DICOMweb server `{id}`: this service has none (start it with --dicomweb URL)")
            } else {
                format!("no DICOMweb server `{id}`: this service has {n} (ids 0 to {}; `GET /api/dicomweb`)", n - 1)
            },
        )
    })
}

fn check_uid(field: &str, uid: &str) -> Result<(), AppError> {
    if is_uid(uid) {
        Ok(())
    } else {
        Err(AppError::invalid(field, format!("`{uid}` is not a DICOM UID"), "digits and dots, at most 64 characters"))
    }
}

/// A search answer: JSON, or no content (an empty result).
fn json_of(src: &DicomWebSource, what: &str, a: &Answer) -> Result<Value, AppError> {
    if a.status == StatusCode::NO_CONTENT || a.body.is_empty() {
        return Ok(Value::Array(Vec::new()));
    }
    if !a.status.is_success() {
        return Err(refused(src, what, a));
    }
    serde_json::from_slice(&a.body).map_err(|e| {
        AppError::new_status(
            StatusCode::BAD_GATEWAY,
            "dicomweb_refused",
            format!("the DICOMweb server {} answered {what} with JSON that does not parse: {e}", src.root),
        )
    })
}

fn bad_answer(src: &DicomWebSource, why: &str) -> AppError {
    AppError::new_status(
        StatusCode::BAD_GATEWAY,
        "dicomweb_refused",
        format!("the DICOMweb server {}: {why}", src.root),
    )
}

/// `GET /api/dicomweb`: the archives this service was started with (`--dicomweb`), by id.
pub async fn servers(State(s): State<AppState>) -> Response {
    let list: Vec<Value> = s
        .config
        .dicomweb
        .iter()
        .enumerate()
        .map(|(i, d)| json!({"id": i.to_string(), "url": d.root, "authorized": d.authorized()}))
        .collect();
    axum::Json(json!({ "servers": list })).into_response()
}

/// `GET /api/dicomweb/{server}/studies?PatientName=...&limit=&offset=`: the studies matching the
/// given attributes, newest request first as the archive orders them.
pub async fn studies(State(s): State<AppState>, Path(server): Path<String>, uri: Uri) -> Result<Response, AppError> {
    let Query(pairs) = Query::<Vec<(String, String)>>::try_from_uri(&uri)
        .map_err(|e| AppError::bad_request("malformed_query", format!("the query string is malformed: {e}")))?;
    let mut query: Vec<(String, String)> = Vec::new();
    let (mut limit, mut offset) = (DEFAULT_LIMIT, 0u32);
    for (k, v) in &pairs {
        match k.as_str() {
            "limit" => {
                limit = v.parse().ok().filter(|n| (1..=MAX_LIMIT).contains(n)).ok_or_else(|| {
                    AppError::invalid(
                        "limit",
                        format!("limit = `{v}` is not a whole number from 1 to {MAX_LIMIT}"),
                        format!("1..={MAX_LIMIT}"),
                    )
                })?;
            }
            "offset" => {
                offset = v.parse().ok().filter(|n| *n <= 1_000_000).ok_or_else(|| {
                    AppError::invalid(
                        "offset",
                        format!("offset = `{v}` is not a whole number up to 1000000"),
                        "0..=1000000",
                    )
                })?;
            }
            name if SEARCH_PARAMETERS.contains(&name) => {
                if v.chars().count() > MAX_MATCH_CHARS || v.chars().any(char::is_control) {
                    return Err(AppError::invalid(
                        name,
                        format!("{name} must be at most {MAX_MATCH_CHARS} printable characters"),
                        "text, `*` and `?` as wildcards",
                    ));
                }
                if !v.is_empty() {
                    query.push((k.clone(), v.clone()));
                }
            }
            other => return Err(AppError::unknown_parameter(other, &SEARCH_PARAMETERS)),
        }
    }
    let src = source(&s, &server)?;
    query.push(("limit".into(), limit.to_string()));
    query.push(("offset".into(), offset.to_string()));
    // One `includefield` a tag: archives differ on comma-separated lists (Orthanc 1.10 reads one).
    query.extend(STUDY_FIELDS.split(',').map(|t| ("includefield".to_owned(), t.to_owned())));
    let q = serde_urlencoded::to_string(&query).map_err(AppError::internal)?;
    let answer = get(&s, src, &format!("/studies?{q}"), "application/dicom+json", MAX_SEARCH_BYTES).await?;
    let found = dicom_json::studies(&json_of(src, "the study search", &answer)?).map_err(|e| bad_answer(src, &e))?;
    Ok(axum::Json(json!({ "server": server, "limit": limit, "offset": offset, "studies": found })).into_response())
}

/// `GET /api/dicomweb/{server}/studies/{study}/series`: the study's series, by series number.
pub async fn series(
    State(s): State<AppState>,
    Path((server, study)): Path<(String, String)>,
) -> Result<Response, AppError> {
    let src = source(&s, &server)?;
    check_uid("study", &study)?;
    let fields: Vec<String> = SERIES_FIELDS.split(',').map(|t| format!("includefield={t}")).collect();
    let path = format!("/studies/{study}/series?{}", fields.join("&"));
    let answer = get(&s, src, &path, "application/dicom+json", MAX_SEARCH_BYTES).await?;
    let found = dicom_json::series(&json_of(src, &format!("the series search of study {study}"), &answer)?)
        .map_err(|e| bad_answer(src, &e))?;
    Ok(axum::Json(json!({ "server": server, "study": study, "series": found })).into_response())
}

/// The media types a series is asked in: explicit VR little endian first (every archive can
/// give it, and the reader needs no codec), then whatever the archive stores.
pub const ACCEPT_UNCOMPRESSED: &str =
    "multipart/related; type=\"application/dicom\"; transfer-syntax=1.2.840.10008.1.2.1";
pub const ACCEPT_ANY: &str = "multipart/related; type=\"application/dicom\"";

/// `POST /api/dicomweb/{server}/studies/{study}/series/{series}`: retrieves the series, reads it
/// and keeps it as an upload is kept (201 new, 200 already held; `Location`).
pub async fn retrieve(
    State(s): State<AppState>,
    Path((server, study, series)): Path<(String, String, String)>,
) -> Result<Response, AppError> {
    let src = source(&s, &server)?.clone();
    check_uid("study", &study)?;
    check_uid("series", &series)?;
    // A retrieval holds up to the upload limit in memory, as an upload does: same slots.
    let _receiving = s.uploads.acquire().await?;
    let path = format!("/studies/{study}/series/{series}");
    let what = format!("the retrieval of series {series}");
    let max = s.config.max_body_bytes;
    let mut answer = get(&s, &src, &path, ACCEPT_UNCOMPRESSED, max).await?;
    let mut asked = "explicit VR little endian";
    // An archive that does not transcode answers 406 (or 400) to a transfer syntax it does not hold.
    if matches!(answer.status, StatusCode::NOT_ACCEPTABLE | StatusCode::BAD_REQUEST) {
        answer = get(&s, &src, &path, ACCEPT_ANY, max).await?;
        asked = "the archive's own transfer syntax";
    }
    if !answer.status.is_success() {
        return Err(refused(&src, &what, &answer));
    }
    let boundary = multipart::boundary(&answer.content_type).map_err(|e| bad_answer(&src, &e))?;
    let cap = s.config.max_upload_volume_bytes;
    let limits = crate::load::upload_limits(&s, cap);
    let root = src.root.clone();
    let (uid, study_uid) = (series.clone(), study.clone());
    let refused =
        AppError::bad_request("malformed_file", "the retrieved series could not be parsed: the reader failed on it");
    let entry = crate::load::parse_off_thread(&s, "a retrieved DICOMweb series", refused, move || {
            let parts = multipart::split(&answer.body, &boundary, MAX_ZIP_ENTRIES).map_err(|e| bad_answer(&src, &e))?;
            if parts.is_empty() {
                return Err(bad_answer(&src, &format!("series {uid} came back with no instances")));
            }
            let files: Vec<(String, &[u8])> =
                parts.iter().enumerate().map(|(i, p)| (format!("instance-{i:05}.dcm"), p.body)).collect();
            let mut loaded = parse_dicom_series_with(&files, Some(&uid), &limits).map_err(|e| {
                // Past a size limit: 413 as for an upload; otherwise what the reader says.
                let as_upload = crate::load::upload_error(&e, "series.dcm");
                if as_upload.status == StatusCode::PAYLOAD_TOO_LARGE {
                    as_upload
                } else {
                    AppError::bad_request("malformed_file", format!("the retrieved series {uid} does not read as one volume: {e}"))
                }
            })?;
            loaded.notes.push(format!(
                "retrieved from the DICOMweb server {root} (study {study_uid}, series {uid}): {} instances, asked in {asked}",
                parts.len()
            ));
            if loaded.name.is_empty() {
                loaded.name = format!("series {uid}");
            }
            Ok(crate::load::entry(loaded, Source::Upload))
    })
    .await??;
    crate::load::counted(&s, crate::load::keep(&s, entry, cap).await)
}
