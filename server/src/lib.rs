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
//! voxcast_server::serve::serve(listener, state, std::future::pending()).await?;
//! # Ok(()) }
//! ```
//!
//! Module map: [`error`] (one JSON error type; render requests are parsed and validated by
//! `voxcast-request`, shared with the viewer),
//! [`entry`] (a loaded volume and its listing), [`volumes`] (the registry and the download stream), [`load`] (files and uploads through
//! `voxcast-formats`), [`cache`] (Levoy's RGBO volumes), [`limit`] (admission control),
//! [`metrics`], [`render`] (one render to PNG), [`route`] (a load balancer's routing hint), [`routes`]
//! (the route table: every method and path, what it reads and what it can answer), [`cli`]
//! (the `voxcast` command), [`serve`] (the socket: timeouts, the connection cap, lingering after
//! refusals), `api` (the router and handlers) and `page` (the placeholder page served when no web
//! viewer is built).
//! The HTTP API is documented in `docs/api.md` and in `server/openapi.json`.
// Handlers answer every input with a status: no unwrap, expect or panic outside tests.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![forbid(unsafe_code)]
// This crate needs Rust 1.89 (std's `File::lock`, for the volume store), where clippy offers
// let-chains for nested `if let`s; rewriting the existing ones is left to its own change.
#![allow(clippy::collapsible_if)]

mod api;
mod body;
pub mod cache;
pub mod calibration;
pub mod cli;
pub mod cost;
pub mod dicom;
pub mod dicom_json;
pub mod dicomweb;
pub mod dicomweb_source;
pub mod entry;
pub mod error;
pub mod fair;
pub mod hash;
pub mod isolation;
pub mod limit;
pub mod load;
pub mod lod;
pub mod metrics;
pub mod multipart;
pub mod orientation;
mod page;
pub mod png;
pub mod pyramid;
pub mod render;
pub mod resolve;
pub mod route;
pub mod routes;
pub mod serve;
pub mod slice;
pub mod store;
pub mod store_faults;
pub mod store_object;
pub mod store_v2;
pub mod volumes;
pub mod work;
pub mod zarr;
pub mod zarr_http;

pub use api::app;
pub use error::AppError;

use entry::{Source, VolumeEntry};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};
use volumes::Registry;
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
    /// Renders (and upload parses) admitted to run at once; default four per core. The CPU is
    /// shared between them by [`fair::Scheduler`] (one token per core), so a slot bounds memory
    /// (an image buffer, a pool of threads) rather than CPU, and a cheap render finds one while
    /// expensive ones run.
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
    /// Largest voxel bytes of one uploaded volume (after decompression; checked against a raw
    /// upload's declared layout before parsing, and against every parsed upload before it is
    /// kept). Files given with `--volume` are bounded only by [`Config::max_volume_bytes`].
    pub max_upload_volume_bytes: usize,
    /// Static files of the web viewer, served at `/`; a placeholder page when absent.
    pub web_dir: Option<PathBuf>,
    /// A connection must send a whole request head within this (also the idle keep-alive
    /// timeout: hyper runs the same timer while it waits for the next request).
    pub header_timeout: Duration,
    /// Open connections at most; beyond, new ones wait in the listen backlog.
    pub max_connections: usize,
    /// A request body (upload, JSON) may pause at most this long between chunks, and must
    /// average [`Config::min_body_rate`] bytes/s once this long has passed.
    pub body_grace: Duration,
    /// Slowest average rate of a request body after [`Config::body_grace`], bytes per second.
    pub min_body_rate: u64,
    /// Downloads (`GET /api/volumes/{id}/data`) streaming at once; more get 503.
    pub max_concurrent_downloads: usize,
    /// How `DELETE /api/volumes/{id}` is allowed (refused by default).
    pub delete: DeletePolicy,
    /// After a stop signal, how long connections may take to finish before they are dropped.
    pub shutdown_grace: Duration,
    /// What one request's parsing may inflate in total (gzip, zip entries, deflated DICOM data
    /// sets, RLE and JPEG frames; `voxcast_formats::Inflation`).
    pub max_inflate_bytes: usize,
    /// Largest `width * height` of a slice image (`GET /api/slice`).
    pub max_slice_pixels: u64,
    /// The DICOMweb archives the viewer may search and retrieve from (`--dicomweb`), by position.
    pub dicomweb: Vec<dicomweb_source::DicomWebSource>,
    /// A DICOMweb request (search or retrieval) must end within this.
    pub dicomweb_timeout: Duration,
    /// Bytes of output buffers (images, PNGs, accumulators) that renders and slices in flight
    /// may hold together ([`work::WorkBudget`]).
    pub max_work_bytes: usize,
    /// The cost model's time per eq. 6 sample on one core, ns ([`cost`]): renders predicted past
    /// their deadline at this rate are refused at admission (0 admits every render).
    pub render_ns_per_sample: f64,
    /// Renders predicted to take at most this long, and slices, are admitted through a lane of
    /// their own ([`Shared::cheap`]), so they never wait for a slot behind expensive renders.
    pub cheap_render: Duration,
    /// Slots of the cheap lane (its queue is four times this).
    pub max_cheap_renders: usize,
}

/// Who may delete volumes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DeletePolicy {
    /// Nobody: `DELETE` answers 403.
    Disabled,
    /// Anyone (`--allow-delete`).
    Anyone,
    /// Requests with `Authorization: Bearer <token>` (`--admin-token`).
    Token(String),
}

/// Cores available to this process.
#[must_use]
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
}

impl Default for Config {
    fn default() -> Self {
        let cores = cores();
        Self {
            max_body_bytes: 256 << 20,
            max_json_bytes: 1 << 20,
            max_pixels: 2048 * 2048,
            render_timeout: Duration::from_secs(30),
            max_concurrent_renders: 4 * cores,
            max_queued_renders: 4 * cores.max(4),
            max_concurrent_uploads: 2,
            retry_after_secs: 1,
            rgbo_cache_bytes: 512 << 20,
            max_volume_bytes: 4 << 30,
            max_upload_volume_bytes: 512 << 20,
            web_dir: Some(PathBuf::from("web/dist")),
            header_timeout: Duration::from_secs(10),
            max_connections: serve::default_max_connections(),
            body_grace: Duration::from_secs(5),
            min_body_rate: 64 << 10,
            max_concurrent_downloads: 16,
            delete: DeletePolicy::Disabled,
            shutdown_grace: Duration::from_secs(3),
            max_inflate_bytes: 1 << 30,
            max_slice_pixels: 4096 * 4096,
            dicomweb: Vec::new(),
            dicomweb_timeout: Duration::from_secs(120),
            max_work_bytes: 1 << 30,
            render_ns_per_sample: 5.0,
            cheap_render: Duration::from_millis(100),
            max_cheap_renders: 2 * cores,
        }
    }
}

/// Shared state of the service.
#[derive(Debug)]
pub struct Shared {
    pub config: Config,
    pub volumes: Registry,
    pub cache: voxcast_request::RgboCache,
    /// `quality=auto`'s scene features per (volume, transfer function).
    pub features: voxcast_request::FeatureCache,
    /// `quality=auto`'s probed choices per (volume, transfer function, view bucket, settings).
    pub probes: voxcast_request::ProbeCache,
    pub metrics: metrics::Metrics,
    pub limiter: limit::Limiter,
    /// Admission of cheap work: renders predicted within [`Config::cheap_render`], and slices.
    pub cheap: limit::Limiter,
    /// Predicted time of the expensive renders in flight ([`cost::Committed`]).
    pub committed: Arc<cost::Committed>,
    /// The cost model's time per sample, learned from the renders run ([`calibration`]).
    pub calibration: Arc<calibration::Calibration>,
    /// Shares the CPU between renders tile by tile and cancels them ([`fair`]).
    pub scheduler: Arc<fair::Scheduler>,
    /// Bounds the volume downloads streaming at once.
    pub downloads: limit::Limiter,
    /// Bounds the memory of uploads in flight (bodies are read whole before parsing).
    pub uploads: limit::Limiter,
    /// Bounds the output buffers of the renders and slices in flight.
    pub work: Arc<work::WorkBudget>,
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
        Self::with_store(config, None)
    }

    /// A service with no volumes in memory, backed by `store` ([`store`]) when given.
    #[must_use]
    pub fn with_store(config: Config, store: Option<store::Store>) -> Self {
        Self(Arc::new(Shared {
            volumes: Registry::with_store(config.max_volume_bytes, store),
            cache: cache::service_cache(config.rgbo_cache_bytes),
            features: voxcast_request::FeatureCache::default(),
            probes: voxcast_request::ProbeCache::default(),
            metrics: metrics::Metrics::default(),
            limiter: limit::Limiter::new(
                config.max_concurrent_renders,
                config.max_queued_renders,
                config.retry_after_secs,
            ),
            cheap: limit::Limiter::new(
                config.max_cheap_renders,
                config.max_cheap_renders.saturating_mul(4),
                config.retry_after_secs,
            ),
            committed: Arc::default(),
            calibration: Arc::default(),
            uploads: limit::Limiter::new(config.max_concurrent_uploads, 0, config.retry_after_secs),
            scheduler: Arc::new(fair::Scheduler::new(cores())),
            downloads: limit::Limiter::new(config.max_concurrent_downloads, 0, config.retry_after_secs),
            work: Arc::new(work::WorkBudget::new(config.max_work_bytes, config.retry_after_secs)),
            started: Instant::now(),
            config,
        }))
    }

    /// A service holding the embedded head phantom (id `head-phantom`).
    #[must_use]
    pub fn with_default_volume(config: Config) -> Self {
        Self::with_default_volume_in(config, None)
    }

    /// [`AppState::with_default_volume`] backed by `store` when given.
    #[must_use]
    pub fn with_default_volume_in(config: Config, store: Option<store::Store>) -> Self {
        let state = Self::with_store(config, store);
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
    let entry = VolumeEntry::new(
        "head-phantom".into(),
        Source::Embedded,
        "procedural".into(),
        volume,
        vec!["3D Shepp–Logan head phantom, built in".into()],
    );
    phantom_facts(entry)
}

/// What the server states about a head phantom: not a scan of any modality (its piecewise
/// constant values would pass for a label map), and its own preset.
#[must_use]
pub fn phantom_facts(entry: VolumeEntry) -> VolumeEntry {
    let mut entry = entry.with_modality(Some(voxcast_core::Modality::Other));
    entry.default_preset = voxcast_core::presets::NamedPreset::Range(Preset::HeadPhantom);
    entry.defaults.preset = entry.default_preset;
    entry.defaults.notes = vec!["a built-in phantom, not a scan: its own preset head-phantom".into()];
    entry
}
