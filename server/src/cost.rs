//! The cost model at admission: a render the model predicts cannot finish before its deadline
//! is refused before any work, instead of running until the deadline cancels it.
//!
//! The prediction is the one the viewer makes before each frame (`quality::MODEL`, eq. 7-11):
//! sample positions (the clipped rays of a grid of pixels, scaled to the image and the passes)
//! times the method's cost per sample relative to eq. 6, times the occupied fraction of
//! macrocells for methods that leap empty space, times a time per eq. 6 sample on one core,
//! over the cores a render may use. The time per sample is learned per method from the renders
//! that ran ([`crate::calibration`]); until a method has run, the server's
//! `--render-ns-per-sample`, chosen faster than the renderer measures, stands in.

use crate::entry::VolumeEntry;
use crate::error::AppError;
use voxcast_core::quality::{MODEL, occupancy};
use voxcast_core::{Pipeline, Prepared};
use voxcast_request::RenderRequest;

/// Pixels per image axis whose rays are measured.
const GRID: u32 = 32;

/// What the model predicts for one render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// Sample positions along every ray of every pass.
    pub samples: f64,
    /// Cost per sample position relative to eq. 6, the occupied fraction included.
    pub relative_cost: f64,
    /// Predicted CPU time on one core.
    pub cpu_seconds: f64,
    /// Predicted wall time on `threads` cores.
    pub seconds: f64,
}

/// Predicts `params` (transfer function resolved) on `entry` at `ns_per_sample` per eq. 6 sample
/// on one core, spread over `threads`. Builds the volume's macrocell ranges when a leaping
/// method needs them (kept for the render): call it from a blocking thread.
pub fn predict(
    entry: &VolumeEntry,
    params: &RenderRequest,
    ns_per_sample: f64,
    threads: usize,
) -> Result<Prediction, AppError> {
    let tf = params.transfer_function().ok_or_else(|| AppError::internal("transfer function not resolved"))?;
    let s = &params.settings;
    let prepared = Prepared::new(&entry.volume, tf, &params.camera, s).map_err(crate::render::render_error)?;
    let (gx, gy) = (GRID.min(s.width), GRID.min(s.height));
    let mut positions = 0u64;
    for y in 0..gy {
        for x in 0..gx {
            let px = ((f64::from(x) + 0.5) * f64::from(s.width) / f64::from(gx)) as u32;
            let py = ((f64::from(y) + 0.5) * f64::from(s.height) / f64::from(gy)) as u32;
            positions += prepared.rays.segment(px, py).map_or(0, |r| u64::from(r.samples));
        }
    }
    let per_pixel = positions as f64 / f64::from(gx * gy);
    let samples = per_pixel * f64::from(s.width) * f64::from(s.height) * f64::from(params.passes.max(1));
    let (cost, leaps) = match s.pipeline {
        // Levoy's resampling of the RGBO volume is at least eq. 6's work a sample.
        Pipeline::Levoy => (1.0, true),
        _ => MODEL
            .methods
            .iter()
            .find(|m| m.reconstruction == s.reconstruction)
            .map_or((1.0, true), |m| (m.cost, m.leaps)),
    };
    let occupied = if leaps && s.empty_space_skipping { f64::from(occupancy(&entry.volume, tf)) } else { 1.0 };
    let relative_cost = cost * occupied.max(0.01);
    let cpu_seconds = samples * relative_cost * ns_per_sample * 1e-9;
    let seconds = cpu_seconds / threads.max(1) as f64;
    Ok(Prediction { samples, relative_cost, cpu_seconds, seconds })
}

/// Pixels per axis of the probe [`calibrate`] renders.
const PROBE: u32 = 32;

/// Teaches `calibration` the rate of `params`' method on `entry` before its first render is
/// admitted: renders a [`PROBE`]-pixel-square frame of the same volume, transfer function, view
/// and settings on one core and records the CPU time its tiles held a token of `scheduler` for
/// (as every render's rate is learned: waiting for a token under load does not count) per
/// predicted sample. Without it the first renders of a method are predicted from the configured
/// rate alone, which admitted a burst of renders that then ran to their deadline. Only the fused
/// pipeline is probed (Levoy's first frame builds an RGBO volume of the whole volume, which a
/// probe should not pay); the volume's one-off preparations (macrocells, B-spline coefficients)
/// happen before. Call it from a blocking thread.
pub fn calibrate(
    entry: &VolumeEntry,
    params: &RenderRequest,
    calibration: &crate::calibration::Calibration,
    scheduler: &std::sync::Arc<crate::fair::Scheduler>,
    deadline: std::time::Instant,
) {
    if params.settings.pipeline != Pipeline::Fused {
        return;
    }
    let mut probe = params.clone();
    probe.settings.width = params.settings.width.min(PROBE);
    probe.settings.height = params.settings.height.min(PROBE);
    probe.passes = 1;
    let Ok(predicted) = predict(entry, &probe, 1.0, 1) else { return };
    let Some(tf) = probe.transfer_function() else { return };
    let Ok(prepared) = Prepared::new(&entry.volume, tf, &probe.camera, &probe.settings) else { return };
    let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(1).build() else { return };
    let job = scheduler.job(crate::fair::Lane::Cheap, 1, deadline, std::sync::Arc::default());
    let prepared = prepared.with_interrupt(voxcast_core::Interrupt(&job));
    if pool.install(|| prepared.render(None, voxcast_core::system_clock)).is_ok() {
        let method = crate::calibration::method(probe.settings.pipeline, probe.settings.reconstruction);
        calibration.finished(method, job.attained().as_secs_f64(), predicted.samples * predicted.relative_cost);
    }
}

/// The predicted time of the renders admitted and not yet finished (the expensive lane): they
/// run earliest deadline first on the cores the lane can count on
/// ([`crate::fair::Scheduler::expensive_cores`]), so a render is admitted only when it and they
/// together are predicted within the deadline on those cores. Deterministic: a sum of
/// predictions, not of measurements.
#[derive(Debug, Default)]
pub struct Committed(std::sync::Mutex<f64>);

/// One render's share of [`Committed`], given back on drop.
#[derive(Debug)]
pub struct Commitment {
    committed: std::sync::Arc<Committed>,
    seconds: f64,
}

impl Drop for Commitment {
    fn drop(&mut self) {
        let mut t = self.committed.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        *t = (*t - self.seconds).max(0.0);
    }
}

impl Committed {
    /// Commits `seconds` when the renders in flight and it are predicted within `deadline`
    /// seconds; else the seconds already committed.
    pub fn commit(self: &std::sync::Arc<Self>, seconds: f64, deadline: f64) -> Result<Commitment, f64> {
        let mut t = self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if *t > 0.0 && *t + seconds > deadline {
            return Err(*t);
        }
        *t += seconds;
        Ok(Commitment { committed: self.clone(), seconds })
    }

    /// Seconds committed now.
    #[must_use]
    pub fn seconds(&self) -> f64 {
        *self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// The refusal of a render that fits the deadline alone but not beside the renders in flight:
/// 503 with `Retry-After`, naming both predictions and the deadline.
#[must_use]
pub fn busy(p: &Prediction, committed: f64, deadline_ms: u128, retry_after: u64) -> AppError {
    AppError::unavailable(
        "overloaded",
        format!(
            "the cost model predicts this render takes {:.1} s beside {committed:.1} s of renders in flight, past this \
             server's deadline of {deadline_ms} ms; try again shortly",
            p.seconds
        ),
        retry_after,
    )
}

/// The refusal of a render that fits the deadline alone but not behind the expensive renders
/// running or waiting with earlier deadlines, at the rate learned by now: 503 with `Retry-After`.
#[must_use]
pub fn behind(p: &Prediction, deadline_ms: u128, retry_after: u64) -> AppError {
    AppError::unavailable(
        "overloaded",
        format!(
            "the cost model predicts this render takes {:.1} s behind the renders in flight with earlier deadlines, \
             past this server's deadline of {deadline_ms} ms; try again shortly",
            p.seconds
        ),
        retry_after,
    )
}

/// The refusal of a render predicted past `deadline_ms`: 422 naming the prediction and the
/// deadline (waiting cannot help, unlike a 503).
#[must_use]
pub fn refusal(p: &Prediction, deadline_ms: u128, ns_per_sample: f64, threads: usize) -> AppError {
    AppError {
        field: Some("width".into()),
        allowed: Some(format!(
            "a render predicted to finish within the deadline of {deadline_ms} ms: fewer pixels, a larger step, a \
             cheaper reconstruction, fewer passes"
        )),
        ..AppError::new_status(
            axum::http::StatusCode::UNPROCESSABLE_ENTITY,
            "deadline_unreachable",
            format!(
                "the cost model predicts this render takes {:.1} s ({:.3e} sample positions x {:.2} relative cost x \
                 {ns_per_sample} ns on {threads} cores), past this server's deadline of {deadline_ms} ms; it was \
                 refused before any work",
                p.seconds, p.samples, p.relative_cost
            ),
        )
    }
}
