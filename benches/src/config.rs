//! The two measured configurations: the paper's setting (its operations, as far as the core can
//! express them) and today's default path, and the threads a frame runs on.

use voxcast_core::{Pipeline, Reconstruction, RenderSettings, TransferFunction};

/// Single-threaded (as the paper's sequential implementation) or on every thread of rayon's pool.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Threads {
    Single,
    All,
}

impl Threads {
    pub const BOTH: [Self; 2] = [Self::Single, Self::All];

    #[must_use]
    pub const fn parallel(self) -> bool {
        matches!(self, Self::All)
    }

    /// `1` or `all` (CSV).
    #[must_use]
    pub const fn key(self) -> &'static str {
        match self {
            Self::Single => "1",
            Self::All => "all",
        }
    }

    /// For prose: "1 thread" or "all N threads".
    #[must_use]
    pub fn label(self) -> String {
        match self {
            Self::Single => "1 thread".to_owned(),
            Self::All => format!("all {} threads", rayon::current_num_threads()),
        }
    }
}

/// Which configuration a frame was rendered with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Run {
    /// The paper's setting: the scalar sample loop (`simd: false`), trilinear value with the eq. 6
    /// gradient named explicitly, early ray termination off (every sample along every ray is
    /// taken, as the model counts them), no empty-space skipping, and eq. 1 gradient opacity on
    /// (Levoy's pipeline has it in the paper; the proposed pipeline classifies "equal to Levoy's
    /// approach", so both get it). One thread, as the paper's sequential implementation.
    Paper,
    /// Today's default path: `RenderSettings::default()` but size, step and threads (SIMD lanes,
    /// early termination at the default opacity, empty-space skipping on), with the paper's
    /// reconstruction (eq. 6) named explicitly, since the service's default is now interpolated
    /// central differences and this run is about the paper's two pipelines; the same transfer
    /// function without eq. 1. One thread and all threads.
    Today,
}

impl Run {
    pub const ALL: [Self; 2] = [Self::Paper, Self::Today];

    /// `paper` or `today` (CSV, keys).
    #[must_use]
    pub const fn key(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Today => "today",
        }
    }

    /// For headings: "run A (the paper's setting)".
    #[must_use]
    pub const fn label(self) -> &'static str {
        match self {
            Self::Paper => "run A, the paper's setting",
            Self::Today => "run B, today's default path",
        }
    }

    /// The thread modes this run is measured with.
    #[must_use]
    pub fn threads(self) -> Vec<Threads> {
        match self {
            Self::Paper => vec![Threads::Single],
            Self::Today => Threads::BOTH.to_vec(),
        }
    }

    /// Whether eq. 1 (gradient opacity) is on.
    #[must_use]
    pub const fn eq1(self) -> bool {
        matches!(self, Self::Paper)
    }

    /// The transfer function of this run: `base` with eq. 1 at `gradient_reference` (paper) or
    /// without it (today).
    #[must_use]
    pub fn transfer(self, base: &TransferFunction, gradient_reference: f32) -> TransferFunction {
        TransferFunction { gradient_opacity: self.eq1().then_some(gradient_reference), ..base.clone() }
    }

    /// The settings of a frame of this run.
    #[must_use]
    pub fn settings(self, pipeline: Pipeline, threads: Threads, step: f32, width: u32, height: u32) -> RenderSettings {
        let base =
            RenderSettings { width, height, pipeline, step, parallel: threads.parallel(), ..RenderSettings::default() };
        match self {
            Self::Paper => RenderSettings {
                simd: false,
                reconstruction: Reconstruction::TrilinearEq6,
                early_termination: 1.0,
                empty_space_skipping: false,
                jitter: false,
                ..base
            },
            Self::Today => RenderSettings { reconstruction: Reconstruction::TrilinearEq6, ..base },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_run_uses_the_papers_operations_and_today_the_defaults() {
        let p = Run::Paper.settings(Pipeline::Levoy, Threads::Single, 0.2, 10, 10);
        assert!(!p.simd && !p.empty_space_skipping && !p.parallel);
        assert_eq!(p.early_termination, 1.0);
        assert_eq!(p.reconstruction, Reconstruction::TrilinearEq6);
        let t = Run::Today.settings(Pipeline::Fused, Threads::All, 0.8, 10, 10);
        let d = RenderSettings::default();
        assert_eq!(
            (t.simd, t.early_termination, t.empty_space_skipping),
            (d.simd, d.early_termination, d.empty_space_skipping)
        );
        assert_eq!(t.reconstruction, Reconstruction::TrilinearEq6);
        let base = voxcast_core::Preset::Ramp.transfer_function();
        assert_eq!(Run::Paper.transfer(&base, 0.1).gradient_opacity, Some(0.1));
        assert_eq!(Run::Today.transfer(&base, 0.1).gradient_opacity, None);
    }
}
