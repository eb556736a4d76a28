//! What a volume opens with: its modality (as the file states it, else inferred from the voxel
//! type and the histogram), whether its values are Hounsfield units, the default transfer-function
//! preset, the default slice window and a zoom that frames it. Pure, so the service (which lists
//! them) and the browser viewer (which applies them, also to dropped files) decide alike.
//!
//! # Inference
//! - **CT in HU** ([`hounsfield_check`]): the minimum is at or below -500 and at least 0.5 % of
//!   the voxels lie in the air band `[-1100, -900]`, and the 99th percentile is above -200 (there
//!   is tissue), and the maximum at most 40000. A file stating CT whose values fail this is a
//!   "CT not in HU": it gets the range-fraction preset `ct-skin-bone` and a note saying so.
//! - **Label map** ([`crate::presets::labels_of`]): whole values, at least 0, 2 to
//!   [`crate::presets::MAX_LABELS`] distinct values, a range under 4096 values.
//! - Otherwise **other**. MR cannot be told from other unsigned scans by its values, so a volume
//!   is MR only when its file says so.
//!
//! # Defaults by modality
//! | modality | preset | window |
//! |---|---|---|
//! | CT in HU | `ct-hu-skin-bone` | `ct-soft-tissue` |
//! | CT not in HU | `ct-skin-bone` (fractions of the range) | `foreground` with a background, else `p1-p99` |
//! | MR | `mr-surface` (percentiles) | `foreground` |
//! | label map | `labels` | `full-range` |
//! | other | `ct-skin-bone` (fractions of the range) | `foreground` with a background, else `p1-p99` |
//!
//! A volume has a **background** ([`has_background`]) when at least [`BACKGROUND_SHARE`] of its
//! voxels lie in the lowest [`BACKGROUND_BAND`] of its value range (the air around a scan): its
//! slices are then windowed on the foreground (the 2nd to 98th percentile above Otsu's
//! threshold), so the air does not take half the grey levels.
//!
//! A percentile window narrower than [`MIN_WINDOW_SHARE`] of the value range (a volume that is
//! mostly one value) gives way to `foreground`, then `full-range`, with a note.
//!
//! # Pipeline
//! A label map renders by Levoy's pipeline: each voxel is classified by its own label before
//! the colours are interpolated, so between two labels only their two colours blend. The
//! resample-first pipeline would interpolate the label numbers first and show the colours of
//! every label numbered between them as fringes. Everything else renders resample-first.

use crate::Pipeline;
use crate::camera::OrbitCamera;
use crate::histogram::Histogram;
use crate::hounsfield::hounsfield_check;
use crate::orientation::Modality;
use crate::presets::{CtHuPreset, MrPreset, NamedPreset, labels_of};
use crate::screen::screen_from_world;
use crate::transfer::Preset;
use crate::volume::Volume;
use crate::window::{Window, WindowPreset};
use glam::Vec3;

/// Where a volume's modality came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModalitySource {
    /// The file states it.
    File,
    /// Inferred from the voxel type and the histogram.
    Inferred,
}

impl ModalitySource {
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::File => "file",
            Self::Inferred => "inferred",
        }
    }
}

/// What a volume opens with (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeDefaults {
    pub modality: Modality,
    pub modality_source: ModalitySource,
    /// Values are CT numbers in Hounsfield units (the HU presets and windows apply).
    pub hounsfield: bool,
    pub preset: NamedPreset,
    pub window_preset: WindowPreset,
    pub window: Window,
    /// The pipeline a render names none of renders by (module docs).
    pub pipeline: Pipeline,
    /// A zoom at which the default camera's view holds the whole volume box with a margin.
    pub zoom: f32,
    /// What was decided and why, for the user.
    pub notes: Vec<String>,
}

/// The default window of `preset`, unless it spans less than [`MIN_WINDOW_SHARE`] of the value
/// range (a volume that is mostly one value, such as the air around an angiography's vessels,
/// has its 1st and 99th percentiles next to each other, and its slices would show black and
/// white only): then the foreground window, then the full range, with a note.
fn broad_window(
    preset: WindowPreset,
    h: &Histogram,
    hounsfield: bool,
    notes: &mut Vec<String>,
) -> (WindowPreset, Window) {
    let (lo, hi) = h.range();
    let of = |p: WindowPreset| p.window(h, hounsfield).unwrap_or_else(|_| Window::spanning(lo, hi));
    let first = of(preset);
    if preset.is_hounsfield() || hi <= lo || first.width >= MIN_WINDOW_SHARE * (hi - lo) {
        return (preset, first);
    }
    let (next, window) = [WindowPreset::Foreground, WindowPreset::Full]
        .into_iter()
        .filter(|&p| p != preset)
        .map(|p| (p, of(p)))
        .find(|(_, w)| w.width >= MIN_WINDOW_SHARE * (hi - lo))
        .unwrap_or((WindowPreset::Full, Window::spanning(lo, hi)));
    notes.push(format!(
        "the {} window is {} wide on values from {lo} to {hi} (mostly one value): using the {} window",
        preset.name(),
        first.width,
        next.name()
    ));
    (next, window)
}

/// The smallest share of the value range a default window spans.
pub const MIN_WINDOW_SHARE: f32 = 1.0 / 64.0;

/// Share of the voxels in the lowest [`BACKGROUND_BAND`] of the range that makes a background.
pub const BACKGROUND_SHARE: f64 = 0.2;
/// The lowest part of the value range a background lies in.
pub const BACKGROUND_BAND: f32 = 0.02;

/// Whether the volume of histogram `h` has a background (module docs).
#[must_use]
pub fn has_background(h: &Histogram) -> bool {
    let (lo, hi) = h.range();
    hi > lo && h.fraction_between(f32::NEG_INFINITY, lo + BACKGROUND_BAND * (hi - lo)) >= BACKGROUND_SHARE
}

/// The slice window of a volume that is neither CT in HU, MR nor a label map: the foreground's
/// with a background, else the 1st to 99th percentile.
fn plain_window(h: &Histogram) -> WindowPreset {
    if has_background(h) { WindowPreset::Foreground } else { WindowPreset::Percentiles }
}

impl VolumeDefaults {
    /// The defaults of `volume` (with its histogram `h`), given what its file states.
    #[must_use]
    pub fn decide(volume: &Volume, h: &Histogram, stated: Option<Modality>) -> Self {
        let mut notes = Vec::new();
        let hu = hounsfield_check(h);
        let (modality, modality_source) = match stated {
            Some(m) => (m, ModalitySource::File),
            None if hu.is_ok() => (Modality::Ct, ModalitySource::Inferred),
            None if labels_of(h).is_ok() && h.distinct().is_some_and(|d| d.len() >= 2) => {
                (Modality::Label, ModalitySource::Inferred)
            }
            None => (Modality::Other, ModalitySource::Inferred),
        };
        let hounsfield = modality == Modality::Ct && hu.is_ok();
        let (mut preset, window_preset) = match modality {
            Modality::Ct if hounsfield => (NamedPreset::CtHu(CtHuPreset::SkinBone), WindowPreset::CtSoftTissue),
            Modality::Ct => {
                notes.push(format!(
                    "CT whose values are not Hounsfield units ({}): the HU presets and windows do not apply; \
                     using ct-skin-bone (fractions of the value range)",
                    hu.as_ref().err().map_or("", String::as_str)
                ));
                (NamedPreset::Range(Preset::CtSkinBone), plain_window(h))
            }
            Modality::Mr => (NamedPreset::Mr(MrPreset::Surface), WindowPreset::Foreground),
            Modality::Label => (NamedPreset::Labels, WindowPreset::Full),
            Modality::Other => (NamedPreset::Range(Preset::CtSkinBone), plain_window(h)),
        };
        if let Err(e) = preset.check(h, hounsfield) {
            // A file stating a label map that is not one.
            notes.push(format!("{e}; using ct-skin-bone"));
            preset = NamedPreset::Range(Preset::CtSkinBone);
        }
        let (window_preset, window) = broad_window(window_preset, h, hounsfield, &mut notes);
        let pipeline = Self::pipeline_for(preset);
        if pipeline == Pipeline::Levoy {
            notes.push(
                "labels are classified voxel by voxel (Levoy's pipeline), so no colour of a label numbered in between \
                 shows at a boundary"
                    .to_owned(),
            );
        }
        let how = match modality_source {
            ModalitySource::File => "as the file states",
            ModalitySource::Inferred => "inferred from the values",
        };
        notes.insert(0, format!("modality {} ({how}); preset {}", modality.name(), preset.name()));
        Self {
            modality,
            modality_source,
            hounsfield,
            preset,
            window_preset,
            window,
            pipeline,
            zoom: default_zoom(volume, &OrbitCamera::default()),
            notes,
        }
    }

    /// The pipeline of a volume whose default preset is `preset` (module docs): Levoy's for the
    /// `labels` colour table, else resample-first.
    #[must_use]
    pub fn pipeline_for(preset: NamedPreset) -> Pipeline {
        if preset == NamedPreset::Labels { Pipeline::Levoy } else { Pipeline::Fused }
    }

    /// The presets a viewer offers for this volume: every range preset, the HU presets for CT in
    /// HU, the MR (percentile) presets for anything but a label map, `labels` for a label map.
    #[must_use]
    pub fn offered_presets(&self, h: &Histogram) -> Vec<NamedPreset> {
        NamedPreset::ALL
            .into_iter()
            .filter(|p| p.check(h, self.hounsfield).is_ok())
            .filter(|p| match p {
                NamedPreset::Mr(_) => self.modality != Modality::Label,
                NamedPreset::Labels => self.modality == Modality::Label,
                _ => true,
            })
            .collect()
    }

    /// The window presets that apply: the CT windows for CT in HU, the percentile ones always.
    #[must_use]
    pub fn offered_windows(&self) -> Vec<WindowPreset> {
        WindowPreset::ALL.into_iter().filter(|w| self.hounsfield || !w.is_hounsfield()).collect()
    }
}

/// Share of the (square) view the volume box may fill at most, on each axis.
pub const FRAME_FILL: f32 = 0.85;

/// The zoom at which `camera`'s view of `volume`'s box fills [`FRAME_FILL`] of a square image on
/// its larger screen axis, within `[0.5, 4]`. Found by bisection (24 steps) on the projected corners.
#[must_use]
pub fn default_zoom(volume: &Volume, camera: &OrbitCamera) -> f32 {
    let h = volume.world_half_extent();
    let radius = h.length();
    let extent = |zoom: f32| -> f32 {
        let cam = OrbitCamera { zoom, ..*camera };
        let Ok(view) = cam.view(radius, 256, 256) else { return f32::INFINITY };
        let mut m = 0.0f32;
        for c in 0..8 {
            let corner = Vec3::new(
                if c & 1 == 0 { -h.x } else { h.x },
                if c & 2 == 0 { -h.y } else { h.y },
                if c & 4 == 0 { -h.z } else { h.z },
            );
            let Some([x, y]) = screen_from_world(&view, camera.target + corner) else { return f32::INFINITY };
            m = m.max((x / 128.0 - 1.0).abs()).max((y / 128.0 - 1.0).abs());
        }
        m
    };
    let (mut lo, mut hi) = (0.5f32, 4.0f32);
    if extent(lo) >= FRAME_FILL {
        return lo;
    }
    if extent(hi) <= FRAME_FILL {
        return hi;
    }
    for _ in 0..24 {
        let mid = 0.5 * (lo + hi);
        if extent(mid) <= FRAME_FILL { lo = mid } else { hi = mid }
    }
    // Rounded down to 1/100, so the listed value is short and still frames the box.
    (lo * 100.0).floor() / 100.0
}
