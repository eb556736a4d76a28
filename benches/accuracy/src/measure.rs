//! Ground truth and measurements: the study's own reference renderer, the normal error of every
//! method at the same positions, image error (whole frame and foreground), and frame timing.
//!
//! # The reference shares only the camera's rays with the core
//! [`reference`] takes the rays (`RaySetup`: the camera's pixel rays clipped to the domain box)
//! from the core and nothing else: classification (the transfer function evaluated
//! continuously, no lookup table), opacity correction, Blinn–Phong shading with the flat-colour
//! blend, front-to-back compositing and the background are written again below from their
//! formulas ([`blinn_phong`], [`correct`], the loop of [`reference`]), so a bug in the core's
//! `Accum`, `Shader` or `correct_opacity` cannot cancel out. The value and gradient come from the
//! closed form (analytic scenes) or from the full-resolution scan reconstructed with the most
//! accurate method (real scans: a reconstruction, not a rendering step).
//!
//! # Truth under the core's border convention
//! The core reads clamp-to-edge in the outer half voxel of the domain box (`sampling.rs`), so the
//! field it reconstructs there is `f(clamp(p))`, constant along the face normal. The reference
//! renders exactly that field from the closed form, `value(clamp(p))`, with the gradient
//! component along a clamped axis set to 0. Everywhere inside `[-1, 1]^3` it is the analytic field.

use crate::EARLY_TERMINATION;
use crate::analytic::Analytic;
use crate::scenes::{Method, Scene, Truth};
use glam::Vec3;
use rayon::prelude::*;
use voxcast_core::sampling::Grid;
#[cfg(not(unix))]
use voxcast_core::system_clock;
use voxcast_core::{
    Image, Lighting, Material, OrbitCamera, Prepared, RaySetup, Reconstruction, RenderError, RenderSettings, View,
    Volume, VoxelData,
};

/// A straight RGB image with channels in `[0, 1]`, rows top to bottom, and which pixels the
/// volume covers.
#[derive(Clone, Debug)]
pub struct Picture {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<Vec3>,
    /// Covered pixels: the reference's where its opacity is at least half an 8-bit level, a
    /// core image's where its colour differs from the (black) background.
    pub covered: Vec<bool>,
}

/// Image error of one picture against a reference.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImageError {
    /// Mean squared error over every pixel and R, G, B.
    pub mse: f64,
    /// The same over the pixels either image covers.
    pub mse_masked: f64,
    /// Pixels either image covers.
    pub masked: usize,
    pub pixels: usize,
}

impl Picture {
    /// The RGB channels of an 8-bit image over a black background.
    #[must_use]
    pub fn from_image(image: &Image) -> Self {
        let rgb: Vec<Vec3> =
            image.rgba.chunks_exact(4).map(|p| Vec3::new(p[0].into(), p[1].into(), p[2].into()) / 255.0).collect();
        let covered = image.rgba.chunks_exact(4).map(|p| p[..3] != [0, 0, 0]).collect();
        Self { width: image.width, height: image.height, rgb, covered }
    }

    /// Root-mean-square difference over every pixel and R, G, B channel (channels in `[0, 1]`).
    ///
    /// # Panics
    /// If the sizes differ.
    #[must_use]
    pub fn rmse(&self, other: &Self) -> f64 {
        self.error(other).mse.sqrt()
    }

    /// Whole-frame and foreground errors against `reference`.
    ///
    /// # Panics
    /// If the sizes differ.
    #[must_use]
    pub fn error(&self, reference: &Self) -> ImageError {
        assert_eq!((self.width, self.height), (reference.width, reference.height), "picture sizes differ");
        let (mut sum, mut sum_m, mut masked) = (0.0f64, 0.0f64, 0usize);
        for i in 0..self.rgb.len() {
            let d = f64::from((self.rgb[i] - reference.rgb[i]).length_squared());
            sum += d;
            if self.covered[i] || reference.covered[i] {
                sum_m += d;
                masked += 1;
            }
        }
        let n = self.rgb.len();
        ImageError {
            mse: sum / (3 * n) as f64,
            mse_masked: if masked > 0 { sum_m / (3 * masked) as f64 } else { 0.0 },
            masked,
            pixels: n,
        }
    }

    /// Pixels either picture covers.
    #[must_use]
    pub fn union_mask(&self, other: &Self) -> Vec<bool> {
        self.covered.iter().zip(&other.covered).map(|(a, b)| *a || *b).collect()
    }
}

/// Peak signal-to-noise ratio in dB for channels in `[0, 1]`; capped at 99 dB for equal images.
#[must_use]
pub fn psnr(rmse: f64) -> f64 {
    if rmse > 0.0 { (20.0 * (1.0 / rmse).log10()).min(99.0) } else { 99.0 }
}

/// Value and world gradient of `field` at world position `w` under the core's border convention
/// (module docs).
#[must_use]
pub fn truth(field: &Analytic, w: Vec3) -> (f32, Vec3) {
    let c = w.clamp(Vec3::splat(-1.0), Vec3::ONE);
    let inside = Vec3::select(w.abs().cmpgt(Vec3::ONE), Vec3::ZERO, Vec3::ONE);
    (field.value(c), field.gradient(c) * inside)
}

/// A grid over any voxel type (and the volume, for the prefiltered B-spline's cached
/// coefficients).
#[derive(Debug)]
pub struct AnyGrid<'a> {
    volume: &'a Volume,
    lattice: voxcast_core::sampling::Lattice,
    grid: Typed<'a>,
}

#[derive(Debug)]
enum Typed<'a> {
    U8(Grid<'a, u8>),
    U16(Grid<'a, u16>),
    F32(Grid<'a, f32>),
}

impl<'a> AnyGrid<'a> {
    #[must_use]
    pub fn new(volume: &'a Volume) -> Self {
        let grid = match volume.data() {
            VoxelData::U8(d) => Typed::U8(Grid::new(volume, d)),
            VoxelData::U16(d) => Typed::U16(Grid::new(volume, d)),
            VoxelData::F32(d) => Typed::F32(Grid::new(volume, d)),
        };
        Self { volume, lattice: voxcast_core::sampling::Lattice::new(volume.dims()), grid }
    }

    fn to_world(&self, d: Vec3) -> Vec3 {
        match &self.grid {
            Typed::U8(g) => g.grad_to_world(d),
            Typed::U16(g) => g.grad_to_world(d),
            Typed::F32(g) => g.grad_to_world(d),
        }
    }

    /// Value and world gradient by `recon` at voxel position `p`, as the fused kernel computes
    /// them (the prefiltered B-spline from the volume's cached coefficients).
    #[must_use]
    pub fn value_grad(&self, recon: Reconstruction, p: Vec3) -> (f32, Vec3) {
        let (v, d) = if recon == Reconstruction::CubicBSplinePrefiltered {
            voxcast_core::reconstruction::bspline_value_grad(&self.volume.bspline().coefficients, &self.lattice, p)
        } else {
            match &self.grid {
                Typed::U8(g) => recon.value_grad(g, p),
                Typed::U16(g) => recon.value_grad(g, p),
                Typed::F32(g) => recon.value_grad(g, p),
            }
        };
        (v, self.to_world(d))
    }

    /// Levoy's normal between voxels: the central-difference (eq. 3) voxel gradients
    /// interpolated trilinearly, in world units.
    #[must_use]
    pub fn levoy_grad(&self, p: Vec3) -> Vec3 {
        use voxcast_core::reconstruction::central_interpolated;
        match &self.grid {
            Typed::U8(g) => g.grad_to_world(central_interpolated(g, p)),
            Typed::U16(g) => g.grad_to_world(central_interpolated(g, p)),
            Typed::F32(g) => g.grad_to_world(central_interpolated(g, p)),
        }
    }
}

/// Blinn–Phong of the core's shader, written again from its specification
/// (`core/src/shading.rs` module docs): two-sided, `lit = rgb (ka + kd |N.L|) + ks |N.H|^n`;
/// the flat colour `rgb (ka + kd)` blended in by `w = min(1, |g| / surface)`, exactly flat at or
/// below the zero bound; clamped to `[0, 1]`. Unlike the core it keeps highlights under 1/1024.
#[derive(Clone, Copy, Debug)]
pub struct Lit {
    pub material: Material,
    pub light: Vec3,
    pub half: Vec3,
    /// Gradient magnitudes (data units per world unit) at or below this shade flat.
    pub zero: f32,
    /// Gradient magnitude from which a sample is a full surface.
    pub surface: f32,
}

impl Lit {
    /// The headlight of the default lighting for a view along `forward`, for data spanning
    /// `value_width` with reference step `min_spacing`.
    #[must_use]
    pub fn headlight(forward: Vec3, value_width: f32, min_spacing: f32) -> Self {
        let l = Lighting::default();
        let light = -forward.normalize();
        // The viewer is along the light: the half vector is the light itself.
        Self {
            material: l.material,
            light,
            half: light,
            zero: 1e-6 * value_width / min_spacing,
            surface: l.surface_gradient * value_width / min_spacing,
        }
    }
}

/// The shaded colour of `rgb` at a sample with world gradient `g` (data units).
#[must_use]
pub fn blinn_phong(lit: &Lit, rgb: Vec3, g: Vec3) -> Vec3 {
    let m = lit.material;
    let flat = rgb * (m.ambient + m.diffuse);
    let len = g.length();
    if len <= lit.zero {
        return flat.clamp(Vec3::ZERO, Vec3::ONE);
    }
    let n = g / len;
    let n_dot_l = n.dot(lit.light).abs().min(1.0);
    let n_dot_h = n.dot(lit.half).abs().min(1.0);
    let lit_rgb = rgb * (m.ambient + m.diffuse * n_dot_l) + Vec3::splat(m.specular * n_dot_h.powf(m.shininess));
    let w = (len / lit.surface).min(1.0);
    (flat * (1.0 - w) + lit_rgb * w).clamp(Vec3::ZERO, Vec3::ONE)
}

/// Opacity per reference step `alpha` over a step of `ratio` reference steps (Beer–Lambert).
#[must_use]
pub fn correct(alpha: f32, ratio: f32) -> f32 {
    1.0 - (1.0 - alpha.clamp(0.0, 1.0)).powf(ratio)
}

/// The core's view of `scene` through `camera` at `width x height` (the methods' volume sets
/// the orbit radius).
///
/// # Panics
/// If the camera is invalid.
#[must_use]
pub fn view_of(scene: &Scene, camera: &OrbitCamera, width: u32, height: u32) -> View {
    camera.view(scene.volume.world_half_extent().length(), width, height).expect("valid camera")
}

/// Renders `scene` through view `view_index` from its truth with step `step` (voxels of the
/// methods' volume's smallest spacing; any size), early termination at [`EARLY_TERMINATION`],
/// eq. 1 gradient opacity when the transfer function has it. Rows in parallel.
#[must_use]
pub fn reference(scene: &Scene, view_index: usize, width: u32, height: u32, step: f32) -> Picture {
    let view = view_of(scene, &scene.views[view_index], width, height);
    let data = &scene.volume;
    let (scale, _) = scene.data_from_truth;
    let (lo, hi) = scene.truth_range;
    let w_t = (hi - lo).max(f32::MIN_POSITIVE);
    // The truth's range in data units sets the shading bounds (the core uses its volume's own
    // range, which noise widens and a reduction narrows: a difference of the method's, not the
    // truth's).
    let w_d = w_t * scale;
    let tf = &scene.transfer;
    let world_step = step * data.min_spacing();
    let (rays_volume, grid): (&Volume, Option<AnyGrid<'_>>) = match &scene.truth {
        Truth::Analytic(_) => (data, None),
        Truth::Scan { volume, .. } => (volume, Some(AnyGrid::new(volume))),
    };
    let rays = RaySetup::new(rays_volume, view, world_step / rays_volume.min_spacing(), false);
    // Gradients are in the volume's axes (scaled per voxel, not rotated), so the light is too,
    // as the core's shader has it: for an oriented scan (the MRI head) the patient-space view
    // direction lit the reference from elsewhere.
    let lit = Lit::headlight(rays.to_volume_axes(view.forward), w_d, data.min_spacing());
    let ratio = world_step / data.min_spacing();
    let sample = |p: Vec3| -> (f32, Vec3) {
        match (&scene.truth, &grid) {
            (Truth::Analytic(f), _) => truth(f, rays_volume.world_from_voxel(p)),
            (Truth::Scan { reconstruction, .. }, Some(g)) => g.value_grad(*reconstruction, p),
            (Truth::Scan { .. }, None) => unreachable!("a scan has its grid"),
        }
    };
    let rows: Vec<Vec<(Vec3, f32)>> = (0..height)
        .into_par_iter()
        .map(|y| {
            (0..width)
                .map(|x| {
                    // Front to back: C += (1 - A) a c, A += (1 - A) a.
                    let (mut c, mut a) = (Vec3::ZERO, 0.0f32);
                    if let Some(ray) = rays.segment(x, y) {
                        for k in 0..ray.samples {
                            let p = ray.start + ray.delta * k as f32;
                            let (v, g) = sample(p);
                            let at = (v - lo) / w_t;
                            let mut alpha_ref = tf.opacity_at(at);
                            if alpha_ref <= 0.0 {
                                continue;
                            }
                            // Eq. 1: the gradient in normalised data units per reference step.
                            let g_data = g * scale;
                            if let Some(g_ref) = tf.gradient_opacity {
                                alpha_ref *= (g_data.length() * data.min_spacing() / w_d / g_ref).min(1.0);
                            }
                            let alpha = correct(alpha_ref, ratio);
                            let rgb = blinn_phong(&lit, tf.colour_at(at), g_data);
                            c += rgb * (alpha * (1.0 - a));
                            a += alpha * (1.0 - a);
                            if a >= EARLY_TERMINATION {
                                break;
                            }
                        }
                    }
                    // Over the opaque black background: C + (1 - A) * 0.
                    (c, a)
                })
                .collect()
        })
        .collect();
    let px: Vec<(Vec3, f32)> = rows.concat();
    Picture {
        width,
        height,
        rgb: px.iter().map(|p| p.0).collect(),
        covered: px.iter().map(|p| p.1 >= 0.5 / 255.0).collect(),
    }
}

/// Angle between estimated and true normals over a set of shaded samples, in degrees.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AngleStats {
    /// Samples with a normal on both sides.
    pub count: usize,
    /// Shaded samples without a normal: the estimate is at or below the shader's zero-gradient
    /// bound (it shades them flat), or the true gradient vanishes.
    pub flat: usize,
    pub mean: f64,
    pub p95: f64,
    pub max: f64,
}

impl AngleStats {
    fn from_angles(mut angles: Vec<f32>, flat: usize) -> Self {
        if angles.is_empty() {
            return Self { flat, ..Self::default() };
        }
        angles.sort_by(f32::total_cmp);
        let n = angles.len();
        let mean = angles.iter().map(|&a| f64::from(a)).sum::<f64>() / n as f64;
        let p95 = f64::from(angles[((n - 1) as f64 * 0.95).round() as usize]);
        Self { count: n, flat, mean, p95, max: f64::from(angles[n - 1]) }
    }
}

/// The angle between the estimated normal `est` and the true one, or `None` when either has none
/// (see [`AngleStats::flat`]). `atan2(|a x b|, a . b)` is accurate at small angles, unlike `acos`.
fn angle(zero: f32, est: Vec3, truth: Vec3) -> Option<f32> {
    if est.length() <= zero || truth.length_squared() <= 1e-12 {
        return None;
    }
    Some(est.cross(truth).length().atan2(est.dot(truth)).to_degrees())
}

/// Normal error of every method at the same positions: the samples (voxel positions of the
/// methods' volume) that the truth makes visible along the rays of `view_index` at `step`, up to
/// the truth's early termination. Each fused method's gradient is its reconstruction's; Levoy's
/// is what its pipeline shows between voxels, its central-difference voxel gradients
/// interpolated trilinearly. `flat` counts positions the method's estimate shades flat (at or
/// below the zero bound) or where the true gradient vanishes.
#[must_use]
pub fn normals_same_positions(
    scene: &Scene,
    methods: &[Method],
    view_index: usize,
    width: u32,
    height: u32,
    step: f32,
) -> Vec<AngleStats> {
    let view = view_of(scene, &scene.views[view_index], width, height);
    let data = &scene.volume;
    let rays = RaySetup::new(data, view, step, false);
    let (lo, hi) = scene.truth_range;
    let w_t = (hi - lo).max(f32::MIN_POSITIVE);
    let ratio = step;
    let truth_grid = match &scene.truth {
        Truth::Scan { volume, .. } => Some(AnyGrid::new(volume)),
        Truth::Analytic(_) => None,
    };
    let truth_at = |p: Vec3| -> (f32, Vec3) {
        let w = data.world_from_voxel(p);
        match (&scene.truth, &truth_grid) {
            (Truth::Analytic(f), _) => truth(f, w),
            (Truth::Scan { volume, reconstruction, .. }, Some(g)) => {
                g.value_grad(*reconstruction, volume.voxel_from_world(w))
            }
            (Truth::Scan { .. }, None) => unreachable!("a scan has its grid"),
        }
    };
    // The positions and true gradients (truth units).
    let points: Vec<(Vec3, Vec3)> = (0..height)
        .into_par_iter()
        .flat_map_iter(|y| {
            let mut out = Vec::new();
            for x in 0..width {
                let Some(ray) = rays.segment(x, y) else { continue };
                let mut a = 0.0f32;
                for k in 0..ray.samples {
                    let p = ray.start + ray.delta * k as f32;
                    let (v, g) = truth_at(p);
                    let alpha = correct(scene.transfer.opacity_at((v - lo) / w_t), ratio);
                    if alpha <= 0.0 {
                        continue;
                    }
                    out.push((p, g));
                    a += alpha * (1.0 - a);
                    if a >= EARLY_TERMINATION {
                        break;
                    }
                }
            }
            out
        })
        .collect();
    let grid = AnyGrid::new(data);
    let (lo_d, hi_d) = data.value_range();
    let zero = 1e-6 * (hi_d - lo_d).max(f32::MIN_POSITIVE) / data.min_spacing();
    methods
        .iter()
        .map(|&method| {
            let results: Vec<Option<f32>> = points
                .par_iter()
                .map(|&(p, g_true)| {
                    let est = match method {
                        Method::Levoy(_) => grid.levoy_grad(p),
                        Method::Fused(r) => grid.value_grad(r, p).1,
                    };
                    angle(zero, est, g_true)
                })
                .collect();
            let flat = results.iter().filter(|r| r.is_none()).count();
            AngleStats::from_angles(results.into_iter().flatten().collect(), flat)
        })
        .collect()
}

/// Normal error at the samples `method` itself shades at `step` (the study's old columns, kept
/// for comparability; analytic scenes of f32 voxels only): for the fused methods, the visible
/// samples of every ray (the same positions, classification and early termination as the
/// renderer's), with the method's gradient against the analytic one; for Levoy's, the voxels it
/// shades (eq. 3 at the voxel against the analytic gradient there; the same at every step).
///
/// # Errors
/// If the core rejects the settings.
pub fn normals_own_samples(
    scene: &Scene,
    method: Method,
    width: u32,
    height: u32,
    step: f32,
) -> Result<AngleStats, RenderError> {
    let Truth::Analytic(field) = &scene.truth else { return Ok(AngleStats::default()) };
    let settings = method.settings(width, height, step);
    let prepared = Prepared::new(&scene.volume, &scene.render_transfer, &scene.views[0], &settings)?;
    let volume = &scene.volume;
    let VoxelData::F32(data) = volume.data() else { return Ok(AngleStats::default()) };
    let grid = Grid::new(volume, data);
    let (lut, shader) = (&prepared.lut, &prepared.shader);
    let zero = shader.grad_epsilon2.sqrt();
    let per_row: Vec<(Vec<f32>, usize)> = match method {
        Method::Levoy(_) => {
            let [nx, ny, nz] = volume.dims();
            (0..nz)
                .into_par_iter()
                .map(|k| {
                    let (mut angles, mut flat) = (Vec::new(), 0);
                    for j in 0..ny {
                        for i in 0..nx {
                            if lut.lookup(volume.voxel(i, j, k)).alpha <= settings.skip_threshold {
                                continue;
                            }
                            let est = grid.grad_to_world(grid.central_difference(i, j, k));
                            let p = Vec3::new(i as f32, j as f32, k as f32);
                            match angle(zero, est, field.gradient(volume.world_from_voxel(p))) {
                                Some(a) => angles.push(a),
                                None => flat += 1,
                            }
                        }
                    }
                    (angles, flat)
                })
                .collect()
        }
        Method::Fused(recon) => (0..height)
            .into_par_iter()
            .map(|y| {
                let (mut angles, mut flat) = (Vec::new(), 0);
                for x in 0..width {
                    let Some(ray) = prepared.rays.segment(x, y) else { continue };
                    let mut acc_alpha = 0.0;
                    for k in 0..ray.samples {
                        let p = ray.start + ray.delta * k as f32;
                        let (value, grad) = recon.value_grad_volume(volume, p);
                        let alpha = lut.lookup(value).alpha;
                        if alpha <= settings.skip_threshold {
                            continue;
                        }
                        let est = grid.grad_to_world(grad);
                        match angle(zero, est, truth(field, volume.world_from_voxel(p)).1) {
                            Some(a) => angles.push(a),
                            None => flat += 1,
                        }
                        acc_alpha += alpha * (1.0 - acc_alpha);
                        if acc_alpha >= settings.early_termination {
                            break;
                        }
                    }
                }
                (angles, flat)
            })
            .collect(),
    };
    let flat = per_row.iter().map(|r| r.1).sum();
    Ok(AngleStats::from_angles(per_row.into_iter().flat_map(|r| r.0).collect(), flat))
}

/// Timings of a few identical frames (median and spread), and the image.
#[derive(Clone, Debug)]
pub struct Timing {
    /// Whole frame, median: Levoy's RGBO build (T1) plus ray casting.
    pub frame_seconds: f64,
    /// Smallest and largest whole-frame time of the repeats.
    pub frame_min: f64,
    pub frame_max: f64,
    /// Frames timed.
    pub repeats: usize,
    /// Ray casting alone, median.
    pub cast_seconds: f64,
    /// Levoy's RGBO build (T1), median; 0 for the fused pipeline.
    pub build_seconds: f64,
    /// Samples taken per frame (exact, the same every frame).
    pub samples: u64,
    /// Samples leapt over by empty-space skipping per frame.
    pub samples_leapt: u64,
    /// Samples per second of ray casting.
    pub samples_per_second: f64,
    pub image: Image,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Seconds of CPU time of the calling thread (`CLOCK_THREAD_CPUTIME_ID`), so that other
/// processes on a shared machine do not inflate a frame's time. A [`voxcast_core::Clock`].
#[cfg(unix)]
#[must_use]
pub fn thread_cpu_seconds() -> f64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// The wall clock where there is no per-thread CPU clock.
#[cfg(not(unix))]
#[must_use]
pub fn thread_cpu_seconds() -> f64 {
    system_clock()
}

/// Whether [`thread_cpu_seconds`] measures CPU time (and not the wall clock).
pub const HAS_THREAD_CPU_CLOCK: bool = cfg!(unix);

/// Renders `frames` identical frames of `scene` through `camera` with the core (settings as
/// given, normally single-threaded), timed by [`thread_cpu_seconds`]: median and range.
///
/// # Errors
/// If the core rejects the settings.
///
/// # Panics
/// If `frames` is 0 or two frames differ (the core is deterministic).
pub fn time_frames(
    scene: &Scene,
    camera: &OrbitCamera,
    settings: &RenderSettings,
    frames: usize,
) -> Result<Timing, RenderError> {
    time_render(&scene.volume, &scene.render_transfer, camera, settings, frames)
}

/// [`time_frames`] of any volume under any transfer function.
///
/// # Errors
/// If the core rejects the settings.
///
/// # Panics
/// If `frames` is 0 or two frames differ (the core is deterministic).
pub fn time_render(
    volume: &Volume,
    transfer: &voxcast_core::TransferFunction,
    camera: &OrbitCamera,
    settings: &RenderSettings,
    frames: usize,
) -> Result<Timing, RenderError> {
    assert!(frames > 0, "at least one frame");
    let mut runs = Vec::with_capacity(frames);
    for _ in 0..frames {
        let prepared = Prepared::new(volume, transfer, camera, settings)?;
        runs.push(prepared.render(None, thread_cpu_seconds)?);
    }
    assert!(runs.windows(2).all(|w| w[0].image == w[1].image), "frames are identical");
    let totals: Vec<f64> = runs.iter().map(|f| f.stats.total_seconds()).collect();
    let total = median(totals.clone());
    let cast = median(runs.iter().map(|f| f.stats.render_seconds).collect());
    let build = median(runs.iter().map(|f| f.stats.rgbo_build_seconds).collect());
    let samples = runs[0].stats.samples;
    Ok(Timing {
        frame_seconds: total,
        frame_min: totals.iter().copied().fold(f64::INFINITY, f64::min),
        frame_max: totals.iter().copied().fold(0.0, f64::max),
        repeats: frames,
        cast_seconds: cast,
        build_seconds: build,
        samples,
        samples_leapt: runs[0].stats.samples_leapt,
        samples_per_second: if cast > 0.0 { samples as f64 / cast } else { 0.0 },
        image: runs.swap_remove(0).image,
    })
}
