//! The time per sample the cost model ([`crate::cost`]) predicts with, learned from the renders
//! this server ran.
//!
//! `--render-ns-per-sample` is a guess made before any render: the model's cost per method
//! (`quality::MODEL`) and the machine's speed both drift from it, and a render predicted from it
//! alone was admitted, ran until its deadline and failed. Every render that ends teaches the rate
//! of its method (pipeline and reconstruction), measured as the CPU time its tiles held a token
//! of the fair scheduler for (so waiting for a token under load does not inflate it) per
//! predicted sample: a finished one an averaged estimate; one stopped by the deadline a lower
//! bound (it needed more than it got), which the rate is raised to at once, so the same render asked again is refused at
//! admission instead of running to its deadline a second time. Until a method has run, the
//! configured rate is used; the service probes a method with a small render of its own before
//! its first render ([`crate::cost::calibrate`]), so that stand-in rarely decides anything.
//!
//! A rate learned while the machine was overloaded would refuse the method's large renders for
//! good once the load is gone (refused renders teach nothing). So every [`REMEASURE_EVERY`]th render
//! of a method predicted past its deadline is admitted anyway: it runs and corrects the rate,
//! down when it finishes, up when the deadline stops it.

use std::collections::HashMap;
use std::sync::{Mutex, PoisonError};
use voxcast_core::{Pipeline, Reconstruction};

/// What a rate is learned for: the pipeline and, in the fused one, the reconstruction.
pub type Method = (Pipeline, Option<Reconstruction>);

/// The weight of a new measurement in the running estimate.
const WEIGHT: f64 = 0.5;

/// Of the renders of a method predicted past their deadline, every this many is admitted to
/// measure the rate again.
pub const REMEASURE_EVERY: u32 = 4;

/// Learned nanoseconds per relative sample on one core, per [`Method`].
#[derive(Debug, Default)]
pub struct Calibration(Mutex<HashMap<Method, Learned>>);

/// What is known of one method.
#[derive(Clone, Copy, Debug)]
struct Learned {
    ns: f64,
    /// Renders predicted past their deadline since the last one admitted to measure again.
    refused: u32,
}

/// The method a render's settings use.
#[must_use]
pub fn method(pipeline: Pipeline, reconstruction: Reconstruction) -> Method {
    (pipeline, (pipeline == Pipeline::Fused).then_some(reconstruction))
}

/// Nanoseconds per relative sample on one core that `cpu_seconds` of CPU time for `work`
/// relative samples (sample positions times relative cost) mean.
fn rate_of(cpu_seconds: f64, work: f64) -> Option<f64> {
    let ns = cpu_seconds * 1e9 / work;
    (work > 0.0 && ns.is_finite() && ns > 0.0).then_some(ns)
}

impl Calibration {
    /// The rate to predict `m` with: learned, else `configured`.
    #[must_use]
    pub fn rate(&self, m: Method, configured: f64) -> f64 {
        self.0.lock().unwrap_or_else(PoisonError::into_inner).get(&m).map_or(configured, |l| l.ns)
    }

    /// Whether a rate has been learned for `m`.
    #[must_use]
    pub fn knows(&self, m: Method) -> bool {
        self.0.lock().unwrap_or_else(PoisonError::into_inner).contains_key(&m)
    }

    /// A render of `m` is predicted past its deadline: whether to admit it all the same, to
    /// measure the rate again (every [`REMEASURE_EVERY`]th such render of a method with a learned
    /// rate; never on the configured rate alone).
    pub fn remeasure(&self, m: Method) -> bool {
        let mut rates = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        let Some(l) = rates.get_mut(&m) else { return false };
        l.refused += 1;
        if l.refused < REMEASURE_EVERY {
            return false;
        }
        l.refused = 0;
        true
    }

    /// A render of `m` finished after `cpu_seconds` of CPU time for `work` relative samples.
    pub fn finished(&self, m: Method, cpu_seconds: f64, work: f64) {
        let Some(ns) = rate_of(cpu_seconds, work) else { return };
        let mut rates = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        let l = rates.entry(m).or_insert(Learned { ns, refused: 0 });
        l.ns += WEIGHT * (ns - l.ns);
    }

    /// A render of `m` was stopped by its deadline after `cpu_seconds` of CPU time, before its
    /// `work` relative samples were done: the rate is at least what finishing then means.
    pub fn stopped(&self, m: Method, cpu_seconds: f64, work: f64) {
        let Some(ns) = rate_of(cpu_seconds, work) else { return };
        let mut rates = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        let l = rates.entry(m).or_insert(Learned { ns, refused: 0 });
        l.ns = l.ns.max(ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FUSED_EQ6: Method = (Pipeline::Fused, Some(Reconstruction::TrilinearEq6));

    #[test]
    fn the_configured_rate_stands_until_a_method_has_run() {
        let c = Calibration::default();
        assert_eq!(c.rate(FUSED_EQ6, 5.0), 5.0);
        c.finished(FUSED_EQ6, 2.0, 1e8);
        assert_eq!(c.rate(FUSED_EQ6, 5.0), 20.0, "2 s of CPU for 1e8 samples: 20 ns a sample");
        assert_eq!(c.rate((Pipeline::Levoy, None), 5.0), 5.0, "another method keeps the configured rate");
    }

    #[test]
    fn finished_renders_average_and_a_deadline_raises_the_rate_at_once() {
        let c = Calibration::default();
        c.finished(FUSED_EQ6, 1.0, 1e8); // 10 ns
        c.finished(FUSED_EQ6, 3.0, 1e8); // 30 ns: halfway
        assert_eq!(c.rate(FUSED_EQ6, 5.0), 20.0);
        c.stopped(FUSED_EQ6, 30.0, 1e8); // at least 300 ns
        assert_eq!(c.rate(FUSED_EQ6, 5.0), 300.0);
        c.stopped(FUSED_EQ6, 1.0, 1e8); // a lower bound under the rate changes nothing
        assert_eq!(c.rate(FUSED_EQ6, 5.0), 300.0);
    }

    #[test]
    fn every_fourth_render_predicted_past_its_deadline_is_admitted_to_measure_again() {
        let c = Calibration::default();
        assert!(!c.remeasure(FUSED_EQ6), "no re-measuring on the configured rate alone");
        c.stopped(FUSED_EQ6, 30.0, 1e8);
        let admitted: Vec<bool> = (0..2 * REMEASURE_EVERY).map(|_| c.remeasure(FUSED_EQ6)).collect();
        let mut want = vec![false; 2 * REMEASURE_EVERY as usize];
        want[REMEASURE_EVERY as usize - 1] = true;
        want[2 * REMEASURE_EVERY as usize - 1] = true;
        assert_eq!(admitted, want);
        // The re-measuring render finished quickly: the rate falls, and it is averaged from there.
        c.finished(FUSED_EQ6, 1.0, 1e8);
        assert_eq!(c.rate(FUSED_EQ6, 5.0), 155.0);
    }

    #[test]
    fn empty_or_broken_measurements_are_ignored() {
        let c = Calibration::default();
        c.finished(FUSED_EQ6, 1.0, 0.0);
        c.stopped(FUSED_EQ6, f64::NAN, 1e8);
        c.finished(FUSED_EQ6, 0.0, 1e8);
        assert_eq!(c.rate(FUSED_EQ6, 5.0), 5.0);
    }

    #[test]
    fn levoy_is_one_method_whatever_the_reconstruction() {
        assert_eq!(
            method(Pipeline::Levoy, Reconstruction::TrilinearEq6),
            method(Pipeline::Levoy, Reconstruction::CatmullRom)
        );
        assert_ne!(
            method(Pipeline::Fused, Reconstruction::TrilinearEq6),
            method(Pipeline::Fused, Reconstruction::CatmullRom)
        );
    }
}
