//! Writers of test files, shared by the tests of `voxcast-formats`, `voxcast-server` and
//! `voxcast-web` as a dev-dependency: nothing in the product depends on this crate.
//!
//! [`dicom`] writes single-frame grey-scale DICOM slices in every transfer syntax the reader
//! supports, and series of them.
#![forbid(unsafe_code)]

pub mod dicom;
