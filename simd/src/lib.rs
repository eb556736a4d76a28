//! Which SIMD path a render runs on, chosen at run time: one portable binary (built for the
//! x86-64 baseline, SSE2) runs its sample loops inside a `#[target_feature(enable = "avx2")]`
//! function when the CPU has it (or an `"avx512f"` one when asked, [`Path::detect`]), so that
//! the same generic kernel code is compiled three times (baseline, AVX2, AVX-512) and AVX2 is
//! called where the CPU has it.
//!
//! The kernels do not know which path chose them: they are generic over a lane count `N`
//! ([`Job::run`]), and [`dispatch`] picks `N` (4, 8 or 16 `f32` lanes) and the compiled copy.
//! On wasm32 and other targets there is one path, [`Path::Baseline`] (simd128 when the build
//! enables it).
//!
//! # The unsafe boundary
//! Calling a `#[target_feature]` function is `unsafe`: it is undefined behaviour on a CPU without
//! the feature. This crate's two `unsafe` blocks do exactly that, each after
//! [`Path::supported`] (std's cached `is_x86_feature_detected!`) said yes; nothing else in the
//! workspace uses `unsafe` (every other crate has `#![forbid(unsafe_code)]`).
//!
//! # Rounding
//! The AVX2 function enables `fma` too, which lets LLVM *use* FMA instructions only where the
//! source asks for a fused multiply-add (`mul_add`); Rust never contracts `a * b + c` on its own,
//! so every path rounds every operation the same way. The renders of every path are asserted
//! bit-identical in the core's tests.

/// A SIMD path.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Path {
    /// The build's own target features: SSE2 on x86-64, simd128 on wasm32 built with it, scalar
    /// lanes elsewhere. Four `f32` lanes.
    #[default]
    Baseline,
    /// x86-64 with AVX2 (and FMA, unused by the kernels): eight lanes.
    Avx2,
    /// x86-64 with AVX-512F: sixteen lanes.
    Avx512,
}

impl Path {
    pub const ALL: [Self; 3] = [Self::Baseline, Self::Avx2, Self::Avx512];

    /// `sse2`, `simd128`, `scalar`, `avx2` or `avx512`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Baseline => BASELINE_NAME,
            Self::Avx2 => "avx2",
            Self::Avx512 => "avx512",
        }
    }

    /// The path of [`Path::name`] (`baseline` also names the baseline).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        if name == "baseline" {
            return Some(Self::Baseline);
        }
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// `f32` lanes a batch of this path holds.
    #[must_use]
    pub const fn lanes(self) -> usize {
        match self {
            Self::Baseline => 4,
            Self::Avx2 => 8,
            Self::Avx512 => 16,
        }
    }

    /// Whether this CPU runs this path.
    #[must_use]
    pub fn supported(self) -> bool {
        match self {
            Self::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            Self::Avx2 | Self::Avx512 => false,
        }
    }

    /// The path a render takes unless told otherwise: AVX2 where the CPU has it, else the
    /// baseline. AVX-512F is never chosen by itself: it has not been shown faster (sixteen lanes
    /// compute more lanes past a ray's termination or a run's end; docs/decisions.md has the one
    /// measurement). It runs only when forced.
    #[must_use]
    pub fn detect() -> Self {
        if Self::Avx2.supported() { Self::Avx2 } else { Self::Baseline }
    }

    /// Every path this CPU supports, narrowest first.
    #[must_use]
    pub fn available() -> Vec<Self> {
        Self::ALL.into_iter().filter(|p| p.supported()).collect()
    }
}

impl std::fmt::Display for Path {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(target_arch = "x86_64")]
const BASELINE_NAME: &str = "sse2";
#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
const BASELINE_NAME: &str = "simd128";
#[cfg(not(any(target_arch = "x86_64", all(target_arch = "wasm32", target_feature = "simd128"))))]
const BASELINE_NAME: &str = "scalar";

/// Work generic over its lane count: [`dispatch`] calls `run::<N>` inside the function compiled
/// for the chosen path. Implementations should mark `run` (and what it calls in the hot loop)
/// `#[inline(always)]`, so that it is compiled into that function with its target features.
pub trait Job {
    type Output;
    fn run<const N: usize>(self) -> Self::Output;
}

/// Runs `job` on `path`: `job.run::<path.lanes()>()` compiled for that path's target features.
/// A path this CPU does not support runs as [`Path::Baseline`] (never undefined behaviour).
#[inline]
pub fn dispatch<J: Job>(path: Path, job: J) -> J::Output {
    match path {
        #[cfg(target_arch = "x86_64")]
        Path::Avx512 if path.supported() => {
            // SAFETY: `Path::Avx512.supported()` just checked that the CPU has AVX-512F, the only
            // feature `run_avx512` enables.
            #[allow(unsafe_code)]
            unsafe {
                run_avx512(job)
            }
        }
        #[cfg(target_arch = "x86_64")]
        Path::Avx2 if path.supported() => {
            // SAFETY: `Path::Avx2.supported()` just checked that the CPU has AVX2 and FMA, the
            // features `run_avx2` enables.
            #[allow(unsafe_code)]
            unsafe {
                run_avx2(job)
            }
        }
        _ => job.run::<4>(),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_avx2<J: Job>(job: J) -> J::Output {
    job.run::<8>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn run_avx512<J: Job>(job: J) -> J::Output {
    job.run::<16>()
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Lanes;
    impl Job for Lanes {
        type Output = usize;
        fn run<const N: usize>(self) -> usize {
            N
        }
    }

    #[test]
    fn every_supported_path_runs_its_lane_count_and_unsupported_ones_fall_back() {
        for path in Path::ALL {
            let want = if path.supported() { path.lanes() } else { 4 };
            assert_eq!(dispatch(path, Lanes), want, "{path}");
        }
        assert!(Path::detect().supported());
        assert_eq!(Path::available()[0], Path::Baseline);
    }

    #[test]
    fn names_round_trip() {
        for path in Path::ALL {
            assert_eq!(Path::from_name(path.name()), Some(path));
        }
        assert_eq!(Path::from_name("baseline"), Some(Path::Baseline));
        assert_eq!(Path::from_name("avx"), None);
    }
}
