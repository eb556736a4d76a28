//! voxcast's browser viewer: the core compiled to WebAssembly, ray-marching on the browser's CPU.
//!
//! The page (`web/static/`) runs one wasm instance on its main thread (slices, values), one in a
//! loading worker (file parsing, histograms) and one per render worker, over one shared memory;
//! each holds the loaded volume
//! ([`shared`]: one copy of the voxels, whatever the worker count) in a [`session::Session`] and
//! renders the bands of rows the page hands out ([`voxcast_core::Prepared::render_rows`]), so a
//! frame stitched from bands is byte for byte the frame the core renders whole.
//!
//! A frame's parameters are the server's render request (`voxcast_request`, [`params::ViewFrame`])
//! and its set-up is the server's ([`voxcast_request::render_frame`]), so the page's canvas and
//! the server's PNG of a view come from the same code.
//!
//! Natively the crate is plain Rust (the parameter and session logic, tested with `cargo test`,
//! and the benchmark scene); the wasm-bindgen layer, [`bindings`], exists only on wasm32.
//!
//! ```
//! use voxcast_web::{params::ViewFrame, session::Session};
//! let mut session = Session::new(voxcast_core::procedural::head_phantom([16, 16, 8]), "phantom", vec![]);
//! // The request in the server's names; the session places the volume's default preset.
//! let frame = ViewFrame::from_json(r#"{"request": {"width": 8, "height": 8}}"#).unwrap();
//! let (rgba, stats) = session.render_rows(&frame, 2, 6, voxcast_core::system_clock).unwrap();
//! assert_eq!((rgba.len(), stats.stats.pixels), (8 * 4 * 4, 8 * 4));
//! ```
#![forbid(unsafe_code)]

pub mod bench;
#[cfg(target_arch = "wasm32")]
pub mod bindings;
pub mod inspect;
pub mod params;
pub mod session;
pub mod shared;
