//! voxcast's browser viewer: the core compiled to WebAssembly, ray-marching on the browser's CPU.
//!
//! The page (`web/static/`) runs one wasm instance on its main thread (file parsing, histogram)
//! and one per Web Worker; each worker holds the same volume in a [`session::Session`] and
//! renders the bands of rows the page hands out ([`voxcast_core::Prepared::render_rows`]), so a
//! frame stitched from bands is byte for byte the frame the core renders whole.
//!
//! Natively the crate is plain Rust (the parameter and session logic, tested with `cargo test`,
//! and the benchmark scene); the wasm-bindgen layer, [`bindings`], exists only on wasm32.
//!
//! ```
//! use voxcast_web::{params::ViewParams, session::Session};
//! let mut session = Session::new(voxcast_core::procedural::head_phantom([16, 16, 8]), "phantom", vec![]);
//! let params = ViewParams { width: 8, height: 8, ..ViewParams::default() };
//! let (rgba, stats) = session.render_rows(&params, 2, 6, voxcast_core::system_clock).unwrap();
//! assert_eq!((rgba.len(), stats.stats.pixels), (8 * 4 * 4, 8 * 4));
//! ```
#![forbid(unsafe_code)]

pub mod bench;
#[cfg(target_arch = "wasm32")]
pub mod bindings;
pub mod inspect;
pub mod params;
pub mod session;
