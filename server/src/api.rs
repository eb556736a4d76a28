//! The router and its handlers.

use crate::body::{Pace, read_body};
use crate::error::AppError;
use crate::fair::{CancelOnDrop, CancelReason};
use crate::metrics::Gauges;
use crate::render::{Rendered, etag, render_png};
use crate::routes::{Handler, LIST_PARAMETERS, PRESET_PARAMETERS, ROUTES, Route};
use crate::volumes::VolumeStream;
use crate::{AppState, OPENAPI_JSON, page};
use axum::Router;
use axum::body::Body;
use axum::extract::{MatchedPath, Path, Query, Request, State};
use axum::http::{HeaderMap, HeaderName, HeaderValue, StatusCode, Uri, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{MethodRouter, on};
use serde_json::json;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};
use voxcast_core::presets::NamedPreset;
use voxcast_core::{Interrupt, RenderStats};
use voxcast_formats::vxcv::MEDIA_TYPE;
use voxcast_request::{Fields, RenderRequest};

/// The whole service: `/api/...`, `/healthz`, `/metrics`, and `/` (the web viewer's files from
/// [`crate::Config::web_dir`], or a placeholder page listing the volumes when that folder is
/// absent), routed by [`ROUTES`]. Every response is counted in the metrics.
pub fn app(state: AppState) -> Router {
    let web_dir = state.config.web_dir.clone().filter(|d| d.join("index.html").is_file());
    let (mut api, mut router) = (Router::new(), Router::new());
    for route in &ROUTES {
        // With a built viewer its files answer `/` (the fallback service below).
        if route.handler == Handler::Index && web_dir.is_some() {
            continue;
        }
        let mut method_router = handler(route);
        if route.hint_in_uri {
            // A balancer's routing hint must match the volume the path or query names.
            method_router = method_router.route_layer(middleware::from_fn(crate::route::check_uri));
        }
        match route.path.strip_prefix("/api") {
            Some(path) => api = api.route(path, method_router),
            None => router = router.route(route.path, method_router),
        }
    }
    let api = api.fallback(api_not_found).method_not_allowed_fallback(method_not_allowed);
    let router = router.nest("/api", api).method_not_allowed_fallback(method_not_allowed);
    let router = match web_dir {
        Some(dir) => router.fallback_service(
            tower_http::services::ServeDir::new(dir)
                .append_index_html_on_directories(true)
                .fallback(axum::handler::HandlerWithoutStateExt::into_service(not_found)),
        ),
        None => router.fallback(not_found),
    };
    router
        .layer(middleware::from_fn_with_state(state.clone(), track))
        .layer(middleware::from_fn(request_limits))
        .layer(middleware::from_fn(crate::isolation::isolate))
        .layer(tower_http::catch_panic::CatchPanicLayer::custom(|_| {
            AppError::internal("a handler panicked").into_response()
        }))
        .with_state(state)
}

/// The handler of `route`, on its method.
fn handler(route: &Route) -> MethodRouter<AppState> {
    let m = route.method.filter();
    match route.handler {
        Handler::ListVolumes => on(m, list_volumes),
        Handler::Upload => on(m, crate::load::upload),
        Handler::Volume => on(m, get_volume),
        Handler::DeleteVolume => on(m, crate::load::delete_volume),
        Handler::VolumeData => on(m, volume_data),
        Handler::RenderGet => on(m, render_get),
        Handler::RenderPost => on(m, render_post),
        Handler::Presets => on(m, presets),
        Handler::Slice => on(m, slice_get),
        Handler::OpenApi => on(m, openapi),
        Handler::Healthz => on(m, healthz),
        Handler::Metrics => on(m, metrics),
        Handler::DicomWebServers => on(m, crate::dicomweb::servers),
        Handler::DicomWebStudies => on(m, crate::dicomweb::studies),
        Handler::DicomWebSeries => on(m, crate::dicomweb::series),
        Handler::DicomWebRetrieve => on(m, crate::dicomweb::retrieve),
        Handler::Index => on(m, page::index),
    }
}

/// Longest request target (path and query) answered; longer gets a JSON 414.
pub const MAX_URI_BYTES: usize = 8 << 10;
/// Largest total of header names and values; more gets a JSON 431.
pub const MAX_HEADER_BYTES: usize = 16 << 10;
/// Most header lines; more gets a JSON 431.
pub const MAX_HEADERS: usize = 100;

/// 414 and 431 as this API's JSON errors. hyper's own limits (a 256 KiB request head,
/// [`MAX_HEADERS`] x 2 lines, 64 KiB targets) lie above these, so requests between the two get a
/// JSON answer; only heads past hyper's limits get its bare status line.
async fn request_limits(req: Request, next: Next) -> Response {
    let target = req.uri().path_and_query().map_or(0, |p| p.as_str().len());
    if target > MAX_URI_BYTES {
        return AppError {
            field: Some("uri".into()),
            allowed: Some(format!("at most {MAX_URI_BYTES} bytes of path and query")),
            ..AppError::new_status(
                StatusCode::URI_TOO_LONG,
                "uri_too_long",
                format!("the request target is {target} bytes, more than this server's limit of {MAX_URI_BYTES}"),
            )
        }
        .into_response();
    }
    let headers = req.headers();
    let bytes: usize = headers.iter().map(|(k, v)| k.as_str().len() + v.len()).sum();
    if headers.len() > MAX_HEADERS || bytes > MAX_HEADER_BYTES {
        return AppError {
            field: Some("headers".into()),
            allowed: Some(format!("at most {MAX_HEADERS} headers and {MAX_HEADER_BYTES} bytes of names and values")),
            ..AppError::new_status(
                StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE,
                "headers_too_large",
                format!(
                    "the request has {} headers of {bytes} bytes, more than this server's limits of {MAX_HEADERS} \
                     headers and {MAX_HEADER_BYTES} bytes",
                    headers.len()
                ),
            )
        }
        .into_response();
    }
    next.run(req).await
}

/// Counts every response by route pattern, method and status.
async fn track(State(s): State<AppState>, req: Request, next: Next) -> Response {
    let route = req.extensions().get::<MatchedPath>().map_or_else(
        || if req.uri().path().starts_with("/api/") { "/api/*unmatched" } else { "/*static" }.to_owned(),
        |p| p.as_str().to_owned(),
    );
    let method = req.method().clone();
    let response = next.run(req).await;
    s.metrics.request(&route, method.as_str(), response.status().as_u16());
    response
}

async fn api_not_found(req: Request) -> AppError {
    AppError::not_found("no_such_endpoint", format!("no endpoint {} {}", req.method(), req.uri().path()))
        .with_field("path")
}

async fn not_found() -> AppError {
    AppError::not_found("not_found", "not found")
}

async fn method_not_allowed() -> AppError {
    AppError::method_not_allowed()
}

async fn healthz(State(s): State<AppState>) -> Response {
    let body = json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "volumes": s.volumes.list().len(),
        "uptime_seconds": s.started.elapsed().as_secs_f64(),
        "store": s.volumes.store().map(crate::store::Store::health),
    });
    axum::Json(body).into_response()
}

async fn metrics(State(s): State<AppState>) -> Response {
    let g = Gauges {
        renders_running: s.limiter.running() + s.cheap.running(),
        renders_waiting: s.limiter.waiting() + s.cheap.waiting(),
        render_slots: s.limiter.max_running(),
        volumes: s.volumes.list().len(),
        volume_bytes: s.volumes.bytes(),
        volume_cache_bytes: s.volumes.cached_bytes(),
        cache: s.cache.stats(),
        uptime_seconds: s.started.elapsed().as_secs_f64(),
    };
    let mut text = s.metrics.render_text(&g);
    if s.volumes.store().is_some() {
        // A folder listing: off the async threads.
        let state = s.clone();
        let lines = tokio::task::spawn_blocking(move || state.volumes.store().map(crate::store::metrics_text));
        text.push_str(&lines.await.ok().flatten().unwrap_or_default());
    }
    ([(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], text).into_response()
}

async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], OPENAPI_JSON).into_response()
}

/// Largest `limit` of a page of `GET /api/volumes`.
pub const MAX_PAGE: usize = 1000;

/// `GET /api/volumes?limit=N&after=ID`: a page in order of id, with `next` (the `after` of the
/// following page, null on the last); without `limit` or `after`, every volume as before.
async fn list_volumes(State(s): State<AppState>, uri: Uri) -> Result<Response, AppError> {
    let Query(pairs) = Query::<Vec<(String, String)>>::try_from_uri(&uri)
        .map_err(|e| AppError::bad_request("malformed_query", format!("the query string is malformed: {e}")))?;
    let (mut limit, mut after) = (None, None);
    for (k, v) in pairs {
        match k.as_str() {
            "limit" if limit.is_none() => {
                let n = v.trim().parse::<usize>().ok().filter(|n| (1..=MAX_PAGE).contains(n)).ok_or_else(|| {
                    AppError::invalid(
                        "limit",
                        format!("limit = `{v}` is not a whole number from 1 to {MAX_PAGE}"),
                        format!("1..{MAX_PAGE}"),
                    )
                })?;
                limit = Some(n);
            }
            "after" if after.is_none() => {
                if v.is_empty() || v.len() > 64 || !v.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
                    return Err(AppError::invalid(
                        "after",
                        format!("after = `{}` is not a volume id (the `next` of the page before)", v.escape_debug()),
                        "a volume id: letters, digits and dashes, at most 64",
                    ));
                }
                after = Some(v);
            }
            "limit" | "after" => {
                return Err(AppError::invalid(&k, format!("`{k}` is given more than once"), "one value"));
            }
            other => return Err(AppError::unknown_parameter(other, &LIST_PARAMETERS)),
        }
    }
    if limit.is_none() && after.is_none() {
        return Ok(list_all(s).await);
    }
    let limit = limit.unwrap_or(100);
    let state = s.clone();
    let (page, next) = tokio::task::spawn_blocking(move || state.volumes.page(after.as_deref(), limit))
        .await
        .map_err(AppError::internal)?;
    let infos: Vec<serde_json::Value> = page
        .iter()
        .map(|item| match item {
            crate::volumes::Listed::Held(e) => serde_json::to_value(e.info()).unwrap_or_default(),
            crate::volumes::Listed::Stored(id, m) => m.info(id, &m.source()),
        })
        .collect();
    Ok(axum::Json(json!({ "volumes": infos, "next": next })).into_response())
}

async fn list_all(s: AppState) -> Response {
    // With a store: also the volumes other replicas stored (from their headers, voxels unread).
    let state = s.clone();
    let stored = tokio::task::spawn_blocking(move || {
        state.volumes.sweep();
        state.volumes.stored_only()
    })
    .await
    .unwrap_or_default();
    let list = s.volumes.list();
    let sources: Vec<_> = stored.iter().map(|(_, m)| m.source()).collect();
    let mut infos: Vec<serde_json::Value> =
        list.iter().map(|e| serde_json::to_value(e.info()).unwrap_or_default()).collect();
    infos.extend(stored.iter().zip(&sources).map(|((id, m), source)| m.info(id, source)));
    axum::Json(json!({ "volumes": infos })).into_response()
}

async fn get_volume(State(s): State<AppState>, Path(id): Path<String>) -> Result<Response, AppError> {
    let entry = crate::resolve::resolve(&s, Some(&id)).await?;
    Ok(axum::Json(entry.info()).into_response())
}

/// Every named preset and how it is placed; range presets carry their transfer function, and
/// with `?volume=ID` every preset is placed for that volume (`transfer_function`, or `error` when
/// it does not apply to it).
async fn presets(State(s): State<AppState>, uri: Uri) -> Result<Response, AppError> {
    let Query(pairs) = Query::<Vec<(String, String)>>::try_from_uri(&uri)
        .map_err(|e| AppError::bad_request("malformed_query", format!("the query string is malformed: {e}")))?;
    let mut volume = None;
    for (k, v) in pairs {
        match k.as_str() {
            "volume" if volume.is_none() => volume = Some(crate::resolve::resolve(&s, Some(&v)).await?),
            "volume" => return Err(AppError::invalid("volume", "`volume` is given more than once", "one value")),
            other => return Err(AppError::unknown_parameter(other, &PRESET_PARAMETERS)),
        }
    }
    let list: Vec<_> = NamedPreset::ALL
        .iter()
        .map(|p| {
            let mut item = json!({ "name": p.name(), "placement": p.placement() });
            match (&volume, p) {
                (Some(entry), _) => match entry.preset_tf(*p) {
                    Ok(tf) => item["transfer_function"] = json!(tf),
                    Err(e) => item["error"] = json!(e.message),
                },
                (None, NamedPreset::Range(r)) => item["transfer_function"] = json!(r.transfer_function()),
                (None, _) => {}
            }
            item
        })
        .collect();
    let mut body = json!({ "presets": list });
    if let Some(entry) = &volume {
        body["volume"] = json!(entry.id);
        body["default_preset"] = json!(entry.default_preset.name());
    }
    Ok(axum::Json(body).into_response())
}

/// `GET /api/slice`: an 8-bit grey PNG of one slice through a window/level ([`crate::slice`]).
async fn slice_get(State(s): State<AppState>, uri: Uri, headers: HeaderMap) -> Result<Response, AppError> {
    let Query(pairs) = Query::<Vec<(String, String)>>::try_from_uri(&uri)
        .map_err(|e| AppError::bad_request("malformed_query", format!("the query string is malformed: {e}")))?;
    let params = crate::slice::SliceParams::parse(pairs)?;
    let entry = crate::resolve::resolve(&s, params.volume.as_deref()).await?;
    let slice = params.resolve(&entry)?;
    let tag = crate::slice::slice_etag(&entry, &slice);
    if if_none_match(&headers, &tag) {
        return Ok(not_modified(&tag));
    }
    // Bounded output, then admission: the grey image and its PNG count against the work
    // budget, and the encoding takes a render slot.
    let bytes = crate::slice::admit(&entry, &slice, s.config.max_slice_pixels)?;
    let reserved = s.work.reserve(bytes, &format!("a slice of volume `{}`", entry.id), "axis")?;
    let slot = s.cheap.acquire().await?;
    let plane = voxcast_core::slice::anatomical_plane(entry.volume.orientation(), slice.axis);
    let [left, right, top, bottom] =
        voxcast_core::slice::slice_labels(entry.volume.orientation(), slice.axis, slice.convention);
    let volume_id = entry.id.clone();
    let png = tokio::task::spawn_blocking(move || {
        let (_slot, _reserved) = (slot, reserved);
        crate::slice::slice_png(&entry, &slice)
    })
    .await
    .map_err(AppError::internal)??;
    let mut response = (StatusCode::OK, png).into_response();
    let h = response.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static("image/png"));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    let pairs = [
        ("etag", tag),
        ("x-volume", volume_id),
        ("x-slice-axis", slice.axis.name().to_owned()),
        ("x-slice-index", slice.index.to_string()),
        ("x-slice-plane", plane.unwrap_or("oblique").to_owned()),
        ("x-orientation-labels", format!("left={left} right={right} top={top} bottom={bottom}")),
        ("x-slice-convention", slice.convention.name().to_owned()),
        ("x-window", slice.window.width.to_string()),
        ("x-level", slice.window.level.to_string()),
    ];
    for (name, value) in pairs {
        if let Ok(v) = HeaderValue::from_str(&value) {
            h.insert(HeaderName::from_static(name), v);
        }
    }
    Ok(response)
}

/// Voxels in the binary volume format (see [`crate::volumes`]), streamed in chunks straight from
/// the shared volume (no copy of the whole volume per request) under a download limit.
async fn volume_data(
    State(s): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let entry = crate::resolve::resolve(&s, Some(&id)).await?;
    let tag = format!("\"v-{}\"", crate::hash::hex(entry.hash));
    if if_none_match(&headers, &tag) {
        return Ok(not_modified(&tag));
    }
    let slot = match s.downloads.acquire().await {
        Ok(slot) => slot,
        Err(e) => {
            s.metrics.download("refused");
            return Err(e);
        }
    };
    s.metrics.download("served");
    let body = VolumeStream::new(entry, slot, s.config.body_grace, s.config.min_body_rate);
    Ok((
        [
            (header::CONTENT_TYPE, MEDIA_TYPE.to_owned()),
            (header::ETAG, tag),
            (header::CACHE_CONTROL, "no-cache".to_owned()),
        ],
        Body::new(body),
    )
        .into_response())
}

async fn render_get(State(s): State<AppState>, uri: Uri, headers: HeaderMap) -> Result<Response, AppError> {
    let Query(pairs) = Query::<Vec<(String, String)>>::try_from_uri(&uri)
        .map_err(|e| AppError::bad_request("malformed_query", format!("the query string is malformed: {e}")))?;
    render(s, Fields::from_query(pairs)?, &headers).await
}

async fn render_post(State(s): State<AppState>, headers: HeaderMap, body: Body) -> Result<Response, AppError> {
    if let Some(ct) = headers.get(header::CONTENT_TYPE) {
        let ct = ct.to_str().unwrap_or("");
        if !ct.trim_start().to_ascii_lowercase().starts_with("application/json") {
            return Err(AppError::unsupported_media(
                format!("POST /api/render takes a JSON body, not `{ct}`"),
                "application/json",
            ));
        }
    }
    let bytes = read_body(body, &headers, s.config.max_json_bytes, Pace::of(&s.config)).await?;
    render(s, Fields::from_json(&bytes)?, &headers).await
}

/// Validates, answers 304 when the client has this render, else renders under the limiter and
/// the deadline.
async fn render(s: AppState, fields: Fields, headers: &HeaderMap) -> Result<Response, AppError> {
    let limits = voxcast_request::Limits { max_pixels: s.config.max_pixels };
    let mut params = RenderRequest::parse(fields, &limits)?;
    // POST's volume is in the body: checked against the balancer's routing hint here.
    crate::route::check(headers, params.volume.as_deref())?;
    let entry = crate::resolve::resolve(&s, params.volume.as_deref()).await?;
    entry.resolve_transfer(&mut params)?;
    let mut reuse = voxcast_request::AutoReuse::default();
    if params.auto_budget_db.is_some() {
        // quality=auto reads the whole volume and renders its probes: off the async threads.
        let (volume_entry, state) = (entry.clone(), s.clone());
        let resolved = tokio::task::spawn_blocking(move || {
            params
                .resolve_quality(volume_entry.hash, &volume_entry.volume, &state.features, &state.probes)
                .map(|r| (params, r))
        })
        .await
        .map_err(AppError::internal)??;
        (params, reuse) = resolved;
    }
    // A multiscale volume: the level and box this view needs, read off the async threads.
    let (entry, params, level) = {
        let (e, p) = (entry.clone(), params.clone());
        match tokio::task::spawn_blocking(move || crate::lod::frame_entry(&e, &p))
            .await
            .map_err(AppError::internal)??
        {
            Some((e, p, choice)) => (e, p, Some(choice)),
            None => (entry, params, None),
        }
    };
    if params.settings.pipeline == voxcast_core::Pipeline::Fused
        && params.settings.reconstruction == voxcast_core::Reconstruction::CubicBSplinePrefiltered
    {
        s.volumes.admit_bspline(&entry)?;
    }
    if params.settings.pipeline == voxcast_core::Pipeline::Levoy {
        crate::cache::admit(&s.cache, entry.volume.voxel_count(), params.settings.rgbo_precision)?;
    }
    let tag = etag(&entry, &params);
    if if_none_match(headers, &tag) {
        return Ok(not_modified(&tag));
    }
    // The cost model first: a render that cannot finish before its deadline does no work.
    let method = crate::calibration::method(params.settings.pipeline, params.settings.reconstruction);
    if s.config.render_ns_per_sample != 0.0 && !s.calibration.knows(method) {
        // The method's first render here: a small probe render teaches the rate first.
        let (probe_entry, probe_params, calibration) = (entry.clone(), params.clone(), s.calibration.clone());
        let (scheduler, deadline) = (s.scheduler.clone(), Instant::now() + s.config.render_timeout);
        tokio::task::spawn_blocking(move || {
            crate::cost::calibrate(&probe_entry, &probe_params, &calibration, &scheduler, deadline);
        })
        .await
        .map_err(AppError::internal)?;
    }
    let (ns, threads, deadline_ms) = (
        // 0 turns the check off; otherwise the rate learned for the method, once it has run.
        if s.config.render_ns_per_sample == 0.0 {
            0.0
        } else {
            s.calibration.rate(method, s.config.render_ns_per_sample)
        },
        s.scheduler.tokens(),
        s.config.render_timeout.as_millis(),
    );
    let (checked_entry, checked) = (entry.clone(), params.clone());
    let predicted = tokio::task::spawn_blocking(move || crate::cost::predict(&checked_entry, &checked, ns, threads))
        .await
        .map_err(AppError::internal)??;
    if predicted.seconds * 1e3 > deadline_ms as f64 && !s.calibration.remeasure(method) {
        s.metrics.rejected("predicted");
        return Err(crate::cost::refusal(&predicted, deadline_ms, ns, threads));
    }
    let reserved = s.work.reserve(
        render_bytes(&params),
        &format!("a {} x {} render", params.settings.width, params.settings.height),
        "width",
    )?;
    // Cheap renders have a lane of their own: they never queue behind expensive ones (the CPU is
    // shared between all of them by the fair scheduler).
    let cheap = predicted.seconds < s.config.cheap_render.as_secs_f64();
    // An expensive render shares the cores with the expensive renders in flight: admitted only
    // when it and they are predicted within the deadline together.
    let commitment = if cheap {
        None
    } else {
        // The expensive renders registered now, at the rate learned by now: the check that would
        // stop this render before its first tile, made before it waits for a slot.
        let need = Duration::try_from_secs_f64(predicted.cpu_seconds).unwrap_or(Duration::MAX);
        if ns != 0.0 && !s.scheduler.fits(Instant::now() + s.config.render_timeout, need) {
            s.metrics.rejected("predicted");
            return Err(crate::cost::behind(&predicted, deadline_ms, s.limiter.retry_after()));
        }
        // Expensive renders run one after another on the cores reserved for them (more when the
        // cheap lane is idle), so the sum is of predictions on those cores.
        match s.committed.commit(predicted.cpu_seconds / s.scheduler.expensive_cores() as f64, deadline_ms as f64 / 1e3)
        {
            Ok(c) => Some(c),
            Err(committed) => {
                s.metrics.rejected("predicted");
                return Err(crate::cost::busy(&predicted, committed, deadline_ms, s.limiter.retry_after()));
            }
        }
    };
    let pipeline = params.settings.pipeline;
    let auto = params.auto;
    let volume_id = entry.id.clone();
    let labels = crate::orientation::orientation_labels(&params);
    let state = s.clone();
    let deadline = Instant::now() + s.config.render_timeout;
    let cancel = Arc::new(AtomicBool::new(false));
    let work = async move {
        // Dropped when the deadline answers first or the client leaves: the render stops.
        let _cancel_on_drop = CancelOnDrop(cancel.clone());
        let slot = if cheap { state.cheap.acquire().await? } else { state.limiter.acquire().await? };
        tokio::task::spawn_blocking(move || {
            let (_slot, _reserved, _commitment) = (slot, reserved, commitment);
            let started = Instant::now();
            let threads = state.scheduler.tokens();
            let lane = if cheap { crate::fair::Lane::Cheap } else { crate::fair::Lane::Expensive };
            let mut job = state.scheduler.job(lane, threads, deadline, cancel);
            if !cheap && ns != 0.0 {
                // Its predicted CPU time at the rate learned by now, asked again at every tile:
                // when the renders ahead of it ran slower than admission predicted, it stops as
                // soon as it can no longer end in time.
                let (calibration, configured) = (state.calibration.clone(), state.config.render_ns_per_sample);
                let work = predicted.samples * predicted.relative_cost;
                job = job.needing(crate::fair::Need(Box::new(move || {
                    Duration::try_from_secs_f64(work * calibration.rate(method, configured) * 1e-9)
                        .unwrap_or(Duration::MAX)
                })));
            }
            let out = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                Ok(pool) => pool.install(|| render_png(&entry, &params, Some(&state.cache), Some(Interrupt(&job)))),
                Err(e) => Err(AppError::internal(e)),
            };
            let seconds = started.elapsed().as_secs_f64();
            state.metrics.render_seconds(pipeline, seconds);
            // The cost model learns this method's time per sample from every render that ends.
            // A render stopped when its deadline had come (by the deadline itself, or by the
            // request's timeout dropping it) needed more than the time it ran.
            // It learns from the CPU time the render's tiles held tokens for, which waiting for
            // a token under load does not lengthen.
            let work = predicted.samples * predicted.relative_cost;
            let cpu = job.attained().as_secs_f64();
            let ran_out = Instant::now() >= deadline;
            match job.reason() {
                None if out.is_ok() => state.calibration.finished(method, cpu, work),
                Some(CancelReason::Deadline | CancelReason::ClientGone) if ran_out => {
                    state.calibration.stopped(method, cpu, work);
                }
                _ => {}
            }
            if let Some(reason) = job.reason() {
                state.metrics.cancelled(reason.name());
            }
            (out, seconds, job.reason())
        })
        .await
        .map_err(AppError::internal)
    };
    let (out, seconds, stopped) = match tokio::time::timeout(s.config.render_timeout, work).await {
        Err(_) => {
            s.metrics.rejected("deadline");
            return Err(deadline_exceeded(&s));
        }
        Ok(Err(e)) => {
            if e.code == "overloaded" {
                s.metrics.rejected("overloaded");
            }
            return Err(e);
        }
        Ok(Ok(done)) => done,
    };
    match stopped {
        Some(CancelReason::Deadline) => {
            s.metrics.rejected("deadline");
            return Err(deadline_exceeded(&s));
        }
        Some(CancelReason::Late) => {
            s.metrics.rejected("late");
            return Err(AppError::unavailable(
                "overloaded",
                format!(
                    "the renders ahead of this one took longer than predicted: the cost model now predicts it would \
                     end past this server's deadline of {} ms, so it was stopped after {seconds:.1} s; try again \
                     shortly",
                    s.config.render_timeout.as_millis()
                ),
                s.limiter.retry_after(),
            ));
        }
        Some(CancelReason::Shutdown) => {
            return Err(AppError::unavailable(
                "shutting_down",
                "the server is shutting down; the render was cancelled",
                s.limiter.retry_after(),
            ));
        }
        Some(CancelReason::ClientGone) | None => {}
    }
    let Rendered { png, frame } = out?;
    s.metrics.render(pipeline, &frame.stats);
    let mut response = (StatusCode::OK, png).into_response();
    let h = response.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static("image/png"));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    if let Ok(v) = HeaderValue::from_str(&tag) {
        h.insert(header::ETAG, v);
    }
    stats_headers(h, &frame.stats, seconds);
    h.insert(HeaderName::from_static("x-pipeline"), HeaderValue::from_static(pipeline.name()));
    if let Some(choice) = auto {
        let pairs = [
            ("x-auto-reconstruction", choice.reconstruction.name().to_owned()),
            ("x-auto-step", choice.step.to_string()),
            ("x-auto-predicted-psnr", format!("{:.2}", choice.predicted_psnr)),
            ("x-auto-meets-budget", choice.meets_budget.to_string()),
            // How far the prediction falls short of the budget (0.00 when it meets it).
            ("x-auto-shortfall-db", format!("{:.2}", choice.shortfall_db)),
            ("x-auto-features", if reuse.features_cached { "cached" } else { "measured" }.to_owned()),
            ("x-auto-probes", if reuse.probe_cached { "cached" } else { "measured" }.to_owned()),
        ];
        for (name, value) in pairs {
            if let Ok(v) = HeaderValue::from_str(&value) {
                h.insert(HeaderName::from_static(name), v);
            }
        }
    }
    if let Ok(v) = HeaderValue::from_str(&volume_id) {
        h.insert(HeaderName::from_static("x-volume"), v);
    }
    if let Some(c) = level {
        let boxed = (0..3).map(|m| format!("{}-{}", c.lo[m], c.hi[m])).collect::<Vec<_>>().join(",");
        for (name, value) in [
            ("x-level", c.level.to_string()),
            ("x-level-wanted", c.wanted.to_string()),
            ("x-levels", c.levels.to_string()),
            ("x-level-box", boxed),
            ("x-level-bricks", format!("{} read, {} cached", c.bricks_read, c.bricks_cached)),
        ] {
            if let Ok(v) = HeaderValue::from_str(&value) {
                h.insert(HeaderName::from_static(name), v);
            }
        }
    }
    if let Ok(v) = HeaderValue::from_str(&labels) {
        h.insert(HeaderName::from_static("x-orientation-labels"), v);
    }
    Ok(response)
}

/// Output bytes a render allocates: the RGBA image, its PNG (at most about the image), and with
/// refinement passes the f32 accumulator and the pass being added.
fn render_bytes(params: &RenderRequest) -> usize {
    let pixels = params.settings.width as usize * params.settings.height as usize;
    let passes = if params.passes > 1 { 4 * 4 + 4 } else { 0 };
    pixels.saturating_mul(4 + 4 + passes)
}

fn deadline_exceeded(s: &AppState) -> AppError {
    AppError::unavailable(
        "deadline_exceeded",
        format!(
            "the render did not finish within this server's deadline of {} ms",
            s.config.render_timeout.as_millis()
        ),
        s.limiter.retry_after(),
    )
}

/// Render statistics headers, all documented in the OpenAPI document.
fn stats_headers(h: &mut HeaderMap, s: &RenderStats, wall_seconds: f64) {
    let ms = |secs: f64| format!("{:.3}", secs * 1e3);
    let pairs: [(&'static str, String); 16] = [
        ("x-render-time-ms", ms(s.total_seconds())),
        ("x-ray-time-ms", ms(s.render_seconds)),
        ("x-rgbo-build-ms", ms(s.rgbo_build_seconds)),
        ("x-wall-time-ms", ms(wall_seconds)),
        ("x-samples", s.samples.to_string()),
        ("x-samples-leapt", s.samples_leapt.to_string()),
        ("x-samples-skipped", s.samples_skipped.to_string()),
        ("x-samples-composited", s.samples_composited.to_string()),
        ("x-samples-gradient", s.samples_gradient.to_string()),
        ("x-samples-shaded", s.samples_shaded.to_string()),
        ("x-rays", s.rays.to_string()),
        ("x-rays-terminated", s.rays_terminated.to_string()),
        ("x-voxels-classified", s.voxels_classified.to_string()),
        ("x-voxels-shaded", s.voxels_shaded.to_string()),
        ("x-rgbo-bytes", s.intermediate_bytes.to_string()),
        ("x-rgbo-built", s.rgbo_built.to_string()),
    ];
    for (name, value) in pairs {
        if let Ok(v) = HeaderValue::from_str(&value) {
            h.insert(HeaderName::from_static(name), v);
        }
    }
}

/// Whether `If-None-Match` lists `tag` (weak comparison) or `*`.
pub(crate) fn if_none_match(headers: &HeaderMap, tag: &str) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .any(|v| v.split(',').map(str::trim).any(|t| t == "*" || t.strip_prefix("W/").unwrap_or(t) == tag))
}

fn not_modified(tag: &str) -> Response {
    let mut r = StatusCode::NOT_MODIFIED.into_response();
    if let Ok(v) = HeaderValue::from_str(tag) {
        r.headers_mut().insert(header::ETAG, v);
    }
    r.headers_mut().insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    r
}
