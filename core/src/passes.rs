//! Idle refinement: passes of the same view, each with its rays' first samples offset by another
//! fraction of a step, averaged into a running mean.
//!
//! Pass `i` offsets every ray's first sample by [`pass_offset`]`(i)` of a step (in the ray set-up,
//! [`crate::pipeline`]), the additive recurrence `frac(i / phi)` (the golden-ratio, "R1",
//! low-discrepancy sequence: any `N` consecutive offsets spread over `[0, 1)` within about `1/N`
//! of evenly), the same for every pixel, build and thread count, so a pass count gives one image. With jitter on, the offset is added
//! to the pixel's own jitter fraction (modulo 1: a Cranley–Patterson rotation of the sequence), so
//! each pixel's offsets are still evenly spread and the noise averages out. Pass 0 is the plain
//! frame, bit for bit (asserted), so `passes = 1` is today's image.
//!
//! [`Accumulator`] keeps integer sums of the 8-bit passes and gives `round(sum / n)`: the same
//! integer arithmetic in the viewer (`web/static/refine.js`), so the viewer's and the service's
//! refined images are equal pixel for pixel. [`Accumulator::add`] returns the change per pass, the
//! mean absolute change of the running mean over all channels, in 8-bit levels; the viewer stops
//! refining when it is below [`CONVERGED_LEVELS`] (0.5 of a level).
//!
//! [`pass_offset`]: crate::pipeline::pass_offset

use crate::camera::OrbitCamera;
use crate::clock::Clock;
use crate::render::{Frame, Image, Prepared, RenderError, RenderSettings};
use crate::stats::RenderStats;
use crate::transfer::TransferFunction;
use crate::volume::Volume;

/// The most passes one accumulated frame may ask for (the service's bound too).
pub const MAX_PASSES: u32 = 64;

/// The viewer's convergence threshold: mean change per pass, in 8-bit levels.
pub const CONVERGED_LEVELS: f64 = 0.5;

/// A running mean of 8-bit RGBA passes (module docs).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Accumulator {
    pub width: u32,
    pub height: u32,
    sum: Vec<u32>,
    passes: u32,
}

impl Accumulator {
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        Self { width, height, sum: vec![0; 4 * width as usize * height as usize], passes: 0 }
    }

    /// Passes added so far.
    #[must_use]
    pub fn passes(&self) -> u32 {
        self.passes
    }

    /// Adds one pass; returns the mean absolute change of the running mean per channel, in
    /// 8-bit levels (`f64::INFINITY` for the first pass).
    ///
    /// # Panics
    /// If the image's size differs from the accumulator's.
    pub fn add(&mut self, image: &Image) -> f64 {
        assert_eq!((image.width, image.height), (self.width, self.height), "pass size differs");
        let n = f64::from(self.passes);
        let mut change = 0.0;
        for (s, &v) in self.sum.iter_mut().zip(&image.rgba) {
            // mean_{n+1} - mean_n = (v - mean_n) / (n + 1)
            if self.passes > 0 {
                change += (f64::from(v) - f64::from(*s) / n).abs() / (n + 1.0);
            }
            *s += u32::from(v);
        }
        self.passes += 1;
        if self.passes == 1 { f64::INFINITY } else { change / self.sum.len().max(1) as f64 }
    }

    /// The running mean, each channel `round(sum / n)` (halves up), by integer arithmetic.
    #[must_use]
    pub fn image(&self) -> Image {
        let n = self.passes.max(1);
        let rgba = self.sum.iter().map(|&s| ((s + n / 2) / n).min(255) as u8).collect();
        Image { width: self.width, height: self.height, rgba }
    }
}

/// Renders `passes` passes (0 .. passes) of a view and averages them ([`Accumulator`]); the stats
/// are the sums over the passes (render time included). `passes` must be in `[1, MAX_PASSES]`.
/// `settings.pass` is ignored: the passes are numbered from 0. Levoy's RGBO volume does not
/// depend on the pass and is built once.
pub fn render_passes(
    volume: &Volume,
    transfer: &TransferFunction,
    camera: &OrbitCamera,
    settings: &RenderSettings,
    passes: u32,
    clock: Clock,
) -> Result<Frame, RenderError> {
    let mut rgbo = None;
    accumulate(passes, settings.width, settings.height, |pass| {
        let prepared = Prepared::new(volume, transfer, camera, &RenderSettings { pass, ..*settings })?;
        let mut built = None;
        if settings.pipeline == crate::Pipeline::Levoy
            && settings.mode == crate::RenderMode::Composite
            && rgbo.is_none()
        {
            built = Some(prepared.build_rgbo(clock));
        }
        let mut frame = prepared.render(built.as_ref().or(rgbo.as_ref()), clock)?;
        if let Some(b) = built {
            let s = &mut frame.stats;
            (s.rgbo_built, s.rgbo_build_seconds, s.voxels_classified, s.voxels_shaded) =
                (true, b.build_seconds, b.voxels_classified, b.voxels_shaded);
            rgbo = Some(b);
        }
        Ok(frame)
    })
}

/// Averages the frames `frame(0) .. frame(passes - 1)` ([`Accumulator`]): the image is their
/// running mean, the stats their sums (the RGBO build as the frames report it). `passes` must be
/// in `[1, MAX_PASSES]`; the first error stops it.
pub fn accumulate<E: From<RenderError>>(
    passes: u32,
    width: u32,
    height: u32,
    mut frame: impl FnMut(u32) -> Result<Frame, E>,
) -> Result<Frame, E> {
    check_passes(passes)?;
    let mut acc = Accumulator::new(width, height);
    let mut stats = RenderStats::default();
    for pass in 0..passes {
        let f = frame(pass)?;
        acc.add(&f.image);
        let s = &f.stats;
        stats.pixels = s.pixels;
        stats.intermediate_bytes = s.intermediate_bytes;
        stats.render_seconds += s.render_seconds;
        if s.rgbo_built {
            stats.rgbo_built = true;
            stats.rgbo_build_seconds += s.rgbo_build_seconds;
            stats.voxels_classified += s.voxels_classified;
            stats.voxels_shaded += s.voxels_shaded;
        }
        stats.add_rays(s);
    }
    Ok(Frame { image: acc.image(), stats })
}

/// `passes` in `[1, MAX_PASSES]`.
pub fn check_passes(passes: u32) -> Result<(), RenderError> {
    if (1..=MAX_PASSES).contains(&passes) {
        Ok(())
    } else {
        Err(RenderError::OutOfRange { field: "passes", value: f64::from(passes), min: 1.0, max: f64::from(MAX_PASSES) })
    }
}
