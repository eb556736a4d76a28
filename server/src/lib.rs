//! voxcast's HTTP render service: PNG renders of loaded volumes over REST, the browser viewer's
//! static files, Prometheus metrics, and the same renders from the command line.
//!
//! [`app`] builds the whole service as an [`axum::Router`], so tests drive it with
//! `tower::ServiceExt::oneshot` and `main.rs` only binds a socket:
//!
//! ```no_run
//! # async fn run() -> anyhow::Result<()> {
//! use voxcast_server::{AppState, Config, app};
//! let state = AppState::with_default_volume(Config::default());
//! let listener = tokio::net::TcpListener::bind("127.0.0.1:8080").await?;
//! axum::serve(listener, app(state)).await?;
//! # Ok(()) }
//! ```
//!
//! Module map: [`params`] (request parsing and validation), [`error`] (one JSON error type),
//! [`volumes`] (registry and binary volume format), [`load`] (files and uploads through
//! `voxcast-formats`), [`cache`] (Levoy's RGBO volumes), [`limit`] (admission control),
//! [`metrics`], [`render`] (one render to PNG), [`cli`] (the `voxcast` command), `api` (the
//! router and handlers) and `page` (the placeholder page served when no web viewer is built).
//! The HTTP API is documented in `docs/api.md` and in `server/openapi.json`.
#![forbid(unsafe_code)]

mod api;
pub mod cache;
pub mod cli;
pub mod error;
pub mod features;
pub mod hash;
pub mod limit;
pub mod load;
pub mod metrics;
mod page;
pub mod params;
pub mod render;
pub mod volumes;

pub use api::app;
pub use error::AppError;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};
use volumes::{Registry, Source, VolumeEntry};
use voxcast_core::{Preset, procedural};

/// The OpenAPI 3.1 description of the service, served at `/api/openapi.json`.
pub const OPENAPI_JSON: &str = include_str!("../openapi.json");

/// Everything configurable about the service; see `voxcast serve --help` for the flags.
#[derive(Clone, Debug)]
pub struct Config {
    /// Largest upload (`POST /api/volumes`) in bytes.
    pub max_body_bytes: usize,
    /// Largest JSON body of `POST /api/render` in bytes.
    pub max_json_bytes: usize,
    /// Largest `width * height` of a render.
    pub max_pixels: u64,
    /// Deadline of a render request, waiting for a slot included.
    pub render_timeout: Duration,
    /// Renders (and upload parses) running at once; default one per core.
    pub max_concurrent_renders: usize,
    /// Requests that may wait for a slot; beyond that, 503 at once.
    pub max_queued_renders: usize,
    /// Uploads being received and parsed at once (each may hold `max_body_bytes` in memory);
    /// more get 503.
    pub max_concurrent_uploads: usize,
    /// `Retry-After` seconds of a 503.
    pub retry_after_secs: u64,
    /// Byte budget of the RGBO cache.
    pub rgbo_cache_bytes: usize,
    /// Byte budget of all loaded volumes (the embedded default included).
    pub max_volume_bytes: usize,
    /// Most volumes held.
    pub max_volumes: usize,
    /// Static files of the web viewer, served at `/`; a placeholder page when absent.
    pub web_dir: Option<PathBuf>,
}

impl Default for Config {
    fn default() -> Self {
        let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
        Self {
            max_body_bytes: 256 << 20,
            max_json_bytes: 1 << 20,
            max_pixels: 2048 * 2048,
            render_timeout: Duration::from_secs(30),
            max_concurrent_renders: cores,
            max_queued_renders: 4 * cores.max(4),
            max_concurrent_uploads: 2,
            retry_after_secs: 1,
            rgbo_cache_bytes: 512 << 20,
            max_volume_bytes: 4 << 30,
            max_volumes: 256,
            web_dir: Some(PathBuf::from("web/dist")),
        }
    }
}

/// Shared state of the service.
#[derive(Debug)]
pub struct Shared {
    pub config: Config,
    pub volumes: Registry,
    pub cache: cache::RgboCache,
    /// `quality=auto`'s scene features per (volume, transfer function).
    pub features: features::FeatureCache,
    pub metrics: metrics::Metrics,
    pub limiter: limit::Limiter,
    /// Bounds the memory of uploads in flight (bodies are read whole before parsing).
    pub uploads: limit::Limiter,
    pub started: Instant,
}

/// Cheap to clone: one `Arc`.
#[derive(Clone, Debug)]
pub struct AppState(pub Arc<Shared>);

impl std::ops::Deref for AppState {
    type Target = Shared;
    fn deref(&self) -> &Shared {
        &self.0
    }
}

impl AppState {
    /// A service with no volumes.
    #[must_use]
    pub fn new(config: Config) -> Self {
        Self(Arc::new(Shared {
            volumes: Registry::new(config.max_volume_bytes, config.max_volumes),
            cache: cache::RgboCache::new(config.rgbo_cache_bytes),
            features: features::FeatureCache::default(),
            metrics: metrics::Metrics::default(),
            limiter: limit::Limiter::new(
                config.max_concurrent_renders,
                config.max_queued_renders,
                config.retry_after_secs,
            ),
            uploads: limit::Limiter::new(config.max_concurrent_uploads, 0, config.retry_after_secs),
            started: Instant::now(),
            config,
        }))
    }

    /// A service holding the embedded head phantom (id `head-phantom`).
    #[must_use]
    pub fn with_default_volume(config: Config) -> Self {
        let state = Self::new(config);
        // The embedded volume is 1 MB; only a budget below that could refuse it.
        if let Err(e) = state.volumes.insert(head_phantom_entry()) {
            eprintln!("voxcast: the embedded head phantom was not loaded: {e}");
        }
        state
    }
}

/// The embedded default volume: the 3D Shepp–Logan head phantom at 128 x 128 x 60.
#[must_use]
pub fn head_phantom_entry() -> VolumeEntry {
    let volume = procedural::head_phantom(procedural::HEAD_PHANTOM_DIMS);
    let mut entry = VolumeEntry::new(
        "head-phantom".into(),
        Source::Embedded,
        "procedural".into(),
        volume,
        vec!["3D Shepp–Logan head phantom, built in".into()],
    );
    entry.default_preset = Preset::HeadPhantom;
    entry
}
