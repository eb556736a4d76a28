//! Render requests: raw query parameters or a JSON body, parsed into one validated
//! [`RenderParams`] before any work starts.
//!
//! Both sources go through the same field readers, so a query string and a JSON body with the
//! same values give the same parameters, the same canonical form and so the same ETag. Every
//! rejection names the field and what it accepts (see [`crate::AppError`]).

use crate::error::AppError;
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;
use voxcast_core::histogram::Histogram;
use voxcast_core::passes::MAX_PASSES;
use voxcast_core::presets::NamedPreset;
use voxcast_core::quality::{self, AutoChoice, BUDGET_RANGE_DB, SceneFeatures};
use voxcast_core::{
    ClipPlane, Crop, Light, Lighting, MAX_IMAGE_SIDE, Material, OrbitCamera, Pipeline, Projection, Reconstruction,
    RenderMode, RenderSettings, RgboPrecision, STEP_RANGE, TransferError, TransferFunction, UpAxis, Window,
};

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
const CHOSEN_BY_AUTO: [&str; 3] = ["pipeline", "step", "reconstruction"];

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

/// Limits that depend on the server's configuration rather than on the renderer.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Largest `width * height`.
    pub max_pixels: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Self { max_pixels: 2048 * 2048 }
    }
}

/// Where the transfer function came from.
#[derive(Clone, Debug, PartialEq)]
pub enum TransferSource {
    /// A named preset (given, or the volume's default), resolved for the volume.
    Preset(NamedPreset),
    /// A full transfer function in the JSON body.
    Custom,
}

/// A validated render request.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderParams {
    /// Volume id; `None` means the server's default volume.
    pub volume: Option<String>,
    pub camera: OrbitCamera,
    pub settings: RenderSettings,
    /// `None` until [`RenderParams::resolve_transfer`] gives it the volume's default preset.
    pub transfer: Option<(TransferSource, TransferFunction)>,
    /// A `preset` given by name, placed per volume by [`RenderParams::resolve_transfer`].
    pub preset: Option<NamedPreset>,
    /// `gradient_opacity` given as a parameter, applied over the preset's or body's value.
    gradient_opacity: Option<Option<f32>>,
    /// `quality=auto`: the PSNR budget (dB), until [`RenderParams::resolve_quality`] applies it.
    pub auto_budget_db: Option<f32>,
    /// What `quality=auto` chose, once resolved.
    pub auto: Option<AutoChoice>,
    /// Refinement passes averaged into the image (`passes`, 1 = the plain frame).
    pub passes: u32,
}

/// A raw field: query text, or a JSON value.
#[derive(Clone, Debug)]
enum Raw {
    Text(String),
    Json(Value),
}

/// Raw fields by name, consumed as they are read so that leftovers are unknown names.
#[derive(Debug, Default)]
pub struct Fields(BTreeMap<String, Raw>);

impl Fields {
    /// Fields from `(name, value)` query pairs; a name given twice is an error.
    pub fn from_query<I: IntoIterator<Item = (String, String)>>(pairs: I) -> Result<Self, AppError> {
        let mut map = BTreeMap::new();
        for (k, v) in pairs {
            if map.contains_key(&k) {
                return Err(AppError::invalid(&k, format!("`{k}` is given more than once"), "one value"));
            }
            map.insert(k, Raw::Text(v));
        }
        Ok(Self(map))
    }

    /// Fields from a JSON object.
    pub fn from_json(bytes: &[u8]) -> Result<Self, AppError> {
        let value: Value = crate::json::parse_strict(bytes)
            .map_err(|e| AppError::bad_request("malformed_json", format!("the body is not valid JSON: {e}")))?;
        let Value::Object(obj) = value else {
            return Err(AppError::bad_request("malformed_json", "the body must be a JSON object"));
        };
        Ok(Self(obj.into_iter().map(|(k, v)| (k, Raw::Json(v))).collect()))
    }

    /// Sets `name` to query text, replacing any earlier value.
    pub fn set_text(&mut self, name: &str, value: &str) {
        self.0.insert(name.to_owned(), Raw::Text(value.to_owned()));
    }

    fn take(&mut self, name: &str) -> Option<Raw> {
        self.0.remove(name)
    }

    /// A text value (query text or JSON string; JSON numbers and booleans as written).
    fn text(&mut self, name: &str) -> Result<Option<String>, AppError> {
        match self.take(name) {
            None => Ok(None),
            Some(Raw::Text(s)) => Ok(Some(s)),
            Some(Raw::Json(Value::String(s))) => Ok(Some(s)),
            Some(Raw::Json(v @ (Value::Number(_) | Value::Bool(_)))) => Ok(Some(v.to_string())),
            Some(Raw::Json(_)) => Err(AppError::invalid(name, format!("{name} must be a string"), "a string")),
        }
    }

    /// A finite number in `[min, max]`.
    fn number(&mut self, name: &str, min: f64, max: f64) -> Result<Option<f64>, AppError> {
        let v = match self.take(name) {
            None => return Ok(None),
            Some(Raw::Text(s)) => parse_number(name, &s, min, max)?,
            Some(Raw::Json(Value::String(s))) => parse_number(name, &s, min, max)?,
            Some(Raw::Json(Value::Number(n))) => {
                n.as_f64().ok_or_else(|| AppError::out_of_range(name, &n, min as f32, max as f32))?
            }
            Some(Raw::Json(other)) => {
                return Err(AppError::invalid(name, format!("{name} must be a number, got {other}"), range(min, max)));
            }
        };
        // Compared as the f32 the renderer will get, so a documented bound such as step = 0.05
        // (an f32 constant) is accepted exactly as written.
        let (v32, min32, max32) = (v as f32, min as f32, max as f32);
        if !(v.is_finite() && v32.is_finite() && (min32..=max32).contains(&v32)) {
            return Err(AppError::out_of_range(name, v, min32, max32));
        }
        Ok(Some(v))
    }

    /// A number with its range from [`RANGES`].
    fn ranged(&mut self, name: &str) -> Result<Option<f64>, AppError> {
        let (_, min, max) = RANGES.iter().find(|r| r.0 == name).copied().unwrap_or((name, f64::MIN, f64::MAX));
        self.number(name, min, max)
    }

    /// An integer in `[min, max]`.
    fn integer(&mut self, name: &str) -> Result<Option<u32>, AppError> {
        let Some(v) = self.ranged(name)? else { return Ok(None) };
        if v.fract() != 0.0 {
            return Err(AppError::invalid(name, format!("{name} = {v} must be a whole number"), "an integer"));
        }
        Ok(Some(v as u32))
    }

    /// Three finite numbers: `x,y,z` text or a JSON array.
    fn vec3(&mut self, name: &str) -> Result<Option<[f32; 3]>, AppError> {
        let Some(parts) = self.list(name)? else { return Ok(None) };
        let allowed = "three finite numbers `x,y,z`";
        if parts.len() != 3 {
            return Err(AppError::invalid(name, format!("{name} needs 3 numbers, got {}", parts.len()), allowed));
        }
        let mut out = [0.0; 3];
        for (o, p) in out.iter_mut().zip(&parts) {
            *o = *p as f32;
            if !o.is_finite() {
                return Err(AppError::invalid(name, format!("{name} has a non-finite component {p}"), allowed));
            }
        }
        Ok(Some(out))
    }

    /// A list of numbers: comma-separated text or a JSON array.
    fn list(&mut self, name: &str) -> Result<Option<Vec<f64>>, AppError> {
        let bad = |what: String| AppError::invalid(name, format!("{name}: {what}"), "comma-separated numbers");
        match self.take(name) {
            None => Ok(None),
            Some(Raw::Text(s) | Raw::Json(Value::String(s))) => s
                .split(',')
                .map(|p| p.trim().parse::<f64>().map_err(|_| bad(format!("`{p}` is not a number"))))
                .collect::<Result<_, _>>()
                .map(Some),
            Some(Raw::Json(Value::Array(a))) => a
                .iter()
                .map(|v| v.as_f64().ok_or_else(|| bad(format!("{v} is not a number"))))
                .collect::<Result<_, _>>()
                .map(Some),
            Some(Raw::Json(other)) => Err(bad(format!("expected a list, got {other}"))),
        }
    }

    /// One of `names`.
    fn choice<T: Copy>(&mut self, name: &str, names: &[(&str, T)]) -> Result<Option<T>, AppError> {
        let Some(s) = self.text(name)? else { return Ok(None) };
        names.iter().find(|(n, _)| n.eq_ignore_ascii_case(s.trim())).map(|(_, v)| Some(*v)).ok_or_else(|| {
            let list: Vec<&str> = names.iter().map(|(n, _)| *n).collect();
            AppError::invalid(name, format!("{name} = `{s}` is not one of {}", list.join(", ")), list.join(", "))
        })
    }

    /// Names left over after parsing.
    fn has(&self, name: &str) -> bool {
        self.0.contains_key(name)
    }

    fn leftover(&self) -> Option<&str> {
        self.0.keys().next().map(String::as_str)
    }
}

fn range(min: f64, max: f64) -> String {
    format!("[{min}, {max}]")
}

fn parse_number(name: &str, s: &str, min: f64, max: f64) -> Result<f64, AppError> {
    let t = s.trim();
    t.parse::<f64>().map_err(|_| {
        AppError::invalid(name, format!("{name} = `{s}` is not a number"), format!("a number in {}", range(min, max)))
    })
}

const ON_OFF: [(&str, bool); 6] =
    [("on", true), ("off", false), ("true", true), ("false", false), ("1", true), ("0", false)];

impl RenderParams {
    /// Parses and validates `fields`; everything but the volume's existence and its default
    /// preset is checked here.
    pub fn parse(mut f: Fields, limits: &Limits) -> Result<Self, AppError> {
        let volume = f.text("volume")?;
        let d = RenderSettings::default();
        let width = f.integer("width")?.unwrap_or(d.width);
        let height = f.integer("height")?.unwrap_or(d.height);
        let pixels = u64::from(width) * u64::from(height);
        if pixels > limits.max_pixels {
            return Err(AppError::invalid(
                "width*height",
                format!("{width} x {height} = {pixels} pixels is more than this server's cap of {}", limits.max_pixels),
                format!("width * height <= {}", limits.max_pixels),
            ));
        }

        let c = OrbitCamera::default();
        let camera = OrbitCamera {
            azimuth_deg: f.number("azimuth", -1e6, 1e6)?.map_or(c.azimuth_deg, |v| v as f32),
            elevation_deg: f.ranged("elevation")?.map_or(c.elevation_deg, |v| v as f32),
            zoom: f.ranged("zoom")?.map_or(c.zoom, |v| v as f32),
            target: f.vec3("target")?.map_or(c.target, glam::Vec3::from),
            projection: f
                .choice(
                    "projection",
                    &[("perspective", Projection::Perspective), ("orthographic", Projection::Orthographic)],
                )?
                .unwrap_or(c.projection),
            fov_y_deg: f.ranged("fov")?.map_or(c.fov_y_deg, |v| v as f32),
            up: f.choice("up", &UpAxis::ALL.map(|a| (a.name(), a)))?.unwrap_or(c.up),
        };

        let auto = f.choice("quality", &[("manual", false), ("auto", true)])?.unwrap_or(false);
        let budget = f.number("budget_db", f64::from(BUDGET_RANGE_DB.0), f64::from(BUDGET_RANGE_DB.1))?;
        if auto {
            if let Some(name) = CHOSEN_BY_AUTO.into_iter().find(|n| f.has(n)) {
                return Err(AppError::invalid(
                    name,
                    format!("`{name}` is chosen by quality=auto: give one or the other"),
                    "quality=manual (the default) to set it",
                ));
            }
        } else if budget.is_some() {
            return Err(AppError::invalid("budget_db", "budget_db applies only with quality=auto", "quality=auto"));
        }
        let auto_budget_db = auto.then(|| budget.map_or(DEFAULT_BUDGET_DB, |b| b as f32));
        let pipeline = f.choice("pipeline", &Pipeline::ALL.map(|p| (p.name(), p)))?.unwrap_or(d.pipeline);
        let step = f.ranged("step")?.map_or(d.step, |v| v as f32);
        let skip_threshold = f.ranged("threshold")?.map_or(d.skip_threshold, |v| v as f32);
        let early_termination = f.ranged("early_termination")?.map_or(d.early_termination, |v| v as f32);
        let background = parse_background(&mut f)?.unwrap_or(d.background);
        let rgbo_precision = f.choice("rgbo", &RgboPrecision::ALL.map(|p| (p.name(), p)))?.unwrap_or(d.rgbo_precision);
        let reconstruction =
            f.choice("reconstruction", &Reconstruction::ALL.map(|r| (r.name(), r)))?.unwrap_or(d.reconstruction);
        let jitter = f.choice("jitter", &ON_OFF)?.unwrap_or(d.jitter);
        let empty_space_skipping = f.choice("empty_space", &ON_OFF)?.unwrap_or(d.empty_space_skipping);
        let simd = f.choice("simd", &ON_OFF)?.unwrap_or(d.simd);
        let (mode, iso_value, window) = parse_mode(&mut f)?;
        let crop = parse_crop(&mut f)?;
        let passes = f.number("passes", 1.0, f64::from(MAX_PASSES))?.map_or(Ok(1), |v| {
            if v.fract() == 0.0 {
                Ok(v as u32)
            } else {
                Err(AppError::invalid("passes", format!("passes = {v} must be a whole number"), "an integer"))
            }
        })?;
        // Every pass renders the whole frame: the work is bounded like 16 frames of the pixel cap.
        let pass_budget = limits.max_pixels.saturating_mul(16);
        if u64::from(passes).saturating_mul(pixels) > pass_budget {
            return Err(AppError::invalid(
                "passes",
                format!("{passes} passes of {pixels} pixels exceed this server's budget of {pass_budget}"),
                format!("passes * width * height <= {pass_budget}"),
            ));
        }

        let l = Lighting::default();
        let m = Material::default();
        let material = Material {
            ambient: f.ranged("ambient")?.map_or(m.ambient, |v| v as f32),
            diffuse: f.ranged("diffuse")?.map_or(m.diffuse, |v| v as f32),
            specular: f.ranged("specular")?.map_or(m.specular, |v| v as f32),
            shininess: f.ranged("shininess")?.map_or(m.shininess, |v| v as f32),
        };
        let lighting = Lighting {
            enabled: f.choice("shading", &ON_OFF)?.unwrap_or(l.enabled),
            material,
            light: parse_light(&mut f)?.unwrap_or(l.light),
            surface_gradient: f.number("surface_gradient", 1e-6, 1.0)?.map_or(l.surface_gradient, |v| v as f32),
        };
        let settings = RenderSettings {
            width,
            height,
            pipeline,
            step,
            early_termination,
            skip_threshold,
            background,
            lighting,
            reconstruction,
            jitter,
            empty_space_skipping,
            rgbo_precision,
            // Four-lane sampling: the same image as the scalar loop, so, like empty-space
            // skipping, it is not part of the canonical form (the ETag).
            simd,
            // The widest SIMD path this CPU has (same image on every path).
            simd_path: None,
            parallel: true,
            mode,
            iso_value,
            window,
            crop,
            pass: 0,
        };

        let gradient_opacity = match f.text("gradient_opacity")? {
            None => None,
            Some(s) if s.eq_ignore_ascii_case("off") || s.eq_ignore_ascii_case("null") => Some(None),
            Some(s) => {
                let v = parse_number("gradient_opacity", &s, 0.0, 1e6)?;
                if !(v.is_finite() && v > 0.0 && v <= 1e6 && (v as f32) > 0.0) {
                    return Err(AppError::invalid(
                        "gradient_opacity",
                        format!("gradient_opacity = {v} must be positive and at most 1e6, or `off`"),
                        "(0, 1e6] or off",
                    ));
                }
                Some(Some(v as f32))
            }
        };
        let preset = f.text("preset")?;
        let custom = f.take("transfer_function");
        let mut named = None;
        let transfer = match (preset, custom) {
            (Some(_), Some(_)) => {
                return Err(AppError::invalid(
                    "preset",
                    "give either preset or transfer_function, not both",
                    "one of preset, transfer_function",
                ));
            }
            (Some(name), None) => {
                named = Some(parse_preset(&name)?);
                None
            }
            (None, Some(raw)) => Some((TransferSource::Custom, parse_transfer(raw)?)),
            (None, None) => None,
        };
        let mut params = finish(f, volume, camera, settings, transfer, gradient_opacity)?;
        params.auto_budget_db = auto_budget_db;
        params.preset = named;
        params.passes = passes;
        Ok(params)
    }

    /// With `quality=auto`, measures the scene under the resolved transfer function (`measure`,
    /// e.g. [`SceneFeatures::measure`] of the volume, or a cache of it) and applies the cheapest
    /// pipeline, reconstruction and step predicted to meet the budget (`voxcast_core::quality`).
    /// Call after [`RenderParams::resolve_transfer`]; measuring is a pass over the volume, so not
    /// on an async thread.
    pub fn resolve_quality(
        &mut self,
        measure: impl FnOnce(&TransferFunction) -> SceneFeatures,
    ) -> Result<(), AppError> {
        let (Some(budget), Some(tf)) = (self.auto_budget_db.take(), self.transfer_function()) else { return Ok(()) };
        let choice = quality::choose_with(&measure(tf), budget)
            .map_err(|e| AppError::invalid("budget_db", e.to_string(), "[10, 60]"))?;
        self.settings = choice.apply(&self.settings);
        self.auto = Some(choice);
        Ok(())
    }

    /// Places the named preset (or `default` when the request named no transfer function) for a
    /// volume with histogram `histogram` (`hounsfield`: values in HU), and applies a
    /// `gradient_opacity` parameter. A preset that does not apply to the volume is a 400 naming
    /// `preset`.
    pub fn resolve_transfer(
        &mut self,
        default: NamedPreset,
        histogram: &Histogram,
        hounsfield: bool,
    ) -> Result<(), AppError> {
        if self.transfer.is_none() {
            let preset = self.preset.unwrap_or(default);
            let tf = preset.transfer_function(histogram, hounsfield).map_err(|e| AppError {
                code: "preset_not_applicable",
                ..AppError::invalid(
                    "preset",
                    e.to_string(),
                    "a preset of the volume (GET /api/volumes: defaults.presets)",
                )
            })?;
            self.transfer = Some((TransferSource::Preset(preset), tf));
        }
        if let (Some(g), Some((_, tf))) = (self.gradient_opacity.take(), self.transfer.as_mut()) {
            tf.gradient_opacity = g;
        }
        Ok(())
    }

    /// [`RenderParams::resolve_transfer`] for a registered volume, with its default preset.
    pub fn resolve_transfer_for(&mut self, entry: &crate::entry::VolumeEntry) -> Result<(), AppError> {
        if let (None, Some(p)) = (&self.transfer, self.preset) {
            // The volume's own error: it lists the presets that apply to it.
            entry.preset_tf(p)?;
        }
        self.resolve_transfer(entry.default_preset, &entry.histogram, entry.defaults.hounsfield)
    }

    /// The resolved transfer function (`None` before [`RenderParams::resolve_transfer`]).
    #[must_use]
    pub fn transfer_function(&self) -> Option<&TransferFunction> {
        self.transfer.as_ref().map(|t| &t.1)
    }

    /// A canonical text of everything that determines the image except the volume (which the
    /// ETag adds by content hash): defaults filled in, the transfer function resolved to its
    /// control points, numbers in their shortest round-trip form.
    #[must_use]
    pub fn canonical(&self) -> String {
        #[derive(Serialize)]
        struct Canonical<'a> {
            width: u32,
            height: u32,
            azimuth: f32,
            elevation: f32,
            up: &'a str,
            zoom: f32,
            target: [f32; 3],
            projection: &'a str,
            fov: f32,
            pipeline: &'a str,
            step: f32,
            threshold: f32,
            early_termination: f32,
            background: [f32; 4],
            shading: bool,
            material: Material,
            light: Option<[f32; 3]>,
            surface_gradient: f32,
            rgbo: &'a str,
            reconstruction: &'a str,
            jitter: bool,
            transfer_function: Option<&'a TransferFunction>,
            // Absent at their defaults, so a request without them keeps its earlier ETag.
            #[serde(skip_serializing_if = "Option::is_none")]
            mode: Option<&'a str>,
            #[serde(skip_serializing_if = "Option::is_none")]
            iso: Option<f32>,
            #[serde(skip_serializing_if = "Option::is_none")]
            window: Option<[f32; 2]>,
            #[serde(skip_serializing_if = "Option::is_none")]
            crop: Option<[f32; 6]>,
            #[serde(skip_serializing_if = "Option::is_none")]
            clip: Option<[f32; 4]>,
            #[serde(skip_serializing_if = "Option::is_none")]
            passes: Option<u32>,
        }
        let (s, c) = (&self.settings, &self.camera);
        let canonical = Canonical {
            width: s.width,
            height: s.height,
            azimuth: c.azimuth_deg,
            elevation: c.elevation_deg,
            up: c.up.name(),
            zoom: c.zoom,
            target: c.target.to_array(),
            projection: c.projection.name(),
            fov: c.fov_y_deg,
            // The other modes resample the scalar field whatever the pipeline.
            pipeline: if s.mode == RenderMode::Composite { s.pipeline.name() } else { "-" },
            step: s.step,
            threshold: s.skip_threshold,
            early_termination: s.early_termination,
            background: s.background,
            shading: s.lighting.enabled,
            material: s.lighting.material,
            light: match s.lighting.light {
                Light::Headlight => None,
                Light::Directional(d) => Some(d.to_array()),
            },
            surface_gradient: s.lighting.surface_gradient,
            // Only Levoy's pipeline stores RGBO voxels; the fused image does not depend on it.
            rgbo: if s.pipeline == Pipeline::Levoy { s.rgbo_precision.name() } else { "-" },
            // Levoy's pipeline ignores the reconstruction; empty-space skipping changes no pixel
            // (the core asserts it), so it is not part of the image's identity.
            reconstruction: if s.pipeline == Pipeline::Fused { s.reconstruction.name() } else { "-" },
            jitter: s.jitter,
            transfer_function: self.transfer.as_ref().map(|t| &t.1),
            mode: (s.mode != RenderMode::Composite).then(|| s.mode.name()),
            iso: (s.mode == RenderMode::Isosurface).then_some(s.iso_value),
            window: s.window.filter(|_| s.mode.is_projection()).map(|w| [w.level, w.width]),
            crop: (s.crop.lo != Crop::FULL.lo || s.crop.hi != Crop::FULL.hi).then(|| {
                let (lo, hi) = (s.crop.lo, s.crop.hi);
                [lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]]
            }),
            clip: s.crop.plane.map(|p| {
                let n = glam::Vec3::from(p.normal).normalize();
                [n.x, n.y, n.z, p.offset]
            }),
            passes: (self.passes > 1).then_some(self.passes),
        };
        serde_json::to_string(&canonical).unwrap_or_default()
    }
}

fn finish(
    f: Fields,
    volume: Option<String>,
    camera: OrbitCamera,
    settings: RenderSettings,
    transfer: Option<(TransferSource, TransferFunction)>,
    gradient_opacity: Option<Option<f32>>,
) -> Result<RenderParams, AppError> {
    if let Some(name) = f.leftover() {
        return Err(AppError::unknown_parameter(name, &PARAMETERS));
    }
    // Belt and braces: the core's own checks, with the field names of this API.
    settings.validate().map_err(|e| AppError::invalid("settings", e.to_string(), "see /api/openapi.json"))?;
    camera.validate().map_err(|e| AppError::invalid("camera", e.to_string(), "see /api/openapi.json"))?;
    Ok(RenderParams {
        volume,
        camera,
        settings,
        transfer,
        preset: None,
        gradient_opacity,
        auto_budget_db: None,
        auto: None,
        passes: 1,
    })
}

/// `mode`, `iso` (isosurface only, required there) and `window` with `level` (projections only,
/// both or neither).
fn parse_mode(f: &mut Fields) -> Result<(RenderMode, f32, Option<Window>), AppError> {
    let names = RenderMode::ALL.map(|m| (m.name(), m));
    let mode = f.choice("mode", &names)?.unwrap_or_default();
    let iso = f.number("iso", -3.4e38, 3.4e38)?;
    let window = f.number("window", 1e-30, 3.4e38)?;
    let level = f.number("level", -3.4e38, 3.4e38)?;
    let iso = match (mode, iso) {
        (RenderMode::Isosurface, Some(v)) => v as f32,
        (RenderMode::Isosurface, None) => {
            return Err(AppError::invalid(
                "iso",
                "mode=isosurface needs iso (a value in the volume's units)",
                "a number",
            ));
        }
        (_, Some(_)) => {
            return Err(AppError::invalid("iso", "iso applies only with mode=isosurface", "mode=isosurface"));
        }
        (_, None) => 0.0,
    };
    let window = match (window, level) {
        (None, None) => None,
        (Some(width), Some(level)) if mode.is_projection() => {
            Some(Window { level: level as f32, width: (width as f32).max(f32::MIN_POSITIVE) })
        }
        (Some(_), Some(_)) => {
            let field = "window";
            return Err(AppError::invalid(
                field,
                "window and level apply only with mode=mip, minip or average",
                "a projection mode",
            ));
        }
        (Some(_), None) => return Err(AppError::invalid("level", "window needs level too", "both window and level")),
        (None, Some(_)) => return Err(AppError::invalid("window", "level needs window too", "both window and level")),
    };
    Ok((mode, iso, window))
}

/// `crop=x0,x1,y0,y1,z0,z1` (normalised, `0 <= lo < hi <= 1`) and `clip=nx,ny,nz,offset` (world
/// normal towards the removed side, offset in bounding radii in `[-1, 1]`).
fn parse_crop(f: &mut Fields) -> Result<Crop, AppError> {
    let mut crop = Crop::FULL;
    let box_allowed = "six numbers `x0,x1,y0,y1,z0,z1` with 0 <= low < high <= 1 per axis";
    if let Some(parts) = f.list("crop").map_err(|e| AppError::invalid("crop", e.message, box_allowed))? {
        if parts.len() != 6 {
            return Err(AppError::invalid("crop", format!("crop needs 6 numbers, got {}", parts.len()), box_allowed));
        }
        for axis in 0..3 {
            let (lo, hi) = (parts[2 * axis], parts[2 * axis + 1]);
            if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 1.0) {
                let name = ["x", "y", "z"][axis];
                return Err(AppError::invalid(
                    "crop",
                    format!("crop {name} = [{lo}, {hi}] is not 0 <= low < high <= 1"),
                    box_allowed,
                ));
            }
            (crop.lo[axis], crop.hi[axis]) = (lo as f32, hi as f32);
        }
    }
    let clip_allowed = "four numbers `nx,ny,nz,offset`: a non-zero normal and an offset in [-1, 1]";
    if let Some(parts) = f.list("clip").map_err(|e| AppError::invalid("clip", e.message, clip_allowed))? {
        if parts.len() != 4 {
            return Err(AppError::invalid("clip", format!("clip needs 4 numbers, got {}", parts.len()), clip_allowed));
        }
        let plane = ClipPlane { normal: [parts[0] as f32, parts[1] as f32, parts[2] as f32], offset: parts[3] as f32 };
        let check = Crop { plane: Some(plane), ..Crop::FULL };
        check.validate().map_err(|e| AppError::invalid("clip", e.to_string(), clip_allowed))?;
        crop.plane = Some(plane);
    }
    // The box is stored as f32: a low and high a hair apart may meet.
    crop.validate().map_err(|e| AppError::invalid("crop", e.to_string(), box_allowed))?;
    Ok(crop)
}

/// The preset named `name` (placed per volume later).
pub fn parse_preset(name: &str) -> Result<NamedPreset, AppError> {
    NamedPreset::from_name(name.trim()).ok_or_else(|| {
        let names: Vec<&str> = NamedPreset::ALL.iter().map(|p| p.name()).collect();
        AppError::invalid("preset", format!("unknown preset `{name}`"), names.join(", "))
    })
}

fn parse_background(f: &mut Fields) -> Result<Option<[f32; 4]>, AppError> {
    let allowed = "`#rrggbb`, `#rrggbbaa`, or `r,g,b[,a]` with components in [0, 1]";
    let bad = |msg: String| AppError::invalid("background", msg, allowed);
    if let Some(Raw::Text(s) | Raw::Json(Value::String(s))) = f.0.get("background") {
        if let Some(hex) = s.trim().strip_prefix('#') {
            let hex = hex.to_owned();
            f.take("background");
            if !(hex.len() == 6 || hex.len() == 8) || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
                return Err(bad(format!("background = `#{hex}` is not #rrggbb or #rrggbbaa")));
            }
            let mut out = [0.0, 0.0, 0.0, 1.0];
            for (i, o) in out.iter_mut().enumerate().take(hex.len() / 2) {
                *o = f32::from(u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap_or(0)) / 255.0;
            }
            return Ok(Some(out));
        }
    }
    let Some(parts) = f.list("background").map_err(|e| bad(e.message))? else { return Ok(None) };
    if !(parts.len() == 3 || parts.len() == 4) {
        return Err(bad(format!("background needs 3 or 4 components, got {}", parts.len())));
    }
    let mut out = [0.0, 0.0, 0.0, 1.0];
    for (i, (o, p)) in out.iter_mut().zip(&parts).enumerate() {
        if !(p.is_finite() && (0.0..=1.0).contains(p)) {
            return Err(bad(format!("background component {i} = {p} is outside [0, 1]")));
        }
        *o = *p as f32;
    }
    Ok(Some(out))
}

fn parse_light(f: &mut Fields) -> Result<Option<Light>, AppError> {
    let allowed = "`headlight`, or a direction towards the light `x,y,z` (finite, non-zero)";
    if let Some(Raw::Text(s) | Raw::Json(Value::String(s))) = f.0.get("light") {
        if s.trim().eq_ignore_ascii_case("headlight") {
            f.take("light");
            return Ok(Some(Light::Headlight));
        }
    }
    let Some(d) = f.vec3("light").map_err(|e| AppError::invalid("light", e.message, allowed))? else {
        return Ok(None);
    };
    let d = glam::Vec3::from(d);
    if d.length_squared() == 0.0 || !d.length_squared().is_finite() {
        return Err(AppError::invalid("light", "the light direction must be non-zero", allowed));
    }
    Ok(Some(Light::Directional(d)))
}

/// A transfer function from JSON: `{"colour": [{"x", "rgb"}], "opacity": [{"x", "alpha"}],
/// "gradient_opacity"?}`, validated by the core.
fn parse_transfer(raw: Raw) -> Result<TransferFunction, AppError> {
    let field = "transfer_function";
    let allowed = "{\"colour\": [{\"x\": 0..1, \"rgb\": [r, g, b]}...], \"opacity\": [{\"x\": 0..1, \"alpha\": 0..1}...], \
                   \"gradient_opacity\": null | number > 0}; x sorted, at most 256 points each";
    let value = match raw {
        Raw::Json(v) => v,
        Raw::Text(s) => crate::json::parse_strict(s.as_bytes())
            .map_err(|e| AppError::invalid(field, format!("transfer_function is not JSON: {e}"), allowed))?,
    };
    check_transfer_keys(&value)?;
    let tf: TransferFunction = serde_json::from_value(value)
        .map_err(|e| AppError::invalid(field, format!("malformed transfer_function: {e}"), allowed))?;
    tf.validate().map_err(|e| {
        let path = match &e {
            TransferError::Empty { list } | TransferError::TooMany { list, .. } => format!("{field}.{list}"),
            TransferError::OutOfRange { list, index, field: f, .. } => format!("{field}.{list}[{index}].{f}"),
            TransferError::Unsorted { list, index, .. } => format!("{field}.{list}[{index}].x"),
            TransferError::GradientReference(_) => format!("{field}.gradient_opacity"),
            _ => field.to_owned(),
        };
        AppError { code: "invalid_transfer_function", ..AppError::invalid(path, e.to_string(), allowed) }
    })?;
    Ok(tf)
}

/// Names a transfer function's JSON may use, by level; anything else is refused like an unknown
/// query parameter (`transfer_function.colour[0].rbg`).
fn check_transfer_keys(value: &Value) -> Result<(), AppError> {
    const TOP: [&str; 3] = ["colour", "opacity", "gradient_opacity"];
    const COLOUR: [&str; 2] = ["x", "rgb"];
    const OPACITY: [&str; 2] = ["x", "alpha"];
    let unknown = |path: String, known: &[&str]| AppError {
        code: "unknown_parameter",
        ..AppError::invalid(path.clone(), format!("unknown field `{path}`"), known.join(", "))
    };
    let Value::Object(top) = value else { return Ok(()) };
    for (k, v) in top {
        if !TOP.contains(&k.as_str()) {
            return Err(unknown(format!("transfer_function.{k}"), &TOP));
        }
        let known: &[&str] = match k.as_str() {
            "colour" => &COLOUR,
            "opacity" => &OPACITY,
            _ => continue,
        };
        let Value::Array(points) = v else { continue };
        for (i, p) in points.iter().enumerate() {
            if let Value::Object(point) = p {
                if let Some(bad) = point.keys().find(|n| !known.contains(&n.as_str())) {
                    return Err(unknown(format!("transfer_function.{k}[{i}].{bad}"), known));
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::Preset;

    fn q(pairs: &[(&str, &str)]) -> Result<RenderParams, AppError> {
        let f = Fields::from_query(pairs.iter().map(|(k, v)| ((*k).to_owned(), (*v).to_owned())))?;
        RenderParams::parse(f, &Limits::default())
    }

    #[test]
    fn query_and_json_give_the_same_canonical_form() {
        let mut a = q(&[("width", "64"), ("zoom", "1.5"), ("target", "1,2,3"), ("shading", "off")]).unwrap();
        let f = Fields::from_json(br#"{"width": 64, "zoom": 1.5, "target": [1,2,3], "shading": false}"#).unwrap();
        let mut b = RenderParams::parse(f, &Limits::default()).unwrap();
        let h = Histogram::of(&voxcast_core::procedural::head_phantom([8, 8, 8]));
        a.resolve_transfer(NamedPreset::Range(Preset::HeadPhantom), &h, false).unwrap();
        b.resolve_transfer(NamedPreset::Range(Preset::HeadPhantom), &h, false).unwrap();
        assert_eq!(a.canonical(), b.canonical());
    }

    #[test]
    fn nan_and_infinity_are_out_of_range() {
        for v in ["NaN", "inf", "-inf", "1e999"] {
            let e = q(&[("zoom", v)]).unwrap_err();
            assert_eq!(e.field.as_deref(), Some("zoom"), "{v}");
            assert_eq!(e.code, "out_of_range");
        }
    }

    #[test]
    fn background_forms() {
        let p = q(&[("background", "#ff000080")]).unwrap();
        assert_eq!(p.settings.background, [1.0, 0.0, 0.0, 128.0 / 255.0]);
        let p = q(&[("background", "0,0.5,1")]).unwrap();
        assert_eq!(p.settings.background, [0.0, 0.5, 1.0, 1.0]);
        assert_eq!(q(&[("background", "#12")]).unwrap_err().field.as_deref(), Some("background"));
    }
}
