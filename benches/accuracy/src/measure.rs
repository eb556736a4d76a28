//! Ground truth and measurements: the analytic reference renderer, the normal error at the samples
//! a method shades, image error, and frame timing.
//!
//! # Truth under the core's border convention
//! The core reads clamp-to-edge in the outer half voxel of the domain box (`sampling.rs`), so the
//! field it reconstructs there is `f(clamp(p))`, constant along the face normal. The reference
//! renders exactly that field from the closed form, `Field::value(clamp(p))`, with the gradient
//! component along a clamped axis set to 0. Everywhere inside `[-1, 1]^3` it is the analytic field.

use crate::EARLY_TERMINATION;
use crate::scenes::{Method, Scene};
use glam::Vec3;
use rayon::prelude::*;
use voxcast_core::procedural::Field;
use voxcast_core::sampling::Grid;
#[cfg(not(unix))]
use voxcast_core::system_clock;
use voxcast_core::{
    Accum, Image, Lighting, Prepared, RaySetup, Reconstruction, RenderError, RenderSettings, Shader, VoxelData,
    correct_opacity,
};

/// A straight RGB image with channels in `[0, 1]`, rows top to bottom.
#[derive(Clone, Debug)]
pub struct Picture {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<Vec3>,
}

impl Picture {
    /// The RGB channels of an 8-bit image.
    #[must_use]
    pub fn from_image(image: &Image) -> Self {
        let rgb =
            image.rgba.chunks_exact(4).map(|p| Vec3::new(p[0].into(), p[1].into(), p[2].into()) / 255.0).collect();
        Self { width: image.width, height: image.height, rgb }
    }

    /// Root-mean-square difference over every pixel and R, G, B channel (channels in `[0, 1]`).
    ///
    /// # Panics
    /// If the sizes differ.
    #[must_use]
    pub fn rmse(&self, other: &Self) -> f64 {
        assert_eq!((self.width, self.height), (other.width, other.height), "picture sizes differ");
        let sum: f64 = self.rgb.iter().zip(&other.rgb).map(|(a, b)| f64::from((*a - *b).length_squared())).sum();
        (sum / (3 * self.rgb.len()) as f64).sqrt()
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
pub fn truth(field: &Field, w: Vec3) -> (f32, Vec3) {
    let c = w.clamp(Vec3::splat(-1.0), Vec3::ONE);
    let inside = Vec3::select(w.abs().cmpgt(Vec3::ONE), Vec3::ZERO, Vec3::ONE);
    (field.value(c), field.gradient(c) * inside)
}

/// Renders `scene` from its closed-form field and gradient with step `step` (voxels; any size,
/// the core's step range does not apply), the continuous transfer function (no lookup table), the
/// core's shader and compositing, rays and camera, eq. 1 gradient opacity when the transfer
/// function has it (with the analytic gradient), and early termination at [`EARLY_TERMINATION`].
/// Rows in parallel.
///
/// # Panics
/// If the scene's camera is invalid.
#[must_use]
pub fn reference(scene: &Scene, width: u32, height: u32, step: f32) -> Picture {
    let volume = &scene.volume;
    let view = scene.camera.view(volume.world_half_extent().length(), width, height).expect("valid camera");
    let (lo, hi) = volume.value_range();
    let shader = Shader::new(&Lighting::default(), view.forward, hi - lo, volume.min_spacing());
    let rays = RaySetup::new(volume, view, step, false);
    let background = RenderSettings::default().background;
    let tf = &scene.transfer;
    let rows: Vec<Vec<Vec3>> = (0..height)
        .into_par_iter()
        .map(|y| {
            (0..width)
                .map(|x| {
                    let mut acc = Accum::default();
                    if let Some(ray) = rays.segment(x, y) {
                        for k in 0..ray.samples {
                            let p = ray.delta.mul_add(Vec3::splat(k as f32), ray.start);
                            let (v, grad) = truth(&scene.field, volume.world_from_voxel(p));
                            let at = (v - lo) / (hi - lo);
                            let mut alpha_ref = tf.opacity_at(at);
                            if alpha_ref <= 0.0 {
                                continue;
                            }
                            // Eq. 1: the gradient in normalised value units per reference step.
                            if let Some(g_ref) = tf.gradient_opacity {
                                alpha_ref *= (grad.length() * volume.min_spacing() / (hi - lo) / g_ref).min(1.0);
                            }
                            let alpha = correct_opacity(alpha_ref, step);
                            acc.add(shader.shade(tf.colour_at(at), grad) * alpha, alpha);
                            if acc.alpha >= EARLY_TERMINATION {
                                break;
                            }
                        }
                    }
                    let c = acc.over(background);
                    Vec3::new(c[0], c[1], c[2])
                })
                .collect()
        })
        .collect();
    Picture { width, height, rgb: rows.concat() }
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
fn angle(shader: &Shader, est: Vec3, truth: Vec3) -> Option<f32> {
    if est.length_squared() <= shader.grad_epsilon2 || truth.length_squared() <= 1e-12 {
        return None;
    }
    Some(est.cross(truth).length().atan2(est.dot(truth)).to_degrees())
}

/// Normal error at the samples `method` shades at `step`: for the fused methods, the visible
/// samples of every ray (the same positions, classification and early termination as the
/// renderer's), with the method's gradient against the analytic one; for Levoy's, the voxels it
/// shades (eq. 3 at the voxel against the analytic gradient there; the same at every step).
///
/// # Errors
/// If the core rejects the settings.
pub fn normal_errors(
    scene: &Scene,
    method: Method,
    width: u32,
    height: u32,
    step: f32,
) -> Result<AngleStats, RenderError> {
    let settings = method.settings(width, height, step);
    let prepared = Prepared::new(&scene.volume, &scene.transfer, &scene.camera, &settings)?;
    let volume = &scene.volume;
    let VoxelData::F32(data) = volume.data() else { unreachable!("analytic fields are sampled as f32") };
    let grid = Grid::new(volume, data);
    let (lut, shader) = (&prepared.lut, &prepared.shader);
    let field = &scene.field;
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
                            match angle(shader, est, field.gradient(volume.world_from_voxel(p))) {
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
                        let p = ray.delta.mul_add(Vec3::splat(k as f32), ray.start);
                        let (value, grad) = reconstruct(volume, recon, p);
                        let alpha = lut.lookup(value).alpha;
                        if alpha <= settings.skip_threshold {
                            continue;
                        }
                        let est = grid.grad_to_world(grad);
                        match angle(shader, est, truth(field, volume.world_from_voxel(p)).1) {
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

/// Value and gradient (value units per voxel) by `recon`, as the fused kernel computes them (the
/// prefiltered B-spline from the volume's cached coefficients).
fn reconstruct(volume: &voxcast_core::Volume, recon: Reconstruction, p: Vec3) -> (f32, Vec3) {
    recon.value_grad_volume(volume, p)
}

/// Median timings of a few identical frames, and the image.
#[derive(Clone, Debug)]
pub struct Timing {
    /// Whole frame: Levoy's RGBO build (T1) plus ray casting.
    pub frame_seconds: f64,
    /// Ray casting alone.
    pub cast_seconds: f64,
    /// Levoy's RGBO build (T1); 0 for the fused pipeline.
    pub build_seconds: f64,
    /// Samples taken per frame (exact, the same every frame).
    pub samples: u64,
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

/// Renders `frames` identical frames with the core (settings as given, normally single-threaded),
/// timed by [`thread_cpu_seconds`], and takes the median of each time.
///
/// # Errors
/// If the core rejects the settings.
///
/// # Panics
/// If `frames` is 0 or two frames differ (the core is deterministic).
pub fn time_frames(scene: &Scene, settings: &RenderSettings, frames: usize) -> Result<Timing, RenderError> {
    assert!(frames > 0, "at least one frame");
    let mut runs = Vec::with_capacity(frames);
    for _ in 0..frames {
        let prepared = Prepared::new(&scene.volume, &scene.transfer, &scene.camera, settings)?;
        runs.push(prepared.render(None, thread_cpu_seconds)?);
    }
    assert!(runs.windows(2).all(|w| w[0].image == w[1].image), "frames are identical");
    let total = median(runs.iter().map(|f| f.stats.total_seconds()).collect());
    let cast = median(runs.iter().map(|f| f.stats.render_seconds).collect());
    let build = median(runs.iter().map(|f| f.stats.rgbo_build_seconds).collect());
    let samples = runs[0].stats.samples;
    Ok(Timing {
        frame_seconds: total,
        cast_seconds: cast,
        build_seconds: build,
        samples,
        samples_per_second: if cast > 0.0 { samples as f64 / cast } else { 0.0 },
        image: runs.swap_remove(0).image,
    })
}
