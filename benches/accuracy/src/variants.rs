//! One setting flipped against the sweep: jittered ray starts at low sampling rates (wood-grain
//! rings traded for noise), and Levoy's eq. 1 gradient-scaled opacity on and off.

use crate::measure::{self, Picture};
use crate::scenes::{Method, Scene};
use crate::{Error, SceneResult};

/// Steps at which jitter is compared (low rates, where rings show).
pub const JITTER_STEPS: [f32; 2] = [1.0, 2.0];
/// Eq. 1 reference gradient (normalised value units per voxel) of the gradient-opacity runs.
pub const EQ1_REFERENCE: f32 = 0.1;

/// A configuration measured against a reference.
#[derive(Clone, Debug)]
pub struct Variant {
    pub method: Method,
    pub step: f32,
    /// Jittered ray starts.
    pub jitter: bool,
    /// Eq. 1 gradient opacity on.
    pub eq1: bool,
    pub frame_seconds: f64,
    pub rmse: f64,
    pub psnr: f64,
    pub ssim: f64,
    pub picture: Picture,
}

fn measure_one(
    scene: &Scene,
    reference: &Picture,
    method: Method,
    step: f32,
    jitter: bool,
    (width, height, frames): (u32, u32, usize),
) -> Result<Variant, Error> {
    let settings = voxcast_core::RenderSettings { jitter, ..method.settings(width, height, step) };
    let timing = measure::time_frames(scene, &scene.views[0], &settings, frames)?;
    let picture = Picture::from_image(&timing.image);
    let rmse = picture.rmse(reference);
    Ok(Variant {
        method,
        step,
        jitter,
        eq1: scene.transfer.gradient_opacity.is_some(),
        frame_seconds: timing.frame_seconds,
        rmse,
        psnr: measure::psnr(rmse),
        ssim: crate::ssim::ssim(&picture, reference),
        picture,
    })
}

/// Eq. 6 at [`JITTER_STEPS`], without and with jitter, against the scene's reference.
///
/// # Errors
/// If the core rejects a configuration.
pub fn jitter(result: &SceneResult, size: (u32, u32, usize)) -> Result<Vec<Variant>, Error> {
    let mut out = Vec::new();
    for step in JITTER_STEPS {
        for on in [false, true] {
            out.push(measure_one(&result.scene, &result.references[0], Method::EQ6, step, on, size)?);
        }
    }
    Ok(out)
}

/// The eq. 1 study: `scene` with gradient opacity [`EQ1_REFERENCE`], its own analytic reference,
/// and every method at `step`.
#[derive(Debug)]
pub struct Eq1 {
    pub scene: Scene,
    pub convergence_rmse: f64,
    pub rows: Vec<Variant>,
}

/// Runs the eq. 1 study on `scene` (whose transfer function gets gradient opacity).
///
/// # Errors
/// If the core rejects a configuration.
pub fn eq1(mut scene: Scene, step: f32, reference_step: f32, size: (u32, u32, usize)) -> Result<Eq1, Error> {
    let mut tf = scene.transfer.clone();
    tf.gradient_opacity = Some(EQ1_REFERENCE);
    scene.set_transfer(tf);
    let (w, h, _) = size;
    let reference = measure::reference(&scene, 0, w, h, reference_step);
    let coarse = measure::reference(&scene, 0, w, h, 2.0 * reference_step);
    let mut rows = Vec::new();
    for method in Method::all() {
        rows.push(measure_one(&scene, &reference, method, step, false, size)?);
    }
    Ok(Eq1 { convergence_rmse: coarse.rmse(&reference), scene, rows })
}
