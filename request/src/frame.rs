//! One frame of a request, set up and rendered by one function for the server (whole frames,
//! each refinement pass of `passes`) and the viewer's workers (bands of rows): the frame's
//! settings ([`RenderRequest::frame_settings`]), the validated [`Prepared`] frame with the
//! caller's gate, the volume's kept classification and, for Levoy's pipeline, the RGBO volume
//! from the caller's [`RgboCache`] ([`render_frame`]).
//!
//! What the viewer adds to a request ([`FrameOptions`]: the pass, a coarse step, a frozen light)
//! is the identity for the server, so a server's frame is a worker's with the default options.

use crate::fields::Fields;
use crate::{RenderRequest, RequestError, RgboCache};
use voxcast_core::{
    Clock, Frame, Interrupt, KeptClassification, OrbitCamera, Pipeline, Prepared, RenderError, RenderMode,
    RenderSettings, STEP_RANGE, Shader, Volume,
};

/// The names [`FrameOptions::parse`] reads.
pub const OPTIONS: [&str; 3] = ["pass", "step_factor", "shade_as"];

/// The range of [`FrameOptions::step_factor`].
pub const STEP_FACTOR_RANGE: (f32, f32) = (1.0, 80.0);

/// How one frame of a request is rendered, beyond the request itself. The default is the
/// request's plain frame, as the server renders it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameOptions {
    /// The refinement pass this frame is (`voxcast_core::passes`): 0 is the plain frame; the
    /// viewer averages passes 0 .. N-1 as the server's `passes=N` does.
    pub pass: u32,
    /// Multiplies the step the frame renders with, after `quality=auto`'s choice (capped at the
    /// core's largest step): how the viewer's coarse frames while dragging honour the coarse
    /// setting in every mode. 1 renders the step as given or chosen.
    pub step_factor: f32,
    /// Shade as the camera at this `[azimuth, elevation]` would (same up axis), instead of the
    /// frame's own: a light that stays fixed in the world while the view moves. Levoy's RGBO
    /// volume depends on the view only through the shading, so frames that share it reuse one
    /// RGBO volume across orbit steps. `None`: the frame's own view.
    pub shade_as: Option<[f32; 2]>,
}

impl Default for FrameOptions {
    fn default() -> Self {
        Self { pass: 0, step_factor: 1.0, shade_as: None }
    }
}

impl FrameOptions {
    /// The options in `fields` ([`OPTIONS`]; absent ones at their defaults), refusing any other
    /// name: `pass` a whole number, `step_factor` in [`STEP_FACTOR_RANGE`], `shade_as` two
    /// finite numbers (or `null`/`off` for none).
    pub fn parse(mut f: Fields) -> Result<Self, RequestError> {
        let d = Self::default();
        let pass = match f.number("pass", 0.0, f64::from(u32::MAX))? {
            Some(v) if v.fract() != 0.0 => {
                return Err(RequestError::invalid("pass", format!("pass = {v} must be a whole number"), "an integer"));
            }
            Some(v) => v as u32,
            None => d.pass,
        };
        let (lo, hi) = STEP_FACTOR_RANGE;
        let step_factor = f.number("step_factor", f64::from(lo), f64::from(hi))?.map_or(d.step_factor, |v| v as f32);
        let shade_as = if f.is_null("shade_as") {
            f.take("shade_as");
            None
        } else {
            let allowed = "two finite numbers `azimuth,elevation` (degrees), or null";
            match f.list("shade_as").map_err(|e| RequestError::invalid("shade_as", e.message, allowed))? {
                None => d.shade_as,
                Some(v) => match v[..] {
                    [a, e] if (a as f32).is_finite() && (e as f32).is_finite() => Some([a as f32, e as f32]),
                    _ => return Err(RequestError::invalid("shade_as", format!("shade_as = {v:?}"), allowed)),
                },
            }
        };
        if let Some(name) = f.leftover() {
            return Err(RequestError::unknown_parameter(name, &OPTIONS));
        }
        Ok(Self { pass, step_factor, shade_as })
    }
}

impl RenderRequest {
    /// The settings a frame of this request with `options` renders with: the request's (after
    /// `quality=auto`, once resolved) with the pass, and the step times the step factor, capped
    /// at the core's largest step.
    #[must_use]
    pub fn frame_settings(&self, options: &FrameOptions) -> RenderSettings {
        let mut s = RenderSettings { pass: options.pass, ..self.settings };
        if options.step_factor != 1.0 {
            s.step = (s.step * options.step_factor).min(STEP_RANGE.1);
        }
        s
    }
}

/// Whether a frame with `settings` renders from an RGBO volume: Levoy's pipeline compositing (the
/// other modes resample the scalar field).
#[must_use]
pub fn uses_rgbo(settings: &RenderSettings) -> bool {
    settings.pipeline == Pipeline::Levoy && settings.mode == RenderMode::Composite
}

/// What a frame renders: the volume, the classification kept for its frames, and where Levoy's
/// RGBO volume comes from (a cache and the volume's identity in it; `None`: built for the frame
/// and dropped).
#[derive(Clone, Copy, Debug)]
pub struct Scene<'a> {
    pub volume: &'a Volume,
    pub classified: &'a KeptClassification,
    pub rgbo: Option<(&'a RgboCache, u128)>,
}

/// Why a frame was not rendered.
#[derive(Clone, Debug, PartialEq)]
pub enum FrameError {
    /// A value of the request the core refused, in the request's names.
    Invalid(RequestError),
    /// The gate said stop.
    Cancelled,
    /// Nothing a request field causes: an unresolved transfer function, a SIMD path this CPU
    /// lacks.
    Failed(String),
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Invalid(e) => e.fmt(f),
            Self::Cancelled => RenderError::Cancelled.fmt(f),
            Self::Failed(why) => f.write_str(why),
        }
    }
}

impl std::error::Error for FrameError {}

impl From<RenderError> for FrameError {
    fn from(e: RenderError) -> Self {
        match RequestError::from_render(&e) {
            Some(r) => Self::Invalid(r),
            None if e == RenderError::Cancelled => Self::Cancelled,
            None => Self::Failed(e.to_string()),
        }
    }
}

/// Sets up and renders rows `rows` (`None`: all) of the frame of `request` with `options` on
/// `scene`. The request's transfer function and `quality=auto` must be resolved
/// ([`RenderRequest::resolve_transfer`], [`RenderRequest::resolve_quality`]).
///
/// The frame is [`Prepared`] from the request's camera and [`RenderRequest::frame_settings`];
/// `interrupt`, when given, is asked once before the frame's first work (the server's fair turn)
/// and then before every tile; the volume's kept classification is applied; the shader follows
/// [`FrameOptions::shade_as`]; Levoy's RGBO volume comes from the scene's cache, and when this
/// frame built it, the counters say so (T1 and its voxels). The pixels and counters of a band
/// are those rows of the whole frame.
pub fn render_frame(
    scene: &Scene<'_>,
    request: &RenderRequest,
    options: &FrameOptions,
    rows: Option<(u32, u32)>,
    interrupt: Option<Interrupt<'_>>,
    clock: Clock,
) -> Result<Frame, FrameError> {
    let volume = scene.volume;
    let tf = request.transfer_function().ok_or_else(|| FrameError::Failed("transfer function not resolved".into()))?;
    let settings = request.frame_settings(options);
    let mut prepared = Prepared::new(volume, tf, &request.camera, &settings)?;
    if let Some(i) = interrupt {
        prepared = prepared.with_interrupt(i);
        // Stopped or cancelled before the first tile (the check also waits for a fair turn).
        let go = i.0.go_on();
        i.0.band_done();
        if !go {
            return Err(FrameError::Cancelled);
        }
    }
    // After the fair turn: the classification is the frame's first work.
    prepared = scene.classified.apply(prepared);
    if let Some([azimuth_deg, elevation_deg]) = options.shade_as {
        let shading = OrbitCamera { azimuth_deg, elevation_deg, ..request.camera };
        let radius = volume.world_half_extent().length();
        let view = shading.view(radius, settings.width, settings.height).map_err(RenderError::from)?;
        let (lo, hi) = volume.value_range();
        prepared.shader = Shader::new(&settings.lighting, view.forward, hi - lo, volume.min_spacing());
    }
    let (y0, y1) = rows.unwrap_or((0, settings.height));
    match scene.rgbo {
        Some((cache, id)) if uses_rgbo(&settings) => {
            let (rgbo, built) = cache.get_or_build(id, &prepared.rgbo_key(), || prepared.build_rgbo(clock));
            let mut frame = prepared.render_rows(y0, y1, Some(&rgbo), clock)?;
            if built {
                let s = &mut frame.stats;
                (s.rgbo_built, s.rgbo_build_seconds, s.voxels_classified, s.voxels_shaded) =
                    (true, rgbo.build_seconds, rgbo.voxels_classified, rgbo.voxels_shaded);
            }
            Ok(frame)
        }
        _ => Ok(prepared.render_rows(y0, y1, None, clock)?),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Limits, RgboPolicy};
    use voxcast_core::procedural::head_phantom;
    use voxcast_core::{Preset, system_clock};

    fn request(pairs: &[(&str, &str)]) -> RenderRequest {
        let f = Fields::from_query(pairs.iter().map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))).unwrap();
        let mut r = RenderRequest::parse(f, &Limits::default()).unwrap();
        let h = voxcast_core::histogram::Histogram::of(&head_phantom([4, 4, 4]));
        r.resolve_transfer(voxcast_core::presets::NamedPreset::Range(Preset::HeadPhantom), &h, false).unwrap();
        r
    }

    fn options(json: &str) -> Result<FrameOptions, RequestError> {
        FrameOptions::parse(Fields::from_json(json.as_bytes()).unwrap())
    }

    #[test]
    fn options_parse_with_their_defaults_and_name_what_is_wrong() {
        assert_eq!(options("{}"), Ok(FrameOptions::default()));
        let o = options(r#"{"pass": 3, "step_factor": 2.5, "shade_as": [10, -20]}"#).unwrap();
        assert_eq!(o, FrameOptions { pass: 3, step_factor: 2.5, shade_as: Some([10.0, -20.0]) });
        assert_eq!(options(r#"{"shade_as": null}"#).unwrap().shade_as, None);
        for (json, field) in [
            (r#"{"pass": 1.5}"#, "pass"),
            (r#"{"pass": -1}"#, "pass"),
            (r#"{"step_factor": 0.5}"#, "step_factor"),
            (r#"{"step_factor": 81}"#, "step_factor"),
            (r#"{"step_factor": "NaN"}"#, "step_factor"),
            (r#"{"shade_as": [1]}"#, "shade_as"),
            (r#"{"shade_as": "up"}"#, "shade_as"),
            (r#"{"passes": 2}"#, "passes"),
        ] {
            let e = options(json).unwrap_err();
            assert_eq!(e.field.as_deref(), Some(field), "{json}: {e}");
            assert!(e.message.contains(field), "{json}: {e}");
        }
    }

    #[test]
    fn the_frame_settings_take_the_pass_and_the_step_factor_capped() {
        let r = request(&[("step", "0.5")]);
        assert_eq!(r.frame_settings(&FrameOptions::default()), r.settings);
        let s = r.frame_settings(&FrameOptions { pass: 2, step_factor: 3.0, shade_as: None });
        assert_eq!((s.pass, s.step), (2, 1.5));
        let capped = r.frame_settings(&FrameOptions { step_factor: 80.0, ..FrameOptions::default() });
        assert_eq!(capped.step, STEP_RANGE.1);
    }

    #[test]
    fn bands_of_a_frame_are_rows_of_the_cores_whole_frame_for_both_pipelines() {
        let volume = head_phantom([24, 24, 12]);
        let classified = KeptClassification::default();
        let cache = RgboCache::new(RgboPolicy::WORKER);
        for pipeline in ["fused", "levoy"] {
            let r = request(&[("width", "20"), ("height", "17"), ("pipeline", pipeline)]);
            let tf = r.transfer_function().unwrap();
            let full = voxcast_core::render(&volume, tf, &r.camera, &r.settings).unwrap();
            // The server's frame: whole, no cache.
            let alone = Scene { volume: &volume, classified: &classified, rgbo: None };
            let whole = render_frame(&alone, &r, &FrameOptions::default(), None, None, system_clock).unwrap();
            assert!(whole.image == full.image, "{pipeline}");
            assert_eq!(whole.stats.samples, full.stats.samples);
            // A worker's bands, with a cache: one build for the frame.
            let scene = Scene { rgbo: Some((&cache, 0)), ..alone };
            let (mut rgba, mut builds) = (Vec::new(), 0);
            for rows in [(0, 5), (5, 6), (6, 17)] {
                let band = render_frame(&scene, &r, &FrameOptions::default(), Some(rows), None, system_clock).unwrap();
                builds += u32::from(band.stats.rgbo_built);
                rgba.extend(band.image.rgba);
            }
            assert!(rgba == full.image.rgba, "{pipeline}");
            assert_eq!(builds, u32::from(pipeline == "levoy"), "{pipeline}");
        }
    }

    #[test]
    fn a_gate_is_asked_before_the_first_work_and_a_refused_request_names_its_field() {
        let volume = head_phantom([16, 16, 8]);
        let classified = KeptClassification::default();
        let scene = Scene { volume: &volume, classified: &classified, rgbo: None };
        let r = request(&[("width", "16"), ("height", "8")]);
        let never = || false;
        let e = render_frame(&scene, &r, &FrameOptions::default(), None, Some(Interrupt(&never)), system_clock);
        assert_eq!(e.unwrap_err(), FrameError::Cancelled);
        assert_eq!(FrameError::Cancelled.to_string(), "the render was cancelled");
        // A step the request allows, pushed past the core's range by nothing but a caller.
        let tiny = FrameOptions { step_factor: 0.001, ..FrameOptions::default() };
        let Err(FrameError::Invalid(e)) = render_frame(&scene, &r, &tiny, None, None, system_clock) else {
            panic!("a step below the core's range is refused");
        };
        assert_eq!((e.code, e.field.as_deref()), ("out_of_range", Some("step")));
        let mut unresolved = r.clone();
        unresolved.transfer = None;
        let e = render_frame(&scene, &unresolved, &FrameOptions::default(), None, None, system_clock);
        assert!(matches!(e, Err(FrameError::Failed(_))));
    }
}
