//! A render request: raw fields (a query string or a JSON body, [`Fields`]) parsed into one
//! validated [`RenderRequest`] before any work starts, with the server's public names
//! ([`crate::PARAMETERS`]). The server renders it to a PNG, the viewer's workers render bands of
//! it, and both set its frames up alike ([`crate::frame`]).
//!
//! A query string and a JSON body with the same values give the same request, the same
//! canonical form and so the same ETag. Every rejection names the field and what it accepts
//! ([`RequestError`]).

use crate::RequestError;
use crate::features::FeatureCache;
use crate::fields::{Fields, ON_OFF, Raw, parse_number};
use crate::names::{CHOSEN_BY_AUTO, DEFAULT_BUDGET_DB, PARAMETERS};
use crate::probes::ProbeCache;
use crate::transfer::parse_transfer;
use serde::Serialize;
use serde_json::Value;
use voxcast_core::histogram::Histogram;
use voxcast_core::passes::MAX_PASSES;
use voxcast_core::presets::NamedPreset;
use voxcast_core::quality::{AutoChoice, BUDGET_RANGE_DB};
use voxcast_core::quality_probe::Probed;
use voxcast_core::{
    ClipPlane, Crop, Light, Lighting, Material, OrbitCamera, Pipeline, Projection, Reconstruction, RenderMode,
    RenderSettings, RgboPrecision, TransferFunction, UpAxis, Volume, Window,
};

/// Limits that depend on who renders (a server's configuration, the viewer's canvas) rather
/// than on the renderer.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Largest `width * height`; `passes * width * height` may be at most 16 times this.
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
pub struct RenderRequest {
    /// Volume id; `None` means the server's default volume.
    pub volume: Option<String>,
    pub camera: OrbitCamera,
    pub settings: RenderSettings,
    /// `None` until [`RenderRequest::resolve_transfer`] gives it the volume's default preset.
    pub transfer: Option<(TransferSource, TransferFunction)>,
    /// A `preset` given by name, placed per volume by [`RenderRequest::resolve_transfer`].
    pub preset: Option<NamedPreset>,
    /// `gradient_opacity` given as a parameter, until [`RenderRequest::resolve_transfer`] applies
    /// it over the preset's value (over a body's transfer function, parsing does).
    gradient_opacity: Option<Option<f32>>,
    /// `quality=auto`: the PSNR budget (dB), until [`RenderRequest::resolve_quality`] applies it.
    pub auto_budget_db: Option<f32>,
    /// What `quality=auto` chose, once resolved.
    pub auto: Option<AutoChoice>,
    /// The probes behind that choice.
    pub auto_probe: Option<Probed>,
    /// Refinement passes averaged into the image (`passes`, 1 = the plain frame).
    pub passes: u32,
    /// Whether `pipeline` was given; else [`RenderRequest::resolve_pipeline`] takes the volume's.
    pipeline_given: bool,
}

impl RenderRequest {
    /// Parses and validates `fields`; everything but the volume's existence and its default
    /// preset is checked here.
    pub fn parse(mut f: Fields, limits: &Limits) -> Result<Self, RequestError> {
        let volume = f.text("volume")?;
        let d = RenderSettings::default();
        let width = f.integer("width")?.unwrap_or(d.width);
        let height = f.integer("height")?.unwrap_or(d.height);
        let pixels = u64::from(width) * u64::from(height);
        if pixels > limits.max_pixels {
            return Err(RequestError::invalid(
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
                return Err(RequestError::invalid(
                    name,
                    format!("`{name}` is chosen by quality=auto: give one or the other"),
                    "quality=manual (the default) to set it",
                ));
            }
        } else if budget.is_some() {
            return Err(RequestError::invalid("budget_db", "budget_db applies only with quality=auto", "quality=auto"));
        }
        let auto_budget_db = auto.then(|| budget.map_or(DEFAULT_BUDGET_DB, |b| b as f32));
        let pipeline_given = f.has("pipeline");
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
                Err(RequestError::invalid("passes", format!("passes = {v} must be a whole number"), "an integer"))
            }
        })?;
        // Every pass renders the whole frame: the work is bounded like 16 frames of the pixel cap.
        let pass_budget = limits.max_pixels.saturating_mul(16);
        if u64::from(passes).saturating_mul(pixels) > pass_budget {
            return Err(RequestError::invalid(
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
                    return Err(RequestError::invalid(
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
        let mut transfer = match (preset, custom) {
            (Some(_), Some(_)) => {
                return Err(RequestError::invalid(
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
        // Over the body's own value now; over a preset's once it is placed (`resolve_transfer`).
        let gradient_opacity = match (gradient_opacity, transfer.as_mut()) {
            (Some(g), Some((_, tf))) => {
                tf.gradient_opacity = g;
                None
            }
            (g, _) => g,
        };
        let mut params = finish(f, volume, camera, settings, transfer, gradient_opacity)?;
        params.auto_budget_db = auto_budget_db;
        params.preset = named;
        params.passes = passes;
        params.pipeline_given = pipeline_given;
        Ok(params)
    }

    /// A request naming no pipeline renders by the volume's default (`default`: Levoy's for a
    /// label map, `voxcast_core::defaults`); `quality=auto` chooses among the fused
    /// reconstructions, so it stays on the fused pipeline.
    pub fn resolve_pipeline(&mut self, default: Pipeline) {
        if self.names_pipeline() {
            return;
        }
        self.settings.pipeline = default;
    }

    /// Whether the pipeline is settled without the volume: given, or fused for `quality=auto`.
    #[must_use]
    pub fn names_pipeline(&self) -> bool {
        self.pipeline_given || self.auto_budget_db.is_some()
    }

    /// With `quality=auto`, chooses the cheapest fused reconstruction and step measured to meet
    /// the budget in this view: the scene's features under the resolved transfer function order
    /// the candidates by predicted cost (`features`, kept per volume identity `hash` and transfer
    /// function), and small probe frames of this view measure them
    /// (`voxcast_core::quality_probe`, kept per view bucket in `probes`). Call after
    /// [`RenderRequest::resolve_transfer`]; measuring and probing read the volume, so not on an
    /// async thread.
    ///
    /// # Errors
    /// The budget out of range, or the core's refusal of the frame's settings.
    pub fn resolve_quality(
        &mut self,
        hash: u128,
        volume: &Volume,
        features: &FeatureCache,
        probes: &ProbeCache,
    ) -> Result<AutoReuse, RequestError> {
        let (Some(budget), Some(tf)) = (self.auto_budget_db, self.transfer_function()) else {
            return Ok(AutoReuse::default());
        };
        let (min, max) = BUDGET_RANGE_DB;
        if !(min..=max).contains(&budget) {
            return Err(RequestError::out_of_range("budget_db", f64::from(budget), f64::from(min), f64::from(max)));
        }
        let (f, features_cached) = features.get_or_measure(hash, volume, tf);
        let (probed, probe_cached) =
            probes.get_or_probe(hash, volume, tf, &self.camera, &self.settings, &f, budget).map_err(|e| {
                RequestError::from_render(&e).unwrap_or_else(|| RequestError::invalid("quality", e.to_string(), "auto"))
            })?;
        self.auto_budget_db = None;
        self.settings = probed.choice.apply(&self.settings);
        self.auto = Some(probed.choice);
        self.auto_probe = Some(probed);
        Ok(AutoReuse { features_cached, probe_cached })
    }

    /// Places the named preset (or `default` when the request named no transfer function) for a
    /// volume with histogram `histogram` (`hounsfield`: values in HU), and applies a
    /// `gradient_opacity` parameter over it. A preset that does not apply to the volume is a 400
    /// naming `preset`. Nothing is left to do when the body gave the transfer function
    /// ([`RenderRequest::transfer_function`] is then `Some` from parsing on).
    pub fn resolve_transfer(
        &mut self,
        default: NamedPreset,
        histogram: &Histogram,
        hounsfield: bool,
    ) -> Result<(), RequestError> {
        if self.transfer.is_none() {
            let preset = self.preset.unwrap_or(default);
            let tf = preset.transfer_function(histogram, hounsfield).map_err(|e| RequestError {
                code: "preset_not_applicable",
                ..RequestError::invalid(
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

    /// The resolved transfer function (`None` before [`RenderRequest::resolve_transfer`]).
    #[must_use]
    pub fn transfer_function(&self) -> Option<&TransferFunction> {
        self.transfer.as_ref().map(|t| &t.1)
    }

    /// The request as a JSON body in the public names, every field given (the pipeline too, so
    /// the body no longer takes the volume's default pipeline): what
    /// [`RenderRequest::parse`] reads back as this request (before `quality=auto` is resolved; a
    /// resolved transfer function is written as its control points). The viewer starts its
    /// controls from the body of the default request.
    #[must_use]
    pub fn to_body(&self) -> String {
        #[derive(Serialize)]
        #[serde(untagged)]
        enum Either<'a, T> {
            Name(&'a str),
            Value(T),
        }
        #[derive(Serialize)]
        struct Body<'a> {
            #[serde(skip_serializing_if = "Option::is_none")]
            volume: Option<&'a str>,
            width: u32,
            height: u32,
            azimuth: f32,
            elevation: f32,
            up: &'a str,
            zoom: f32,
            target: [f32; 3],
            projection: &'a str,
            fov: f32,
            quality: &'a str,
            #[serde(skip_serializing_if = "Option::is_none")]
            budget_db: Option<f32>,
            #[serde(skip_serializing_if = "Option::is_none")]
            pipeline: Option<&'a str>,
            #[serde(skip_serializing_if = "Option::is_none")]
            step: Option<f32>,
            #[serde(skip_serializing_if = "Option::is_none")]
            reconstruction: Option<&'a str>,
            threshold: f32,
            early_termination: f32,
            background: [f32; 4],
            shading: bool,
            ambient: f32,
            diffuse: f32,
            specular: f32,
            shininess: f32,
            light: Either<'a, [f32; 3]>,
            surface_gradient: f32,
            rgbo: &'a str,
            jitter: bool,
            empty_space: bool,
            simd: bool,
            mode: &'a str,
            #[serde(skip_serializing_if = "Option::is_none")]
            iso: Option<f32>,
            #[serde(skip_serializing_if = "Option::is_none")]
            window: Option<f32>,
            #[serde(skip_serializing_if = "Option::is_none")]
            level: Option<f32>,
            crop: [f32; 6],
            #[serde(skip_serializing_if = "Option::is_none")]
            clip: Option<[f32; 4]>,
            passes: u32,
            #[serde(skip_serializing_if = "Option::is_none")]
            gradient_opacity: Option<Either<'a, f32>>,
            #[serde(skip_serializing_if = "Option::is_none")]
            preset: Option<&'a str>,
            #[serde(skip_serializing_if = "Option::is_none")]
            transfer_function: Option<&'a TransferFunction>,
        }
        let (s, c, m) = (&self.settings, &self.camera, &self.settings.lighting.material);
        let auto = self.auto_budget_db.is_some();
        let manual = |v| (!auto).then_some(v);
        let (lo, hi) = (s.crop.lo, s.crop.hi);
        let body = Body {
            volume: self.volume.as_deref(),
            width: s.width,
            height: s.height,
            azimuth: c.azimuth_deg,
            elevation: c.elevation_deg,
            up: c.up.name(),
            zoom: c.zoom,
            target: c.target.to_array(),
            projection: c.projection.name(),
            fov: c.fov_y_deg,
            quality: if auto { "auto" } else { "manual" },
            budget_db: self.auto_budget_db,
            pipeline: manual(s.pipeline.name()),
            step: (!auto).then_some(s.step),
            reconstruction: manual(s.reconstruction.name()),
            threshold: s.skip_threshold,
            early_termination: s.early_termination,
            background: s.background,
            shading: s.lighting.enabled,
            ambient: m.ambient,
            diffuse: m.diffuse,
            specular: m.specular,
            shininess: m.shininess,
            light: match s.lighting.light {
                Light::Headlight => Either::Name("headlight"),
                Light::Directional(d) => Either::Value(d.to_array()),
            },
            surface_gradient: s.lighting.surface_gradient,
            rgbo: s.rgbo_precision.name(),
            jitter: s.jitter,
            empty_space: s.empty_space_skipping,
            simd: s.simd,
            mode: s.mode.name(),
            iso: (s.mode == RenderMode::Isosurface).then_some(s.iso_value),
            window: s.window.map(|w| w.width),
            level: s.window.map(|w| w.level),
            crop: [lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]],
            clip: s.crop.plane.map(|p| [p.normal[0], p.normal[1], p.normal[2], p.offset]),
            passes: self.passes,
            gradient_opacity: self.gradient_opacity.map(|g| g.map_or(Either::Name("off"), Either::Value)),
            preset: self.preset.filter(|_| self.transfer.is_none()).map(|p| p.name()),
            transfer_function: self.transfer_function(),
        };
        serde_json::to_string(&body).unwrap_or_default()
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
) -> Result<RenderRequest, RequestError> {
    if let Some(name) = f.leftover() {
        return Err(RequestError::unknown_parameter(name, &PARAMETERS));
    }
    // Belt and braces: the core's own checks, with the field names of this API.
    settings.validate().map_err(|e| RequestError::invalid("settings", e.to_string(), "see /api/openapi.json"))?;
    camera.validate().map_err(|e| RequestError::invalid("camera", e.to_string(), "see /api/openapi.json"))?;
    Ok(RenderRequest {
        volume,
        camera,
        settings,
        transfer,
        preset: None,
        gradient_opacity,
        auto_budget_db: None,
        auto_probe: None,
        auto: None,
        passes: 1,
        pipeline_given: false,
    })
}

/// `mode`, `iso` (isosurface only, required there) and `window` with `level` (projections only,
/// both or neither).
fn parse_mode(f: &mut Fields) -> Result<(RenderMode, f32, Option<Window>), RequestError> {
    let names = RenderMode::ALL.map(|m| (m.name(), m));
    let mode = f.choice("mode", &names)?.unwrap_or_default();
    let iso = f.number("iso", -3.4e38, 3.4e38)?;
    let window = f.number("window", 1e-30, 3.4e38)?;
    let level = f.number("level", -3.4e38, 3.4e38)?;
    let iso = match (mode, iso) {
        (RenderMode::Isosurface, Some(v)) => v as f32,
        (RenderMode::Isosurface, None) => {
            return Err(RequestError::invalid(
                "iso",
                "mode=isosurface needs iso (a value in the volume's units)",
                "a number",
            ));
        }
        (_, Some(_)) => {
            return Err(RequestError::invalid("iso", "iso applies only with mode=isosurface", "mode=isosurface"));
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
            return Err(RequestError::invalid(
                field,
                "window and level apply only with mode=mip, minip or average",
                "a projection mode",
            ));
        }
        (Some(_), None) => {
            return Err(RequestError::invalid("level", "window needs level too", "both window and level"));
        }
        (None, Some(_)) => {
            return Err(RequestError::invalid("window", "level needs window too", "both window and level"));
        }
    };
    Ok((mode, iso, window))
}

/// `crop=x0,x1,y0,y1,z0,z1` (normalised, `0 <= lo < hi <= 1`) and `clip=nx,ny,nz,offset` (world
/// normal towards the removed side, offset in bounding radii in `[-1, 1]`).
fn parse_crop(f: &mut Fields) -> Result<Crop, RequestError> {
    let mut crop = Crop::FULL;
    let box_allowed = "six numbers `x0,x1,y0,y1,z0,z1` with 0 <= low < high <= 1 per axis";
    if let Some(parts) = f.list("crop").map_err(|e| RequestError::invalid("crop", e.message, box_allowed))? {
        if parts.len() != 6 {
            return Err(RequestError::invalid(
                "crop",
                format!("crop needs 6 numbers, got {}", parts.len()),
                box_allowed,
            ));
        }
        for axis in 0..3 {
            let (lo, hi) = (parts[2 * axis], parts[2 * axis + 1]);
            if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 1.0) {
                let name = ["x", "y", "z"][axis];
                return Err(RequestError::invalid(
                    "crop",
                    format!("crop {name} = [{lo}, {hi}] is not 0 <= low < high <= 1"),
                    box_allowed,
                ));
            }
            (crop.lo[axis], crop.hi[axis]) = (lo as f32, hi as f32);
        }
    }
    let clip_allowed = "four numbers `nx,ny,nz,offset`: a non-zero normal and an offset in [-1, 1]";
    if let Some(parts) = f.list("clip").map_err(|e| RequestError::invalid("clip", e.message, clip_allowed))? {
        if parts.len() != 4 {
            return Err(RequestError::invalid(
                "clip",
                format!("clip needs 4 numbers, got {}", parts.len()),
                clip_allowed,
            ));
        }
        let plane = ClipPlane { normal: [parts[0] as f32, parts[1] as f32, parts[2] as f32], offset: parts[3] as f32 };
        let check = Crop { plane: Some(plane), ..Crop::FULL };
        check.validate().map_err(|e| RequestError::invalid("clip", e.to_string(), clip_allowed))?;
        crop.plane = Some(plane);
    }
    // The box is stored as f32: a low and high a hair apart may meet.
    crop.validate().map_err(|e| RequestError::invalid("crop", e.to_string(), box_allowed))?;
    Ok(crop)
}

/// The preset named `name` (placed per volume later).
pub fn parse_preset(name: &str) -> Result<NamedPreset, RequestError> {
    NamedPreset::from_name(name.trim()).ok_or_else(|| {
        let names: Vec<&str> = NamedPreset::ALL.iter().map(|p| p.name()).collect();
        RequestError::invalid("preset", format!("unknown preset `{name}`"), names.join(", "))
    })
}

fn parse_background(f: &mut Fields) -> Result<Option<[f32; 4]>, RequestError> {
    let allowed = "`#rrggbb`, `#rrggbbaa`, or `r,g,b[,a]` with components in [0, 1]";
    let bad = |msg: String| RequestError::invalid("background", msg, allowed);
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

fn parse_light(f: &mut Fields) -> Result<Option<Light>, RequestError> {
    let allowed = "`headlight`, or a direction towards the light `x,y,z` (finite, non-zero)";
    if let Some(Raw::Text(s) | Raw::Json(Value::String(s))) = f.0.get("light") {
        if s.trim().eq_ignore_ascii_case("headlight") {
            f.take("light");
            return Ok(Some(Light::Headlight));
        }
    }
    let Some(d) = f.vec3("light").map_err(|e| RequestError::invalid("light", e.message, allowed))? else {
        return Ok(None);
    };
    let d = glam::Vec3::from(d);
    if d.length_squared() == 0.0 || !d.length_squared().is_finite() {
        return Err(RequestError::invalid("light", "the light direction must be non-zero", allowed));
    }
    Ok(Some(Light::Directional(d)))
}

/// What resolving `quality=auto` reused from the caches.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AutoReuse {
    pub features_cached: bool,
    pub probe_cached: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::Preset;

    fn q(pairs: &[(&str, &str)]) -> Result<RenderRequest, RequestError> {
        let f = Fields::from_query(pairs.iter().map(|(k, v)| ((*k).to_owned(), (*v).to_owned())))?;
        RenderRequest::parse(f, &Limits::default())
    }

    #[test]
    fn query_and_json_give_the_same_canonical_form() {
        let mut a = q(&[("width", "64"), ("zoom", "1.5"), ("target", "1,2,3"), ("shading", "off")]).unwrap();
        let f = Fields::from_json(br#"{"width": 64, "zoom": 1.5, "target": [1,2,3], "shading": false}"#).unwrap();
        let mut b = RenderRequest::parse(f, &Limits::default()).unwrap();
        let h = Histogram::of(&voxcast_core::procedural::head_phantom([8, 8, 8]));
        a.resolve_transfer(NamedPreset::Range(Preset::HeadPhantom), &h, false).unwrap();
        b.resolve_transfer(NamedPreset::Range(Preset::HeadPhantom), &h, false).unwrap();
        assert_eq!(a.canonical(), b.canonical());
    }

    #[test]
    fn the_body_of_a_request_parses_back_to_it() {
        let tf = r#"{"colour": [{"x": 0, "rgb": [1, 0.5, 0]}], "opacity": [{"x": 0.1, "alpha": 0}, {"x": 0.9, "alpha": 0.7}]}"#;
        let cases: [&[(&str, &str)]; 7] = [
            &[],
            &[
                ("volume", "ct"),
                ("width", "97"),
                ("azimuth", "12.3"),
                ("elevation", "-40.5"),
                ("up", "-z"),
                ("zoom", "1.7"),
                ("target", "1,-2.5,3"),
                ("projection", "orthographic"),
                ("pipeline", "levoy"),
                ("step", "0.3"),
                ("threshold", "0.02"),
                ("early_termination", "0.9"),
                ("background", "#10204080"),
                ("shading", "off"),
                ("ambient", "0.3"),
                ("specular", "0.1"),
                ("light", "0.5,-0.6,0.8"),
                ("surface_gradient", "0.01"),
                ("rgbo", "f32"),
                ("jitter", "on"),
                ("empty_space", "off"),
                ("simd", "off"),
                ("crop", "0.1,0.9,0,0.5,0.2,1"),
                ("clip", "1,0,1,0.25"),
                ("passes", "4"),
            ],
            &[("quality", "auto"), ("budget_db", "42")],
            &[("mode", "isosurface"), ("iso", "0.4"), ("reconstruction", "catmull-rom")],
            &[("mode", "mip"), ("window", "80"), ("level", "120")],
            &[("preset", "ct-bone"), ("gradient_opacity", "0.2")],
            &[("transfer_function", tf), ("gradient_opacity", "off")],
        ];
        for pairs in cases {
            let r = q(pairs).unwrap();
            let body = r.to_body();
            let back = RenderRequest::parse(Fields::from_json(body.as_bytes()).unwrap(), &Limits::default());
            // A body names the pipeline (but with quality=auto, which chooses it): read back, the
            // request no longer takes the volume's.
            let named = RenderRequest { pipeline_given: r.auto_budget_db.is_none(), ..r.clone() };
            assert_eq!(back.as_ref(), Ok(&named), "{pairs:?}: {body}");
        }
        // Numbers in their shortest form, so a page shows 0.99, not 0.9900000095367432.
        let body = q(&[]).unwrap().to_body();
        assert!(body.contains(r#""early_termination":0.99,"#), "{body}");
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
