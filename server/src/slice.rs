//! `GET /api/slice`: one slice of a volume through a window/level, as an 8-bit grey PNG, by the
//! core's [`render_slice`] (the browser viewer calls the same function, so the bytes agree).

use crate::entry::VolumeEntry;
use crate::error::AppError;
use crate::hash::{Hasher128, hex};
use voxcast_core::slice::{Convention, SliceAxis, anatomical_plane, render_slice, slice_count, slice_layout};
use voxcast_core::window::{Window, WindowPreset};

/// Every parameter of `GET /api/slice`.
pub const SLICE_PARAMETERS: [&str; 7] = ["volume", "axis", "index", "window", "level", "window_preset", "convention"];

/// Axis names accepted besides the voxel axes (for axis-aligned orientations).
const PLANES: [&str; 3] = ["sagittal", "coronal", "axial"];

/// A parsed slice request; the volume-dependent parts are checked by [`SliceParams::resolve`].
#[derive(Clone, Debug, PartialEq)]
pub struct SliceParams {
    pub volume: Option<String>,
    /// `i`, `j`, `k`, or an anatomical plane name.
    axis: String,
    index: Option<f64>,
    window: Option<f32>,
    level: Option<f32>,
    preset: Option<WindowPreset>,
    convention: Convention,
}

/// A slice request resolved for its volume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slice {
    pub axis: SliceAxis,
    pub index: usize,
    pub window: Window,
    /// Which side the slice shows the patient from (`voxcast_core::slice`'s layout).
    pub convention: Convention,
}

fn number(name: &str, s: &str) -> Result<f64, AppError> {
    let v: f64 =
        s.trim().parse().map_err(|_| AppError::invalid(name, format!("{name} = `{s}` is not a number"), "a number"))?;
    if !v.is_finite() || !(v as f32).is_finite() {
        return Err(AppError::invalid(name, format!("{name} = {s} is not finite"), "a finite number"));
    }
    Ok(v)
}

impl SliceParams {
    /// Parses query pairs: unknown names and repeated names are errors.
    pub fn parse(pairs: Vec<(String, String)>) -> Result<Self, AppError> {
        let mut seen: Vec<String> = Vec::new();
        let mut p = Self {
            volume: None,
            axis: "k".into(),
            index: None,
            window: None,
            level: None,
            preset: None,
            convention: Convention::default(),
        };
        for (k, v) in pairs {
            if seen.contains(&k) {
                return Err(AppError::invalid(&k, format!("`{k}` is given more than once"), "one value"));
            }
            match k.as_str() {
                "volume" => p.volume = Some(v.clone()),
                "axis" => {
                    let a = v.trim().to_ascii_lowercase();
                    if SliceAxis::from_name(&a).is_none() && !PLANES.contains(&a.as_str()) {
                        return Err(AppError::invalid(
                            "axis",
                            format!("axis = `{v}` is not a voxel axis or a plane"),
                            "i, j, k, sagittal, coronal, axial",
                        ));
                    }
                    p.axis = a;
                }
                "index" => {
                    let n = number("index", &v)?;
                    if n < 0.0 || n.fract() != 0.0 {
                        return Err(AppError::invalid(
                            "index",
                            format!("index = {v} must be a whole number >= 0"),
                            "0..count-1",
                        ));
                    }
                    p.index = Some(n);
                }
                "window" => {
                    let w = number("window", &v)? as f32;
                    Window::new(w, 0.0)
                        .map_err(|e| AppError::invalid("window", e.to_string(), "a finite width > 0"))?;
                    p.window = Some(w);
                }
                "level" => p.level = Some(number("level", &v)? as f32),
                "window_preset" => {
                    p.preset = Some(WindowPreset::from_name(v.trim()).ok_or_else(|| {
                        let names: Vec<&str> = WindowPreset::ALL.iter().map(|w| w.name()).collect();
                        AppError::invalid("window_preset", format!("unknown window preset `{v}`"), names.join(", "))
                    })?);
                }
                "convention" => {
                    p.convention = Convention::from_name(v.trim()).ok_or_else(|| {
                        AppError::invalid(
                            "convention",
                            format!("convention = `{v}` is not a display convention"),
                            "radiological, neurological",
                        )
                    })?;
                }
                other => return Err(AppError::unknown_parameter(other, &SLICE_PARAMETERS)),
            }
            seen.push(k);
        }
        match (p.window, p.level, p.preset) {
            (Some(_), Some(_), None) | (None, None, _) => Ok(p),
            (Some(_) | None, Some(_) | None, Some(_)) => Err(AppError::invalid(
                "window_preset",
                "give either window_preset or window and level, not both",
                "window_preset, or window and level",
            )),
            (Some(_), None, None) => Err(AppError::invalid("level", "window needs level", "window and level together")),
            (None, Some(_), None) => {
                Err(AppError::invalid("window", "level needs window", "window and level together"))
            }
        }
    }

    /// The axis, index (default: the middle slice) and window (default: the volume's) for
    /// `entry`; 400s name the field.
    pub fn resolve(&self, entry: &VolumeEntry) -> Result<Slice, AppError> {
        let orientation = entry.volume.orientation();
        let axis = match SliceAxis::from_name(&self.axis) {
            Some(a) => a,
            None => SliceAxis::ALL
                .into_iter()
                .find(|a| anatomical_plane(orientation, *a) == Some(self.axis.as_str()))
                .ok_or_else(|| {
                    AppError::invalid(
                        "axis",
                        format!(
                            "volume `{}` is not oriented along the patient axes, so it has no {} slices",
                            entry.id, self.axis
                        ),
                        "i, j, k",
                    )
                })?,
        };
        let count = slice_count(&entry.volume, axis);
        let index = match self.index {
            None => count / 2,
            Some(n) if n < count as f64 => n as usize,
            Some(n) => return Err(AppError::out_of_range("index", n, 0, count - 1)),
        };
        let window = match (self.window, self.level, self.preset) {
            (Some(width), Some(level), _) => Window { width, level },
            (_, _, Some(p)) => p.window(&entry.histogram, entry.defaults.hounsfield).map_err(|e| {
                let names: Vec<&str> = entry.defaults.offered_windows().iter().map(|w| w.name()).collect();
                AppError::invalid("window_preset", format!("volume `{}`: {e}", entry.id), names.join(", "))
            })?,
            _ => entry.defaults.window,
        };
        Ok(Slice { axis, index, window, convention: self.convention })
    }
}

/// The ETag of a slice: the volume's content and the resolved axis, index, window and convention.
#[must_use]
pub fn slice_etag(entry: &VolumeEntry, s: &Slice) -> String {
    let mut h = Hasher128::default();
    h.write(concat!("voxcast-slice/", env!("CARGO_PKG_VERSION"), "\n").as_bytes());
    h.write(&entry.hash.to_le_bytes());
    h.write(
        format!("{} {} {:?} {:?} {}", s.axis.name(), s.index, s.window.width, s.window.level, s.convention.name())
            .as_bytes(),
    );
    format!("\"s-{}\"", hex(h.finish()))
}

/// The bytes a slice allocates (its grey image and, at most about as large, its PNG), or a 413
/// naming `--max-slice-pixels` when its image is larger than that.
pub fn admit(entry: &VolumeEntry, s: &Slice, max_pixels: u64) -> Result<usize, AppError> {
    let (w, h) = slice_layout(entry.volume.orientation(), s.axis, s.convention).size(entry.volume.dims());
    let pixels = (w as u64).saturating_mul(h as u64);
    if pixels > max_pixels {
        return Err(AppError::too_large(
            "axis",
            format!(
                "the slice across {} of volume `{}` is {w} x {h} = {pixels} pixels, more than this server's \
                 --max-slice-pixels of {max_pixels}",
                s.axis.name(),
                entry.id
            ),
            format!("slices of at most {max_pixels} pixels"),
        ));
    }
    Ok(usize::try_from(pixels).unwrap_or(usize::MAX).saturating_mul(2))
}

/// The slice as an 8-bit grey PNG.
pub fn slice_png(entry: &VolumeEntry, s: &Slice) -> Result<Vec<u8>, AppError> {
    let img = render_slice(&entry.volume, s.axis, s.index, s.window, s.convention)
        .map_err(|e| AppError::invalid("index", e.to_string(), "0..count-1"))?;
    let (w, h) =
        (u32::try_from(img.width).map_err(AppError::internal)?, u32::try_from(img.height).map_err(AppError::internal)?);
    crate::png::encode(&img.grey, w, h, png::ColorType::Grayscale)
}
