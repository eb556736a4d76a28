//! voxcast core: direct volume rendering by Levoy's pipeline and by the resample-first ("fused")
//! pipeline of Zuffo & Lopes, *A High Performance Direct Volume Rendering Pipeline*.
//!
//! Pure: no I/O, no async runtime, no JavaScript bindings; deterministic (the same image and
//! counters whatever the thread count) and free of `unsafe`. Builds natively (tiles spread over
//! rayon with the default `parallel` feature) and for `wasm32-unknown-unknown` (serial).
//!
//! ```
//! use voxcast_core::{procedural, render, OrbitCamera, Pipeline, Preset, RenderSettings};
//! let volume = procedural::head_phantom([32, 32, 16]);
//! let tf = Preset::HeadPhantom.transfer_function();
//! let settings = RenderSettings { width: 64, height: 64, pipeline: Pipeline::Fused, ..Default::default() };
//! let frame = render(&volume, &tf, &OrbitCamera::default(), &settings).unwrap();
//! assert_eq!(frame.image.rgba.len(), 64 * 64 * 4);
//! assert_eq!(frame.stats.samples, frame.stats.samples_skipped + frame.stats.samples_composited);
//! ```
//!
//! Dependencies point one way: volume → sampling → transfer/shading → composite → pipeline;
//! camera feeds pipeline.
#![forbid(unsafe_code)]

pub mod batch;
mod camera;
mod clock;
mod composite;
pub mod crop;
pub mod defaults;
pub mod empty_space;
pub mod histogram;
pub mod hounsfield;
mod keep;
mod lanes;
pub mod leap;
pub mod lod;
pub mod macrocell;
mod orientation;
pub mod passes;
pub mod pick;
pub mod pipeline;
pub mod prefilter;
pub mod presets;
pub mod procedural;
pub mod quality;
mod quality_fit;
mod quality_model;
pub mod quality_probe;
mod ray;
pub mod reconstruction;
mod render;
pub mod sampling;
pub mod screen;
mod shading;
pub mod slice;
mod stats;
mod transfer;
mod volume;
pub mod wide;
pub mod window;

pub use camera::{CameraError, OrbitCamera, Projection, UpAxis, View, intersect_box};
pub use clock::{Clock, system_clock};
pub use composite::{Accum, back_to_front, to_rgba8};
pub use crop::{ClipPlane, Crop, CropError};
pub use keep::KeptClassification;
pub use orientation::{LABEL_MIN_COMPONENT, Modality, Orientation, OrientationError, direction_letters, screen_labels};
pub use pipeline::levoy::{RgboKey, RgboPrecision, RgboVolume};
pub use pipeline::projection::{RenderMode, Window};
pub use pipeline::{Pipeline, RaySegment, RaySetup, jitter_fraction};
pub use reconstruction::Reconstruction;
pub use render::{
    Classified, Frame, Gate, Image, Interrupt, MAX_IMAGE_SIDE, Prepared, RenderError, RenderSettings, STEP_RANGE,
    render,
};
pub use shading::{Light, Lighting, LightingError, Material, Shader};
pub use stats::RenderStats;
pub use transfer::{
    ColourPoint, LUT_SIZE, Lut, LutEntry, MAX_POINTS, OpacityPoint, Preset, TransferError, TransferFunction,
    correct_opacity,
};
pub use volume::{Volume, VolumeError, Voxel, VoxelData, VoxelType};
pub use voxcast_simd::Path as SimdPath;
