//! The names of a render request, as the server's API documents them (`docs/api.md`,
//! `server/openapi.json`) and the viewer sends them, and the ranges of its numbers.

use voxcast_core::{MAX_IMAGE_SIDE, STEP_RANGE};

/// Every parameter a render request may carry (the JSON body adds `transfer_function`).
pub const PARAMETERS: [&str; 39] = [
    "volume",
    "width",
    "height",
    "azimuth",
    "elevation",
    "up",
    "zoom",
    "projection",
    "fov",
    "target",
    "pipeline",
    "step",
    "preset",
    "shading",
    "threshold",
    "early_termination",
    "background",
    "ambient",
    "diffuse",
    "specular",
    "shininess",
    "light",
    "surface_gradient",
    "gradient_opacity",
    "rgbo",
    "reconstruction",
    "jitter",
    "empty_space",
    "simd",
    "quality",
    "budget_db",
    "mode",
    "iso",
    "window",
    "level",
    "crop",
    "clip",
    "passes",
    "transfer_function",
];

/// The PSNR budget of `quality=auto` when `budget_db` is not given, dB.
pub const DEFAULT_BUDGET_DB: f32 = 30.0;

/// What `quality=auto` chooses, so it may not be given with it.
pub(crate) const CHOSEN_BY_AUTO: [&str; 3] = ["pipeline", "step", "reconstruction"];

/// Ranges of the numeric parameters, as `(name, min, max)`; the core's own limits.
pub const RANGES: [(&str, f64, f64); 12] = [
    ("width", 1.0, MAX_IMAGE_SIDE as f64),
    ("height", 1.0, MAX_IMAGE_SIDE as f64),
    ("elevation", -90.0, 90.0),
    ("zoom", 0.01, 1000.0),
    ("fov", 1.0, 170.0),
    ("step", STEP_RANGE.0 as f64, STEP_RANGE.1 as f64),
    // The core accepts up to 0.999 compared in f64, which the f32 nearest 0.999 exceeds; 0.998
    // keeps every accepted value valid for the core.
    ("threshold", 0.0, 0.998),
    ("early_termination", 0.0, 1.0),
    ("ambient", 0.0, 4.0),
    ("diffuse", 0.0, 4.0),
    ("specular", 0.0, 4.0),
    ("shininess", 1.0, 1024.0),
];
