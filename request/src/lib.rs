//! What voxcast's HTTP service and its browser viewer share about a render: one request type with
//! one set of names (the server's API, `docs/api.md`), parsed from a query string or a JSON body
//! and validated with errors naming the field ([`RenderRequest`], [`Fields`], [`RequestError`]);
//! one set-up of a frame from it ([`render_frame`]: the server's whole frames and passes, the
//! viewer's bands, with the viewer's [`FrameOptions`]); and the caches both keep across frames:
//! Levoy's RGBO volumes ([`RgboCache`], with a policy each), `quality=auto`'s scene features
//! ([`FeatureCache`]) and its probed choices ([`ProbeCache`]).
//!
//! Pure like the core it sits on: no I/O, no clock, no threads of its own. Below
//! `voxcast-server` and `voxcast-web`, above `voxcast-core`.
//!
//! ```
//! use voxcast_request::{Fields, Limits, RenderRequest};
//! let pairs = [("width", "64"), ("pipeline", "levoy"), ("threshold", "0.02")];
//! let fields = Fields::from_query(pairs.map(|(k, v)| (k.to_owned(), v.to_owned())))?;
//! let request = RenderRequest::parse(fields, &Limits::default())?;
//! assert_eq!((request.settings.width, request.settings.skip_threshold), (64, 0.02));
//! let body = Fields::from_json(br#"{"rgbo": "f16"}"#)?;
//! let e = RenderRequest::parse(body, &Limits::default()).unwrap_err();
//! assert_eq!(e.field.as_deref(), Some("rgbo"));
//! # Ok::<(), voxcast_request::RequestError>(())
//! ```
#![forbid(unsafe_code)]

mod error;
pub mod features;
mod fields;
pub mod frame;
pub mod json;
mod mru;
mod names;
pub mod probes;
mod request;
pub mod rgbo_cache;
mod transfer;

pub use error::RequestError;
pub use features::FeatureCache;
pub use fields::Fields;
pub use frame::{FrameError, FrameOptions, Scene, render_frame};
pub use names::{DEFAULT_BUDGET_DB, PARAMETERS, RANGES};
pub use probes::ProbeCache;
pub use request::{AutoReuse, Limits, RenderRequest, TransferSource, parse_preset};
pub use rgbo_cache::{CacheStats, RgboCache, RgboPolicy};
