//! Render modes beside compositing: maximum, minimum and average intensity projection and an
//! isosurface, over the fused pipeline's resampled scalar field (any [`crate::Reconstruction`]).
//! No transfer-function opacity is involved and no RGBO volume: the `pipeline` setting does not
//! apply to these modes.
//!
//! # Colour
//! - **Projections** (MIP, MinIP, average) are grey by window/level ([`Window`], in the volume's
//!   value units; by default the whole value range): `g = clamp((v - (level - width / 2)) / width,
//!   0, 1)`, opaque. A projection shows a value per pixel, not materials: a transfer function's
//!   colours (skin, bone) would paint one value two ways depending on the preset. **MinIP spans
//!   the body**: a ray's minimum is taken from its first sample the transfer function shows (its
//!   opacity by value above the skip threshold) to its last, so the air around a body never wins
//!   and a ray that shows nothing is background, while air inside the body (the airways, the
//!   lungs between tissue) counts; the transfer function draws the outline. Grey with
//!   window/level is how radiologists read a CT MIP, and the slice views use the same mapping.
//!   Rays that miss the volume (or the crop) show the background.
//! - **Isosurface**: the transfer function's colour at the iso value, Blinn–Phong shaded (the
//!   frame's lighting) by the unit gradient at the refined hit, opaque. The solid is `{v >= iso}`;
//!   a ray's hit is its first sample at or above the iso value, refined between it and the sample
//!   before by four regula-falsi steps and a final secant on the reconstructed field. A ray whose
//!   first sample is already inside the solid entered it through a cut (a crop face, the clip
//!   plane or the volume's border): the hit is that sample, shaded with the cut's normal (a cap),
//!   as is a hit whose gradient is zero.
//!
//! # Leaping and early termination (exact)
//! Per macrocell the reconstruction's values lie in its range widened by the method's bound
//! ([`crate::reconstruction::ValueBound`], the same bound compositing leaps by). With empty-space
//! skipping a ray walks the macrocells ([`crate::empty_space`]'s DDA, the same conservative
//! exits) and leaps a run when no sample in it can change the result:
//! - MIP: the macrocell's upper bound is at or below the ray's current maximum; MinIP, before the
//!   ray's first shown sample: no value of the macrocell's range is shown; after it: its lower
//!   bound at or above the current minimum, and the lowest sample since the last shown one (which
//!   a later shown sample would take in) not below it either;
//! - isosurface: its upper bound is below the iso value (no sample can hit);
//! - average: only when every sample in it is exactly the volume's minimum `m` (its range is
//!   `[m, m]` and the method reproduces a constant exactly: the trilinear ones always, the cubics
//!   when `m = 0`), since the average sums `v - m` (in f64) and adding an exact 0 changes no bit;
//!   the leapt samples still count in the denominator.
//!
//! Early termination: MIP stops once its maximum reaches the volume's upper bound (MinIP: the
//! lower), the isosurface at its hit; both are exact. The average never stops early. The image
//! and every counter but `samples_leapt` are the same with and without leaping, and the four-lane
//! path equals the scalar loop (values on lanes by [`crate::reconstruction::Reconstruct::value4`],
//! folded in sample order), asserted in `core/tests/shared/modes.rs`.
//!
//! Counters: every sample a projection takes is composited; an isosurface ray's samples before
//! the hit are skipped and the hit is composited (with one gradient, and shaded when lighting is
//! on); a hit counts as a terminated ray.

use super::{Kernel, RaySegment};
use crate::batch::LANES;
use crate::composite::Accum;
use crate::crop::VoxelCrop;
use crate::empty_space::{EmptySpace, Walk, widen};
use crate::leap::Entry;
use crate::macrocell::MacroGrid;
use crate::reconstruction::Reconstruct;
use crate::sampling::Grid;
use crate::sampling::Lattice;
use crate::shading::Shader;
use crate::stats::RenderStats;
use crate::transfer::Lut;
use crate::volume::Voxel;
use glam::Vec3;

/// What a frame shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum RenderMode {
    /// Classification, shading and front-to-back compositing (either pipeline).
    #[default]
    Composite,
    /// Maximum intensity projection.
    Mip,
    /// Minimum intensity projection.
    MinIp,
    /// Average intensity projection (the mean of the ray's samples).
    Average,
    /// The first hit of the iso value (`RenderSettings::iso_value`), shaded.
    Isosurface,
}

impl RenderMode {
    pub const ALL: [Self; 5] = [Self::Composite, Self::Mip, Self::MinIp, Self::Average, Self::Isosurface];

    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Composite => "composite",
            Self::Mip => "mip",
            Self::MinIp => "minip",
            Self::Average => "average",
            Self::Isosurface => "isosurface",
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// True for MIP, MinIP and average (grey by window/level).
    #[must_use]
    pub const fn is_projection(self) -> bool {
        matches!(self, Self::Mip | Self::MinIp | Self::Average)
    }
}

/// Window/level of the projections, in the volume's value units (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Window {
    /// The value shown mid-grey.
    pub level: f32,
    /// The values from black to white, `> 0`.
    pub width: f32,
}

impl Window {
    /// The window spanning `(lo, hi)` (a whole value range); width at least `f32::MIN_POSITIVE`.
    #[must_use]
    pub fn spanning(lo: f32, hi: f32) -> Self {
        Self { level: 0.5 * (lo + hi), width: (hi - lo).max(f32::MIN_POSITIVE) }
    }

    /// Grey level of value `v`, in `[0, 1]`.
    #[inline]
    #[must_use]
    pub fn grey(&self, v: f32) -> f32 {
        ((v - (self.level - 0.5 * self.width)) / self.width).clamp(0.0, 1.0)
    }
}

/// Per-frame bounds of the macrocells for a mode: each macrocell's widened value range, the
/// volume's widened range, and (for the average) which macrocells hold only the minimum.
#[derive(Debug)]
pub(crate) struct ModeBounds {
    pub grid: MacroGrid,
    pub ranges: Vec<(f32, f32)>,
    /// Average only: the macrocell's every sample is exactly the volume minimum.
    pub constant_min: Vec<bool>,
    /// MinIP only: some value of the macrocell's range is shown (empty for the other modes).
    pub shows: Vec<bool>,
    pub global: (f32, f32),
}

impl ModeBounds {
    /// `raw`: the method's unwidened macrocell ranges (with its apron); `exact_constants`: the
    /// method reproduces a constant field exactly; `vmin`: the volume's minimum.
    /// `shown`: for MinIP, the frame's table and skip threshold (a macrocell shows something when
    /// a table entry its widened range reads is above the threshold).
    pub fn new(
        grid: MacroGrid,
        raw: &[(f32, f32)],
        overshoot: f32,
        exact_constants: bool,
        vmin: f32,
        shown: Option<(&Lut, f32)>,
    ) -> Self {
        let ranges: Vec<(f32, f32)> = raw.iter().map(|&(lo, hi)| widen(lo, hi, overshoot)).collect();
        let global = ranges.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |g, r| (g.0.min(r.0), g.1.max(r.1)));
        let constant_min = raw.iter().map(|&(lo, hi)| lo == vmin && hi == vmin && exact_constants).collect();
        let shows = shown.map_or_else(Vec::new, |(lut, threshold)| {
            ranges
                .iter()
                .map(|&(lo, hi)| (lut.index(lo)..=lut.index(hi)).any(|i| lut.entry(i).alpha > threshold))
                .collect()
        });
        Self { grid, ranges, constant_min, shows, global }
    }
}

/// A mode's kernel for one frame, over the fused pipeline's grid and reconstruction `R`.
#[derive(Debug)]
pub(crate) struct ModeKernel<'a, T, R> {
    pub grid: Grid<'a, T>,
    pub reconstruction: std::marker::PhantomData<R>,
    pub mode: RenderMode,
    pub bounds: &'a ModeBounds,
    /// Leap macrocells (empty-space skipping on).
    pub leap: bool,
    pub simd: bool,
    pub window: Window,
    pub vmin: f32,
    pub iso: f32,
    pub iso_rgb: Vec3,
    /// The frame's transfer function and skip threshold: what MinIP's span counts as shown.
    pub lut: &'a Lut,
    pub threshold: f32,
    pub shader: &'a Shader,
    /// The kept region's faces, for caps.
    pub faces: VoxelCrop,
}

/// What a ray has gathered so far.
#[derive(Clone, Copy, Debug)]
enum State {
    /// MIP: maximum; average: the sum of `v - vmin`.
    Value(f64),
    /// MinIP after the first shown sample: the minimum up to the last shown sample, and the
    /// lowest sample since then (taken in by the next shown sample, dropped at the ray's end).
    Span {
        min: f64,
        pending: f64,
    },
    /// Isosurface: the index of the first sample at or above the iso value.
    Hit(u32),
    Searching,
}

impl<T: Voxel, R: Reconstruct> ModeKernel<'_, T, R> {
    #[inline(always)]
    fn value(&self, ray: &RaySegment, k: f32) -> f32 {
        R::value(&self.grid, ray.start + ray.delta * k).0
    }

    /// Whether the macrocell run `b` can be leapt in state `state`.
    #[inline(always)]
    fn leapable(&self, b: usize, state: State) -> bool {
        let (lo, hi) = self.bounds.ranges[b];
        match (self.mode, state) {
            (RenderMode::Mip, State::Value(m)) => f64::from(hi) <= m,
            (RenderMode::MinIp, State::Searching) => !self.bounds.shows[b],
            (RenderMode::MinIp, State::Span { min, pending }) => f64::from(lo) >= min && pending >= min,
            (RenderMode::Average, _) => self.bounds.constant_min[b],
            (RenderMode::Isosurface, State::Searching) => hi < self.iso,
            _ => false,
        }
    }

    /// Folds sample `k` (value `v`) into `state`; true when the ray is done.
    #[inline(always)]
    fn fold(&self, state: &mut State, k: u32, v: f32, stats: &mut RenderStats) -> bool {
        match self.mode {
            RenderMode::Mip => {
                stats.samples_composited += 1;
                let v = f64::from(v);
                let m = match *state {
                    State::Value(m) => m.max(v),
                    _ => v,
                };
                *state = State::Value(m);
                let done = m >= f64::from(self.bounds.global.1);
                if done {
                    stats.rays_terminated += 1;
                }
                done
            }
            RenderMode::MinIp => {
                stats.samples_composited += 1;
                let shown = self.lut.lookup(v).alpha > self.threshold;
                let v = f64::from(v);
                *state = match (*state, shown) {
                    (State::Span { min, pending }, true) => {
                        State::Span { min: min.min(pending).min(v), pending: f64::INFINITY }
                    }
                    (State::Span { min, pending }, false) => State::Span { min, pending: pending.min(v) },
                    (_, true) => State::Span { min: v, pending: f64::INFINITY },
                    (other, false) => other,
                };
                let done = matches!(*state, State::Span { min, .. } if min <= f64::from(self.bounds.global.0));
                if done {
                    stats.rays_terminated += 1;
                }
                done
            }
            RenderMode::Average => {
                stats.samples_composited += 1;
                let s = match *state {
                    State::Value(s) => s,
                    _ => 0.0,
                };
                *state = State::Value(s + f64::from(v - self.vmin));
                false
            }
            _ => {
                if v >= self.iso {
                    stats.samples_composited += 1;
                    stats.rays_terminated += 1;
                    *state = State::Hit(k);
                    true
                } else {
                    stats.samples_skipped += 1;
                    false
                }
            }
        }
    }

    /// Takes samples `k .. end`; returns the next index and whether the ray is done.
    #[inline(always)]
    fn take(&self, ray: &RaySegment, mut k: u32, end: u32, state: &mut State, stats: &mut RenderStats) -> (u32, bool) {
        if self.simd {
            while k + LANES as u32 <= end {
                let (values, _) = R::value4(&self.grid, ray, k);
                for lane in 0..LANES {
                    let i = k;
                    k += 1;
                    if self.fold(state, i, values[lane], stats) {
                        return (k, true);
                    }
                }
            }
        }
        while k < end {
            let i = k;
            k += 1;
            if self.fold(state, i, self.value(ray, i as f32), stats) {
                return (k, true);
            }
        }
        (k, false)
    }

    /// The ray's result from its final state; `total` samples were taken or leapt.
    fn finish(&self, ray: &RaySegment, state: State, total: u32, stats: &mut RenderStats) -> Accum {
        let grey = |v: f32| {
            let g = self.window.grey(v);
            Accum { rgb: Vec3::splat(g), alpha: 1.0 }
        };
        match (self.mode, state) {
            (RenderMode::Mip, State::Value(m)) | (RenderMode::MinIp, State::Span { min: m, .. }) => grey(m as f32),
            (RenderMode::Average, State::Value(s)) => grey((s / f64::from(total.max(1))) as f32 + self.vmin),
            // Every sample of an average ray was leapt: all were the minimum.
            (RenderMode::Average, _) => grey(self.vmin),
            (RenderMode::Isosurface, State::Hit(k)) => self.shade_hit(ray, k, stats),
            _ => Accum::default(),
        }
    }

    /// The refined, shaded hit of sample `k` (module docs).
    fn shade_hit(&self, ray: &RaySegment, k: u32, stats: &mut RenderStats) -> Accum {
        let t = if k == 0 {
            0.0
        } else {
            let (a, b) = ((k - 1) as f32, k as f32);
            refine_crossing(|t| self.value(ray, t), a, b, self.iso)
        };
        let p = ray.start + ray.delta * t;
        let (_, at) = R::value(&self.grid, p);
        let grad = self.grid.grad_to_world(R::grad(&self.grid, &at));
        stats.samples_gradient += 1;
        let surface = self.shader.inv_surface_gradient.recip();
        // A cap (the first sample is inside) or a flat spot: the cut's normal.
        let normal = if k > 0 && grad.length_squared() > self.shader.grad_epsilon2 {
            grad.normalize()
        } else {
            self.faces.nearest_face_normal(ray.start)
        };
        let rgb = if self.shader.enabled {
            stats.samples_shaded += 1;
            self.shader.shade(self.iso_rgb, normal * surface)
        } else {
            self.iso_rgb
        };
        Accum { rgb, alpha: 1.0 }
    }
}

/// Where `value` crosses `iso` between `a` (below it) and `b` (at or above it): four
/// regula-falsi steps, each keeping the bracket, then a final secant; in `[a, b]`. Deterministic
/// (a fixed number of evaluations), so every build and path refines a hit alike.
#[must_use]
pub fn refine_crossing(value: impl Fn(f32) -> f32, a: f32, b: f32, iso: f32) -> f32 {
    let (mut a, mut b) = (a, b);
    let (mut va, mut vb) = (value(a), value(b));
    let secant = |a: f32, b: f32, va: f32, vb: f32| {
        let w = if vb > va { ((iso - va) / (vb - va)).clamp(0.0, 1.0) } else { 1.0 };
        a + w * (b - a)
    };
    for _ in 0..4 {
        let t = secant(a, b, va, vb);
        if t <= a || t >= b {
            break;
        }
        let v = value(t);
        if v >= iso {
            (b, vb) = (t, v);
        } else {
            (a, va) = (t, v);
        }
    }
    secant(a, b, va, vb)
}

impl<T: Voxel, R: Reconstruct> Kernel for ModeKernel<'_, T, R> {
    fn leaps(&self) -> Option<(&EmptySpace, &Lattice)> {
        None
    }

    /// The modes walk on their own (their leaps depend on the ray's state): `from` is the default
    /// entry ([`Kernel::leaps`] is `None`).
    fn march<const N: usize>(&self, ray: &RaySegment, from: Entry, stats: &mut RenderStats) -> Accum {
        debug_assert_eq!(from, Entry::default());
        let mut state = State::Searching;
        let (mut k, mut leapt) = (0u32, 0u32);
        if self.leap {
            let walk = Walk::new(self.bounds.grid, self.grid.lattice.max, ray);
            while k < ray.samples {
                let (b, end) = walk.cell_run(ray.start + ray.delta * k as f32, ray, k);
                if self.leapable(b, state) {
                    leapt += end - k;
                    k = end;
                    continue;
                }
                let (next, done) = self.take(ray, k, end, &mut state, stats);
                k = next;
                if done {
                    break;
                }
            }
        } else {
            k = self.take(ray, 0, ray.samples, &mut state, stats).0;
        }
        stats.samples += u64::from(k - leapt);
        stats.samples_leapt += u64::from(leapt);
        self.finish(ray, state, k, stats)
    }
}
