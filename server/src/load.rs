//! Volumes from files (`--volume PATH`) and from uploads (`POST /api/volumes`), through the
//! parsers of `voxcast-formats`.
//!
//! # What may be read
//! - A file named on the command line, and the data files its header names (`.nhdr`, `.mhd`,
//!   vtk.js `index.json`), but only inside the header's own folder: every name passes
//!   [`safe_relative_path`] (no absolute paths, no `..`), and the joined path, symlinks resolved,
//!   must still lie inside that folder.
//! - An upload is self-contained: a detached header is refused with a message saying so,
//!   because it cannot bring its data file along (use `.nrrd`, `.mha`, `.nii`, ...).
//!
//! Parsing either succeeds and adds one whole volume, or fails and changes nothing.

use crate::AppState;
use crate::body::{Pace, read_body};
use crate::entry::{Source, VolumeEntry};
use crate::error::AppError;
use crate::volumes::{Inserted, check_renderable};
use axum::body::Body;
use axum::extract::{Query, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use std::path::{Path, PathBuf};
use voxcast_formats::{
    Endian, FormatError, Inflation, Limits, Loaded, NoDataFiles, RawSpec, ScalarType, detect_and_parse_frame,
    parse_raw_with, safe_relative_path,
};

/// Parameters of `POST /api/volumes`.
pub const UPLOAD_PARAMETERS: [&str; 8] =
    ["name", "dims", "type", "endian", "spacing", "header_bytes", "series", "frame"];

/// Reads the volume file at `path` (see the module docs for which data files it may pull in),
/// within the formats crate's default budget.
pub fn load_path(path: &Path) -> anyhow::Result<VolumeEntry> {
    load_path_within(path, usize::MAX)
}

/// [`load_path`] with at most `max_bytes` of voxels, checked from the file's header before
/// anything is inflated or allocated (and never more than the formats crate's default budget).
pub fn load_path_within(path: &Path, max_bytes: usize) -> anyhow::Result<VolumeEntry> {
    load_path_with_bricks(path, max_bytes, DEFAULT_BRICK_BUDGET)
}

/// The brick budget of multiscale volumes when none is given (`--brick-budget-mb`): 1 GiB.
pub const DEFAULT_BRICK_BUDGET: usize = 1 << 30;

/// [`load_path_within`]; a multiscale store whose finest level does not fit `max_bytes` holds the
/// finest level that does, and renders read finer levels' boxes under `brick_budget` bytes
/// ([`crate::pyramid`]; 0: never).
pub fn load_path_with_bricks(path: &Path, max_bytes: usize, brick_budget: usize) -> anyhow::Result<VolumeEntry> {
    let zarr = match path.to_str().and_then(crate::zarr_http::zarr_url) {
        Some((root, level)) => Some((crate::pyramid::PyramidSource::Url(root.clone()), level, root)),
        None => crate::zarr::zarr_dir(path)
            .map(|(dir, level)| (crate::pyramid::PyramidSource::Dir(dir.clone()), level, dir.display().to_string())),
    };
    if let Some((source, level, shown)) = zarr {
        let mut loaded = match &source {
            crate::pyramid::PyramidSource::Url(root) => crate::zarr::load_url(root, level, &budget(max_bytes))?,
            crate::pyramid::PyramidSource::Dir(dir) => crate::zarr::load_dir(dir, level, &budget(max_bytes))?,
        };
        crate::volumes::check_renderable(&loaded.volume).map_err(|e| anyhow::anyhow!("{shown}: {e}"))?;
        let dims = loaded.volume.dims();
        // Not a level asked for, and not the finest: a pyramid to render finer levels from.
        let mut pyramid = None;
        if level.is_none() && brick_budget > 0 {
            let opened = crate::pyramid::Pyramid::open(source, 0, brick_budget)?;
            if let Some(held) = opened.levels.iter().position(|l| l.level.dims == dims).filter(|&h| h > 0) {
                let opened = opened.holding(held, loaded.volume.value_range());
                // The held level maps values as every box does: by the image's range.
                let (lo, hi) = opened.range;
                loaded.volume = loaded.volume.covering_range(lo, hi);
                loaded.notes.push(format!(
                    "multiscale: renders read the level and box their view needs (levels 0 to {}, bricks under {} MiB)",
                    opened.levels.len().saturating_sub(1),
                    brick_budget >> 20
                ));
                pyramid = Some(std::sync::Arc::new(opened));
            }
        }
        let mut entry = entry(loaded, Source::File);
        entry.pyramid = pyramid;
        return Ok(entry);
    }
    if let Some((dir, uid)) = crate::dicom::dicom_dir(path) {
        let loaded = crate::dicom::load_dir(&dir, uid.as_deref(), budget(max_bytes))?;
        return Ok(entry(loaded, Source::File));
    }
    // `FILE#N`: volume N of a 4-D NIfTI file.
    let (path, frame) = match path.to_str().and_then(|t| t.rsplit_once('#')) {
        Some((file, n)) if !path.exists() && Path::new(file).is_file() => {
            let frame = n.parse().map_err(|_| anyhow::anyhow!("{}: `#{n}` is not a frame number", path.display()))?;
            (Path::new(file), frame)
        }
        _ => (path, 0),
    };
    let bytes = std::fs::read(path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    let dir = path
        .parent()
        .map(|p| if p.as_os_str().is_empty() { Path::new(".") } else { p })
        .unwrap_or(Path::new("."))
        .canonicalize()
        .map_err(|e| anyhow::anyhow!("cannot resolve the folder of {}: {e}", path.display()))?;
    let resolve = |name: &str| read_inside(&dir, name);
    let name = path.to_string_lossy();
    let limits = budget(max_bytes);
    let parsed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        detect_and_parse_frame(&name, &bytes, resolve, &limits, frame)
    }));
    let Ok(parsed) = parsed else {
        anyhow::bail!(
            "{}: the parser failed on this file (a parser bug, reported above); the file is refused",
            path.display()
        );
    };
    let loaded = parsed.map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    crate::volumes::check_renderable(&loaded.volume).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(entry(loaded, Source::File))
}

/// The bytes of `name` relative to `dir`, refusing anything that leaves `dir`.
fn read_inside(dir: &Path, name: &str) -> Result<Vec<u8>, String> {
    let rel = safe_relative_path(name)?;
    let joined: PathBuf = dir.join(&rel);
    let real = joined.canonicalize().map_err(|e| format!("{}: {e}", joined.display()))?;
    if !real.starts_with(dir) {
        return Err(format!("`{name}` resolves outside the header's folder {}", dir.display()));
    }
    std::fs::read(&real).map_err(|e| format!("{}: {e}", real.display()))
}

/// Parser limits for at most `max_bytes` of voxels (never above the formats crate's default).
pub(crate) fn budget(max_bytes: usize) -> Limits {
    let default = Limits::default();
    Limits::with_max_bytes(u64::try_from(max_bytes).unwrap_or(u64::MAX).min(default.max_bytes))
}

/// The parsers' limits for one upload of at most `cap` voxel bytes: the room the store has
/// (counting what an insert may evict) and the inflation allowed a request.
pub(crate) fn upload_limits(s: &AppState, cap: usize) -> Limits {
    budget(cap.min(s.volumes.room_with_eviction())).with_inflation(Inflation::new(
        u64::try_from(s.config.max_inflate_bytes).unwrap_or(u64::MAX),
        format!("--max-inflate-mb (now {} MiB)", s.config.max_inflate_bytes >> 20),
    ))
}

pub(crate) fn entry(loaded: Loaded, source: Source) -> VolumeEntry {
    let mut notes = loaded.notes;
    notes.insert(0, format!("stored as {}", loaded.source_type.name()));
    VolumeEntry::new(loaded.name, source, loaded.format.name().to_owned(), loaded.volume, notes)
        .with_modality(loaded.modality)
}

/// The 4xx an unreadable upload gets: 415 for an unknown format, 413 for dims past the voxel
/// limit, 400 for everything malformed, truncated or inconsistent.
pub(crate) fn upload_error(e: &FormatError, name: &str) -> AppError {
    let message = e.to_string();
    let lower = name.to_ascii_lowercase();
    if matches!(e, FormatError::UnknownFormat { .. }) && (lower.ends_with(".raw") || lower.ends_with(".raw.gz")) {
        return AppError::invalid(
            "dims",
            format!(
                "`{name}` is raw voxels without a layout: give it in the query, `dims=X,Y,Z&type=T` (and \
                 optionally `endian`, `spacing`, `header_bytes`), or in the name, like `head_256x256x113_uint16_be.raw`"
            ),
            "dims=X,Y,Z&type=uint8|int8|uint16|int16|uint32|int32|uint64|int64|float32|float64",
        );
    }
    // A frame the file does not hold (or a format that holds one volume) names the parameter.
    if let FormatError::BadField { field, .. } = e {
        if field == "frame" {
            return AppError::invalid("frame", message, "a volume the 4-D NIfTI file holds (0-based)");
        }
    }
    // A raw upload's layout comes from the query: a bad value there names the query parameter.
    if let FormatError::BadField { format: voxcast_formats::Format::Raw, field, .. } = e {
        if let Some(&param) = UPLOAD_PARAMETERS.iter().find(|&&p| p == field) {
            let allowed = match param {
                "spacing" => "three finite numbers of magnitude 1e-6 to 1e6, comma-separated",
                "header_bytes" => "an integer below the body's length",
                _ => "see docs/api.md",
            };
            return AppError::invalid(param, message, allowed);
        }
    }
    match e {
        FormatError::UnknownFormat { .. } => AppError::unsupported_media(
            message,
            "NRRD (.nrrd), NIfTI-1 (.nii, .nii.gz), MetaImage (.mha), legacy VTK (.vtk), NumPy (.npy, .npz), \
             a zipped OME-Zarr store, DICOM (one .dcm, or a .zip of a series), raw (with dims and type); detected by content, then by the \
             `name` extension",
        ),
        FormatError::TooLarge { limit, unit, .. } => {
            AppError::too_large("body", message, format!("at most {limit} {unit}"))
        }
        FormatError::InflationBudget { limit, .. } => AppError::too_large(
            "body",
            message,
            format!("at most {limit} bytes inflated by one request (--max-inflate-mb)"),
        ),
        FormatError::DecompressedTooLarge { limit, .. } => {
            AppError::too_large("body", message, format!("at most {limit} bytes once inflated"))
        }
        FormatError::Resolve { name, .. } | FormatError::UnsafePath { name, .. } => AppError {
            field: Some("body".into()),
            allowed: Some("a self-contained file: .nrrd, .mha, .nii, .nii.gz, .vtk, .npy, .npz, raw".into()),
            ..AppError::bad_request(
                "detached_header",
                format!(
                    "this header names a separate data file `{name}`, which an upload cannot bring along; \
                     upload a self-contained file (an attached .nrrd or .mha) or load it with --volume"
                ),
            )
        },
        _ => AppError { field: Some("body".into()), ..AppError::bad_request("malformed_file", message) },
    }
}

/// `POST /api/volumes[?name=FILE][&dims=X,Y,Z&type=T&endian=little|big&spacing=X,Y,Z&header_bytes=N]`:
/// the body is the file's bytes. Answers 201 with the new volume's description, or 200 with the
/// volume already holding the same content (type, dims, spacing, voxels).
pub async fn upload(State(s): State<AppState>, uri: Uri, headers: HeaderMap, body: Body) -> Result<Response, AppError> {
    counted(&s, upload_inner(&s, &uri, &headers, body).await)
}

/// `result` of an upload (or a retrieved series), counted in the metrics by its outcome.
pub(crate) fn counted(s: &AppState, result: Result<Response, AppError>) -> Result<Response, AppError> {
    s.metrics.upload(match &result {
        Ok(r) if r.status() == StatusCode::OK => "deduplicated",
        Ok(_) => "accepted",
        Err(_) => "rejected",
    });
    result
}

/// `DELETE /api/volumes/{id}`: removes an uploaded or file volume (not an embedded one) when the
/// server allows it ([`crate::DeletePolicy`]); 204.
pub async fn delete_volume(
    State(s): State<AppState>,
    axum::extract::Path(id): axum::extract::Path<String>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    match &s.config.delete {
        crate::DeletePolicy::Disabled => {
            return Err(AppError::forbidden(
                "deletion_disabled",
                "this server does not delete volumes; start it with --allow-delete or --admin-token TOKEN",
            ));
        }
        crate::DeletePolicy::Anyone => {}
        crate::DeletePolicy::Token(token) => {
            let given = headers
                .get(header::AUTHORIZATION)
                .and_then(|v| v.to_str().ok())
                .and_then(|v| v.strip_prefix("Bearer "))
                .unwrap_or("");
            if !same_secret(given.trim().as_bytes(), token.as_bytes()) {
                return Err(AppError::unauthorized(
                    "deleting a volume needs `Authorization: Bearer <admin token>` (the server's --admin-token)",
                ));
            }
        }
    }
    // With a store this writes and syncs a folder: off the async threads.
    let state = s.clone();
    tokio::task::spawn_blocking(move || state.volumes.remove(&id)).await.map_err(AppError::internal)??;
    Ok(StatusCode::NO_CONTENT.into_response())
}

/// Compares without stopping at the first difference.
fn same_secret(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

async fn upload_inner(s: &AppState, uri: &Uri, headers: &HeaderMap, body: Body) -> Result<Response, AppError> {
    let Query(pairs) = Query::<Vec<(String, String)>>::try_from_uri(uri)
        .map_err(|e| AppError::bad_request("malformed_query", format!("the query string is malformed: {e}")))?;
    if let Some((k, _)) = pairs.iter().find(|(k, _)| !UPLOAD_PARAMETERS.contains(&k.as_str())) {
        return Err(AppError::unknown_parameter(k, &UPLOAD_PARAMETERS));
    }
    let get = |k: &str| pairs.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str());
    if let Some(ct) = headers.get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()) {
        if ct.to_ascii_lowercase().starts_with("multipart/") {
            return Err(AppError::unsupported_media(
                "send the file's bytes as the request body, not as multipart/form-data",
                "any Content-Type but multipart; e.g. application/octet-stream",
            ));
        }
    }
    let name = get("name")
        .map(str::to_owned)
        .or_else(|| headers.get("x-file-name").and_then(|v| v.to_str().ok()).map(str::to_owned))
        .unwrap_or_else(|| "upload".to_owned());
    if name.len() > 255 || name.chars().any(char::is_control) {
        return Err(AppError::invalid("name", "the name must be at most 255 printable characters", "a file name"));
    }
    let raw = raw_spec(&get)?;
    let cap = s.config.max_upload_volume_bytes;
    if let Some(spec) = &raw {
        // The declared layout's size, before a byte is read or allocated.
        let declared = spec
            .dims
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .and_then(|n| n.checked_mul(stored_bytes(spec.scalar)));
        let fits = declared.filter(|&n| n <= cap);
        let Some(n) = fits else {
            return Err(AppError::too_large(
                "dims",
                format!(
                    "dims {:?} of {} declare {} bytes of voxels, more than this server's upload limit of {cap} bytes",
                    spec.dims,
                    get("type").unwrap_or(""),
                    declared.map_or("more than 2^64".to_owned(), |n| n.to_string())
                ),
                format!("at most {cap} bytes of voxels"),
            ));
        };
        s.volumes.check_room(n.saturating_add(crate::volumes::ENTRY_OVERHEAD_BYTES))?;
    }
    let _receiving = s.uploads.acquire().await?;
    let bytes = read_body(body, headers, s.config.max_body_bytes, Pace::of(&s.config)).await?;
    if bytes.is_empty() {
        return Err(
            AppError::bad_request("empty_body", "the body is empty: send the volume file's bytes").with_field("body")
        );
    }
    let gzip = bytes.starts_with(&[0x1f, 0x8b]);
    if let Some(spec) = raw.as_ref().filter(|_| !gzip) {
        if spec.header_bytes >= bytes.len() {
            return Err(AppError::invalid(
                "header_bytes",
                format!(
                    "header_bytes = {} skips the whole body of {} bytes: no voxels are left",
                    spec.header_bytes,
                    bytes.len()
                ),
                format!("an integer below the body's length, {}", bytes.len()),
            ));
        }
    }
    let upload_name = name.clone();
    let series = get("series").map(str::to_owned);
    let frame = match get("frame") {
        None => 0,
        Some(f) => f.parse::<usize>().map_err(|_| {
            AppError::invalid(
                "frame",
                format!("frame = {f} is not a volume number"),
                "an integer >= 0 (a 4-D NIfTI's volume)",
            )
        })?,
    };
    if frame > 0 && (raw.is_some() || crate::dicom::is_dicom_zip(&bytes, &name)) {
        return Err(AppError::invalid(
            "frame",
            format!("frame = {frame}: only 4-D NIfTI files hold several volumes"),
            "0, or a NIfTI file",
        ));
    }
    // The parsers check the header's declared size against this before they inflate or allocate.
    // Room counts the stored volumes an insert may evict; inflation is bounded per request.
    let limits = upload_limits(s, cap);
    let refused = AppError::bad_request(
        "malformed_file",
        "the file could not be parsed: the parser failed on it; it was refused",
    )
    .with_field("body");
    let parsed = parse_off_thread(s, "an upload", refused, move || {
        let loaded = match raw {
            Some(spec) => parse_raw_with(&bytes, &spec, &limits).map(|mut l| {
                l.name = stem(&name).to_owned();
                l
            }),
            // A zip of DICOM files (a folder): one series, `series=UID` or the default.
            None if crate::dicom::is_dicom_zip(&bytes, &name) => {
                crate::dicom::parse_zip(&bytes, series.as_deref(), &limits).map(|mut l| {
                    crate::dicom::name_after(&mut l, stem(&name));
                    l
                })
            }
            None => detect_and_parse_frame(&name, &bytes, NoDataFiles, &limits, frame),
        };
        loaded.map(|l| entry(l, Source::Upload))
    })
    .await?;
    let entry = parsed.map_err(|e| upload_error(&e, &upload_name))?;
    keep(s, entry, cap).await
}

/// Runs the parse `f` on a blocking thread in one of the render and parse slots. A parser fault
/// must not become a 500 or take the service down: a panic (a bug) is logged, naming `what`, and
/// answered `refused`.
pub(crate) async fn parse_off_thread<T: Send + 'static>(
    s: &AppState,
    what: &'static str,
    refused: AppError,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, AppError> {
    let slot = s.limiter.acquire().await?;
    let parsed = tokio::task::spawn_blocking(move || {
        let _slot = slot;
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
    })
    .await
    .map_err(AppError::internal)?;
    parsed.map_err(|_| {
        eprintln!("voxcast: a parser panicked on {what} (a bug); it was refused");
        refused
    })
}

/// Keeps a parsed upload (or a series retrieved over DICOMweb): checked against the upload
/// limit `cap` and for rendering, stored (written and synced first with a store) and answered
/// as an upload is: 201 with the new volume, or 200 with the volume already holding the same
/// content, and its `Location`.
pub(crate) async fn keep(s: &AppState, entry: VolumeEntry, cap: usize) -> Result<Response, AppError> {
    let size = entry.volume.byte_size();
    if size > cap {
        return Err(AppError::too_large(
            "body",
            format!("the file holds {size} bytes of voxels, more than this server's upload limit of {cap} bytes"),
            format!("at most {cap} bytes of voxels"),
        ));
    }
    check_renderable(&entry.volume).map_err(|m| {
        AppError::invalid(
            "spacing",
            m,
            "positive spacings within a factor of 1000 of each other, extent representable in f32",
        )
    })?;
    // With a store the volume is written and synced before it is served: off the async threads.
    let state = s.clone();
    let inserted =
        tokio::task::spawn_blocking(move || state.volumes.insert(entry)).await.map_err(AppError::internal)??;
    let status = if matches!(inserted, Inserted::New(_)) { StatusCode::CREATED } else { StatusCode::OK };
    let entry = inserted.entry();
    let location = format!("/api/volumes/{}", entry.id);
    let mut response = (status, axum::Json(entry.info())).into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        response.headers_mut().insert(header::LOCATION, v);
    }
    Ok(response)
}

/// Bytes per voxel the service keeps for a stored type (see `voxcast_formats`' conversions:
/// 8-bit types stay u8, 16-bit u16, wider ones f32).
fn stored_bytes(t: ScalarType) -> usize {
    match t.size() {
        1 => 1,
        2 => 2,
        _ => 4,
    }
}

fn stem(name: &str) -> &str {
    let base = name.rsplit(['/', '\\']).next().unwrap_or(name);
    base.split('.').next().filter(|s| !s.is_empty()).unwrap_or("upload")
}

/// A raw layout from `dims`, `type`, `endian`, `spacing`, `header_bytes`; `None` without `dims`.
fn raw_spec<'a>(get: &impl Fn(&str) -> Option<&'a str>) -> Result<Option<RawSpec>, AppError> {
    let Some(dims) = get("dims") else {
        if let Some(k) = ["type", "endian", "spacing", "header_bytes"].into_iter().find(|k| get(k).is_some()) {
            return Err(AppError::invalid(
                k,
                format!("`{k}` describes a raw upload, which also needs `dims`"),
                "dims=X,Y,Z",
            ));
        }
        return Ok(None);
    };
    let parse_list = |field: &str, s: &str| -> Result<Vec<f64>, AppError> {
        s.split(',')
            .map(|p| p.trim().parse::<f64>())
            .collect::<Result<Vec<_>, _>>()
            .ok()
            .filter(|v| v.len() == 3 && v.iter().all(|x| x.is_finite() && *x > 0.0))
            .ok_or_else(|| AppError::invalid(field, format!("{field} = `{s}` is not three positive numbers"), "X,Y,Z"))
    };
    let d = parse_list("dims", dims)?;
    if d.iter().any(|x| x.fract() != 0.0 || *x > 1e9) {
        return Err(AppError::invalid("dims", format!("dims = `{dims}` must be whole numbers"), "X,Y,Z integers >= 1"));
    }
    let type_names = "uint8, int8, uint16, int16, uint32, int32, uint64, int64, float32, float64";
    let scalar = get("type")
        .ok_or_else(|| AppError::invalid("type", "a raw upload needs `type`", type_names))
        .and_then(|t| {
            ScalarType::from_name(t)
                .ok_or_else(|| AppError::invalid("type", format!("unknown voxel type `{t}`"), type_names))
        })?;
    let mut spec = RawSpec::new([d[0] as usize, d[1] as usize, d[2] as usize], scalar);
    spec.endian = match get("endian").map(str::to_ascii_lowercase).as_deref() {
        None | Some("little" | "le") => Endian::Little,
        Some("big" | "be") => Endian::Big,
        Some(other) => return Err(AppError::invalid("endian", format!("unknown byte order `{other}`"), "little, big")),
    };
    if let Some(sp) = get("spacing") {
        let v = parse_list("spacing", sp)?;
        spec.spacing = [v[0] as f32, v[1] as f32, v[2] as f32];
    }
    if let Some(h) = get("header_bytes") {
        spec.header_bytes = h.trim().parse().map_err(|_| {
            AppError::invalid("header_bytes", format!("header_bytes = `{h}` is not a whole number"), "an integer >= 0")
        })?;
    }
    Ok(Some(spec))
}
