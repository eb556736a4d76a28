//! Named transfer functions resolved per volume: the fixed presets of [`Preset`] (positions as
//! fractions of the value range), CT presets placed at Hounsfield units, MR presets placed at
//! percentiles of the volume's histogram, and a label colour table.
//!
//! A transfer function's positions are normalised over the volume's value range, so a preset
//! placed in data units is converted per volume: its value-space control points are mapped to
//! `(v - min) / (max - min)` and clipped exactly to `[min, max]` (a point beyond the range is
//! replaced by the function's value at the range's end). Colours and opacities keep their
//! meaning: the same HU gives the same colour and opacity on every CT in HU.

use crate::histogram::Histogram;
use crate::hounsfield::hounsfield_check;
use crate::transfer::{ColourPoint, MAX_POINTS, OpacityPoint, Preset, TransferFunction};

/// CT presets placed at Hounsfield units (valid only for CT in HU).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CtHuPreset {
    /// The skin surface (air/skin boundary near -300 HU), opaque.
    Skin,
    /// Bone from about 200 HU, opaque ivory.
    Bone,
    /// Translucent soft tissue (about 0 to 100 HU), fat and air hidden, bone faint.
    SoftTissue,
    /// Lung parenchyma and airway walls (about -900 to -400 HU), translucent.
    Lung,
    /// Contrast-enhanced vessels (about 150 to 450 HU) in red, bone faint.
    Vessels,
    /// Translucent skin over opaque bone.
    SkinBone,
}

/// MR presets placed at percentiles of the foreground (the voxels above Otsu's threshold).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MrPreset {
    /// The first surface above the background: opacity rises from Otsu's threshold to the
    /// foreground's 10th percentile.
    Surface,
    /// Translucent tissue, brighter voxels more opaque (25th to 98th foreground percentile).
    Tissue,
    /// Only the brightest voxels (above the foreground's 90th percentile).
    Bright,
}

/// A transfer-function preset by name, resolved per volume by [`NamedPreset::transfer_function`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NamedPreset {
    /// A fixed preset (positions as fractions of the value range).
    Range(Preset),
    /// A CT preset at Hounsfield units.
    CtHu(CtHuPreset),
    /// An MR preset at histogram percentiles.
    Mr(MrPreset),
    /// A colour table: a distinct colour per label value, the background label transparent.
    Labels,
}

/// Why a preset does not apply to a volume.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum PresetError {
    #[error(
        "preset `{preset}` is placed at Hounsfield units and applies only to CT in HU; this volume's values are not HU ({why})"
    )]
    NotHounsfield { preset: &'static str, why: String },
    #[error(
        "preset `labels` needs a label map (whole values from 0, at most {max} distinct, range under 4096 values); this volume {why}"
    )]
    NotLabels { max: usize, why: String },
}

/// Most labels the `labels` preset colours (two colour points each).
pub const MAX_LABELS: usize = MAX_POINTS / 2 - 1;

impl NamedPreset {
    /// Every named preset, in the order the API lists them.
    pub const ALL: [Self; 16] = [
        Self::Range(Preset::HeadPhantom),
        Self::Range(Preset::CtSkin),
        Self::Range(Preset::CtBone),
        Self::Range(Preset::CtSkinBone),
        Self::Range(Preset::MlIso),
        Self::Range(Preset::Ramp),
        Self::CtHu(CtHuPreset::Skin),
        Self::CtHu(CtHuPreset::Bone),
        Self::CtHu(CtHuPreset::SoftTissue),
        Self::CtHu(CtHuPreset::Lung),
        Self::CtHu(CtHuPreset::Vessels),
        Self::CtHu(CtHuPreset::SkinBone),
        Self::Mr(MrPreset::Surface),
        Self::Mr(MrPreset::Tissue),
        Self::Mr(MrPreset::Bright),
        Self::Labels,
    ];

    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Range(p) => p.name(),
            Self::CtHu(CtHuPreset::Skin) => "ct-hu-skin",
            Self::CtHu(CtHuPreset::Bone) => "ct-hu-bone",
            Self::CtHu(CtHuPreset::SoftTissue) => "ct-hu-soft-tissue",
            Self::CtHu(CtHuPreset::Lung) => "ct-hu-lung",
            Self::CtHu(CtHuPreset::Vessels) => "ct-hu-vessels",
            Self::CtHu(CtHuPreset::SkinBone) => "ct-hu-skin-bone",
            Self::Mr(MrPreset::Surface) => "mr-surface",
            Self::Mr(MrPreset::Tissue) => "mr-tissue",
            Self::Mr(MrPreset::Bright) => "mr-bright",
            Self::Labels => "labels",
        }
    }

    /// How the preset is placed: `range` (fractions of the value range), `hounsfield`,
    /// `percentiles` or `labels`.
    #[must_use]
    pub const fn placement(self) -> &'static str {
        match self {
            Self::Range(_) => "range",
            Self::CtHu(_) => "hounsfield",
            Self::Mr(_) => "percentiles",
            Self::Labels => "labels",
        }
    }

    /// The preset named `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Whether the preset applies to a volume with this histogram (`hounsfield`: its values are
    /// CT numbers in HU, see [`crate::defaults`]).
    pub fn check(self, histogram: &Histogram, hounsfield: bool) -> Result<(), PresetError> {
        match self {
            Self::CtHu(_) if !hounsfield => Err(PresetError::NotHounsfield {
                preset: self.name(),
                why: hounsfield_check(histogram).err().unwrap_or_else(|| "not a CT".to_owned()),
            }),
            Self::Labels => labels_of(histogram).map(|_| ()),
            _ => Ok(()),
        }
    }

    /// The preset's transfer function for a volume with this histogram.
    pub fn transfer_function(self, histogram: &Histogram, hounsfield: bool) -> Result<TransferFunction, PresetError> {
        self.check(histogram, hounsfield)?;
        let range = histogram.range();
        Ok(match self {
            Self::Range(p) => p.transfer_function(),
            Self::CtHu(p) => {
                let (colour, opacity) = ct_hu_points(p);
                place(&colour, &opacity, range)
            }
            Self::Mr(p) => {
                let (colour, opacity) = mr_points(p, histogram);
                place(&colour, &opacity, range)
            }
            Self::Labels => label_table(histogram)?,
        })
    }
}

/// A control point in data units: value, then colour or opacity.
type ValueColour = (f32, [f32; 3]);
type ValueOpacity = (f32, f32);

fn ct_hu_points(p: CtHuPreset) -> (Vec<ValueColour>, Vec<ValueOpacity>) {
    const SKIN: [f32; 3] = [0.9, 0.65, 0.55];
    const BONE: [f32; 3] = [1.0, 0.96, 0.88];
    match p {
        CtHuPreset::Skin => (vec![(-1000.0, SKIN), (3000.0, [1.0, 0.85, 0.75])], vec![(-500.0, 0.0), (-300.0, 0.7)]),
        CtHuPreset::Bone => (
            vec![(150.0, [0.9, 0.82, 0.7]), (400.0, BONE), (2000.0, [1.0, 1.0, 1.0])],
            vec![(150.0, 0.0), (300.0, 0.8), (2000.0, 0.9)],
        ),
        CtHuPreset::SoftTissue => (
            vec![(-100.0, [0.85, 0.6, 0.45]), (40.0, [0.8, 0.35, 0.3]), (100.0, [0.95, 0.55, 0.45]), (300.0, BONE)],
            vec![(-20.0, 0.0), (30.0, 0.05), (80.0, 0.08), (150.0, 0.0), (250.0, 0.0), (500.0, 0.06)],
        ),
        CtHuPreset::Lung => (
            vec![(-950.0, [0.9, 0.6, 0.6]), (-600.0, [0.95, 0.75, 0.7]), (-300.0, [1.0, 0.9, 0.85])],
            vec![(-950.0, 0.0), (-750.0, 0.15), (-450.0, 0.25), (-300.0, 0.0)],
        ),
        CtHuPreset::Vessels => (
            vec![(100.0, [0.7, 0.1, 0.1]), (300.0, [0.95, 0.25, 0.2]), (500.0, BONE)],
            vec![(100.0, 0.0), (200.0, 0.7), (420.0, 0.7), (550.0, 0.1)],
        ),
        CtHuPreset::SkinBone => (
            vec![(-400.0, [0.9, 0.6, 0.5]), (150.0, [0.9, 0.6, 0.5]), (400.0, BONE), (2000.0, [1.0, 1.0, 1.0])],
            vec![(-500.0, 0.0), (-350.0, 0.04), (50.0, 0.04), (150.0, 0.0), (250.0, 0.0), (550.0, 0.85), (2000.0, 0.9)],
        ),
    }
}

fn mr_points(p: MrPreset, h: &Histogram) -> (Vec<ValueColour>, Vec<ValueOpacity>) {
    let t = h.otsu();
    let f = |q: f64| h.quantile_above(t, q);
    match p {
        MrPreset::Surface => {
            (vec![(t, [0.85, 0.62, 0.52]), (f(0.9), [1.0, 0.9, 0.82])], vec![(t, 0.0), (f(0.1).max(t), 0.7)])
        }
        MrPreset::Tissue => (
            vec![(t, [0.35, 0.3, 0.3]), (f(0.5), [0.8, 0.65, 0.55]), (f(0.98), [1.0, 0.95, 0.85])],
            vec![(t, 0.0), (f(0.25), 0.015), (f(0.75), 0.04), (f(0.98), 0.4)],
        ),
        MrPreset::Bright => {
            (vec![(f(0.9), [0.9, 0.8, 0.5]), (f(0.99), [1.0, 1.0, 0.9])], vec![(f(0.9), 0.0), (f(0.99), 0.8)])
        }
    }
}

/// Piecewise-linear in data units, evaluated at `v` (constant beyond the ends).
fn eval<const N: usize>(points: &[(f32, [f32; N])], v: f32) -> [f32; N] {
    let i = points.partition_point(|p| p.0 <= v);
    if i == 0 {
        return points[0].1;
    }
    if i == points.len() {
        return points[i - 1].1;
    }
    let (a, b) = (points[i - 1], points[i]);
    let w = (v - a.0) / (b.0 - a.0);
    std::array::from_fn(|k| a.1[k] + w * (b.1[k] - a.1[k]))
}

/// Points in data units (sorted by value) to normalised positions over `range`, clipped exactly.
fn normalise<const N: usize>(points: &[(f32, [f32; N])], (lo, hi): (f32, f32)) -> Vec<(f32, [f32; N])> {
    let width = hi - lo;
    if width <= 0.0 {
        return vec![(0.0, eval(points, lo))];
    }
    let mut out = vec![(0.0, eval(points, lo))];
    out.extend(points.iter().filter(|p| p.0 > lo && p.0 < hi).map(|p| (((p.0 - lo) / width).clamp(0.0, 1.0), p.1)));
    out.push((1.0, eval(points, hi)));
    out
}

fn place(colour: &[ValueColour], opacity: &[ValueOpacity], range: (f32, f32)) -> TransferFunction {
    let opacity1: Vec<(f32, [f32; 1])> = opacity.iter().map(|&(v, a)| (v, [a])).collect();
    TransferFunction {
        colour: normalise(colour, range).into_iter().map(|(x, rgb)| ColourPoint { x, rgb }).collect(),
        opacity: normalise(&opacity1, range).into_iter().map(|(x, [alpha])| OpacityPoint { x, alpha }).collect(),
        gradient_opacity: None,
    }
}

/// The labels of a label map (value, count), or why the histogram is not one.
pub fn labels_of(h: &Histogram) -> Result<Vec<(f32, u64)>, PresetError> {
    let no = |why: String| PresetError::NotLabels { max: MAX_LABELS, why };
    if !h.is_integer() {
        return Err(no("has values that are not whole numbers".into()));
    }
    if h.range().0 < 0.0 {
        return Err(no(format!("has negative values (minimum {})", h.range().0)));
    }
    let Some(labels) = h.distinct() else {
        let (lo, hi) = h.range();
        return Err(no(format!("spans {lo}..{hi}")));
    };
    if labels.len() > MAX_LABELS {
        return Err(no(format!("has {} distinct values", labels.len())));
    }
    Ok(labels)
}

/// A distinct colour for the `n`-th label: hues a golden angle apart, alternating lightness.
#[must_use]
pub fn label_colour(n: usize) -> [f32; 3] {
    let hue = (n as f32 * 0.381_966).fract();
    let light = if n % 2 == 0 { 0.62 } else { 0.5 };
    hsl(hue, 0.75, light)
}

fn hsl(h: f32, s: f32, l: f32) -> [f32; 3] {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let hp = h * 6.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    [r + m, g + m, b + m].map(|v| v.clamp(0.0, 1.0))
}

/// Opacity per reference step of a label's voxels in the `labels` preset.
pub const LABEL_OPACITY: f32 = 0.6;

/// The label colour table: each label a flat colour and [`LABEL_OPACITY`] over
/// `[label - 0.45, label + 0.45]`; the background (label 0 when present, else the most frequent)
/// transparent. Interpolated values between two labels blend them.
fn label_table(h: &Histogram) -> Result<TransferFunction, PresetError> {
    label_table_with(h, &|_| None, &[])
}

/// The `labels` colour table ([`NamedPreset::Labels`]) with a label's colour from `colour_of` where
/// it gives one (a label list's: ITK-SNAP, FreeSurfer), else the preset's own, and the labels
/// in `hidden` transparent (a viewer's per-label visibility).
///
/// # Errors
/// When the histogram is not a label map's ([`labels_of`]).
pub fn label_table_with(
    h: &Histogram,
    colour_of: &dyn Fn(f32) -> Option<[f32; 3]>,
    hidden: &[f32],
) -> Result<TransferFunction, PresetError> {
    let labels = labels_of(h)?;
    let background =
        labels.iter().find(|l| l.0 == 0.0).or_else(|| labels.iter().max_by_key(|l| l.1)).map_or(f32::NAN, |l| l.0);
    let (lo, hi) = h.range();
    let width = hi - lo;
    let x = |v: f32| if width > 0.0 { ((v - lo) / width).clamp(0.0, 1.0) } else { 0.0 };
    let d = 0.45;
    let (mut colour, mut opacity) = (Vec::new(), Vec::new());
    let mut n = 0;
    for &(v, _) in &labels {
        let (rgb, alpha) = if v == background {
            ([0.0; 3], 0.0)
        } else {
            n += 1;
            let alpha = if hidden.contains(&v) { 0.0 } else { LABEL_OPACITY };
            (colour_of(v).unwrap_or_else(|| label_colour(n - 1)), alpha)
        };
        for p in [x(v - d), x(v + d)] {
            colour.push(ColourPoint { x: p, rgb });
            opacity.push(OpacityPoint { x: p, alpha });
        }
    }
    Ok(TransferFunction { colour, opacity, gradient_opacity: None })
}
