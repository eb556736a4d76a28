//! Transfer functions: piecewise-linear colour and opacity over the volume's value range, baked
//! to a lookup table per frame.
//!
//! Control-point positions are **normalised**: 0 is the volume's minimum value and 1 its maximum,
//! so a preset applies to any volume. Opacities are per *reference step* of one voxel (the
//! smallest spacing); [`Lut::bake`] corrects them for the frame's step,
//! `alpha' = 1 - (1 - alpha)^(step / reference_step)`, so a slab looks the same at any step.

use glam::Vec3;

/// A colour control point: normalised position and linear RGB in `[0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ColourPoint {
    pub x: f32,
    pub rgb: [f32; 3],
}

/// An opacity control point: normalised position and opacity per reference step in `[0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct OpacityPoint {
    pub x: f32,
    pub alpha: f32,
}

/// Piecewise-linear colour and opacity, constant beyond the first and last points.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TransferFunction {
    pub colour: Vec<ColourPoint>,
    pub opacity: Vec<OpacityPoint>,
    /// Levoy's eq. 1: when set, a sample's opacity is multiplied by
    /// `min(1, |grad f| / gradient_reference)`, with `|grad f|` in normalised value units (the
    /// value range is 1) per reference step. `None` leaves opacity unscaled.
    #[cfg_attr(feature = "serde", serde(default))]
    pub gradient_opacity: Option<f32>,
}

/// What is wrong with a transfer function.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TransferError {
    #[error("{list} needs at least one control point")]
    Empty { list: &'static str },
    #[error("{list}[{index}].{field} = {value} is outside [0, 1] (or not finite)")]
    OutOfRange { list: &'static str, index: usize, field: &'static str, value: f32 },
    #[error("{list}[{index}].x = {value} is smaller than the previous point's x: points must be sorted")]
    Unsorted { list: &'static str, index: usize, value: f32 },
    #[error("gradient_opacity = {0} must be finite and positive")]
    GradientReference(f32),
    #[error("{list} has {len} points, more than the {max} allowed")]
    TooMany { list: &'static str, len: usize, max: usize },
}

/// Entries of a baked table.
pub const LUT_SIZE: usize = 1024;
/// Most control points a list may carry.
pub const MAX_POINTS: usize = 256;

impl TransferFunction {
    /// White at opacity `alpha` for every value, no gradient opacity (the perf suite's and the
    /// browser benchmark's uniform variants).
    #[must_use]
    pub fn uniform(alpha: f32) -> Self {
        Self {
            colour: vec![ColourPoint { x: 0.0, rgb: [1.0, 1.0, 1.0] }],
            opacity: vec![OpacityPoint { x: 0.0, alpha }],
            gradient_opacity: None,
        }
    }

    /// Checks ranges and ordering; every renderer calls this before baking.
    pub fn validate(&self) -> Result<(), TransferError> {
        fn unit(list: &'static str, index: usize, field: &'static str, v: f32) -> Result<(), TransferError> {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(TransferError::OutOfRange { list, index, field, value: v })
            }
        }
        fn sorted(list: &'static str, xs: impl Iterator<Item = f32>) -> Result<(), TransferError> {
            let mut prev = f32::NEG_INFINITY;
            for (index, x) in xs.enumerate() {
                if x < prev {
                    return Err(TransferError::Unsorted { list, index, value: x });
                }
                prev = x;
            }
            Ok(())
        }
        for (list, len) in [("colour", self.colour.len()), ("opacity", self.opacity.len())] {
            if len == 0 {
                return Err(TransferError::Empty { list });
            }
            if len > MAX_POINTS {
                return Err(TransferError::TooMany { list, len, max: MAX_POINTS });
            }
        }
        for (i, p) in self.colour.iter().enumerate() {
            unit("colour", i, "x", p.x)?;
            for (c, name) in p.rgb.iter().zip(["rgb[0]", "rgb[1]", "rgb[2]"]) {
                unit("colour", i, name, *c)?;
            }
        }
        for (i, p) in self.opacity.iter().enumerate() {
            unit("opacity", i, "x", p.x)?;
            unit("opacity", i, "alpha", p.alpha)?;
        }
        sorted("colour", self.colour.iter().map(|p| p.x))?;
        sorted("opacity", self.opacity.iter().map(|p| p.x))?;
        if let Some(g) = self.gradient_opacity {
            if !(g.is_finite() && g > 0.0) {
                return Err(TransferError::GradientReference(g));
            }
        }
        Ok(())
    }

    /// Colour at normalised position `x`.
    #[must_use]
    pub fn colour_at(&self, x: f32) -> Vec3 {
        piecewise(&self.colour, x, |p| p.x, |p| Vec3::from(p.rgb))
    }

    /// Opacity per reference step at normalised position `x`.
    #[must_use]
    pub fn opacity_at(&self, x: f32) -> f32 {
        piecewise(&self.opacity, x, |p| p.x, |p| p.alpha)
    }

    /// The named presets, for listing.
    pub const PRESETS: [Preset; 6] =
        [Preset::HeadPhantom, Preset::CtSkin, Preset::CtBone, Preset::CtSkinBone, Preset::MlIso, Preset::Ramp];
}

fn piecewise<P, V>(points: &[P], x: f32, px: impl Fn(&P) -> f32, pv: impl Fn(&P) -> V) -> V
where
    V: Copy + std::ops::Mul<f32, Output = V> + std::ops::Add<Output = V>,
{
    let i = points.partition_point(|p| px(p) <= x);
    if i == 0 {
        return pv(&points[0]);
    }
    if i == points.len() {
        return pv(&points[i - 1]);
    }
    let (a, b) = (&points[i - 1], &points[i]);
    let w = (x - px(a)) / (px(b) - px(a));
    pv(a) * (1.0 - w) + pv(b) * w
}

/// A named transfer function shipped with voxcast.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Preset {
    /// The Shepp–Logan head phantom: translucent skull, pink brain, opaque yellow features.
    HeadPhantom,
    /// CT-like: soft tissue (skin) as an opaque surface, bone hidden.
    CtSkin,
    /// CT-like: bone only, opaque ivory.
    CtBone,
    /// CT-like: translucent skin over opaque bone.
    CtSkinBone,
    /// The Marschner–Lobb 0.5 isosurface: a narrow opacity peak at the middle of the range.
    MlIso,
    /// Grey ramp: colour and opacity rise with value.
    Ramp,
}

impl Preset {
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::HeadPhantom => "head-phantom",
            Self::CtSkin => "ct-skin",
            Self::CtBone => "ct-bone",
            Self::CtSkinBone => "ct-skin-bone",
            Self::MlIso => "ml-iso",
            Self::Ramp => "ramp",
        }
    }

    /// The preset named `name`, if any.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        TransferFunction::PRESETS.into_iter().find(|p| p.name() == name)
    }

    /// The preset's transfer function.
    #[must_use]
    pub fn transfer_function(self) -> TransferFunction {
        let c = |x, r, g, b| ColourPoint { x, rgb: [r, g, b] };
        let o = |x, alpha| OpacityPoint { x, alpha };
        let (colour, opacity, gradient_opacity) = match self {
            // Phantom values (0..1 over 0..255): 0 air, 0.2 brain, 0.3 small features,
            // 1.0 skull. Opacity rises monotonically: a peak at the features' 0.3 would also
            // light up every partial-volume voxel between brain and skull (speckles before
            // classification in Levoy's pipeline, a shell after it in the fused one).
            Self::HeadPhantom => (
                vec![c(0.0, 0.0, 0.0, 0.0), c(0.2, 0.95, 0.55, 0.55), c(0.3, 1.0, 0.85, 0.3), c(1.0, 1.0, 1.0, 0.95)],
                vec![o(0.0, 0.0), o(0.12, 0.0), o(0.2, 0.012), o(0.3, 0.1), o(1.0, 0.16)],
                None,
            ),
            Self::CtSkin => (
                vec![c(0.0, 0.0, 0.0, 0.0), c(0.2, 0.9, 0.65, 0.55), c(1.0, 1.0, 0.9, 0.8)],
                vec![o(0.0, 0.0), o(0.18, 0.0), o(0.24, 0.7), o(1.0, 0.7)],
                None,
            ),
            Self::CtBone => (
                vec![c(0.0, 0.0, 0.0, 0.0), c(0.4, 0.95, 0.9, 0.8), c(1.0, 1.0, 1.0, 1.0)],
                vec![o(0.0, 0.0), o(0.38, 0.0), o(0.45, 0.8), o(1.0, 0.9)],
                None,
            ),
            Self::CtSkinBone => (
                vec![
                    c(0.0, 0.0, 0.0, 0.0),
                    c(0.2, 0.9, 0.6, 0.5),
                    c(0.35, 0.9, 0.6, 0.5),
                    c(0.45, 1.0, 0.97, 0.9),
                    c(1.0, 1.0, 1.0, 1.0),
                ],
                vec![
                    o(0.0, 0.0),
                    o(0.18, 0.0),
                    o(0.22, 0.04),
                    o(0.33, 0.04),
                    o(0.38, 0.0),
                    o(0.42, 0.0),
                    o(0.48, 0.85),
                    o(1.0, 0.9),
                ],
                None,
            ),
            Self::MlIso => (
                vec![c(0.0, 0.9, 0.9, 0.9), c(1.0, 0.9, 0.9, 0.9)],
                vec![o(0.0, 0.0), o(0.46, 0.0), o(0.5, 0.9), o(0.54, 0.0), o(1.0, 0.0)],
                None,
            ),
            Self::Ramp => (vec![c(0.0, 0.0, 0.0, 0.0), c(1.0, 1.0, 1.0, 1.0)], vec![o(0.0, 0.0), o(1.0, 0.2)], None),
        };
        TransferFunction { colour, opacity, gradient_opacity }
    }
}

/// One baked table entry.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LutEntry {
    pub rgb: Vec3,
    /// Opacity corrected for the frame's step.
    pub alpha: f32,
    /// Opacity per reference step (uncorrected), for eq. 1 scaling before correction.
    pub alpha_ref: f32,
}

/// A transfer function baked for one volume value range and one step.
#[derive(Clone, Debug)]
pub struct Lut {
    entries: Box<[LutEntry]>,
    pub(crate) lo: f32,
    pub(crate) scale: f32,
    /// `step / reference_step`, the opacity-correction exponent.
    pub step_ratio: f32,
    /// Eq. 1 reference in value units per world unit, if gradient opacity is on.
    pub gradient_reference: Option<f32>,
}

impl Lut {
    /// Bakes `tf` (assumed valid) for values in `range` and a step of `step_ratio` reference
    /// steps. `min_spacing` converts eq. 1's reference (per reference step) to world units.
    #[must_use]
    pub fn bake(tf: &TransferFunction, range: (f32, f32), step_ratio: f32, min_spacing: f32) -> Self {
        let entries = (0..LUT_SIZE)
            .map(|i| {
                let x = i as f32 / (LUT_SIZE - 1) as f32;
                let alpha_ref = tf.opacity_at(x);
                LutEntry { rgb: tf.colour_at(x), alpha: correct_opacity(alpha_ref, step_ratio), alpha_ref }
            })
            .collect();
        let width = range.1 - range.0;
        let scale = if width > 0.0 { (LUT_SIZE - 1) as f32 / width } else { 0.0 };
        let gradient_reference = tf.gradient_opacity.map(|g| g * width.max(f32::MIN_POSITIVE) / min_spacing);
        Self { entries, lo: range.0, scale, step_ratio, gradient_reference }
    }

    /// The entry for data value `v`: nearest of [`LUT_SIZE`] entries (a NaN reads entry 0).
    #[inline(always)]
    #[must_use]
    pub fn lookup(&self, v: f32) -> &LutEntry {
        &self.entries[self.index(v)]
    }

    /// The table index [`Lut::lookup`] reads for value `v`; monotonic in `v`.
    #[inline(always)]
    #[must_use]
    pub fn index(&self, v: f32) -> usize {
        crate::sampling::trunc_index(((v - self.lo) * self.scale + 0.5).clamp(0.0, (LUT_SIZE - 1) as f32))
    }

    /// The table indices of four values, as [`Lut::index`] gives each (see [`crate::batch`]).
    #[inline(always)]
    #[must_use]
    pub fn index4(&self, v: glam::Vec4) -> [usize; 4] {
        use glam::Vec4;
        let x = (v - Vec4::splat(self.lo)) * Vec4::splat(self.scale) + Vec4::splat(0.5);
        crate::lanes::whole_lanes(x.clamp(Vec4::ZERO, Vec4::splat((LUT_SIZE - 1) as f32)).trunc())
    }

    /// Entry `i` of the table.
    ///
    /// # Panics
    /// If `i >= LUT_SIZE`.
    #[inline(always)]
    #[must_use]
    pub fn entry(&self, i: usize) -> &LutEntry {
        &self.entries[i]
    }

    /// Eq. 1 for a sample whose world gradient has magnitude squared `grad2`: the step-corrected
    /// opacity of `alpha_ref * min(1, |grad| / reference)`. Without gradient opacity, `entry.alpha`.
    #[inline(always)]
    #[must_use]
    pub fn alpha_with_gradient(&self, entry: &LutEntry, grad2: f32) -> f32 {
        match self.gradient_reference {
            None => entry.alpha,
            Some(g_ref) => {
                let factor = (grad2.sqrt() / g_ref).min(1.0);
                correct_opacity(entry.alpha_ref * factor, self.step_ratio)
            }
        }
    }
}

/// Opacity correction for a step of `step_ratio` reference steps:
/// `1 - (1 - alpha)^step_ratio` (exact for a homogeneous medium, Beer–Lambert).
#[inline]
#[must_use]
pub fn correct_opacity(alpha: f32, step_ratio: f32) -> f32 {
    if alpha >= 1.0 { 1.0 } else { 1.0 - (1.0 - alpha).powf(step_ratio) }
}
