//! One wasm instance's state: a volume, shared with the page's other instances, and what this
//! instance shows about it.
//!
//! Every worker of the page holds a [`Session`] over the same [`Held`] volume and renders the
//! bands of rows it is given. Levoy's RGBO volume depends on the transfer function, the lighting
//! *and the view* (the headlight and the Blinn half vector follow the camera), so it is built once
//! per frame, by the worker that renders the frame's first band while the others wait for it, and
//! reused for the frame's other bands; frames shaded as from one fixed view
//! ([`voxcast_request::FrameOptions::shade_as`], the page's coarse frames while orbiting) share
//! one RGBO volume across orbit steps ([`voxcast_request::RgboCache`]).

use crate::params::{ParamError, ViewFrame};
pub use crate::shared::SeriesChoice;
use crate::shared::{Facts, Held};
use serde::Serialize;
use std::sync::Arc;
use voxcast_core::defaults::VolumeDefaults;
use voxcast_core::histogram::Histogram;
use voxcast_core::pick::{HIT_SHARE, Hit, first_hit};
use voxcast_core::{Clock, Gate, Interrupt, Prepared, RenderStats, Volume, VoxelType};
use voxcast_request::frame::uses_rgbo;
use voxcast_request::{RenderRequest, Scene, render_frame};

/// The error of a band its gate stopped ([`Session::render_rows_gated`]).
pub const CANCELLED: &str = "the render was cancelled";

/// A volume loaded in this instance.
#[derive(Debug)]
pub struct Session {
    /// Shared with the page's other instances ([`crate::shared`]).
    held: Arc<Held>,
    name: String,
}

/// What `quality = auto` chose for a frame, as the page shows it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AutoPick {
    pub reconstruction: &'static str,
    pub step: f32,
    pub predicted_psnr: f64,
    pub meets_budget: bool,
}

/// What the page shows about a volume (and how it sends the voxels to workers).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VolumeInfo {
    pub name: String,
    pub dims: [usize; 3],
    pub spacing: [f32; 3],
    pub voxel_type: &'static str,
    pub range: [f32; 2],
    pub bytes: usize,
    pub notes: Vec<String>,
    /// Where the volume sits in LPS patient space: the unit directions of voxel axes i, j, k
    /// (three numbers each), then the position (mm) of voxel (0, 0, 0).
    pub orientation: [f32; 12],
    /// The patient directions the voxel axes point to most (`LPS` for none given).
    pub axes: String,
    /// The series of a dropped DICOM set when it holds more than one (the loaded one marked), in
    /// the order the reader prefers them; empty otherwise.
    pub series: Vec<SeriesChoice>,
    /// How many volumes the dropped file holds (a 4-D NIfTI: more than 1), and the one shown.
    pub frames: usize,
    pub frame: usize,
}

/// A band's counters as the page reads them: the band's place and the core's
/// [`RenderStats`], whose fields serialise flat beside `y0` and `y1`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BandStats {
    pub y0: u32,
    pub y1: u32,
    #[serde(flatten)]
    pub stats: RenderStats,
    /// With `quality = auto`, what it chose.
    pub auto: Option<AutoPick>,
    /// The step the band rendered with (voxels): the given or chosen one times `step_factor`.
    pub step: f32,
}

/// Parses a voxel type name (`u8`, `u16`, `f32`).
pub fn voxel_type_from_name(name: &str) -> Option<VoxelType> {
    [VoxelType::U8, VoxelType::U16, VoxelType::F32].into_iter().find(|t| t.name() == name)
}

/// An orientation as 12 numbers: the direction of voxel axes i, j, k, then the origin.
#[must_use]
pub fn orientation_numbers(o: &voxcast_core::Orientation) -> [f32; 12] {
    let mut out = [0.0; 12];
    let d = o.direction().to_cols_array();
    out[..9].copy_from_slice(&d);
    out[9..].copy_from_slice(&o.origin().to_array());
    out
}

/// The inverse of [`orientation_numbers`]; an empty slice is the identity.
pub fn orientation_from_numbers(v: &[f32]) -> Result<voxcast_core::Orientation, String> {
    if v.is_empty() {
        return Ok(voxcast_core::Orientation::IDENTITY);
    }
    let &[a, b, c, d, e, f, g, h, i, x, y, z] = v else {
        return Err(format!("orientation: expected 12 numbers (3 axis directions and an origin), got {}", v.len()));
    };
    voxcast_core::Orientation::new([[a, b, c], [d, e, f], [g, h, i]], [x, y, z])
        .map_err(|e| format!("orientation: {e}"))
}

/// Parses dropped files with the server's parsers: the header (`.nhdr`, `.mhd`, vtk.js
/// `index.json`) or the single self-contained file, with the other files as its data files.
pub fn session_from_files(files: Vec<(String, Vec<u8>)>, series: Option<&str>) -> Result<Session, String> {
    session_from_files_frame(files, series, 0)
}

/// [`session_from_files`] showing the volume `frame` (0-based) of a 4-D NIfTI file.
pub fn session_from_files_frame(
    files: Vec<(String, Vec<u8>)>,
    series: Option<&str>,
    frame: usize,
) -> Result<Session, String> {
    if let Some(session) = dicom_session(&files, series)? {
        return Ok(session);
    }
    if let Some(session) = zarr_folder_session(&files)? {
        return Ok(session);
    }
    let is_header = |name: &str| {
        let n = name.to_ascii_lowercase();
        n.ends_with(".nhdr") || n.ends_with(".mhd") || n.ends_with(".json")
    };
    let primary = files
        .iter()
        .position(|(n, _)| is_header(n))
        .or_else(|| files.iter().position(|(n, b)| voxcast_formats::detect_format(n, b).is_some()))
        .ok_or_else(|| match files.first() {
            Some((n, _)) => {
                format!("{n}: not a volume format voxcast reads (NRRD, NIfTI, MetaImage, VTK, vtk.js, npy, OME-Zarr)")
            }
            None => "no file given".to_owned(),
        })?;
    let (name, bytes) = &files[primary];
    // Data files are matched by their base name: a browser drop has no folders.
    let resolve = |wanted: &str| -> Result<Vec<u8>, String> {
        let base = wanted.rsplit('/').next().unwrap_or(wanted);
        files
            .iter()
            .find(|(n, _)| n == wanted || n == base)
            .map(|(_, b)| b.clone())
            .ok_or_else(|| format!("the header names the data file {wanted:?}: drop it together with the header"))
    };
    let loaded =
        voxcast_formats::detect_and_parse_frame(name, bytes, resolve, &voxcast_formats::Limits::default(), frame)
            .map_err(|e| e.to_string())?;
    let label = if loaded.name.is_empty() { name.clone() } else { loaded.name.clone() };
    let mut notes = loaded.notes.clone();
    notes.insert(0, format!("{} file {name}", loaded.format.name()));
    let label_names = label_list(&files, primary, &mut notes);
    Ok(Session::with_facts(
        loaded.volume,
        label,
        Facts {
            notes,
            stated_modality: loaded.modality,
            label_names,
            frames: loaded.frames,
            frame,
            ..Facts::default()
        },
    ))
}

/// The names of a label list dropped beside the volume: the first other file named `.txt`,
/// `.lut`, `.label` or `.ctbl` that reads as one (ITK-SNAP, FreeSurfer, a plain list), with a
/// note either way.
fn label_list(
    files: &[(String, Vec<u8>)],
    primary: usize,
    notes: &mut Vec<String>,
) -> Vec<voxcast_formats::label_names::LabelName> {
    let is_list = |n: &str| {
        let n = n.to_ascii_lowercase();
        [".txt", ".lut", ".label", ".ctbl"].iter().any(|e| n.ends_with(e))
    };
    for (i, (name, bytes)) in files.iter().enumerate() {
        if i == primary || !is_list(name) {
            continue;
        }
        match std::str::from_utf8(bytes)
            .map_err(|e| e.to_string())
            .and_then(voxcast_formats::label_names::parse_label_names)
        {
            Ok(names) => {
                notes.push(format!("{} label names from {name}", names.len()));
                return names;
            }
            Err(e) => notes.push(format!("{name} is not a label list: {e}")),
        }
    }
    Vec::new()
}

/// A dropped Zarr folder (files named by their paths, as the folder walk gives them): the root
/// is the shallowest folder holding Zarr metadata; read as the server reads a store, the finest
/// level that fits.
fn zarr_folder_session(files: &[(String, Vec<u8>)]) -> Result<Option<Session>, String> {
    const ROOT: [&str; 4] = ["zarr.json", ".zgroup", ".zattrs", ".zarray"];
    let root = files
        .iter()
        .filter_map(|(n, _)| {
            let (dir, base) = n.rsplit_once('/').unwrap_or(("", n));
            ROOT.contains(&base).then_some(dir)
        })
        .min_by_key(|d| (d.matches('/').count(), d.len()));
    let Some(root) = root.filter(|_| files.len() > 1) else {
        return Ok(None);
    };
    let prefix = if root.is_empty() { String::new() } else { format!("{root}/") };
    let keys: std::collections::HashMap<&str, &Vec<u8>> =
        files.iter().filter_map(|(n, b)| n.strip_prefix(prefix.as_str()).map(|k| (k, b))).collect();
    let mut store = |key: &str| -> Result<Option<Vec<u8>>, String> { Ok(keys.get(key).map(|b| (*b).clone())) };
    session_from_zarr(root, "Zarr folder", &mut store).map(Some)
}

/// The image at the root of a Zarr store (a dropped folder, or a URL whose keys the page fetches):
/// its finest level that fits the default limits, named by its title or its folder's name
/// (`where_` says what it came from, in the first note).
pub fn session_from_zarr(
    root: &str,
    where_: &str,
    store: &mut dyn voxcast_formats::ZarrStore,
) -> Result<Session, String> {
    let limits = voxcast_formats::Limits::default();
    let loaded = voxcast_formats::parse_zarr(store, voxcast_formats::ZarrOptions::default(), &limits)
        .map_err(|e| e.to_string())?;
    let folder = root.trim_end_matches('/').rsplit('/').next().unwrap_or(root);
    let stem = folder.strip_suffix(".zarr").unwrap_or(folder);
    let stem = stem.strip_suffix(".ome").unwrap_or(stem);
    let label = if loaded.name.is_empty() { stem.to_owned() } else { loaded.name.clone() };
    let mut notes = loaded.notes.clone();
    notes.insert(0, format!("{where_} {folder}"));
    Ok(Session::with_facts(loaded.volume, label, Facts { notes, stated_modality: loaded.modality, ..Facts::default() }))
}

/// A DICOM series when the files are DICOM (a dropped folder or many `.dcm` files) or one zip of
/// them; `None` for anything else. Files that are not DICOM are skipped with a note, as on the
/// server; the series with that UID is loaded, by default the reader's first (the notes and
/// [`VolumeInfo::series`] name the others).
fn dicom_session(files: &[(String, Vec<u8>)], series: Option<&str>) -> Result<Option<Session>, String> {
    let unzipped;
    let set: &[(String, Vec<u8>)] = match files {
        [(name, bytes)]
            if name.to_ascii_lowercase().ends_with(".zip")
                && voxcast_formats::detect_format(name, bytes) != Some(voxcast_formats::Format::Zarr) =>
        {
            unzipped = voxcast_formats::unzip_files(bytes, &voxcast_formats::Limits::default())
                .map_err(|e| format!("{name}: {e}"))?;
            &unzipped
        }
        // One file: `detect_and_parse` reads a single DICOM file as a one-slice series.
        [_] => return Ok(None),
        _ => files,
    };
    if !set.iter().any(|(_, b)| voxcast_formats::is_dicom(b)) {
        return Ok(None);
    }
    let limits = voxcast_formats::Limits::default();
    let listing = voxcast_formats::list_dicom_series(set, &limits).map_err(|e| e.to_string())?;
    let loaded = voxcast_formats::parse_dicom_series_with(set, series, &limits).map_err(|e| e.to_string())?;
    let chosen = series.or_else(|| listing.series.first().map(|s| s.uid.as_str())).unwrap_or_default();
    let label = if loaded.name.is_empty() { "DICOM series".to_owned() } else { loaded.name.clone() };
    let mut notes = loaded.notes.clone();
    notes.insert(0, format!("DICOM series, {} slices from {} files", loaded.volume.dims()[2], set.len()));
    // The series' Modality (0008,0060) picks its defaults, as for the same series uploaded.
    let mut facts = Facts { notes, stated_modality: loaded.modality, ..Facts::default() };
    if listing.series.len() > 1 {
        facts.series = listing
            .series
            .iter()
            .map(|s| SeriesChoice { uid: s.uid.clone(), label: s.label(), loaded: s.uid == chosen })
            .collect();
    }
    Ok(Some(Session::with_facts(loaded.volume, label, facts)))
}

impl Session {
    #[must_use]
    pub fn new(volume: Volume, name: impl Into<String>, notes: Vec<String>) -> Self {
        Self::with_facts(volume, name, Facts { notes, ..Facts::default() })
    }

    /// A session over `volume`, with what its source says about it.
    #[must_use]
    pub fn with_facts(volume: Volume, name: impl Into<String>, facts: Facts) -> Self {
        Self::over(Arc::new(Held::new(volume, facts)), name)
    }

    /// A session over a volume other sessions hold too ([`crate::shared::attach`]): the voxels,
    /// their facts and what rendering them learns are one copy.
    #[must_use]
    pub fn over(held: Arc<Held>, name: impl Into<String>) -> Self {
        Self { held, name: name.into() }
    }

    /// What the volume's source says about it.
    #[must_use]
    pub fn facts(&self) -> &Facts {
        &self.held.facts
    }

    /// The facts, to change them before the volume is shared (after, other sessions rely on them).
    pub fn facts_mut(&mut self) -> Result<&mut Facts, String> {
        Arc::get_mut(&mut self.held)
            .map(|held| &mut held.facts)
            .ok_or_else(|| "the volume is shared with other sessions: its facts are fixed".to_owned())
    }

    /// The volume's value histogram (computed on first use; see [`Held::histogram`]).
    pub fn value_histogram(&self) -> &Histogram {
        self.held.histogram.get_or_init(|| Histogram::of(self.volume()))
    }

    /// What the volume opens with: the core's defaults, as the server lists them.
    #[must_use]
    pub fn defaults(&self) -> crate::inspect::PageDefaults {
        crate::inspect::page_defaults_named(
            self.volume(),
            self.value_histogram(),
            self.facts().stated_modality,
            self.facts().preset_override,
            &self.facts().label_names,
        )
    }

    #[must_use]
    pub fn volume(&self) -> &Volume {
        &self.held.volume
    }

    /// The volume as the sessions that share it hold it ([`crate::shared::publish`]).
    #[must_use]
    pub fn held(&self) -> &Arc<Held> {
        &self.held
    }

    #[must_use]
    pub fn info(&self) -> VolumeInfo {
        let v = self.volume();
        let (lo, hi) = v.value_range();
        VolumeInfo {
            name: self.name.clone(),
            dims: v.dims(),
            spacing: v.spacing().to_array(),
            voxel_type: v.voxel_type().name(),
            range: [lo, hi],
            bytes: v.byte_size(),
            notes: self.facts().notes.clone(),
            orientation: orientation_numbers(v.orientation()),
            axes: v.orientation().code(),
            series: self.facts().series.clone(),
            frames: self.facts().frames.max(1),
            frame: self.facts().frame,
        }
    }

    /// The voxels as little-endian bytes (x fastest), to hand to other instances
    /// ([`voxcast_formats::vxcv::volume_from_voxel_bytes`] reads them back).
    #[must_use]
    pub fn voxel_bytes(&self) -> Vec<u8> {
        voxcast_formats::vxcv::voxel_bytes(self.volume(), 0, self.volume().voxel_count())
    }

    /// Voxel counts in `bins` equal bins over the value range (the last bin includes the maximum).
    #[must_use]
    pub fn histogram(&self, bins: usize) -> Vec<u32> {
        let bins = bins.max(1);
        let mut counts = vec![0u32; bins];
        let (lo, hi) = self.volume().value_range();
        let scale = if hi > lo { bins as f32 / (hi - lo) } else { 0.0 };
        let data = self.volume().data();
        for i in 0..data.len() {
            let b = (((data.get(i) - lo) * scale) as usize).min(bins - 1);
            counts[b] = counts[b].saturating_add(1);
        }
        counts
    }

    /// The camera target after dragging the view by `(dx, dy)` pixels of the frame `frame`
    /// describes (x right, y down): the point at the target's depth moves with the pointer.
    pub fn pan_target(&self, frame: &ViewFrame, dx: f32, dy: f32) -> Result<[f32; 3], ParamError> {
        let camera = &frame.request.camera;
        let settings = frame.request.frame_settings(&frame.options);
        let radius = self.volume().world_half_extent().length();
        let view = camera.view(radius, settings.width, settings.height).map_err(|e| ParamError(e.to_string()))?;
        let per_pixel = match view.projection {
            voxcast_core::Projection::Perspective => 2.0 * (view.eye - camera.target).length() * view.scale,
            voxcast_core::Projection::Orthographic => 2.0 * view.scale,
        } / settings.height as f32;
        let moved = camera.target - view.right * (dx * per_pixel) + view.up * (dy * per_pixel);
        if !moved.is_finite() {
            return Err(ParamError(format!("pan by ({dx}, {dy}) pixels: not a finite target")));
        }
        Ok(moved.to_array())
    }

    /// Resolves `request` for this volume as the server resolves a request for one of its own:
    /// a request naming no transfer function gets its preset (or the volume's default) placed
    /// from the histogram, and `quality=auto` its choice, from scene features measured once per
    /// transfer function (measuring is a pass over the volume, not to be paid per band nor per
    /// budget).
    fn resolve(&mut self, request: &mut RenderRequest) -> Result<(), ParamError> {
        // The viewer names both; other callers get the volume's defaults, as from the server.
        if !request.names_pipeline() || request.transfer_function().is_none() {
            let h = self.value_histogram();
            let d = VolumeDefaults::decide(self.volume(), h, self.facts().stated_modality);
            let preset = self.facts().preset_override.unwrap_or(d.preset);
            request.resolve_pipeline(VolumeDefaults::pipeline_for(preset));
            if request.transfer_function().is_none() {
                request.resolve_transfer(preset, h, d.hounsfield)?;
            }
        }
        let held = &*self.held;
        request.resolve_quality(0, &held.volume, &held.features, &held.probes)?;
        Ok(())
    }

    /// Renders rows `y0 .. y1` of `frame`. Levoy's RGBO volume is reused while its key (transfer
    /// function, lighting, view direction, step) is unchanged.
    pub fn render_rows(
        &mut self,
        frame: &ViewFrame,
        y0: u32,
        y1: u32,
        clock: Clock,
    ) -> Result<(Vec<u8>, BandStats), ParamError> {
        self.render_rows_gated(frame, y0, y1, clock, None)
    }

    /// [`Session::render_rows`], asking `gate` before the band's first work and every tile of 8
    /// columns whether to go on: a `false` stops the band and answers the error [`CANCELLED`]
    /// (the page's superseded frames). A band that ends has the same pixels and counters as
    /// without the gate. The frame is set up as the server sets its frames up
    /// ([`voxcast_request::render_frame`]), on this session's classification and RGBO volumes.
    pub fn render_rows_gated(
        &mut self,
        frame: &ViewFrame,
        y0: u32,
        y1: u32,
        clock: Clock,
        gate: Option<&dyn Gate>,
    ) -> Result<(Vec<u8>, BandStats), ParamError> {
        let mut request = frame.request.clone();
        self.resolve(&mut request)?;
        let auto = request.auto.map(|c| AutoPick {
            reconstruction: c.reconstruction.name(),
            step: c.step,
            predicted_psnr: c.predicted_psnr,
            meets_budget: c.meets_budget,
        });
        let settings = request.frame_settings(&frame.options);
        // One volume a session: its identity in the cache is 0.
        let held = &*self.held;
        let scene = Scene { volume: &held.volume, classified: &held.classified, rgbo: Some((&held.rgbo, 0)) };
        let band = render_frame(&scene, &request, &frame.options, Some((y0, y1)), gate.map(Interrupt), clock)?;
        if !uses_rgbo(&settings) {
            // A frame that needs no RGBO volume frees the page's.
            held.rgbo.clear();
        }
        let stats = BandStats { y0, y1, stats: band.stats, auto, step: settings.step };
        Ok((band.image.rgba, stats))
    }

    /// The point pixel `(x, y)` of `frame` shows ([`voxcast_core::pick`]), or `None`. The frame
    /// is resolved as for rendering, but `quality=auto` is not probed (a click must not render
    /// probe frames): its step and reconstruction are the frame's own.
    pub fn pick(&mut self, frame: &ViewFrame, x: u32, y: u32) -> Result<Option<Hit>, ParamError> {
        let mut request = frame.request.clone();
        request.auto_budget_db = None;
        self.resolve(&mut request)?;
        let settings = request.frame_settings(&frame.options);
        let tf = request.transfer_function().ok_or_else(|| ParamError("the frame has no transfer function".into()))?;
        let prepared =
            Prepared::new(self.volume(), tf, &request.camera, &settings).map_err(|e| ParamError(e.to_string()))?;
        Ok(first_hit(&prepared, x, y, HIT_SHARE))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::Modality;
    use voxcast_core::presets::NamedPreset;
    use voxcast_core::procedural::head_phantom;
    use voxcast_core::{Light, OrbitCamera, Preset, RenderSettings, TransferFunction, VoxelData, render, system_clock};
    use voxcast_request::{FrameOptions, TransferSource};

    fn small() -> Session {
        Session::new(head_phantom([24, 24, 12]), "phantom", vec![])
    }

    /// A frame of the request `query` (`name=value&...`, the server's names) with the options
    /// `options` (JSON members), carrying the head phantom's preset when the query names no
    /// transfer function and the fused pipeline when it names none, as the page always sends both.
    fn view_with(query: &str, options: &str) -> ViewFrame {
        let mut request: serde_json::Map<String, serde_json::Value> = query
            .split('&')
            .filter(|p| !p.is_empty())
            .map(|p| p.split_once('=').map(|(k, v)| (k.to_owned(), v.into())).unwrap())
            .collect();
        request
            .entry("transfer_function")
            .or_insert_with(|| serde_json::to_value(Preset::HeadPhantom.transfer_function()).unwrap());
        // The page names the pipeline too (this small phantom reads as a label map, whose
        // default pipeline is Levoy's).
        if !query.contains("quality=auto") {
            request.entry("pipeline").or_insert_with(|| "fused".into());
        }
        let sep = if options.is_empty() { "" } else { ", " };
        ViewFrame::from_json(&format!(r#"{{"request": {}{sep}{options}}}"#, serde_json::Value::Object(request)))
            .unwrap()
    }

    fn view(query: &str) -> ViewFrame {
        view_with(query, "")
    }

    /// What the core renders `f` with: its camera, its settings with its pass (the step as the
    /// request gives it) and its transfer function.
    fn core_view(f: &ViewFrame) -> (OrbitCamera, RenderSettings, TransferFunction) {
        let tf = f.request.transfer_function().expect("a transfer function").clone();
        (f.request.camera, RenderSettings { pass: f.options.pass, ..f.request.settings }, tf)
    }

    #[test]
    fn bands_stitch_to_the_cores_full_image_for_both_pipelines() {
        let mut session = small();
        for pipeline in ["fused", "levoy"] {
            let params = view(&format!("width=20&height=17&pipeline={pipeline}"));
            let (cam, settings, tf) = core_view(&params);
            let full = render(session.volume(), &tf, &cam, &settings).unwrap();
            let (mut rgba, mut builds) = (Vec::new(), 0);
            for (y0, y1) in [(0, 5), (5, 6), (6, 17)] {
                let (band, stats) = session.render_rows(&params, y0, y1, system_clock).unwrap();
                builds += u32::from(stats.stats.rgbo_built);
                assert_eq!(stats.stats.intermediate_bytes, full.stats.intermediate_bytes);
                rgba.extend(band);
            }
            assert!(rgba == full.image.rgba, "{pipeline}");
            // One RGBO build for the frame's three bands, none for the fused pipeline.
            assert_eq!(builds, u32::from(pipeline == "levoy"));
        }
    }

    #[test]
    fn a_request_without_a_transfer_function_gets_the_volumes_preset_as_on_the_server() {
        let mut session = small();
        session.facts_mut().unwrap().preset_override = Some(NamedPreset::Range(Preset::HeadPhantom));
        let f = ViewFrame::from_json(r#"{"request": {"width": 12, "height": 9}}"#).unwrap();
        let tf = NamedPreset::Range(Preset::HeadPhantom).transfer_function(session.value_histogram(), false).unwrap();
        let full = render(session.volume(), &tf, &f.request.camera, &f.request.settings).unwrap();
        assert!(session.render_rows(&f, 0, 9, system_clock).unwrap().0 == full.image.rgba);
        // A preset named in the request, placed for the volume.
        let bone = ViewFrame::from_json(r#"{"request": {"width": 12, "height": 9, "preset": "ct-bone"}}"#).unwrap();
        let tf =
            NamedPreset::from_name("ct-bone").unwrap().transfer_function(session.value_histogram(), false).unwrap();
        let full = render(session.volume(), &tf, &f.request.camera, &f.request.settings).unwrap();
        assert!(session.render_rows(&bone, 0, 9, system_clock).unwrap().0 == full.image.rgba);
    }

    #[test]
    fn bands_share_one_classification_until_a_transfer_function_changes_what_is_visible() {
        // Each frame is checked against the core's own full render (which classifies afresh).
        let mut session = small();
        let frame = |session: &mut Session, params: &ViewFrame| {
            let (cam, settings, tf) = core_view(params);
            let full = render(session.volume(), &tf, &cam, &settings).unwrap();
            let mut rgba = Vec::new();
            for (y0, y1) in [(0, 5), (5, 11), (11, 17)] {
                rgba.extend(session.render_rows(params, y0, y1, system_clock).unwrap().0);
            }
            assert!(rgba == full.image.rgba, "{tf:?}");
            session.held.classified.made()
        };
        let skin = view("width=20&height=17");
        assert_eq!(frame(&mut session, &skin), 1, "three bands, one classification");
        // Air made visible: another key. Kept from the first frame, the classification would
        // leap the air this one shows, and the image above would differ.
        let mut air = skin.clone();
        let mut tf = Preset::HeadPhantom.transfer_function();
        tf.opacity = vec![voxcast_core::OpacityPoint { x: 0.0, alpha: 0.05 }];
        air.request.transfer = Some((TransferSource::Custom, tf));
        assert_eq!(frame(&mut session, &air), 2);
        assert_eq!(frame(&mut session, &skin), 3);
        // A longer step changes opacities, not which entries are visible: the same key.
        assert_eq!(frame(&mut session, &view("width=20&height=17&step=1.5")), 3);
        // No leaping, or a mode: nothing classified.
        assert_eq!(frame(&mut session, &view("width=20&height=17&empty_space=off")), 3);
        assert_eq!(frame(&mut session, &view("width=20&height=17&mode=mip")), 3);
        assert_eq!(frame(&mut session, &view("width=20&height=17&reconstruction=catmull-rom")), 4);
    }

    #[test]
    fn modes_crops_and_passes_stitch_to_the_cores_image_without_an_rgbo_volume() {
        let mut session = small();
        for (mode, pipeline) in [("mip", "levoy"), ("isosurface", "fused"), ("composite", "levoy")] {
            let iso = if mode == "isosurface" { "&iso=90" } else { "" };
            let params = view_with(
                &format!(
                    "width=20&height=17&pipeline={pipeline}&mode={mode}{iso}&crop=0.1,0.9,0,0.8,0,1&clip=1,0.5,0,0.1&jitter=on"
                ),
                r#""pass": 3"#,
            );
            let (cam, settings, tf) = core_view(&params);
            let full = render(session.volume(), &tf, &cam, &settings).unwrap();
            let (mut rgba, mut builds) = (Vec::new(), 0);
            for (y0, y1) in [(0, 9), (9, 17)] {
                let (band, stats) = session.render_rows(&params, y0, y1, system_clock).unwrap();
                builds += u32::from(stats.stats.rgbo_built);
                rgba.extend(band);
            }
            assert!(rgba == full.image.rgba, "{mode} {pipeline}");
            assert_eq!(builds, u32::from(mode == "composite"), "{mode} {pipeline}");
        }
    }

    #[test]
    fn band_stats_serialise_flat_as_the_page_reads_them() {
        let mut session = small();
        let (_, stats) = session.render_rows(&view("width=8&height=8"), 2, 6, system_clock).unwrap();
        let json = serde_json::to_value(&stats).unwrap();
        assert_eq!((json["y0"].as_u64(), json["y1"].as_u64()), (Some(2), Some(6)));
        assert_eq!(json["pixels"].as_u64(), Some(32));
        assert_eq!(json["samples"].as_u64(), Some(stats.stats.samples));
        assert!(json.get("stats").is_none(), "counters must not nest: {json}");
    }

    /// The core's choice by probing, as a server makes it.
    fn probed(
        volume: &Volume,
        tf: &voxcast_core::TransferFunction,
        cam: &voxcast_core::OrbitCamera,
        settings: &RenderSettings,
        budget: f32,
    ) -> voxcast_core::quality::AutoChoice {
        let features = voxcast_core::quality::SceneFeatures::measure(volume, tf);
        voxcast_core::quality_probe::choose_by_probe(volume, tf, cam, settings, &features, budget).unwrap().choice
    }

    #[test]
    fn auto_quality_renders_the_cores_choice_and_reports_it() {
        let mut session = small();
        let params = view("width=16&height=12&quality=auto&budget_db=35");
        let (cam, settings, tf) = core_view(&params);
        let choice = probed(session.volume(), &tf, &cam, &settings, 35.0);
        let full = render(session.volume(), &tf, &cam, &choice.apply(&settings)).unwrap();
        let (rgba, stats) = session.render_rows(&params, 0, 12, system_clock).unwrap();
        assert!(rgba == full.image.rgba, "the band is the core's render of the choice");
        let pick = stats.auto.expect("auto reports its pick");
        assert_eq!((pick.reconstruction, pick.step), (choice.reconstruction.name(), choice.step));
        let (_, manual) = session.render_rows(&view("width=16&height=12&pipeline=levoy"), 0, 12, system_clock).unwrap();
        assert!(manual.auto.is_none() && manual.stats.rgbo_built, "manual renders levoy as asked");
        // What auto chooses may not be asked beside it, as on the server.
        let f = ViewFrame::from_json(r#"{"request": {"quality": "auto", "pipeline": "levoy"}}"#);
        assert!(f.unwrap_err().0.starts_with("`pipeline` is chosen by quality=auto"));
    }

    #[test]
    fn a_new_view_rebuilds_the_rgbo_volume() {
        let mut session = small();
        let a = view("width=8&height=8&pipeline=levoy");
        let mut b = a.clone();
        b.request.camera.azimuth_deg += 10.0;
        assert!(session.render_rows(&a, 0, 8, system_clock).unwrap().1.stats.rgbo_built);
        assert!(!session.render_rows(&a, 0, 8, system_clock).unwrap().1.stats.rgbo_built);
        assert!(session.render_rows(&b, 0, 8, system_clock).unwrap().1.stats.rgbo_built);
    }

    #[test]
    fn frames_shaded_from_one_view_share_the_rgbo_volume_across_orbit_steps() {
        let mut session = small();
        let base = view("width=12&height=10&pipeline=levoy");
        let c = base.request.camera;
        let frozen = FrameOptions { shade_as: Some([c.azimuth_deg, c.elevation_deg]), ..base.options };
        // Shaded as from its own view, a frame is exactly the plain frame (image and counters).
        let plain = session.render_rows(&base, 0, 10, system_clock).unwrap();
        let own = session.render_rows(&ViewFrame { options: frozen, ..base.clone() }, 0, 10, system_clock).unwrap();
        assert!(own.0 == plain.0);
        assert!(!own.1.stats.rgbo_built, "the same key: the plain frame's RGBO volume is reused");
        assert_eq!(own.1.stats.samples, plain.1.stats.samples);
        // Orbit steps under the frozen light build nothing.
        for da in [5.0, 10.0, 40.0] {
            let mut p = ViewFrame { options: frozen, ..base.clone() };
            p.request.camera.azimuth_deg = c.azimuth_deg + da;
            p.request.camera.elevation_deg = c.elevation_deg - da / 4.0;
            assert!(!session.render_rows(&p, 0, 10, system_clock).unwrap().1.stats.rgbo_built, "orbit {da}");
        }
    }

    #[test]
    fn a_world_fixed_light_without_specular_looks_the_same_shaded_from_any_view() {
        // Diffuse shading under a directional light does not depend on the viewer, so the frozen
        // view may change no pixel then: the frozen shader is the frame's shader, not another.
        let mut session = small();
        for pipeline in ["levoy", "fused"] {
            // The page's `fixed` light: a world direction from the upper left front.
            let p = view(&format!("width=14&height=11&pipeline={pipeline}&light=0.5,-0.6,0.8&specular=0&azimuth=70"));
            let (cam, settings, tf) = core_view(&p);
            let full = render(session.volume(), &tf, &cam, &settings).unwrap();
            let frozen =
                ViewFrame { options: FrameOptions { shade_as: Some([10.0, -30.0]), ..p.options }, ..p.clone() };
            let (rgba, stats) = session.render_rows(&frozen, 0, 11, system_clock).unwrap();
            assert!(rgba == full.image.rgba, "{pipeline}");
            assert_eq!(stats.stats.samples_shaded, full.stats.samples_shaded, "{pipeline}");
            // With a headlight the frozen view does change the shading.
            let mut head = frozen.clone();
            head.request.settings.lighting.light = Light::Headlight;
            let (moved, _) = session.render_rows(&head, 0, 11, system_clock).unwrap();
            let own = ViewFrame { options: FrameOptions::default(), ..head.clone() };
            assert!(moved != session.render_rows(&own, 0, 11, system_clock).unwrap().0, "{pipeline}");
        }
    }

    #[test]
    fn the_step_factor_applies_after_auto_and_manual_alike() {
        let mut session = small();
        let manual = view_with("width=10&height=8&step=0.5", r#""step_factor": 3"#);
        let (cam, settings, tf) = core_view(&manual);
        let want = render(session.volume(), &tf, &cam, &RenderSettings { step: 1.5, ..settings }).unwrap();
        let (rgba, stats) = session.render_rows(&manual, 0, 8, system_clock).unwrap();
        assert!(rgba == want.image.rgba);
        assert_eq!(stats.step, 1.5);
        let auto = view_with("width=10&height=8&quality=auto&budget_db=30", r#""step_factor": 3"#);
        let choice = probed(session.volume(), &tf, &cam, &settings, 30.0);
        let step = (choice.step * 3.0).min(voxcast_core::STEP_RANGE.1);
        let want = render(session.volume(), &tf, &cam, &RenderSettings { step, ..choice.apply(&settings) }).unwrap();
        let (rgba, stats) = session.render_rows(&auto, 0, 8, system_clock).unwrap();
        assert!(rgba == want.image.rgba, "auto honours the coarse step factor");
        assert_eq!(stats.step, step);
        let capped =
            session.render_rows(&view_with("width=10&height=8&step=3", r#""step_factor": 3"#), 0, 8, system_clock);
        assert_eq!(capped.unwrap().1.step, voxcast_core::STEP_RANGE.1);
        for bad in ["0.5", "\"NaN\"", "81"] {
            let err = ViewFrame::from_json(&format!(r#"{{"step_factor": {bad}}}"#)).unwrap_err();
            assert!(err.0.starts_with("step_factor"), "{bad}: {err}");
        }
    }

    #[test]
    fn a_pick_is_the_cores_first_hit_of_the_frame_the_page_shows() {
        let mut session = small();
        let f = view("width=32&height=24&azimuth=30&zoom=1.4");
        let (cam, settings, tf) = core_view(&f);
        let volume = session.volume().clone();
        let prepared = voxcast_core::Prepared::new(&volume, &tf, &cam, &settings).unwrap();
        let mut hits = 0;
        for (x, y) in [(16, 12), (10, 8), (0, 0), (31, 23), (20, 15)] {
            let want = first_hit(&prepared, x, y, HIT_SHARE);
            assert_eq!(session.pick(&f, x, y).unwrap(), want, "({x}, {y})");
            hits += usize::from(want.is_some());
        }
        assert!(hits >= 2, "the phantom is hit at the centre");
        assert_eq!(session.pick(&f, 0, 0).unwrap(), None, "a corner shows the background");
        // quality=auto is not probed for a pick.
        let auto = view("width=32&height=24&quality=auto");
        assert!(session.pick(&auto, 16, 12).unwrap().is_some());
        assert_eq!(session.held.probes.len(), 0, "no probe frames for a click");
    }

    #[test]
    fn a_panned_target_is_the_cores_camera_target() {
        let mut session = small();
        let p = view("width=12&height=9&target=3,-2,1");
        let (cam, settings, tf) = core_view(&p);
        assert_eq!(cam.target, glam::Vec3::new(3.0, -2.0, 1.0));
        let full = render(session.volume(), &tf, &cam, &settings).unwrap();
        assert!(session.render_rows(&p, 0, 9, system_clock).unwrap().0 == full.image.rgba);
        let mut centred = p.clone();
        centred.request.camera.target = glam::Vec3::ZERO;
        assert!(session.render_rows(&centred, 0, 9, system_clock).unwrap().0 != full.image.rgba);
    }

    #[test]
    fn panning_moves_the_target_in_the_view_plane_by_the_pixels_dragged() {
        let session = small();
        for projection in ["perspective", "orthographic"] {
            let p = view(&format!("width=200&height=100&projection={projection}&azimuth=30"));
            let (cam, settings, _) = core_view(&p);
            let view =
                cam.view(session.volume().world_half_extent().length(), settings.width, settings.height).unwrap();
            let t = glam::Vec3::from_array(session.pan_target(&p, 10.0, 0.0).unwrap());
            let t2 = glam::Vec3::from_array(session.pan_target(&p, 20.0, -20.0).unwrap());
            assert!(
                t.dot(view.forward).abs() < 1e-5 && t2.dot(view.forward).abs() < 1e-5,
                "{projection}: in the view plane"
            );
            assert!(t.dot(view.right) < 0.0, "{projection}: dragging right moves the target left, the picture right");
            assert!((t2.dot(view.right) - 2.0 * t.dot(view.right)).abs() < 1e-4, "{projection}: linear in the pixels");
            assert!((t2.dot(view.up) - 2.0 * t.dot(view.right)).abs() < 1e-4, "{projection}: same scale up and right");
            // A drag of the whole frame height moves the target across the view's height at its depth.
            let full = glam::Vec3::from_array(session.pan_target(&p, 0.0, 100.0).unwrap()).length();
            let want = match projection {
                "perspective" => 2.0 * (view.eye - cam.target).length() * view.scale,
                _ => 2.0 * view.scale,
            };
            assert!((full - want).abs() < 1e-3 * want, "{projection}: {full} vs {want}");
        }
    }

    #[test]
    fn a_gate_stops_a_band_and_changes_no_pixel_of_a_band_that_ends() {
        assert_eq!(voxcast_core::RenderError::Cancelled.to_string(), CANCELLED);
        let mut session = small();
        for pipeline in ["fused", "levoy"] {
            let p = view(&format!("width=40&height=9&pipeline={pipeline}"));
            let plain = session.render_rows(&p, 0, 9, system_clock).unwrap();
            let asked = std::sync::atomic::AtomicUsize::new(0);
            let go_on = || {
                asked.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                true
            };
            let gated = session.render_rows_gated(&p, 0, 9, system_clock, Some(&go_on)).unwrap();
            assert!(gated.0 == plain.0, "{pipeline}");
            assert_eq!(gated.1.stats.samples, plain.1.stats.samples);
            assert!(asked.into_inner() >= 6, "asked before the band's first work and per tile of 8 columns");
            // Stopped after the first tile: the band answers CANCELLED, not a partial image.
            let left = std::sync::atomic::AtomicUsize::new(2);
            let twice = || left.fetch_sub(1, std::sync::atomic::Ordering::Relaxed) > 0;
            let err = session.render_rows_gated(&p, 0, 9, system_clock, Some(&twice)).unwrap_err();
            assert_eq!(err.0, CANCELLED, "{pipeline}");
        }
    }

    /// Sessions attached on other threads to a published volume, as the page's workers are.
    fn attached_bands(token: u32, f: &ViewFrame, bands: &[(u32, u32)]) -> Vec<(Vec<u8>, BandStats, bool)> {
        std::thread::scope(|s| {
            let workers: Vec<_> = bands
                .iter()
                .map(|&(y0, y1)| {
                    s.spawn(move || {
                        let mut worker = Session::over(crate::shared::attach(token).unwrap(), "worker");
                        let same = Arc::ptr_eq(worker.held(), &crate::shared::attach(token).unwrap());
                        let (rgba, stats) = worker.render_rows(f, y0, y1, system_clock).unwrap();
                        (rgba, stats, same)
                    })
                })
                .collect();
            workers.into_iter().map(|w| w.join().unwrap()).collect()
        })
    }

    #[test]
    fn sessions_on_other_threads_hold_the_published_volume_itself_and_render_its_rows() {
        let bands = [(0, 6), (6, 11), (11, 16)];
        for (pipeline, reconstruction) in [("fused", "bspline-prefiltered"), ("levoy", "eq6")] {
            let f = view(&format!("width=24&height=16&pipeline={pipeline}&reconstruction={reconstruction}"));
            let whole = small().render_rows(&f, 0, 16, system_clock).unwrap().0;
            // A fresh volume: its coefficients, classification and RGBO volume not made yet.
            let mut page = small();
            let token = crate::shared::publish(page.held());
            let rows = attached_bands(token, &f, &bands);
            assert!(rows.iter().all(|r| r.2), "{pipeline}: one volume, not copies");
            let stitched: Vec<u8> = rows.iter().flat_map(|r| r.0.clone()).collect();
            assert!(stitched == whole, "{pipeline}: the attached sessions' bands are the frame, byte for byte");
            let built = rows.iter().filter(|r| r.1.stats.rgbo_built).count();
            let samples: u64 = rows.iter().map(|r| r.1.stats.samples).sum();
            assert_eq!(samples, small().render_rows(&f, 0, 16, system_clock).unwrap().1.stats.samples);
            if pipeline == "levoy" {
                assert_eq!(built, 1, "one RGBO volume for the frame, whichever worker built it");
                assert_eq!(page.held().rgbo.len(), 1);
            } else {
                assert_eq!(built, 0);
                assert!(page.volume().bspline_built(), "the workers' coefficients are the publisher's");
            }
            // The publisher's own render after the workers: the same frame, nothing rebuilt.
            let (again, stats) = page.render_rows(&f, 0, 16, system_clock).unwrap();
            assert!(again == whole && !stats.stats.rgbo_built, "{pipeline}");
        }
    }

    #[test]
    fn a_token_names_its_volume_while_some_session_holds_it_and_no_other() {
        use crate::shared::{attach, publish};
        let first = Session::new(head_phantom([8, 8, 4]), "a", vec![]);
        let second = Session::new(head_phantom([10, 8, 4]), "b", vec![]);
        let (a, b) = (publish(first.held()), publish(second.held()));
        assert_ne!(a, b);
        assert_eq!(attach(b).unwrap().volume.dims(), [10, 8, 4]);
        let worker = Session::over(attach(a).unwrap(), "worker");
        assert_eq!(worker.info().name, "worker");
        drop(first);
        assert_eq!(attach(a).unwrap().volume.dims(), [8, 8, 4], "a worker still holds it");
        drop(worker);
        let gone = attach(a).unwrap_err();
        assert!(gone.contains("no longer held"), "{gone}");
        let never = attach(u32::MAX).unwrap_err();
        assert!(never.contains("never published"), "{never}");
        assert_eq!(attach(b).unwrap().volume.dims(), [10, 8, 4]);
        // The facts are the source's until the volume is published; after, every session sees
        // the same ones, fixed.
        let mut third = Session::new(head_phantom([8, 8, 4]), "c", vec!["a note".into()]);
        third.facts_mut().unwrap().stated_modality = Some(Modality::Mr);
        let c = publish(third.held());
        let worker = Session::over(attach(c).unwrap(), "worker");
        assert_eq!((worker.facts().stated_modality, worker.info().notes), (Some(Modality::Mr), vec!["a note".into()]));
        assert!(third.facts_mut().unwrap_err().contains("fixed"));
    }

    #[test]
    fn voxel_bytes_round_trip_every_type() {
        let dims = [3, 2, 2];
        for data in [
            VoxelData::U8((0..12).collect()),
            VoxelData::U16((0..12).map(|i| i * 1000).collect()),
            VoxelData::F32((0..12).map(|i| i as f32 * -0.25).collect()),
        ] {
            let volume = Volume::new(dims, [1.0, 2.0, 0.5], data).unwrap();
            let session = Session::new(volume.clone(), "v", vec![]);
            let ty = voxel_type_from_name(session.info().voxel_type).unwrap();
            let bytes = session.voxel_bytes();
            let back = voxcast_formats::vxcv::volume_from_voxel_bytes(dims, [1.0, 2.0, 0.5], ty, &bytes).unwrap();
            assert_eq!(back, volume);
        }
    }

    #[test]
    fn a_dropped_nrrd_with_a_detached_data_file_parses() {
        let header =
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 1 1 2\nencoding: raw\ndata file: v.raw\n\n";
        let files = vec![("v.raw".to_owned(), (0..8).collect()), ("v.nhdr".to_owned(), header.as_bytes().to_vec())];
        let session = session_from_files(files, None).unwrap();
        let info = session.info();
        assert_eq!((info.dims, info.spacing, info.range), ([2, 2, 2], [1.0, 1.0, 2.0], [0.0, 7.0]));
        let missing = session_from_files(vec![("v.nhdr".to_owned(), header.as_bytes().to_vec())], None).unwrap_err();
        assert!(missing.contains("v.raw"), "{missing}");
        assert!(session_from_files(vec![("notes.txt".to_owned(), b"hello".to_vec())], None).is_err());
    }

    /// A Zarr folder as the folder walk names its files (v2 dot files included), and a zipped
    /// store as one file: both read with the writer's voxels.
    #[test]
    fn a_dropped_zarr_folder_or_zip_parses() {
        let volume = head_phantom([20, 18, 9]);
        let mut files = Vec::new();
        let options = voxcast_formats::ZarrWriteOptions { chunk: 8, max_levels: 3 };
        voxcast_formats::write_ome_zarr(&volume, "phantom", options, &mut |k, b| {
            files.push((format!("scans/head.ome.zarr/{k}"), b.to_vec()));
            Ok(())
        })
        .unwrap();
        let session = session_from_files(files.clone(), None).unwrap();
        assert_eq!(session.volume().data(), volume.data());
        assert_eq!(session.info().name, "phantom");
        // One file that is not a store is not taken for one.
        assert!(session_from_files(vec![("scans/zarr.json".to_owned(), b"{}".to_vec())], None).is_err());
        let mut zip = Vec::new();
        {
            let mut w = zip::ZipWriter::new(std::io::Cursor::new(&mut zip));
            for (k, b) in &files {
                w.start_file(k.trim_start_matches("scans/"), zip::write::SimpleFileOptions::default()).unwrap();
                std::io::Write::write_all(&mut w, b).unwrap();
            }
            w.finish().unwrap();
        }
        let session = session_from_files(vec![("head.zip".to_owned(), zip)], None).unwrap();
        assert_eq!(session.volume().data(), volume.data());
    }

    /// A dropped 4-D NIfTI: the first volume by default, another by its frame; the count shows.
    #[test]
    fn a_dropped_4d_nifti_shows_the_frame_asked_for() {
        let mut h = vec![0u8; 352];
        h[0..4].copy_from_slice(&348i32.to_le_bytes());
        for (k, d) in [4i16, 3, 2, 2, 5, 1, 1, 1].iter().enumerate() {
            h[40 + 2 * k..42 + 2 * k].copy_from_slice(&d.to_le_bytes());
        }
        h[70..72].copy_from_slice(&2i16.to_le_bytes());
        h[72..74].copy_from_slice(&8i16.to_le_bytes());
        h[108..112].copy_from_slice(&352f32.to_le_bytes());
        h[344..348].copy_from_slice(b"n+1\0");
        for f in 0..5u8 {
            h.extend((0..12u8).map(|i| f * 20 + i));
        }
        let files = vec![("bold.nii".to_owned(), h)];
        let first = session_from_files(files.clone(), None).unwrap();
        assert_eq!((first.info().frames, first.info().frame), (5, 0));
        let fourth = session_from_files_frame(files.clone(), None, 3).unwrap();
        assert_eq!(fourth.volume().data(), &VoxelData::U8((60..72).collect()));
        assert_eq!(fourth.info().frame, 3);
        let err = session_from_files_frame(files, None, 5).unwrap_err();
        assert!(err.contains("frames 0 to 4"), "{err}");
    }

    use voxcast_testfiles::dicom as dicom_writer;

    #[test]
    fn a_label_list_dropped_with_a_label_map_names_and_colours_its_labels() {
        // 4 x 4 x 2 labels 0, 1, 2, 5; an ITK-SNAP list names 1 and 5 and colours 5 blue.
        let labels: Vec<u8> = (0..32).map(|i| [0u8, 1, 2, 5][i % 4]).collect();
        let mut nrrd = b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 2\nencoding: raw\n\n".to_vec();
        nrrd.extend(&labels);
        let list = "# ITK-SnAP\n1 255 0 0 1 1 1 \"Left hippocampus\"\n5 0 0 255 1 1 1 \"Tumour core\"\n";
        let files = vec![("seg.nrrd".to_owned(), nrrd.clone()), ("seg.txt".to_owned(), list.as_bytes().to_vec())];
        let session = session_from_files(files, None).unwrap();
        assert_eq!(session.facts().label_names.len(), 2);
        assert!(
            session.info().notes.iter().any(|n| n.contains("2 label names from seg.txt")),
            "{:?}",
            session.info().notes
        );
        let d = session.defaults();
        assert_eq!(d.preset, "labels");
        let tf = d.presets.iter().find(|p| p.name == "labels").unwrap().tf.clone();
        let rows = crate::inspect::label_rows(session.value_histogram(), &session.facts().label_names, &tf);
        assert_eq!(
            rows.iter().map(|r| (r.value, r.voxels, r.name.as_str())).collect::<Vec<_>>(),
            [(0.0, 8, ""), (1.0, 8, "Left hippocampus"), (2.0, 8, ""), (5.0, 8, "Tumour core")]
        );
        assert_eq!(rows[3].rgb, [0.0, 0.0, 1.0], "the list's colour");
        assert_eq!(rows.iter().map(|r| r.shown).collect::<Vec<_>>(), [false, true, true, true], "0 is the background");
        // Label 2 hidden: transparent, the others as before.
        let hidden =
            crate::inspect::label_table(session.value_histogram(), &session.facts().label_names, &[2.0]).unwrap();
        let rows = crate::inspect::label_rows(session.value_histogram(), &session.facts().label_names, &hidden);
        assert_eq!(rows.iter().map(|r| r.shown).collect::<Vec<_>>(), [false, true, false, true]);
        // A text file that is not a label list is noted, not fatal; the volume has no names.
        let files = vec![("seg.nrrd".to_owned(), nrrd), ("readme.txt".to_owned(), b"scanned on a Tuesday".to_vec())];
        let session = session_from_files(files, None).unwrap();
        assert!(session.facts().label_names.is_empty());
        assert!(session.info().notes.iter().any(|n| n.contains("readme.txt is not a label list")));
    }

    #[test]
    fn a_dropped_dicom_folder_is_one_series_with_its_orientation() {
        let specs = dicom_writer::series("1.2.3", 4, 6, 5, 10.0, 1.5, |i, j, k| (i + 10 * j + 100 * k) as i64);
        let mut files = dicom_writer::files("head/IM", &specs);
        files.reverse();
        files.push(("head/DICOMDIR.txt".into(), b"index".to_vec()));
        let session = session_from_files(files.clone(), None).unwrap();
        let info = session.info();
        assert_eq!((info.dims, info.spacing), ([6, 4, 5], [0.75, 0.5, 1.5]));
        assert_eq!(info.range, [-1024.0, -1024.0 + 5.0 + 30.0 + 400.0]);
        assert!(info.notes.iter().any(|n| n.contains("DICOM series, 5 slices")), "{:?}", info.notes);
        assert_eq!(session.facts().stated_modality, Some(Modality::Ct), "the series' Modality is kept");
        // An MR series is read as MR, whatever its values look like.
        let mr: Vec<_> =
            specs.iter().cloned().map(|s| dicom_writer::SliceSpec { modality: Some("MR".into()), ..s }).collect();
        let as_mr = session_from_files(dicom_writer::files("mr/IM", &mr), None).unwrap();
        assert_eq!(as_mr.facts().stated_modality, Some(Modality::Mr));
        // Broken series: the error names the file and the tag.
        files.remove(2);
        let err = session_from_files(files, None).unwrap_err();
        assert!(err.contains("(0020,0032)") && err.contains("uneven"), "{err}");
    }

    #[test]
    fn a_dropped_set_of_two_series_lists_both_and_loads_the_one_chosen() {
        let ct = dicom_writer::series("1.2.3", 4, 6, 5, 10.0, 1.5, |i, j, k| (i + 10 * j + 100 * k) as i64);
        let mr: Vec<_> = dicom_writer::series("1.2.9", 3, 3, 2, 0.0, 2.0, |i, _, _| i as i64)
            .into_iter()
            .map(|s| dicom_writer::SliceSpec {
                modality: Some("MR".into()),
                description: "T1 scout".into(),
                series_number: 4,
                ..s
            })
            .collect();
        let mut files = dicom_writer::files("cd/ct/IM", &ct);
        files.extend(dicom_writer::files("cd/mr/IM", &mr));
        let first = session_from_files(files.clone(), None).unwrap();
        let info = first.info();
        assert_eq!(info.dims, [6, 4, 5], "the larger series first");
        let listed: Vec<(&str, bool)> = info.series.iter().map(|s| (s.uid.as_str(), s.loaded)).collect();
        assert_eq!(listed, [("1.2.3", true), ("1.2.9", false)]);
        assert_eq!(info.series[1].label, "#4 \"T1 scout\" (MR, 2 images; UID 1.2.9)");
        let chosen = session_from_files(files.clone(), Some("1.2.9")).unwrap();
        let info = chosen.info();
        assert_eq!((info.dims, chosen.facts().stated_modality), ([3, 3, 2], Some(Modality::Mr)));
        assert_eq!(info.series.iter().map(|s| s.loaded).collect::<Vec<_>>(), [false, true]);
        let err = session_from_files(files, Some("9.9")).unwrap_err();
        assert!(err.contains("9.9") && err.contains("1.2.3"), "{err}");
        // One series: nothing to choose.
        assert!(session_from_files(dicom_writer::files("ct/IM", &ct), None).unwrap().info().series.is_empty());
    }

    #[test]
    fn the_histogram_counts_every_voxel() {
        let session = small();
        let h = session.histogram(64);
        assert_eq!(h.iter().map(|&c| u64::from(c)).sum::<u64>(), 24 * 24 * 12);
        assert!(h[0] > 0 && h[63] > 0, "the minimum and the maximum are in the end bins");
    }

    #[test]
    fn bad_rows_and_ranges_are_errors_not_panics() {
        let mut session = small();
        let p = view("width=8&height=8");
        assert!(session.render_rows(&p, 0, 9, system_clock).is_err());
        let mut zero = p.clone();
        zero.request.settings.step = 0.0;
        assert!(session.render_rows(&zero, 0, 8, system_clock).unwrap_err().0.starts_with("step"));
    }
}
