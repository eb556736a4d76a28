//! Timing frames over an orbit: medians of wall-clock frame times, T1 and ray casting separately.

use crate::machine::cpu_seconds;
use std::time::Instant;
use voxcast_core::{
    Image, KeptClassification, OrbitCamera, Pipeline, Prepared, RenderSettings, RenderStats, TransferFunction, Volume,
    system_clock,
};

/// `n` cameras orbiting the volume: azimuths `30 + 360 i / n` degrees at 20 degrees elevation
/// (the default camera's view first).
#[must_use]
pub fn orbit(n: usize) -> Vec<OrbitCamera> {
    (0..n).map(|i| OrbitCamera { azimuth_deg: 30.0 + 360.0 * i as f32 / n as f32, ..OrbitCamera::default() }).collect()
}

/// One timed frame.
#[derive(Clone, Copy, Debug)]
pub struct FrameTime {
    /// Wall seconds of the frame a caller waits for: `Prepared::new` and `render` (for Levoy's
    /// pipeline with its RGBO volume already built, i.e. cached).
    pub frame: f64,
    /// T1: seconds building Levoy's RGBO volume for this view (0 for the fused pipeline).
    pub t1: f64,
    /// Seconds of ray casting alone, by the core's clock.
    pub cast: f64,
    /// CPU seconds all of this process's threads ran during the frame (T1 excluded), or 0 where
    /// `/proc` cannot tell.
    pub cpu: f64,
    /// CPU seconds of T1.
    pub t1_cpu: f64,
    pub stats: RenderStats,
}

/// The frames of one orbit.
#[derive(Debug)]
pub struct Run {
    pub frames: Vec<FrameTime>,
    /// Threads that rendered (1 for `parallel: false`).
    pub threads: usize,
    /// The image of the first view.
    pub first: Image,
}

/// Median of `v` (mean of the middle two for an even count); 0 for none.
#[must_use]
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

impl Run {
    fn median_of(&self, f: impl Fn(&FrameTime) -> f64) -> f64 {
        median(self.frames.iter().map(f).collect())
    }

    /// Median frame time (Levoy: cached RGBO), seconds.
    #[must_use]
    pub fn frame(&self) -> f64 {
        self.median_of(|f| f.frame)
    }

    /// Median of T1 plus the frame: Levoy's pipeline rebuilding its RGBO volume every view.
    #[must_use]
    pub fn frame_with_t1(&self) -> f64 {
        self.median_of(|f| f.frame + f.t1)
    }

    #[must_use]
    pub fn t1(&self) -> f64 {
        self.median_of(|f| f.t1)
    }

    /// Median CPU seconds of a frame (T1 excluded), all threads.
    #[must_use]
    pub fn cpu(&self) -> f64 {
        self.median_of(|f| f.cpu)
    }

    /// Median CPU seconds of T1.
    #[must_use]
    pub fn t1_cpu(&self) -> f64 {
        self.median_of(|f| f.t1_cpu)
    }

    /// Median over frames of samples per CPU second (all threads' CPU time of the frame): a
    /// throughput per core that does not fall when other processes share the cores.
    #[must_use]
    pub fn samples_per_cpu_second(&self) -> f64 {
        self.median_of(|f| if f.cpu > 0.0 { f.stats.samples as f64 / f.cpu } else { 0.0 })
    }

    /// Mean of a counter over the orbit's frames.
    #[must_use]
    pub fn mean(&self, f: impl Fn(&RenderStats) -> u64) -> f64 {
        self.frames.iter().map(|t| f(&t.stats) as f64).sum::<f64>() / self.frames.len().max(1) as f64
    }

    /// Median over frames of samples per second of ray casting per thread.
    #[must_use]
    pub fn samples_per_core(&self) -> f64 {
        let threads = self.threads as f64;
        self.median_of(|f| if f.cast > 0.0 { f.stats.samples as f64 / f.cast / threads } else { 0.0 })
    }

    /// Median over frames of ray-casting nanoseconds per sample and thread (`cast * threads /
    /// samples`: what one sample costs one core).
    #[must_use]
    pub fn ns_per_sample(&self) -> f64 {
        let threads = self.threads as f64;
        self.median_of(|f| if f.stats.samples > 0 { f.cast * threads * 1e9 / f.stats.samples as f64 } else { 0.0 })
    }
}

/// Renders one frame of `settings.pipeline` (Levoy: building the RGBO volume first, timed
/// separately), returning its timings and image. The frame leaps by `kept`'s classification of
/// macrocells when its key is the frame's (else it classifies, within the frame's time, and keeps
/// it), as the viewer's session and the server's volumes do.
///
/// # Panics
/// If the core rejects the inputs (the benchmark's scenes are all valid).
#[must_use]
pub fn frame(
    volume: &Volume,
    tf: &TransferFunction,
    cam: &OrbitCamera,
    settings: &RenderSettings,
    kept: &KeptClassification,
) -> (FrameTime, Image) {
    let cpu = || cpu_seconds().unwrap_or(0.0);
    let (cpu0, started) = (cpu(), Instant::now());
    let prepared = kept.apply(Prepared::new(volume, tf, cam, settings).expect("valid scene"));
    let (prepare, prepare_cpu) = (started.elapsed().as_secs_f64(), cpu() - cpu0);
    let cpu1 = cpu();
    let (t1, rgbo) = match settings.pipeline {
        Pipeline::Fused => (0.0, None),
        Pipeline::Levoy => {
            let rgbo = prepared.build_rgbo(system_clock);
            (rgbo.build_seconds, Some(rgbo))
        }
    };
    let (cpu2, started) = (cpu(), Instant::now());
    let t1_cpu = if rgbo.is_some() { cpu2 - cpu1 } else { 0.0 };
    let out = prepared.render(rgbo.as_ref(), system_clock).expect("valid scene");
    let frame = prepare + started.elapsed().as_secs_f64();
    let cpu = prepare_cpu + cpu() - cpu2;
    (FrameTime { frame, t1, cast: out.stats.render_seconds, cpu, t1_cpu, stats: out.stats }, out.image)
}

/// Renders every view of `cams` after one untimed warm-up frame of the first (which also builds
/// the volume's macrocell ranges, cached per volume, and the run's classification of them, kept
/// for its frames: the transfer function does not change during a run).
#[must_use]
pub fn run(volume: &Volume, tf: &TransferFunction, settings: &RenderSettings, cams: &[OrbitCamera]) -> Run {
    let threads = if settings.parallel { rayon::current_num_threads() } else { 1 };
    let kept = KeptClassification::default();
    let (_, first) = frame(volume, tf, &cams[0], settings, &kept);
    let frames = cams.iter().map(|cam| frame(volume, tf, cam, settings, &kept).0).collect();
    Run { frames, threads, first }
}

/// [`run`] inside a rayon pool of `threads` threads (with `parallel: true`).
///
/// # Panics
/// If the pool cannot be built.
#[must_use]
pub fn run_in_pool(
    threads: usize,
    volume: &Volume,
    tf: &TransferFunction,
    settings: &RenderSettings,
    cams: &[OrbitCamera],
) -> Run {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("rayon pool");
    pool.install(|| run(volume, tf, &RenderSettings { parallel: true, ..*settings }, cams))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians() {
        assert_eq!(median(vec![]), 0.0);
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
    }

    #[test]
    fn orbit_starts_at_azimuth_30_as_vtk_compare_does() {
        // The suite's orbit keeps its first reports' start (azimuth 30, `vtk_compare.py
        // --azimuth0 30`), not the viewer's default view (anterior, azimuth -90).
        let cams = orbit(12);
        assert_eq!(cams.len(), 12);
        assert_eq!(cams[0], OrbitCamera { azimuth_deg: 30.0, ..OrbitCamera::default() });
        assert!((cams[11].azimuth_deg - 360.0).abs() < 1e-3);
    }
}
