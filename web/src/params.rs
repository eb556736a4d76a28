//! A frame's parameters as the page sends them (JSON), resolved to the core's types.
//!
//! Names follow the server's render query (`azimuth`, `elevation`, `zoom`, `projection`,
//! `pipeline`, `step`, `shading`) so the page can ask the server for the same view.

use glam::Vec3;
use serde::{Deserialize, Serialize};
use voxcast_core::{
    ClipPlane, Crop, Light, Lighting, Material, OrbitCamera, Pipeline, Preset, Projection, Reconstruction, RenderMode,
    RenderSettings, RgboPrecision, TransferFunction, UpAxis, Window,
};

/// Everything the page chooses for a frame. Missing fields take the core's defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViewParams {
    pub width: u32,
    pub height: u32,
    pub azimuth: f32,
    pub elevation: f32,
    /// The world axis shown up: `x`, `-x`, `y`, `-y`, `z` or `-z`.
    pub up: String,
    pub zoom: f32,
    /// The point the camera orbits and looks at (world units, the volume's centre is 0): moved
    /// by panning. The server's `target`.
    pub target: [f32; 3],
    /// `perspective` or `orthographic`.
    pub projection: String,
    pub fov: f32,
    /// `levoy` or `fused`.
    pub pipeline: String,
    pub step: f32,
    pub early_termination: f32,
    pub skip_threshold: f32,
    pub shading: bool,
    pub ambient: f32,
    pub diffuse: f32,
    pub specular: f32,
    pub shininess: f32,
    pub surface_gradient: f32,
    /// `headlight` (follows the camera) or `fixed` (a world light from the upper left front).
    pub light: String,
    /// Storage of Levoy's RGBO volume: `u8` (the paper's) or `f32`.
    pub rgbo_precision: String,
    /// The fused pipeline's reconstruction: `eq6`, `central`, `bspline`, `catmull-rom` or
    /// `bspline-prefiltered`.
    pub reconstruction: String,
    pub jitter: bool,
    pub empty_space_skipping: bool,
    /// Four samples per instruction (wasm simd128 when built with it); off runs the scalar loop.
    /// The image is the same either way.
    pub simd: bool,
    /// `manual`, or `auto`: the reconstruction and step are chosen for `budget_db` by
    /// `voxcast_core::quality` (then `pipeline`, `reconstruction` and `step` are ignored).
    pub quality: String,
    /// PSNR budget of `quality = auto`, dB.
    pub budget_db: f32,
    /// Multiplies the step the frame renders with, after `quality = auto`'s choice (capped at the
    /// core's largest step): how coarse frames while dragging honour the coarse setting in every
    /// mode. 1 renders the step as given or chosen.
    pub step_factor: f32,
    /// Shade as the camera at this `[azimuth, elevation]` would (same up axis), instead of the
    /// frame's own: a light that stays fixed in the world while the view moves. Levoy's RGBO
    /// volume depends on the view only through the shading, so frames that share it reuse one
    /// RGBO volume across orbit steps. `None`: the frame's own view, as the server renders.
    pub shade_as: Option<[f32; 2]>,
    pub background: [f32; 4],
    pub tf: TransferFunction,
    /// `composite`, `mip`, `minip`, `average` or `isosurface` (the server's `mode`).
    pub mode: String,
    /// The isosurface's value, in the volume's units (the server's `iso`).
    pub iso: f32,
    /// Window/level of the projections, `[level, width]` in value units; `null`: the value range.
    pub window: Option<[f32; 2]>,
    /// Crop box `[x0, x1, y0, y1, z0, z1]`, normalised (the server's `crop`).
    pub crop: [f32; 6],
    /// Clip plane `[nx, ny, nz, offset]` (the server's `clip`), or `null`.
    pub clip: Option<[f32; 4]>,
    /// Refinement pass: 0 is the plain frame; the page averages passes 0 .. N-1.
    pub pass: u32,
}

/// The budget of `quality = auto` by default, dB (the server's default too).
pub const DEFAULT_BUDGET_DB: f32 = 30.0;

/// The world direction (towards the light) of the `fixed` light.
pub const FIXED_LIGHT: Vec3 = Vec3::new(0.5, -0.6, 0.8);

impl Default for ViewParams {
    fn default() -> Self {
        let cam = OrbitCamera::default();
        let s = RenderSettings::default();
        let m = s.lighting.material;
        Self {
            width: s.width,
            height: s.height,
            azimuth: cam.azimuth_deg,
            elevation: cam.elevation_deg,
            up: cam.up.name().into(),
            zoom: cam.zoom,
            target: cam.target.to_array(),
            projection: cam.projection.name().into(),
            fov: cam.fov_y_deg,
            pipeline: s.pipeline.name().into(),
            step: s.step,
            early_termination: s.early_termination,
            skip_threshold: s.skip_threshold,
            shading: s.lighting.enabled,
            ambient: m.ambient,
            diffuse: m.diffuse,
            specular: m.specular,
            shininess: m.shininess,
            surface_gradient: s.lighting.surface_gradient,
            light: "headlight".into(),
            rgbo_precision: s.rgbo_precision.name().into(),
            reconstruction: s.reconstruction.name().into(),
            jitter: s.jitter,
            empty_space_skipping: s.empty_space_skipping,
            simd: s.simd,
            quality: "manual".into(),
            budget_db: DEFAULT_BUDGET_DB,
            step_factor: 1.0,
            shade_as: None,
            background: s.background,
            tf: Preset::HeadPhantom.transfer_function(),
            mode: s.mode.name().into(),
            iso: s.iso_value,
            window: None,
            crop: [0.0, 1.0, 0.0, 1.0, 0.0, 1.0],
            clip: None,
            pass: 0,
        }
    }
}

/// A parameter the core has no value for; the message names the field and what is allowed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamError(pub String);

impl std::fmt::Display for ParamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ParamError {}

impl ViewParams {
    /// Parses the page's JSON.
    pub fn from_json(json: &str) -> Result<Self, ParamError> {
        serde_json::from_str(json).map_err(|e| ParamError(format!("view parameters: {e}")))
    }

    /// The step factor of coarse frames, checked: finite, in `[1, 80]`.
    pub fn checked_step_factor(&self) -> Result<f32, ParamError> {
        let f = self.step_factor;
        if f.is_finite() && (1.0..=80.0).contains(&f) {
            Ok(f)
        } else {
            Err(ParamError(format!("step_factor = {f}: expected a number in [1, 80]")))
        }
    }

    /// The budget when `quality` is `auto`, `None` when it is `manual`.
    pub fn auto_budget(&self) -> Result<Option<f32>, ParamError> {
        match self.quality.as_str() {
            "manual" => Ok(None),
            "auto" => Ok(Some(self.budget_db)),
            other => Err(ParamError(format!("quality = {other:?}: expected manual or auto"))),
        }
    }

    /// The camera, settings and transfer function of the frame. Ranges are checked by the core
    /// when it prepares the frame; this only resolves names. `parallel` is off: in the browser,
    /// parallelism is the page's workers.
    pub fn resolve(&self) -> Result<(OrbitCamera, RenderSettings, &TransferFunction), ParamError> {
        let projection = match self.projection.as_str() {
            "perspective" => Projection::Perspective,
            "orthographic" => Projection::Orthographic,
            other => return Err(ParamError(format!("projection = {other:?}: expected perspective or orthographic"))),
        };
        let pipeline = Pipeline::from_name(&self.pipeline)
            .ok_or_else(|| ParamError(format!("pipeline = {:?}: expected levoy or fused", self.pipeline)))?;
        let rgbo_precision = RgboPrecision::from_name(&self.rgbo_precision)
            .ok_or_else(|| ParamError(format!("rgbo_precision = {:?}: expected u8 or f32", self.rgbo_precision)))?;
        let reconstruction = Reconstruction::from_name(&self.reconstruction).ok_or_else(|| {
            let names: Vec<_> = Reconstruction::ALL.iter().map(|r| r.name()).collect();
            ParamError(format!("reconstruction = {:?}: expected one of {}", self.reconstruction, names.join(", ")))
        })?;
        self.auto_budget()?;
        let mode = RenderMode::from_name(&self.mode).ok_or_else(|| {
            let names: Vec<_> = RenderMode::ALL.iter().map(|m| m.name()).collect();
            ParamError(format!("mode = {:?}: expected one of {}", self.mode, names.join(", ")))
        })?;
        let c = self.crop;
        let crop = Crop {
            lo: [c[0], c[2], c[4]],
            hi: [c[1], c[3], c[5]],
            plane: self.clip.map(|p| ClipPlane { normal: [p[0], p[1], p[2]], offset: p[3] }),
        };
        let light = match self.light.as_str() {
            "headlight" => Light::Headlight,
            "fixed" => Light::Directional(FIXED_LIGHT),
            other => return Err(ParamError(format!("light = {other:?}: expected headlight or fixed"))),
        };
        let up = UpAxis::from_name(&self.up).ok_or_else(|| {
            let names: Vec<_> = UpAxis::ALL.iter().map(|a| a.name()).collect();
            ParamError(format!("up = {:?}: expected one of {}", self.up, names.join(", ")))
        })?;
        let camera = OrbitCamera {
            azimuth_deg: self.azimuth,
            elevation_deg: self.elevation,
            zoom: self.zoom,
            target: Vec3::from_array(self.target),
            projection,
            fov_y_deg: self.fov,
            up,
        };
        let settings = RenderSettings {
            width: self.width,
            height: self.height,
            pipeline,
            step: self.step,
            early_termination: self.early_termination,
            skip_threshold: self.skip_threshold,
            background: self.background,
            lighting: Lighting {
                enabled: self.shading,
                material: Material {
                    ambient: self.ambient,
                    diffuse: self.diffuse,
                    specular: self.specular,
                    shininess: self.shininess,
                },
                light,
                surface_gradient: self.surface_gradient,
            },
            reconstruction,
            jitter: self.jitter,
            empty_space_skipping: self.empty_space_skipping,
            rgbo_precision,
            simd: self.simd,
            simd_path: None,
            parallel: false,
            mode,
            iso_value: self.iso,
            window: self.window.map(|[level, width]| Window { level, width }),
            crop,
            pass: self.pass,
        };
        Ok((camera, settings, &self.tf))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_json_gives_the_core_defaults() {
        let p = ViewParams::from_json("{}").unwrap();
        let (cam, settings, tf) = p.resolve().unwrap();
        assert_eq!(cam, OrbitCamera::default());
        assert_eq!(settings, RenderSettings { parallel: false, ..RenderSettings::default() });
        assert_eq!(*tf, Preset::HeadPhantom.transfer_function());
    }

    #[test]
    fn unknown_names_are_rejected_with_the_field_named() {
        assert!(ViewParams::from_json(r#"{"azimut": 3}"#).unwrap_err().0.contains("azimut"));
        for (json, field) in [
            (r#"{"pipeline": "gpu"}"#, "pipeline"),
            (r#"{"projection": "fisheye"}"#, "projection"),
            (r#"{"light": "sun"}"#, "light"),
            (r#"{"rgbo_precision": "f16"}"#, "rgbo_precision"),
            (r#"{"reconstruction": "sinc"}"#, "reconstruction"),
            (r#"{"up": "+z"}"#, "up"),
            (r#"{"quality": "best"}"#, "quality"),
        ] {
            let err = ViewParams::from_json(json).unwrap().resolve().unwrap_err();
            assert!(err.0.starts_with(field), "{json}: {err}");
        }
    }

    #[test]
    fn every_reconstruction_is_offered_by_the_page_and_reaches_the_settings() {
        // The page's select lists exactly the core's methods, by name.
        let page = include_str!("../static/index.html");
        let start = page.find(r#"<select id="reconstruction">"#).expect("the reconstruction select");
        let select = &page[start..start + page[start..].find("</select>").expect("closed")];
        let offered = select.matches("<option value=").count();
        assert_eq!(offered, Reconstruction::ALL.len(), "{select}");
        for r in Reconstruction::ALL {
            assert!(select.contains(&format!(r#"<option value="{}""#, r.name())), "{} missing from the page", r.name());
            let json = format!(r#"{{"reconstruction": "{}"}}"#, r.name());
            assert_eq!(ViewParams::from_json(&json).unwrap().resolve().unwrap().1.reconstruction, r);
        }
    }

    #[test]
    fn mode_crop_clip_and_pass_reach_the_settings() {
        let json = r#"{"mode": "isosurface", "iso": 0.4, "crop": [0.1, 0.9, 0, 1, 0.2, 0.5],
            "clip": [1, 0, 0, 0.25], "pass": 3, "window": [100, 50]}"#;
        let (_, s, _) = ViewParams::from_json(json).unwrap().resolve().unwrap();
        assert_eq!((s.mode, s.iso_value, s.pass), (RenderMode::Isosurface, 0.4, 3));
        assert_eq!((s.crop.lo, s.crop.hi), ([0.1, 0.0, 0.2], [0.9, 1.0, 0.5]));
        assert_eq!(s.crop.plane, Some(ClipPlane { normal: [1.0, 0.0, 0.0], offset: 0.25 }));
        assert_eq!(s.window, Some(Window { level: 100.0, width: 50.0 }));
        let err = ViewParams::from_json(r#"{"mode": "xray"}"#).unwrap().resolve().unwrap_err();
        assert!(err.0.starts_with("mode"), "{err}");
    }

    #[test]
    fn the_scalar_loop_can_be_chosen() {
        assert!(ViewParams::default().resolve().unwrap().1.simd);
        assert!(!ViewParams::from_json(r#"{"simd": false}"#).unwrap().resolve().unwrap().1.simd);
    }

    #[test]
    fn the_up_axis_reaches_the_camera() {
        let (camera, _, _) = ViewParams::from_json(r#"{"up": "-z"}"#).unwrap().resolve().unwrap();
        assert_eq!(camera.up, voxcast_core::UpAxis::MinusZ);
        assert_eq!(ViewParams::default().resolve().unwrap().0.up, voxcast_core::UpAxis::PlusZ);
    }

    #[test]
    fn a_full_transfer_function_parses() {
        let json = r#"{"pipeline": "levoy", "tf": {"colour": [{"x": 0, "rgb": [1, 0, 0]}],
            "opacity": [{"x": 0, "alpha": 0}, {"x": 1, "alpha": 0.5}], "gradient_opacity": 0.1}}"#;
        let p = ViewParams::from_json(json).unwrap();
        let (_, settings, tf) = p.resolve().unwrap();
        assert_eq!(settings.pipeline, Pipeline::Levoy);
        assert_eq!(tf.opacity.len(), 2);
        assert_eq!(tf.gradient_opacity, Some(0.1));
    }
}
