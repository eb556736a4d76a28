//! A loaded volume and what the API says about it ([`VolumeEntry`], the listing's
//! [`VolumeInfo`]): the type the registry ([`crate::volumes`]), the store ([`crate::store`]) and
//! the request handlers all hold, below each of them.

use crate::error::AppError;
use crate::hash::{hex, volume_hash};
use serde::Serialize;
use voxcast_core::defaults::VolumeDefaults;
use voxcast_core::histogram::Histogram;
use voxcast_core::presets::NamedPreset;
use voxcast_core::slice::{SliceAxis, anatomical_plane};
use voxcast_core::{Modality, Volume};
use voxcast_request::RenderRequest;

/// Where a volume came from.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// Built in (procedural).
    Embedded,
    /// A file given on the command line.
    File,
    /// Uploaded through `POST /api/volumes`.
    Upload,
}

/// A loaded volume and what the API says about it.
#[derive(Debug)]
pub struct VolumeEntry {
    pub id: String,
    pub name: String,
    pub source: Source,
    /// The file format it was read from (`procedural` for embedded volumes).
    pub format: String,
    pub volume: Volume,
    /// [`volume_hash`]: the content identity (voxels, geometry, stated modality).
    pub hash: u128,
    /// The preset used when a render request names no transfer function (the defaults' preset
    /// unless the server chose another, as for the embedded phantom).
    pub default_preset: NamedPreset,
    /// Remarks of the loader (conversions, dropped orientation...).
    pub notes: Vec<String>,
    /// The value histogram, computed once: presets and windows are placed from it.
    pub histogram: Histogram,
    /// The modality the file states, if any.
    pub stated_modality: Option<Modality>,
    /// What the volume opens with (`voxcast_core::defaults`).
    pub defaults: VolumeDefaults,
    /// The last classification of its macrocells, which renders of the same transfer function
    /// (by its visible table entries) share.
    pub classified: voxcast_core::KeptClassification,
    /// The multiscale store it is a level of, when its finest level did not fit
    /// ([`crate::pyramid`]): renders read the level and box their view needs from it.
    pub pyramid: Option<std::sync::Arc<crate::pyramid::Pyramid>>,
}

/// The per-volume defaults in `GET /api/volumes`.
#[derive(Debug, Serialize)]
pub struct DefaultsInfo<'a> {
    pub modality: &'static str,
    /// `file` (stated by the file) or `inferred` (from the voxel type and histogram).
    pub modality_source: &'static str,
    /// Values are CT numbers in Hounsfield units.
    pub hounsfield: bool,
    pub preset: &'static str,
    /// The pipeline a render naming none renders by: `levoy` for a label map, else `fused`.
    pub pipeline: &'static str,
    pub window: WindowInfo,
    pub zoom: f64,
    /// The transfer-function presets that apply to this volume.
    pub presets: Vec<&'static str>,
    /// The window presets that apply to this volume.
    pub windows: Vec<&'static str>,
    /// Anatomical names of the slices across `i`, `j`, `k` (axis-aligned orientations), else null.
    pub slice_planes: Option<[&'static str; 3]>,
    pub notes: &'a [String],
}

/// A window/level.
#[derive(Debug, Serialize)]
pub struct WindowInfo {
    pub preset: &'static str,
    pub width: f64,
    pub level: f64,
}

/// An f32 as the f64 of its shortest decimal form, so every JSON path prints it alike.
fn short(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(f64::from(v))
}

/// The JSON description of a volume in `GET /api/volumes`.
#[derive(Debug, Serialize)]
pub struct VolumeInfo<'a> {
    pub id: &'a str,
    pub name: &'a str,
    pub source: &'a Source,
    pub format: &'a str,
    pub dims: [usize; 3],
    pub spacing: [f32; 3],
    pub voxel_type: &'a str,
    pub value_range: [f32; 2],
    pub bytes: usize,
    pub content_hash: String,
    pub default_preset: &'a str,
    pub modality: &'static str,
    pub defaults: DefaultsInfo<'a>,
    pub notes: &'a [String],
    pub data_url: String,
    /// Where the volume sits in LPS patient space (`direction`, `origin`, `axes`, ...).
    #[serde(flatten)]
    pub orientation: OrientationInfo,
}

impl VolumeEntry {
    #[must_use]
    pub fn new(name: String, source: Source, format: String, volume: Volume, notes: Vec<String>) -> Self {
        let hash = volume_hash(&volume, None);
        let histogram = Histogram::of(&volume);
        let defaults = VolumeDefaults::decide(&volume, &histogram, None);
        let default_preset = defaults.preset;
        Self {
            id: String::new(),
            name,
            source,
            format,
            volume,
            hash,
            default_preset,
            notes,
            histogram,
            stated_modality: None,
            defaults,
            classified: voxcast_core::KeptClassification::default(),
            pyramid: None,
        }
    }

    /// Sets the modality the file states and decides the defaults again.
    #[must_use]
    pub fn with_modality(mut self, stated: Option<Modality>) -> Self {
        self.stated_modality = stated;
        self.hash = volume_hash(&self.volume, stated);
        self.defaults = VolumeDefaults::decide(&self.volume, &self.histogram, stated);
        self.default_preset = self.defaults.preset;
        self
    }

    /// Resolves `preset` for this volume (HU presets only on CT in HU, `labels` only on a label
    /// map); a 400 naming `preset` and this volume's presets otherwise.
    pub fn preset_tf(&self, preset: NamedPreset) -> Result<voxcast_core::TransferFunction, AppError> {
        preset.transfer_function(&self.histogram, self.defaults.hounsfield).map_err(|e| {
            let offered: Vec<&str> = self.defaults.offered_presets(&self.histogram).iter().map(|p| p.name()).collect();
            AppError {
                code: "preset_not_applicable",
                ..AppError::invalid("preset", format!("volume `{}`: {e}", self.id), offered.join(", "))
            }
        })
    }

    /// Resolves `request`'s transfer function for this volume: the named preset (a 400 naming
    /// `preset` and this volume's presets when it does not apply), else the body's, else the
    /// volume's default preset ([`RenderRequest::resolve_transfer`]); and its pipeline, when it
    /// names none, the volume's ([`RenderRequest::resolve_pipeline`]).
    pub fn resolve_transfer(&self, request: &mut RenderRequest) -> Result<(), AppError> {
        request.resolve_pipeline(VolumeDefaults::pipeline_for(self.default_preset));
        if let (None, Some(p)) = (request.transfer_function(), request.preset) {
            // The volume's own error: it lists the presets that apply to it.
            self.preset_tf(p)?;
        }
        Ok(request.resolve_transfer(self.default_preset, &self.histogram, self.defaults.hounsfield)?)
    }

    #[must_use]
    pub fn info(&self) -> VolumeInfo<'_> {
        let v = &self.volume;
        let (lo, hi) = v.value_range();
        VolumeInfo {
            id: &self.id,
            name: &self.name,
            source: &self.source,
            format: &self.format,
            dims: v.dims(),
            spacing: v.spacing().to_array(),
            voxel_type: v.voxel_type().name(),
            value_range: [lo, hi],
            bytes: v.byte_size(),
            content_hash: hex(self.hash),
            default_preset: self.default_preset.name(),
            modality: self.defaults.modality.name(),
            defaults: self.defaults_info(),
            notes: &self.notes,
            data_url: format!("/api/volumes/{}/data", self.id),
            orientation: OrientationInfo::of(v),
        }
    }
}

impl VolumeEntry {
    fn defaults_info(&self) -> DefaultsInfo<'_> {
        let d = &self.defaults;
        let orientation = self.volume.orientation();
        let planes = SliceAxis::ALL.map(|a| anatomical_plane(orientation, a));
        DefaultsInfo {
            modality: d.modality.name(),
            modality_source: d.modality_source.name(),
            hounsfield: d.hounsfield,
            preset: self.default_preset.name(),
            pipeline: VolumeDefaults::pipeline_for(self.default_preset).name(),
            window: WindowInfo {
                preset: d.window_preset.name(),
                width: short(d.window.width),
                level: short(d.window.level),
            },
            zoom: short(d.zoom),
            presets: d.offered_presets(&self.histogram).iter().map(|p| p.name()).collect(),
            windows: d.offered_windows().iter().map(|w| w.name()).collect(),
            slice_planes: match planes {
                [Some(a), Some(b), Some(c)] => Some([a, b, c]),
                _ => None,
            },
            notes: &d.notes,
        }
    }
}

/// The orientation fields of `GET /api/volumes`.
#[derive(Debug, Serialize)]
pub struct OrientationInfo {
    /// Always `LPS`: the frame `direction`, `origin` and `centre` are in.
    pub patient_space: &'static str,
    /// Unit direction of voxel axes `i`, `j`, `k` (one vector each), as the file gives it.
    pub direction: [[f32; 3]; 3],
    /// Position (mm) of the centre of voxel `(0, 0, 0)`.
    pub origin: [f32; 3],
    /// The patient directions the voxel axes point to most, e.g. `RAS` (the voxel axes of a
    /// file without orientation are taken as `LPS`).
    pub axes: String,
    /// Position (mm) of the volume's centre, about which the camera orbits.
    pub centre: [f32; 3],
    /// Whether the axes are not along patient axes (rays are turned, the voxels never resampled).
    pub oblique: bool,
}

impl OrientationInfo {
    #[must_use]
    pub fn of(volume: &Volume) -> Self {
        let o = volume.orientation();
        let d = o.direction();
        Self {
            patient_space: "LPS",
            direction: [d.x_axis.to_array(), d.y_axis.to_array(), d.z_axis.to_array()],
            origin: o.origin().to_array(),
            axes: o.code(),
            centre: volume.patient_centre().to_array(),
            oblique: !o.is_axis_aligned(),
        }
    }
}
