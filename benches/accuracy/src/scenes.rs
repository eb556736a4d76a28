//! The scenes and methods of the study.
//!
//! A [`Scene`] is what the methods render (a volume, a transfer function, a few views) and what
//! they are measured against (its [`Truth`]): a closed-form field, or a full-resolution scan
//! reconstructed with the most accurate method. The scenes come in groups ([`Group`]): the
//! analytic scenes `quality = auto` is fitted on, and the scenes it has never seen (real scans,
//! and the stability sweeps: noise, quantisation, anisotropic spacing, a label volume, a
//! homogeneous region, transfer-function width).

use crate::analytic::Analytic;
use crate::volumes as data;
use glam::Vec3;
use std::sync::Arc;
use voxcast_core::procedural::{Field, sample_field};
use voxcast_core::{
    ColourPoint, OpacityPoint, OrbitCamera, Pipeline, Preset, Reconstruction, RenderSettings, RgboPrecision,
    TransferFunction, UpAxis, Volume,
};

/// What a scene's methods are measured against.
#[derive(Clone, Debug)]
pub enum Truth {
    /// The closed form, under the core's border convention (`measure::truth`).
    Analytic(Analytic),
    /// A full-resolution scan (the methods render it reduced by 2), reconstructed with
    /// `reconstruction` at the reference's fine step.
    Scan { volume: Arc<Volume>, reconstruction: Reconstruction, name: String },
}

/// The sweep a scene belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Group {
    /// Noise-free f32 analytic fields: `quality = auto` is fitted on these only.
    Analytic,
    /// Real scans against their full resolution.
    Scan,
    Noise,
    Quantisation,
    Anisotropy,
    Segmented,
    Homogeneous,
    TfWidth,
}

impl Group {
    pub const SWEEPS: [Self; 6] =
        [Self::Noise, Self::Quantisation, Self::Anisotropy, Self::Segmented, Self::Homogeneous, Self::TfWidth];

    #[must_use]
    pub fn title(self) -> &'static str {
        match self {
            Self::Analytic => "Analytic scenes (the fit)",
            Self::Scan => "Real scans",
            Self::Noise => "Additive noise",
            Self::Quantisation => "Quantisation: u8, u16, f32",
            Self::Anisotropy => "Anisotropic spacing 1:1:3",
            Self::Segmented => "A segmented (binary label) volume",
            Self::Homogeneous => "A visible homogeneous region",
            Self::TfWidth => "Transfer-function width",
        }
    }

    #[must_use]
    pub fn slug(self) -> &'static str {
        match self {
            Self::Analytic => "analytic",
            Self::Scan => "scans",
            Self::Noise => "noise",
            Self::Quantisation => "quantisation",
            Self::Anisotropy => "anisotropy",
            Self::Segmented => "segmented",
            Self::Homogeneous => "homogeneous",
            Self::TfWidth => "tf-width",
        }
    }
}

/// One test scene.
#[derive(Debug)]
pub struct Scene {
    /// Title for the report.
    pub title: String,
    /// File-name stem for the charts.
    pub slug: String,
    pub group: Group,
    pub truth: Truth,
    /// The truth's values that the transfer function's `[0, 1]` spans.
    pub truth_range: (f32, f32),
    /// What the methods render.
    pub volume: Volume,
    /// The transfer function over `truth_range` (the reference's).
    pub transfer: TransferFunction,
    /// The same transfer function over the rendered volume's own value range (what the core
    /// normalises by): equal in data units to `transfer`.
    pub render_transfer: TransferFunction,
    /// Views (at least one); the first is the one timed.
    pub views: Vec<OrbitCamera>,
    /// `data = scale * truth + offset`: the units of `volume` against the truth's.
    pub data_from_truth: (f32, f32),
}

/// A narrow opacity peak ("iso shell") at value `at`, half-width `half`, over `range`, with a
/// constant colour.
#[must_use]
pub fn iso_shell(range: (f32, f32), at: f32, half: f32, alpha: f32, rgb: [f32; 3]) -> TransferFunction {
    let (lo, hi) = range;
    let x = |v: f32| ((v - lo) / (hi - lo)).clamp(0.0, 1.0);
    let o = |x, alpha| OpacityPoint { x, alpha };
    TransferFunction {
        colour: vec![ColourPoint { x: 0.0, rgb }, ColourPoint { x: 1.0, rgb }],
        opacity: vec![o(0.0, 0.0), o(x(at - half), 0.0), o(x(at), alpha), o(x(at + half), 0.0), o(1.0, 0.0)],
        gradient_opacity: None,
    }
}

/// `tf` re-expressed over another normalisation: the returned function at `x` is `tf` at
/// `a * x + b` (clipped to `[0, 1]` with the end values kept), for `x` in `[0, 1]`.
#[must_use]
pub fn remap(tf: &TransferFunction, a: f32, b: f32) -> TransferFunction {
    if a == 1.0 && b == 0.0 {
        return tf.clone();
    }
    fn axis<P: Copy + WithX>(points: &[P], px: impl Fn(&P) -> f32, at: impl Fn(f32) -> P, a: f32, b: f32) -> Vec<P> {
        // Breakpoints of the new function: the ends and every old breakpoint mapped into [0, 1].
        let mut xs: Vec<f32> = vec![0.0, 1.0];
        xs.extend(points.iter().map(|p| (px(p) - b) / a).filter(|x| (0.0..=1.0).contains(x)));
        xs.sort_by(f32::total_cmp);
        xs.dedup_by(|u, v| (*u - *v).abs() < 1e-7);
        xs.into_iter().map(|x| at(x).with_x(x)).collect()
    }
    trait WithX {
        fn with_x(self, x: f32) -> Self;
    }
    impl WithX for ColourPoint {
        fn with_x(self, x: f32) -> Self {
            Self { x, ..self }
        }
    }
    impl WithX for OpacityPoint {
        fn with_x(self, x: f32) -> Self {
            Self { x, ..self }
        }
    }
    let colour = axis(
        &tf.colour,
        |p| p.x,
        |x| ColourPoint { x, rgb: tf.colour_at((a * x + b).clamp(0.0, 1.0)).to_array() },
        a,
        b,
    );
    let opacity =
        axis(&tf.opacity, |p| p.x, |x| OpacityPoint { x, alpha: tf.opacity_at((a * x + b).clamp(0.0, 1.0)) }, a, b);
    TransferFunction { colour, opacity, gradient_opacity: tf.gradient_opacity }
}

/// The views of a scene: `base`, then turned by 90° and 200° in azimuth at other elevations.
#[must_use]
pub fn views(base: OrbitCamera, n: usize) -> Vec<OrbitCamera> {
    let turns = [(0.0, 0.0), (90.0, -35.0), (200.0, 15.0)];
    turns
        .iter()
        .take(n.max(1))
        .map(|&(daz, del)| OrbitCamera {
            azimuth_deg: base.azimuth_deg + daz,
            elevation_deg: (base.elevation_deg + del).clamp(-80.0, 80.0),
            ..base
        })
        .collect()
}

fn analytic_camera() -> OrbitCamera {
    OrbitCamera { azimuth_deg: 30.0, elevation_deg: 25.0, zoom: 1.4, ..OrbitCamera::default() }
}

impl Scene {
    /// A scene whose methods render `volume` (data units `data_from_truth` of the truth) under
    /// `transfer` (over `truth_range`).
    #[allow(clippy::too_many_arguments)]
    #[must_use]
    pub fn new(
        title: String,
        slug: String,
        group: Group,
        truth: Truth,
        truth_range: (f32, f32),
        volume: Volume,
        transfer: TransferFunction,
        views: Vec<OrbitCamera>,
        data_from_truth: (f32, f32),
    ) -> Self {
        // x_truth = ((lo_d + x * w_d - offset) / scale - lo_t) / w_t.
        let (lo_d, hi_d) = volume.value_range();
        let (scale, offset) = data_from_truth;
        let (lo_t, hi_t) = truth_range;
        let w_t = (hi_t - lo_t).max(f32::MIN_POSITIVE);
        let a = (hi_d - lo_d) / scale / w_t;
        let b = ((lo_d - offset) / scale - lo_t) / w_t;
        let render_transfer = remap(&transfer, a, b);
        Self { title, slug, group, truth, truth_range, volume, transfer, render_transfer, views, data_from_truth }
    }

    fn analytic(title: &str, slug: &str, group: Group, field: Analytic, volume: Volume, views: usize) -> Self {
        let range = volume.value_range();
        Self::new(
            title.into(),
            slug.into(),
            group,
            Truth::Analytic(field),
            range,
            volume,
            Preset::MlIso.transfer_function(),
            self::views(analytic_camera(), views),
            (1.0, 0.0),
        )
    }

    /// Marschner–Lobb (fM = 6, alpha = 0.25) at `n^3`, its 0.5 isosurface (the `ml-iso` preset).
    #[must_use]
    pub fn marschner_lobb(n: usize) -> Self {
        let f = Field::MARSCHNER_LOBB;
        Self::analytic(
            &format!("Marschner–Lobb {n}³"),
            &format!("ml{n}"),
            Group::Analytic,
            Analytic::Field(f),
            sample_field(&f, [n; 3]),
            1,
        )
    }

    /// Distance to the centre at 48³: an opaque shell at radius 0.7 (a transfer-function peak one
    /// voxel wide).
    #[must_use]
    pub fn sphere() -> Self {
        let f = Field::SphereDistance { centre: Vec3::ZERO };
        let mut scene = Self::analytic(
            "Sphere (distance field) 48³",
            "sphere48",
            Group::Analytic,
            Analytic::Field(f),
            sample_field(&f, [48; 3]),
            1,
        );
        scene.set_transfer(iso_shell(scene.truth_range, 0.7, 2.0 / 47.0, 0.8, [0.95, 0.75, 0.55]));
        scene
    }

    /// A thin sheet `exp(-(z / 0.05)^2)` at 48³ (its 1/e half-width is 1.2 voxels): the two
    /// translucent shells around the 0.5 isosurfaces, 2 voxels apart, seen from 35° above.
    #[must_use]
    pub fn sheet() -> Self {
        let f = Field::Sheet { width: 0.05 };
        let mut scene = Self::analytic(
            "Thin sheet 48³",
            "sheet48",
            Group::Analytic,
            Analytic::Field(f),
            sample_field(&f, [48; 3]),
            1,
        );
        scene.set_transfer(iso_shell(scene.truth_range, 0.5, 0.2, 0.5, [0.6, 0.8, 0.95]));
        for v in &mut scene.views {
            v.elevation_deg = 35.0;
        }
        scene
    }

    /// Replaces the transfer function (over the truth range).
    pub fn set_transfer(&mut self, tf: TransferFunction) {
        let rebuilt = Self::new(
            String::new(),
            String::new(),
            self.group,
            self.truth.clone(),
            self.truth_range,
            self.volume.clone(),
            tf,
            Vec::new(),
            self.data_from_truth,
        );
        self.transfer = rebuilt.transfer;
        self.render_transfer = rebuilt.render_transfer;
    }

    /// The analytic scenes `quality = auto` is fitted on, Marschner–Lobb 41³ first (the
    /// conclusions are about it).
    #[must_use]
    pub fn analytic_all() -> Vec<Self> {
        vec![Self::marschner_lobb(41), Self::marschner_lobb(81), Self::sphere(), Self::sheet()]
    }

    /// The stability sweeps on analytic truth, `views` views each.
    #[must_use]
    pub fn sweeps(views: usize) -> Vec<Self> {
        let mut out = Vec::new();
        let cam = self::views(analytic_camera(), views);
        // Noise on Marschner–Lobb 41³: sigma as a fraction of the value range.
        let ml = Field::MARSCHNER_LOBB;
        let clean = sample_field(&ml, [41; 3]);
        for (i, sigma) in data::NOISE_LEVELS.into_iter().enumerate() {
            let noisy = data::add_noise(&clean, sigma, 0x5eed + i as u64);
            out.push(Self::new(
                format!("Marschner–Lobb 41³ + noise {sigma}"),
                format!("noise-ml41-{i}"),
                Group::Noise,
                Truth::Analytic(Analytic::Field(ml)),
                clean.value_range(),
                noisy,
                Preset::MlIso.transfer_function(),
                cam.clone(),
                (1.0, 0.0),
            ));
        }
        // Quantisation of the sphere's distance field.
        let sphere = Field::SphereDistance { centre: Vec3::ZERO };
        let sphere_clean = sample_field(&sphere, [48; 3]);
        let range = sphere_clean.value_range();
        let shell = iso_shell(range, 0.7, 2.0 / 47.0, 0.8, [0.95, 0.75, 0.55]);
        for ty in [voxcast_core::VoxelType::U8, voxcast_core::VoxelType::U16, voxcast_core::VoxelType::F32] {
            let (volume, affine) = data::quantise(&sphere_clean, ty);
            out.push(Self::new(
                format!("Sphere 48³ stored as {}", data::type_name(ty)),
                format!("quant-sphere48-{}", data::type_name(ty)),
                Group::Quantisation,
                Truth::Analytic(Analytic::Field(sphere)),
                range,
                volume,
                shell.clone(),
                cam.clone(),
                affine,
            ));
        }
        // Anisotropic: the sphere at 49x49x17 (z spacing exactly 3x), the study's shell.
        let aniso = sample_field(&sphere, [49, 49, 17]);
        let r = aniso.value_range();
        out.push(Self::new(
            "Sphere 49x49x17, spacing 1:1:3".into(),
            "aniso-sphere".into(),
            Group::Anisotropy,
            Truth::Analytic(Analytic::Field(sphere)),
            r,
            aniso,
            iso_shell(r, 0.7, 2.0 / 48.0, 0.8, [0.95, 0.75, 0.55]),
            cam.clone(),
            (1.0, 0.0),
        ));
        // A binary label: a ball of radius 0.6 as u8 0/255; truth: the ball with a one-voxel
        // ramp across its exact boundary, the opacity peak at the middle of the ramp.
        let voxel = 2.0 / 47.0;
        let label = data::label_ball(48, 0.6);
        let truth = Analytic::Ramp { inner: sphere, at: 0.6 + 0.5 * voxel, width: voxel };
        out.push(Self::new(
            "Binary label ball 48³ (u8 0/255)".into(),
            "label-ball".into(),
            Group::Segmented,
            Truth::Analytic(truth),
            (0.0, 1.0),
            label,
            iso_shell((0.0, 1.0), 0.5, 0.25, 0.9, [0.85, 0.8, 0.6]),
            cam.clone(),
            (255.0, 0.0),
        ));
        // A visible homogeneous region: a plateau of 1 inside radius 0.45, falling to 0 at
        // 0.75; the plateau and its edge translucent, so rays cross the zero-gradient interior.
        let plateau = Analytic::Ramp { inner: sphere, at: 0.75, width: 0.3 };
        let vol = data::sample_analytic(&plateau, [48; 3]);
        let o = |x, alpha| OpacityPoint { x, alpha };
        let homog = TransferFunction {
            colour: vec![ColourPoint { x: 0.0, rgb: [0.9, 0.5, 0.3] }, ColourPoint { x: 1.0, rgb: [0.95, 0.9, 0.6] }],
            opacity: vec![o(0.0, 0.0), o(0.3, 0.0), o(0.6, 0.03), o(1.0, 0.06)],
            gradient_opacity: None,
        };
        out.push(Self::new(
            "Homogeneous plateau 48³ (translucent)".into(),
            "plateau".into(),
            Group::Homogeneous,
            Truth::Analytic(plateau),
            (0.0, 1.0),
            vol,
            homog,
            cam.clone(),
            (1.0, 0.0),
        ));
        // Transfer-function width on Marschner–Lobb 61³: the narrow iso shell against a wide ramp.
        let ml61 = sample_field(&ml, [61; 3]);
        let r = ml61.value_range();
        let narrow = Preset::MlIso.transfer_function();
        let wide = TransferFunction {
            colour: vec![ColourPoint { x: 0.0, rgb: [0.3, 0.5, 0.9] }, ColourPoint { x: 1.0, rgb: [0.95, 0.9, 0.8] }],
            opacity: vec![o(0.0, 0.0), o(0.3, 0.0), o(0.7, 0.25), o(1.0, 0.25)],
            gradient_opacity: None,
        };
        for (name, tf) in [("narrow iso shell", narrow), ("wide ramp", wide)] {
            out.push(Self::new(
                format!("Marschner–Lobb 61³, {name}"),
                format!("tf-ml61-{}", name.split(' ').next().unwrap_or("tf")),
                Group::TfWidth,
                Truth::Analytic(Analytic::Field(ml)),
                r,
                ml61.clone(),
                tf,
                cam.clone(),
                (1.0, 0.0),
            ));
        }
        out
    }

    /// A real scan: the methods render `full` reduced by 2 ([`data::reduce_by_2`]); the truth is
    /// `full` itself, reconstructed with `reference`.
    #[must_use]
    pub fn scan(
        title: &str,
        slug: &str,
        full: Arc<Volume>,
        transfer: TransferFunction,
        base: OrbitCamera,
        views: usize,
        reference: Reconstruction,
    ) -> Self {
        let reduced = data::reduce_by_2(&full);
        Self::scan_variant(title, slug, Group::Scan, full, reduced, transfer, base, views, reference)
    }

    /// A scan scene whose methods render `rendered` (in the scan's units) against `full`.
    #[allow(clippy::too_many_arguments)]
    #[must_use]
    pub fn scan_variant(
        title: &str,
        slug: &str,
        group: Group,
        full: Arc<Volume>,
        rendered: Volume,
        transfer: TransferFunction,
        base: OrbitCamera,
        views: usize,
        reference: Reconstruction,
    ) -> Self {
        let range = full.value_range();
        Self::new(
            title.into(),
            slug.into(),
            group,
            Truth::Scan {
                name: format!("{:?} {:?}", full.dims(), full.value_range()),
                volume: full,
                reconstruction: reference,
            },
            range,
            rendered,
            transfer,
            self::views(base, views),
            (1.0, 0.0),
        )
    }
}

/// The CT head's and MRI head's views and transfer functions (as the README's pictures use
/// them): the CT head stands upright with `-z` up.
#[must_use]
pub fn scan_camera(ct: bool) -> OrbitCamera {
    if ct {
        OrbitCamera { up: UpAxis::MinusZ, azimuth_deg: 60.0, elevation_deg: 15.0, zoom: 1.4, ..OrbitCamera::default() }
    } else {
        OrbitCamera { azimuth_deg: -60.0, elevation_deg: 15.0, zoom: 1.4, ..OrbitCamera::default() }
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
    /// separates storage quantisation from the pipeline's own error), then every fused
    /// reconstruction of the core (`Reconstruction::ALL`).
    #[must_use]
    pub fn all() -> Vec<Self> {
        let mut v = vec![Self::Levoy(RgboPrecision::U8), Self::Levoy(RgboPrecision::F32)];
        v.extend(Reconstruction::ALL.into_iter().map(Self::Fused));
        v
    }

    /// The fused methods, the ones auto chooses from.
    #[must_use]
    pub fn fused() -> Vec<Self> {
        Reconstruction::ALL.into_iter().map(Self::Fused).collect()
    }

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
    pub fn description(self) -> String {
        match self {
            Self::Levoy(RgboPrecision::U8) => {
                "Levoy: eq. 3 central differences and shading at voxels, 8-bit RGBO resampled (method 1)".into()
            }
            Self::Levoy(RgboPrecision::F32) => {
                "Levoy with f32 RGBO storage: method 1 without storage quantisation".into()
            }
            Self::Fused(Reconstruction::TrilinearEq6) => "fused, trilinear value, eq. 6 derivative (method 2)".into(),
            Self::Fused(Reconstruction::TrilinearCentral) => {
                "fused, trilinear value, central differences interpolated at the sample (method 3)".into()
            }
            Self::Fused(r) => format!("fused, `{}` reconstruction of value and analytic gradient", r.name()),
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
