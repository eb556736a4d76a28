//! The readers' tests, one test binary: natively every module; on wasm32 (in Node, where the
//! viewer parses dropped files) the orientation, DICOM and codec modules, whose tests are also
//! `#[wasm_bindgen_test]`s. The others read the file system or bound wall-clock time, which a
//! wasm32 test has neither of.

#[macro_use]
mod common;

mod codecs;
mod dicom;
mod orientation;
mod zarr;

#[cfg(not(target_arch = "wasm32"))]
mod attacks;
#[cfg(not(target_arch = "wasm32"))]
mod real_files;
#[cfg(not(target_arch = "wasm32"))]
mod rejections;
#[cfg(not(target_arch = "wasm32"))]
mod roundtrip;
#[cfg(not(target_arch = "wasm32"))]
mod vxcv;
