//! The JavaScript face of the crate (wasm32 only): an [`Engine`] per wasm instance (the loading
//! worker's parses files and publishes the volume; the page's main thread has one for slices and
//! values, each render worker one that renders bands, both attached to the published volume in
//! the shared memory, [`crate::shared`]).
//! Structured values cross as JSON strings, pixels and voxels as typed arrays.

use crate::bench;
use crate::params::ViewFrame;
use crate::session::{
    Session, orientation_from_numbers, session_from_files_frame, session_from_zarr, voxel_type_from_name,
};
use voxcast_core::{STEP_RANGE, TransferFunction};
use voxcast_formats::vxcv;
use wasm_bindgen::prelude::*;

#[wasm_bindgen]
extern "C" {
    /// `performance.now()`, present in windows and workers (std's `Instant` panics on wasm32).
    #[wasm_bindgen(js_namespace = performance, js_name = now)]
    fn performance_now() -> f64;

    /// The worker's `self.voxcastWanted(frame)`: whether frame `frame` is still the page's
    /// current one (read from a SharedArrayBuffer the page writes; `worker.js`).
    #[wasm_bindgen(js_namespace = self, js_name = voxcastWanted)]
    fn frame_wanted(frame: u32) -> bool;
}

fn clock() -> f64 {
    performance_now() / 1000.0
}

fn js_error(e: impl std::fmt::Display) -> JsError {
    JsError::new(&e.to_string())
}

/// A volume and its renderer, in one wasm instance.
#[wasm_bindgen]
#[derive(Debug)]
pub struct Engine {
    session: Session,
    last_stats: String,
}

#[wasm_bindgen]
impl Engine {
    /// The embedded default: the 128x128x60 head phantom, generated in wasm.
    pub fn phantom() -> Engine {
        Self::wrap(bench::phantom_session())
    }

    /// A volume from little-endian voxels (x fastest), as [`Session::voxel_bytes`] gives them,
    /// placed in patient space by `orientation` (12 numbers as `info().orientation` gives them;
    /// empty for none).
    pub fn from_voxels(
        name: &str,
        dims: &[u32],
        spacing: &[f32],
        voxel_type: &str,
        bytes: &[u8],
        orientation: &[f32],
    ) -> Result<Engine, JsError> {
        let dims: [u32; 3] = dims.try_into().map_err(|_| js_error("dims: expected 3 numbers"))?;
        let spacing: [f32; 3] = spacing.try_into().map_err(|_| js_error("spacing: expected 3 numbers"))?;
        let ty = voxel_type_from_name(voxel_type)
            .ok_or_else(|| js_error(format!("voxel type {voxel_type:?}: expected u8, u16 or f32")))?;
        let orientation = orientation_from_numbers(orientation).map_err(js_error)?;
        let volume = vxcv::volume_from_voxel_bytes(dims.map(|d| d as usize), spacing, ty, bytes).map_err(js_error)?;
        Ok(Self::wrap(Session::new(volume.with_orientation(orientation), name, vec![])))
    }

    /// A session in this instance over the volume another instance of the page published as
    /// `token` ([`Engine::share`]): the same voxels in the shared memory, not a copy.
    pub fn attach(token: u32, name: &str) -> Result<Engine, JsError> {
        let held = crate::shared::attach(token).map_err(js_error)?;
        Ok(Self::wrap(Session::over(held, name)))
    }

    /// Publishes this engine's volume to the page's other instances: the token
    /// [`Engine::attach`] takes. The volume stays published while some engine holds it.
    pub fn share(&self) -> u32 {
        crate::shared::publish(self.session.held())
    }

    /// A volume in the server's binary form (`GET /api/volumes/{id}/data`, [`vxcv`]), named `name`.
    pub fn from_server_data(name: &str, bytes: &[u8]) -> Result<Engine, JsError> {
        let volume = vxcv::decode(bytes).map_err(js_error)?;
        Ok(Self::wrap(Session::new(volume, name, vec![])))
    }

    /// A volume parsed from dropped files by the server's parsers (`voxcast-formats`): one
    /// self-contained file, a header with its data files, or a DICOM set (`series`: the UID of
    /// the series to load, by default the reader's first; `info().series` lists them); `frame`:
    /// the volume of a 4-D NIfTI file (`info().frames` says how many it holds).
    pub fn from_files(
        names: Vec<String>,
        contents: Vec<js_sys::Uint8Array>,
        series: Option<String>,
        frame: Option<u32>,
    ) -> Result<Engine, JsError> {
        if names.len() != contents.len() {
            return Err(js_error("from_files: one content per name"));
        }
        let files = names.into_iter().zip(contents.iter().map(js_sys::Uint8Array::to_vec)).collect();
        let frame = frame.map_or(0, |f| usize::try_from(f).unwrap_or(usize::MAX));
        Ok(Self::wrap(session_from_files_frame(files, series.as_deref(), frame).map_err(js_error)?))
    }

    /// The image of the Zarr store at `url`, its keys fetched by `get(key)`: the key's bytes as a
    /// `Uint8Array`, or `null` when the store has none (the loading worker fetches them with
    /// synchronous requests).
    pub fn from_zarr(url: &str, get: &js_sys::Function) -> Result<Engine, JsError> {
        let mut store = |key: &str| -> Result<Option<Vec<u8>>, String> {
            let v = get.call1(&JsValue::NULL, &JsValue::from_str(key)).map_err(|e| {
                e.as_string().or_else(|| js_sys::Error::from(e).message().as_string()).unwrap_or_default()
            })?;
            if v.is_null() || v.is_undefined() {
                return Ok(None);
            }
            Ok(Some(js_sys::Uint8Array::new(&v).to_vec()))
        };
        Ok(Self::wrap(session_from_zarr(url, "OME-Zarr", &mut store).map_err(js_error)?))
    }

    fn wrap(session: Session) -> Engine {
        Engine { session, last_stats: String::new() }
    }

    /// Name, dims, spacing, voxel type, value range, bytes and parser notes, as JSON.
    pub fn info(&self) -> String {
        serde_json::to_string(&self.session.info()).unwrap_or_default()
    }

    /// Voxel counts in `bins` equal bins over the value range.
    pub fn histogram(&self, bins: usize) -> Vec<u32> {
        self.session.histogram(bins)
    }

    /// Renders rows `y0 .. y1` of the frame described by `params` (JSON, see `ViewFrame`):
    /// RGBA8 bytes, `width x (y1 - y0)`. The band's counters are in [`Engine::last_stats`].
    pub fn render_rows(&mut self, params: &str, y0: u32, y1: u32) -> Result<Vec<u8>, JsError> {
        let params = ViewFrame::from_json(params).map_err(js_error)?;
        let (rgba, stats) = self.session.render_rows(&params, y0, y1, clock).map_err(js_error)?;
        self.last_stats = serde_json::to_string(&stats).unwrap_or_default();
        Ok(rgba)
    }

    /// The camera target after dragging the view by `(dx, dy)` pixels of the frame `params` (JSON)
    /// describes: `[x, y, z]`.
    pub fn pan_target(&self, params: &str, dx: f32, dy: f32) -> Result<Vec<f32>, JsError> {
        let params = ViewFrame::from_json(params).map_err(js_error)?;
        Ok(self.session.pan_target(&params, dx, dy).map_err(js_error)?.to_vec())
    }

    /// [`Engine::render_rows`] of frame `frame`, stopping between tiles once the worker's
    /// `self.voxcastWanted(frame)` says the page no longer wants it: then the error's message is
    /// [`crate::session::CANCELLED`].
    pub fn render_rows_of(&mut self, params: &str, y0: u32, y1: u32, frame: u32) -> Result<Vec<u8>, JsError> {
        let params = ViewFrame::from_json(params).map_err(js_error)?;
        let gate = move || frame_wanted(frame);
        let (rgba, stats) = self.session.render_rows_gated(&params, y0, y1, clock, Some(&gate)).map_err(js_error)?;
        self.last_stats = serde_json::to_string(&stats).unwrap_or_default();
        Ok(rgba)
    }

    /// The counters of the last band, as JSON.
    pub fn last_stats(&self) -> String {
        self.last_stats.clone()
    }

    /// Sets the modality the volume's source states (`ct`, `mr`, `label`, `other`; empty for
    /// none) and, optionally, a preset it insists on (empty for none).
    pub fn set_source_facts(&mut self, modality: &str, preset: &str) -> Result<(), JsError> {
        let facts = self.session.facts_mut().map_err(js_error)?;
        facts.stated_modality = match modality {
            "" => None,
            m => Some(crate::inspect::modality_from_name(m).ok_or_else(|| js_error(format!("modality {m:?}")))?),
        };
        facts.preset_override = match preset {
            "" => None,
            p => Some(
                voxcast_core::presets::NamedPreset::from_name(p).ok_or_else(|| js_error(format!("preset {p:?}")))?,
            ),
        };
        Ok(())
    }

    /// The volume's defaults and its placed presets and windows, as JSON (`inspect::PageDefaults`).
    pub fn defaults(&self) -> String {
        serde_json::to_string(&self.session.defaults()).unwrap_or_default()
    }

    /// Slice `index` across voxel axis `axis` (`i`, `j`, `k`) through a window, laid out for the
    /// display `convention` (`radiological`, `neurological`): grey bytes,
    /// `slice_shape(axis, convention)[0]` wide.
    pub fn slice(&self, axis: &str, index: u32, width: f32, level: f32, convention: &str) -> Result<Vec<u8>, JsError> {
        crate::inspect::slice(self.session.volume(), axis, index, width, level, convention)
            .map(|s| s.2)
            .map_err(js_error)
    }

    /// `[image width, image height, slice count, voxel axis of the columns, voxel axis of the
    /// rows]` of slices across `axis` laid out for `convention`.
    pub fn slice_shape(&self, axis: &str, convention: &str) -> Result<Vec<u32>, JsError> {
        let s = crate::inspect::slice_shape(self.session.volume(), axis, convention).map_err(js_error)?;
        Ok(s.iter().map(|&n| n as u32).collect())
    }

    /// `[i, j, k, value]` of the voxel at pixel `(column, row)` of a slice laid out for
    /// `convention`; empty outside it.
    pub fn value_at(
        &self,
        axis: &str,
        convention: &str,
        index: u32,
        column: u32,
        row: u32,
    ) -> Result<Vec<f64>, JsError> {
        let v =
            crate::inspect::value_at(self.session.volume(), axis, convention, index, column, row).map_err(js_error)?;
        Ok(v.map(|a| a.to_vec()).unwrap_or_default())
    }

    /// A measurement between the points `[c0, r0, c1, r1]` (fractional pixels) of slice `index`
    /// across `axis` laid out for `convention`: `distance` gives `[mm]`, `circle` (about the
    /// first point, through the second) `[count, mean, sd, min, max]` in the volume's units.
    pub fn measure(
        &self,
        kind: &str,
        axis: &str,
        convention: &str,
        index: u32,
        points: &[f64],
    ) -> Result<Vec<f64>, JsError> {
        let &[c0, r0, c1, r1] = points else {
            return Err(js_error(format!("measure: 4 numbers (two points), not {}", points.len())));
        };
        crate::inspect::measure(self.session.volume(), kind, axis, convention, index, [c0, r0], [c1, r1])
            .map_err(js_error)
    }

    /// The labels of a label map as JSON `[{value, voxels, name, rgb, shown}]` under the transfer
    /// function `tf` (JSON; `shown`: it gives the label any opacity); `[]` for another volume.
    pub fn labels(&self, tf: &str) -> Result<String, JsError> {
        let tf: voxcast_core::TransferFunction =
            serde_json::from_str(tf).map_err(|e| js_error(format!("labels: the transfer function: {e}")))?;
        let rows = crate::inspect::label_rows(self.session.value_histogram(), &self.session.facts().label_names, &tf);
        Ok(serde_json::to_string(&rows).unwrap_or_default())
    }

    /// The `labels` preset of this label map (the dropped label list's colours) with the label
    /// values `hidden` transparent, as transfer-function JSON.
    pub fn label_tf(&self, hidden: &[f64]) -> Result<String, JsError> {
        let hidden: Vec<f32> = hidden.iter().map(|&v| v as f32).collect();
        let tf =
            crate::inspect::label_table(self.session.value_histogram(), &self.session.facts().label_names, &hidden)
                .map_err(js_error)?;
        Ok(serde_json::to_string(&tf).unwrap_or_default())
    }

    /// The point pixel `(x, y)` of the frame `params` (JSON) shows: `[i, j, k, x, y, z, value]`
    /// (voxel coordinates, then patient mm, LPS), empty when the pixel shows nothing
    /// (`voxcast_core::pick`).
    pub fn pick(&mut self, params: &str, x: u32, y: u32) -> Result<Vec<f64>, JsError> {
        let frame = ViewFrame::from_json(params).map_err(js_error)?;
        let hit = self.session.pick(&frame, x, y).map_err(js_error)?;
        Ok(hit
            .map(|h| {
                let (v, p) = (h.voxel, h.patient);
                [v.x, v.y, v.z, p.x, p.y, p.z, h.value].map(f64::from).to_vec()
            })
            .unwrap_or_default())
    }

    /// The four corners (x0, y0, ... x3, y3, frame pixels) of slice `index` across `axis` in the
    /// frame `params` (JSON) describes; empty when a corner is behind the eye.
    pub fn slice_outline(&self, params: &str, axis: &str, index: u32) -> Result<Vec<f32>, JsError> {
        let params = ViewFrame::from_json(params).map_err(js_error)?;
        let quad = crate::inspect::slice_outline(self.session.volume(), &params, axis, index).map_err(js_error)?;
        Ok(quad.map(|q| q.iter().flatten().copied().collect()).unwrap_or_default())
    }
}

/// The page's starting state, as JSON ([`crate::params::page_defaults`]).
#[wasm_bindgen]
pub fn default_params() -> String {
    crate::params::page_defaults()
}

/// The core's transfer-function presets, as JSON `[{name, tf}]`.
#[wasm_bindgen]
pub fn presets() -> String {
    let list: Vec<_> = TransferFunction::PRESETS
        .iter()
        .map(|p| serde_json::json!({ "name": p.name(), "tf": p.transfer_function() }))
        .collect();
    serde_json::Value::Array(list).to_string()
}

/// The core's step range, `[min, max]`, in voxels.
#[wasm_bindgen]
pub fn step_range() -> Vec<f32> {
    vec![STEP_RANGE.0, STEP_RANGE.1]
}

/// [`bench::ceiling_run`] on the embedded phantom, as JSON (`web/bench-node.cjs ... ceiling`).
#[wasm_bindgen]
pub fn ceiling_run(repeats: usize) -> String {
    let mut session = bench::phantom_session();
    serde_json::to_string(&bench::ceiling_run(&mut session, bench::BENCH_SIDE, repeats, clock)).unwrap_or_default()
}

/// The benchmark's frame (head phantom, 512x512, step 0.5) for `pipeline`, as the page's JSON
/// (`ViewFrame::to_json`).
#[wasm_bindgen]
pub fn bench_params(pipeline: &str) -> Result<String, JsError> {
    Ok(bench::bench_params(pipeline).map_err(js_error)?.to_json())
}

/// The cost model of `quality = auto` (`voxcast_core::quality::MODEL`) as JSON
/// `{reconstruction: {cost, leaps}}`: time per sample relative to eq. 6, and whether the method
/// leaps empty space. The page predicts frame times from it and the last frame's counters.
#[wasm_bindgen]
pub fn method_costs() -> String {
    let map: serde_json::Map<String, serde_json::Value> = voxcast_core::quality::MODEL
        .methods
        .iter()
        .map(|m| (m.reconstruction.name().to_owned(), serde_json::json!({ "cost": m.cost, "leaps": m.leaps })))
        .collect();
    serde_json::Value::Object(map).to_string()
}
