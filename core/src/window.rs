//! Window/level: the grey mapping of slice views, and its presets (CT windows in Hounsfield units,
//! MR windows from histogram percentiles).
//!
//! A window of `width` W centred on `level` L maps a value `v` to grey
//! `g = trunc(clamp((v - (L - W / 2)) / W, 0, 1) * 255 + 0.5)`: `L - W/2` and below is black,
//! `L + W/2` and above white, linear between (f32 throughout, no transcendental function, so the
//! native and wasm32 builds give the same bytes).

use crate::histogram::Histogram;
use crate::hounsfield::hounsfield_check;
use crate::presets::PresetError;

/// A grey window: `width` (> 0) and its centre `level`, in the volume's value units.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Window {
    pub width: f32,
    pub level: f32,
}

/// Why a window was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WindowError {
    #[error("window width {0} must be finite and positive")]
    Width(f32),
    #[error("level {0} must be finite")]
    Level(f32),
}

impl Window {
    /// A checked window.
    pub fn new(width: f32, level: f32) -> Result<Self, WindowError> {
        if !(width.is_finite() && width > 0.0) {
            return Err(WindowError::Width(width));
        }
        if !level.is_finite() {
            return Err(WindowError::Level(level));
        }
        Ok(Self { width, level })
    }

    /// The window spanning `[a, b]` (a zero-width span gets a width of 1).
    #[must_use]
    pub fn spanning(a: f32, b: f32) -> Self {
        let (a, b) = (a.min(b), a.max(b));
        let width = if b > a { b - a } else { 1.0 };
        Self { width, level: a + 0.5 * (b - a) }
    }

    /// The grey level of value `v` (module docs).
    #[inline]
    #[must_use]
    pub fn grey(&self, v: f32) -> u8 {
        let t = ((v - (self.level - 0.5 * self.width)) / self.width).clamp(0.0, 1.0);
        crate::sampling::trunc_index(t * 255.0 + 0.5) as u8
    }
}

/// A named window.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WindowPreset {
    /// W 80 L 40 HU.
    CtBrain,
    /// W 400 L 40 HU.
    CtSoftTissue,
    /// W 1800 L 400 HU.
    CtBone,
    /// W 1500 L -600 HU.
    CtLung,
    /// The 1st to the 99th percentile of all voxels.
    Percentiles,
    /// The 2nd to the 98th percentile of the foreground (voxels above Otsu's threshold).
    Foreground,
    /// The whole value range.
    Full,
}

impl WindowPreset {
    pub const ALL: [Self; 7] = [
        Self::CtBrain,
        Self::CtSoftTissue,
        Self::CtBone,
        Self::CtLung,
        Self::Percentiles,
        Self::Foreground,
        Self::Full,
    ];

    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::CtBrain => "ct-brain",
            Self::CtSoftTissue => "ct-soft-tissue",
            Self::CtBone => "ct-bone",
            Self::CtLung => "ct-lung",
            Self::Percentiles => "p1-p99",
            Self::Foreground => "foreground",
            Self::Full => "full-range",
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Whether it is a CT window in HU.
    #[must_use]
    pub const fn is_hounsfield(self) -> bool {
        matches!(self, Self::CtBrain | Self::CtSoftTissue | Self::CtBone | Self::CtLung)
    }

    /// The window for a volume with this histogram (`hounsfield`: values in HU).
    pub fn window(self, h: &Histogram, hounsfield: bool) -> Result<Window, PresetError> {
        let hu = |width, level| {
            if hounsfield {
                Ok(Window { width, level })
            } else {
                Err(PresetError::NotHounsfield {
                    preset: self.name(),
                    why: hounsfield_check(h).err().unwrap_or_else(|| "not a CT".to_owned()),
                })
            }
        };
        match self {
            Self::CtBrain => hu(80.0, 40.0),
            Self::CtSoftTissue => hu(400.0, 40.0),
            Self::CtBone => hu(1800.0, 400.0),
            Self::CtLung => hu(1500.0, -600.0),
            Self::Percentiles => Ok(Window::spanning(h.quantile(0.01), h.quantile(0.99))),
            Self::Foreground => {
                let t = h.otsu();
                Ok(Window::spanning(h.quantile_above(t, 0.02), h.quantile_above(t, 0.98)))
            }
            Self::Full => {
                let (lo, hi) = h.range();
                Ok(Window::spanning(lo, hi))
            }
        }
    }
}
