//! A frame as the page asks its wasm instances for one: the render request, in the server's
//! names and checked by the server's rules (`voxcast_request`, `docs/api.md`), and how the viewer
//! renders it (the pass, a coarse step, a frozen light: [`FrameOptions`]).
//!
//! The page sends `{"request": {...}, "pass": 0, "step_factor": 1, "shade_as": null}`; the
//! request is what `web/static/api.js` sends the server for the same view, so the canvas and the
//! server's PNG come from one request.

use voxcast_core::MAX_IMAGE_SIDE;
use voxcast_request::{Fields, FrameOptions, Limits, RenderRequest, RequestError};

/// The viewer renders any image the core does: the pixel cap is the core's largest side squared.
pub const LIMITS: Limits = Limits { max_pixels: MAX_IMAGE_SIDE as u64 * MAX_IMAGE_SIDE as u64 };

/// A frame's request and options.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewFrame {
    pub request: RenderRequest,
    pub options: FrameOptions,
}

/// A frame the viewer cannot render; the message names the field and what is allowed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamError(pub String);

impl std::fmt::Display for ParamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ParamError {}

impl From<RequestError> for ParamError {
    fn from(e: RequestError) -> Self {
        Self(e.to_string())
    }
}

impl From<voxcast_request::FrameError> for ParamError {
    fn from(e: voxcast_request::FrameError) -> Self {
        Self(e.to_string())
    }
}

impl ViewFrame {
    /// A frame of `request` with the default options (the plain frame, as the server renders it).
    #[must_use]
    pub fn plain(request: RenderRequest) -> Self {
        Self { request, options: FrameOptions::default() }
    }

    /// The page's JSON of this frame, as [`ViewFrame::from_json`] reads it back.
    #[must_use]
    pub fn to_json(&self) -> String {
        let o = &self.options;
        let shade_as = o.shade_as.map_or_else(|| "null".to_owned(), |[a, e]| format!("[{a}, {e}]"));
        format!(
            r#"{{"request": {}, "pass": {}, "step_factor": {}, "shade_as": {shade_as}}}"#,
            self.request.to_body(),
            o.pass,
            o.step_factor
        )
    }

    /// Parses the page's JSON (duplicate keys refused at any depth, as the server refuses them).
    /// `parallel` is off: in the browser, parallelism is the page's workers.
    pub fn from_json(json: &str) -> Result<Self, ParamError> {
        let mut top = Fields::from_json(json.as_bytes())?;
        let request = top.take_object("request")?.unwrap_or_default();
        let mut request = RenderRequest::parse(request, &LIMITS)?;
        request.settings.parallel = false;
        let options = FrameOptions::parse(top)?;
        Ok(Self { request, options })
    }
}

/// The page's starting state: the default request's body (every field in the server's names),
/// and for the fields that apply only with another (`budget_db` with `quality=auto`, `iso` with
/// `mode=isosurface`) the values their controls start at.
#[must_use]
pub fn page_defaults() -> String {
    let request = ViewFrame::from_json("{}").map(|f| f.request.to_body()).unwrap_or_default();
    let mut state: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&request).unwrap_or_default();
    state.insert("budget_db".into(), serde_json::json!(voxcast_request::DEFAULT_BUDGET_DB));
    state.insert("iso".into(), serde_json::json!(voxcast_core::RenderSettings::default().iso_value));
    serde_json::Value::Object(state).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::{ClipPlane, OrbitCamera, Pipeline, Reconstruction, RenderMode, RenderSettings, Window};

    fn frame(request: &str) -> Result<ViewFrame, ParamError> {
        ViewFrame::from_json(&format!(r#"{{"request": {request}}}"#))
    }

    #[test]
    fn an_empty_request_gives_the_core_defaults() {
        let f = ViewFrame::from_json("{}").unwrap();
        assert_eq!(f.request.camera, OrbitCamera::default());
        assert_eq!(f.request.settings, RenderSettings { parallel: false, ..RenderSettings::default() });
        assert_eq!(f.options, FrameOptions::default());
        assert_eq!(frame("{}").unwrap(), f);
    }

    #[test]
    fn unknown_names_and_values_are_rejected_with_the_field_named() {
        assert!(frame(r#"{"azimut": 3}"#).unwrap_err().0.contains("azimut"));
        assert!(ViewFrame::from_json(r#"{"requests": {}}"#).unwrap_err().0.contains("requests"));
        assert!(ViewFrame::from_json(r#"{"request": 3}"#).unwrap_err().0.starts_with("request"));
        assert!(ViewFrame::from_json(r#"{"request": {}, "request": {}}"#).unwrap_err().0.contains("duplicate"));
        for (json, field) in [
            (r#"{"pipeline": "gpu"}"#, "pipeline"),
            (r#"{"projection": "fisheye"}"#, "projection"),
            (r#"{"light": "sun"}"#, "light"),
            (r#"{"rgbo": "f16"}"#, "rgbo"),
            (r#"{"reconstruction": "sinc"}"#, "reconstruction"),
            (r#"{"up": "+z"}"#, "up"),
            (r#"{"quality": "best"}"#, "quality"),
            (r#"{"mode": "xray"}"#, "mode"),
            (r#"{"threshold": 2}"#, "threshold"),
        ] {
            let err = frame(json).unwrap_err();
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
            assert_eq!(frame(&json).unwrap().request.settings.reconstruction, r);
        }
    }

    #[test]
    fn the_pages_controls_carry_the_requests_names() {
        // Every control of a request field has the field's public name as its id.
        let page = include_str!("../static/index.html");
        for name in ["threshold", "rgbo", "empty_space", "early_termination", "surface_gradient", "budget_db"] {
            assert!(voxcast_request::PARAMETERS.contains(&name), "{name}");
            assert!(page.contains(&format!(r#"id="{name}""#)), "no control {name}");
        }
        for old in ["skip_threshold", "rgbo_precision", "empty_space_skipping"] {
            assert!(!page.contains(old), "{old} left in the page");
        }
    }

    #[test]
    fn mode_crop_clip_window_and_options_reach_the_frame() {
        let json = r#"{"request": {"mode": "isosurface", "iso": 0.4, "crop": [0.1, 0.9, 0, 1, 0.2, 0.5],
            "clip": [1, 0, 0, 0.25]}, "pass": 3, "step_factor": 2, "shade_as": [10, 20]}"#;
        let f = ViewFrame::from_json(json).unwrap();
        let s = f.request.frame_settings(&f.options);
        assert_eq!((s.mode, s.iso_value, s.pass), (RenderMode::Isosurface, 0.4, 3));
        assert_eq!((s.crop.lo, s.crop.hi), ([0.1, 0.0, 0.2], [0.9, 1.0, 0.5]));
        assert_eq!(s.crop.plane, Some(ClipPlane { normal: [1.0, 0.0, 0.0], offset: 0.25 }));
        assert_eq!((s.step, f.options.shade_as), (2.0 * RenderSettings::default().step, Some([10.0, 20.0])));
        let mip = frame(r#"{"mode": "mip", "window": 50, "level": 100}"#).unwrap();
        assert_eq!(mip.request.settings.window, Some(Window { level: 100.0, width: 50.0 }));
    }

    #[test]
    fn the_scalar_loop_and_the_up_axis_can_be_chosen() {
        assert!(frame("{}").unwrap().request.settings.simd);
        assert!(!frame(r#"{"simd": false}"#).unwrap().request.settings.simd);
        assert_eq!(frame(r#"{"up": "-z"}"#).unwrap().request.camera.up, voxcast_core::UpAxis::MinusZ);
    }

    #[test]
    fn a_full_transfer_function_parses() {
        let json = r#"{"pipeline": "levoy", "transfer_function": {"colour": [{"x": 0, "rgb": [1, 0, 0]}],
            "opacity": [{"x": 0, "alpha": 0}, {"x": 1, "alpha": 0.5}], "gradient_opacity": 0.1}}"#;
        let f = frame(json).unwrap();
        assert_eq!(f.request.settings.pipeline, Pipeline::Levoy);
        let tf = f.request.transfer_function().expect("given");
        assert_eq!((tf.opacity.len(), tf.gradient_opacity), (2, Some(0.1)));
    }

    #[test]
    fn a_frame_and_the_pages_defaults_read_back() {
        let json = r#"{"request": {"width": 33, "pipeline": "levoy", "mode": "mip", "window": 9, "level": 4},
            "pass": 2, "step_factor": 1.5, "shade_as": [10.5, -3]}"#;
        let f = ViewFrame::from_json(json).unwrap();
        assert_eq!(ViewFrame::from_json(&f.to_json()).unwrap(), f);
        let plain = ViewFrame::plain(f.request.clone());
        assert_eq!(ViewFrame::from_json(&plain.to_json()).unwrap(), plain);
        // The page's state less its control-only values is the default request.
        let mut state: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&page_defaults()).unwrap();
        assert_eq!(state.remove("budget_db"), Some(serde_json::json!(30.0)));
        assert!(state.remove("iso").is_some());
        for name in state.keys() {
            assert!(voxcast_request::PARAMETERS.contains(&name.as_str()), "{name} is not a request field");
        }
        let back = ViewFrame::from_json(&format!(r#"{{"request": {}}}"#, serde_json::Value::Object(state))).unwrap();
        // With its pipeline named, as every body names it.
        assert_eq!(back, ViewFrame::from_json(r#"{"request": {"pipeline": "fused"}}"#).unwrap());
    }

    #[test]
    fn a_canvas_larger_than_the_servers_cap_is_still_a_frame() {
        assert!(frame(r#"{"width": 3840, "height": 2160}"#).is_ok());
        assert!(frame(r#"{"width": 16385}"#).unwrap_err().0.starts_with("width"));
    }
}
