//! The scenes and methods of the study.

use glam::Vec3;
use voxcast_core::procedural::{Field, sample_field};
use voxcast_core::{
    ColourPoint, OpacityPoint, OrbitCamera, Pipeline, Preset, Reconstruction, RenderSettings, RgboPrecision,
    TransferFunction, Volume,
};

/// One analytic test scene: a field sampled on a grid, a transfer function and a camera.
#[derive(Debug)]
pub struct Scene {
    /// Title for the report.
    pub title: &'static str,
    /// File-name stem for the charts.
    pub slug: &'static str,
    pub field: Field,
    pub volume: Volume,
    pub transfer: TransferFunction,
    pub camera: OrbitCamera,
}

/// A narrow opacity peak ("iso shell") at field value `at`, half-width `half` (field units), over
/// the value range of `volume`, with a constant colour.
fn iso_shell(volume: &Volume, at: f32, half: f32, alpha: f32, rgb: [f32; 3]) -> TransferFunction {
    let (lo, hi) = volume.value_range();
    let x = |v: f32| ((v - lo) / (hi - lo)).clamp(0.0, 1.0);
    let o = |x, alpha| OpacityPoint { x, alpha };
    TransferFunction {
        colour: vec![ColourPoint { x: 0.0, rgb }, ColourPoint { x: 1.0, rgb }],
        opacity: vec![o(0.0, 0.0), o(x(at - half), 0.0), o(x(at), alpha), o(x(at + half), 0.0), o(1.0, 0.0)],
        gradient_opacity: None,
    }
}

impl Scene {
    fn new(title: &'static str, slug: &'static str, field: Field, dims: [usize; 3]) -> Self {
        Self {
            title,
            slug,
            field,
            volume: sample_field(&field, dims),
            transfer: Preset::MlIso.transfer_function(),
            camera: OrbitCamera { azimuth_deg: 30.0, elevation_deg: 25.0, zoom: 1.4, ..OrbitCamera::default() },
        }
    }

    /// Marschner–Lobb (fM = 6, alpha = 0.25) at `n^3`, its 0.5 isosurface (the `ml-iso` preset).
    #[must_use]
    pub fn marschner_lobb(n: usize) -> Self {
        let (title, slug) = match n {
            41 => ("Marschner–Lobb 41³", "ml41"),
            81 => ("Marschner–Lobb 81³", "ml81"),
            _ => ("Marschner–Lobb", "ml"),
        };
        Self::new(title, slug, Field::MARSCHNER_LOBB, [n; 3])
    }

    /// Distance to the centre at 48³: an opaque shell at radius 0.7 (a transfer-function peak one
    /// voxel wide).
    #[must_use]
    pub fn sphere() -> Self {
        let mut scene =
            Self::new("Sphere (distance field) 48³", "sphere48", Field::SphereDistance { centre: Vec3::ZERO }, [48; 3]);
        scene.transfer = iso_shell(&scene.volume, 0.7, 2.0 / 47.0, 0.8, [0.95, 0.75, 0.55]);
        scene
    }

    /// A thin sheet `exp(-(z / 0.05)^2)` at 48³ (its 1/e half-width is 1.2 voxels): the two
    /// translucent shells around the 0.5 isosurfaces, 2 voxels apart, seen from 35° above.
    #[must_use]
    pub fn sheet() -> Self {
        let mut scene = Self::new("Thin sheet 48³", "sheet48", Field::Sheet { width: 0.05 }, [48; 3]);
        scene.transfer = iso_shell(&scene.volume, 0.5, 0.2, 0.5, [0.6, 0.8, 0.95]);
        scene.camera.elevation_deg = 35.0;
        scene
    }

    /// All scenes, Marschner–Lobb 41³ first (the conclusions are about it).
    #[must_use]
    pub fn all() -> Vec<Self> {
        vec![Self::marschner_lobb(41), Self::marschner_lobb(81), Self::sphere(), Self::sheet()]
    }
}

/// A rendering method: a pipeline and its gradient estimator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Levoy's RGBO pipeline (central differences at voxels, shaded colours interpolated) with
    /// 8-bit RGBO storage, as in the paper.
    Levoy(RgboPrecision),
    /// The resample-first pipeline with one of the core's reconstructions.
    Fused(Reconstruction),
}

impl Method {
    /// Every method charted: Levoy with 8-bit storage (the paper's) and with f32 storage (which
    /// separates storage quantisation from the pipeline's own error), and the four fused ones.
    pub const ALL: [Self; 7] = [
        Self::Levoy(RgboPrecision::U8),
        Self::Levoy(RgboPrecision::F32),
        Self::Fused(Reconstruction::TrilinearEq6),
        Self::Fused(Reconstruction::TrilinearCentral),
        Self::Fused(Reconstruction::CubicBSpline),
        Self::Fused(Reconstruction::CatmullRom),
        Self::Fused(Reconstruction::CubicBSplinePrefiltered),
    ];

    /// The paper's method (eq. 6).
    pub const EQ6: Self = Self::Fused(Reconstruction::TrilinearEq6);

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Levoy(RgboPrecision::U8) => "levoy",
            Self::Levoy(RgboPrecision::F32) => "levoy-f32",
            Self::Fused(r) => r.name(),
        }
    }

    /// One line on what the method is.
    #[must_use]
    pub fn description(self) -> &'static str {
        match self {
            Self::Levoy(RgboPrecision::U8) => {
                "Levoy: eq. 3 central differences and shading at voxels, 8-bit RGBO resampled (method 1)"
            }
            Self::Levoy(RgboPrecision::F32) => "Levoy with f32 RGBO storage: method 1 without storage quantisation",
            Self::Fused(Reconstruction::TrilinearEq6) => "fused, trilinear value, eq. 6 derivative (method 2)",
            Self::Fused(Reconstruction::TrilinearCentral) => {
                "fused, trilinear value, central differences interpolated at the sample (method 3)"
            }
            Self::Fused(Reconstruction::CubicBSpline) => "fused, cubic B-spline value and analytic gradient (method 4)",
            Self::Fused(Reconstruction::CatmullRom) => "fused, Catmull–Rom value and analytic gradient (method 4)",
            Self::Fused(Reconstruction::CubicBSplinePrefiltered) => {
                "fused, cubic B-spline over prefiltered (interpolating) coefficients, analytic gradient (method 4)"
            }
        }
    }

    /// Render settings of this method at `step`, single-threaded, shading on.
    #[must_use]
    pub fn settings(self, width: u32, height: u32, step: f32) -> RenderSettings {
        let base = RenderSettings {
            width,
            height,
            step,
            early_termination: crate::EARLY_TERMINATION,
            parallel: false,
            ..RenderSettings::default()
        };
        match self {
            Self::Levoy(rgbo_precision) => RenderSettings { pipeline: Pipeline::Levoy, rgbo_precision, ..base },
            Self::Fused(reconstruction) => RenderSettings { pipeline: Pipeline::Fused, reconstruction, ..base },
        }
    }
}
