//! Helpers: a small service, one-shot requests, JSON and PNG decoding.

use axum::Router;
use axum::body::Body;
use axum::http::{HeaderMap, Request, StatusCode};
use std::sync::OnceLock;
use tower::ServiceExt;
use voxcast_core::procedural;
use voxcast_server::entry::{Source, VolumeEntry};
use voxcast_server::{AppState, Config, app};

/// The response of one request.
#[derive(Debug)]
pub struct Reply {
    pub status: StatusCode,
    pub headers: HeaderMap,
    pub body: Vec<u8>,
}

impl Reply {
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }

    pub fn header(&self, name: &str) -> &str {
        self.headers.get(name).and_then(|v| v.to_str().ok()).unwrap_or_else(|| panic!("no header {name}"))
    }

    /// The JSON error's `(code, field)`, asserting the error shape.
    pub fn error(&self) -> (String, Option<String>) {
        assert_eq!(self.headers.get("content-type").unwrap(), "application/json", "error bodies are JSON");
        let j = self.json();
        let e = &j["error"];
        assert_eq!(e["status"], self.status.as_u16(), "{j}");
        assert!(e["message"].as_str().is_some_and(|m| !m.is_empty()), "{j}");
        (e["code"].as_str().unwrap().to_owned(), e["field"].as_str().map(str::to_owned))
    }

    /// Decodes the PNG body as RGBA8.
    pub fn rgba(&self) -> (u32, u32, Vec<u8>) {
        assert_eq!(self.header("content-type"), "image/png");
        let (info, rgba) = decode_png(&self.body);
        assert_eq!((info.color_type, info.bit_depth), (png::ColorType::Rgba, png::BitDepth::Eight), "an RGBA8 PNG");
        (info.width, info.height, rgba)
    }
}

/// A PNG's header and pixels as stored (the service writes 8-bit RGBA renders, grey slices).
pub fn decode_png(bytes: &[u8]) -> (png::OutputInfo, Vec<u8>) {
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().expect("a PNG");
    let mut pixels = vec![0; reader.output_buffer_size().expect("a PNG of a sane size")];
    let info = reader.next_frame(&mut pixels).expect("a PNG's pixels");
    pixels.truncate(info.buffer_size());
    (info, pixels)
}

/// Test configuration: small limits, no web dir.
pub fn config() -> Config {
    Config { web_dir: None, max_pixels: 512 * 512, ..Config::default() }
}

/// A small head phantom (32 x 32 x 16), named like the embedded one; built once.
pub fn small_phantom() -> VolumeEntry {
    static VOLUME: OnceLock<voxcast_core::Volume> = OnceLock::new();
    let volume = VOLUME.get_or_init(|| procedural::head_phantom([32, 32, 16])).clone();
    let e = VolumeEntry::new("head-phantom".into(), Source::Embedded, "procedural".into(), volume, vec![]);
    voxcast_server::phantom_facts(e)
}

/// A service holding the small phantom as `head-phantom`.
pub fn state_with(config: Config) -> AppState {
    let s = AppState::new(config);
    s.volumes.insert(small_phantom()).unwrap();
    s
}

pub fn state() -> AppState {
    state_with(config())
}

/// Sends `req`, and asserts that the answer is one the route table says its route can give.
pub async fn send(app: &Router, req: Request<Body>) -> Reply {
    let (method, path) = (req.method().to_string(), req.uri().path().to_owned());
    let res = app.clone().oneshot(req).await.unwrap();
    let status = res.status();
    let headers = res.headers().clone();
    let body = axum::body::to_bytes(res.into_body(), usize::MAX).await.unwrap().to_vec();
    let reply = Reply { status, headers, body };
    if let Err(e) = answer_of_its_route(&method, &path, &reply) {
        panic!("{e}");
    }
    reply
}

/// Whether `reply` to `method path` is an answer its route in `voxcast_server::routes::ROUTES`
/// lists: a success status of the route, or an error whose code is one of the route's with that
/// code's status. Requests no route answers (static files, unknown paths and methods) pass.
pub fn answer_of_its_route(method: &str, path: &str, reply: &Reply) -> Result<(), String> {
    let Some(route) = voxcast_server::routes::find(method, path) else { return Ok(()) };
    let name = format!("{method} {path} (route {} {})", route.method.name(), route.path);
    if reply.status.as_u16() < 400 {
        return if route.success.contains(&reply.status) {
            Ok(())
        } else {
            Err(format!("{name} answered {}, which its route does not list in `success`", reply.status))
        };
    }
    if method == "HEAD" && reply.body.is_empty() {
        // An error without its body: its status must be one of the route's.
        return if route.statuses().contains(&reply.status) {
            Ok(())
        } else {
            Err(format!("{name} answered {}, which its route does not list", reply.status))
        };
    }
    let json: Option<serde_json::Value> = serde_json::from_slice(&reply.body).ok();
    let code = json.as_ref().and_then(|j| j["error"]["code"].as_str()).unwrap_or("");
    if !route.codes().contains(&code) {
        return Err(format!(
            "{name} answered {} `{code}`, which is no code of its route: add it to the route table \
             (voxcast_server::routes) and document it in server/openapi.json",
            reply.status
        ));
    }
    match voxcast_server::error::status_of(code) {
        Some(s) if s == reply.status => Ok(()),
        listed => Err(format!("{name} answered `{code}` with {}, error::CODES says {listed:?}", reply.status)),
    }
}

pub async fn get(app: &Router, uri: &str) -> Reply {
    send(app, Request::get(uri).body(Body::empty()).unwrap()).await
}

pub async fn post(app: &Router, uri: &str, content_type: &str, body: impl Into<Body>) -> Reply {
    send(app, Request::post(uri).header("content-type", content_type).body(body.into()).unwrap()).await
}

pub fn router() -> (AppState, Router) {
    let s = state();
    (s.clone(), app(s))
}
