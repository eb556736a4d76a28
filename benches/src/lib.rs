//! voxcast's reproduction of the paper's evaluation (Zuffo & Lopes, section 5) and its kernel
//! benchmarks.
//!
//! - `cargo run --release -p voxcast-benches --bin reproduce` measures Tables 1 and 2 (both
//!   pipelines, the paper's sixteen image sizes at SR = 0.2 and 0.8) in two runs, the paper's
//!   setting ([`config::Run::Paper`]) and today's default path, fits the analytical model (eq. 7
//!   to 11: T1, T2, T3) to the exact sample counters with bootstrap intervals ([`uncertainty`]),
//!   compares it with extended models ([`comparison`]), measures the mechanism ([`mechanism`]),
//!   Figure 16 as a comparison ([`figure16`]) and memory, and writes
//!   `docs/paper-reproduction.md`, `.csv`, the charts of Figures 14 and 15 and Figure 16. Every
//!   finding in its prose is worded by [`prose`] from the numbers.
//! - `cargo run --release -p voxcast-benches --bin throughput` prints single-thread samples/s of
//!   both pipelines on the 128x128x60 phantom at 512 x 512, step 0.5.
//! - `cargo bench -p voxcast-kernels` times the per-sample kernels.
//!
//! The modules follow the run: [`paper`] (the paper's numbers), [`workload`] (which head, and
//! [`resample_trilinear`]), [`measure`] (timed frames, medians), [`model`] (least squares, the
//! three cases), [`bootstrap`] and [`uncertainty`], [`comparison`], [`mechanism`], [`figure16`], [`memory`] (RGBO bytes, peak RSS per pipeline in child processes), [`report`]
//! and [`charts`] (outputs), [`reproduction`] (the run and atomic writing).
#![forbid(unsafe_code)]

pub mod bootstrap;
pub mod charts;
pub mod comparison;
pub mod config;
pub mod figure16;
pub mod machine;
pub mod measure;
pub mod mechanism;
pub mod memory;
pub mod model;
pub mod paper;
pub mod prose;
pub mod report;
pub mod reproduction;
mod resample;
pub mod uncertainty;
pub mod workload;

pub use resample::resample_trilinear;
