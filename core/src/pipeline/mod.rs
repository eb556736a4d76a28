//! The two pipelines over shared ray set-up: [`levoy`] (classify and shade voxels, then resample
//! RGBO) and [`fused`] (resample the scalar field, then classify and shade the sample).

pub mod fused;
pub mod levoy;
pub mod projection;

use crate::camera::{View, intersect_box};
use crate::composite::Accum;
use crate::crop::VoxelCrop;
use crate::empty_space::{EmptySpace, MacrocellRun, Walk};
use crate::leap::{Entry, Leaps};
pub use crate::ray::RaySegment;
use crate::sampling::Lattice;
use crate::screen::{PixelRect, footprint};
use crate::stats::RenderStats;
use crate::volume::Volume;
use glam::{Mat3, Vec3};

/// Which pipeline renders a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Pipeline {
    /// Levoy's: an RGBO volume of classified, shaded voxels, resampled along rays (28 lerps).
    Levoy,
    /// Zuffo & Lopes's resample-first pipeline: value and gradient from the same eight corners
    /// (eq. 6), classification and shading per sample, transparent samples skipped (section 3.2).
    Fused,
}

impl Pipeline {
    pub const ALL: [Self; 2] = [Self::Levoy, Self::Fused];

    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Levoy => "levoy",
            Self::Fused => "fused",
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }
}

/// Per-frame geometry of rays in voxel space. A ray's parameter `t` is in world units, so a step
/// of `dt` is the same world distance whatever the spacing; samples sit at
/// `t_near + k dt` for `k = 0 .. ceil((t_far - t_near) / dt)`.
///
/// The view lives in the world frame (patient space about the volume's centre,
/// [`Volume::world_from_voxel`]); rays are turned into the volume's axes by the transpose of the
/// orientation's rigid part, a rotation, so `t` keeps its length. The volume is never resampled.
#[derive(Clone, Copy, Debug)]
pub struct RaySetup {
    pub view: View,
    /// World to volume axes (`R^T`), `None` when the volume's axes are the world's (identity
    /// direction: the rays are exactly those of a volume without orientation).
    axes_from_world: Option<Mat3>,
    centre_voxel: Vec3,
    inv_spacing: Vec3,
    box_lo: Vec3,
    box_hi: Vec3,
    /// Step in world units: `step * min_spacing`.
    pub dt: f32,
    jitter: bool,
    /// The frame's crop in voxel coordinates, `None` when it crops nothing ([`crate::crop`]).
    pub crop: Option<VoxelCrop>,
    /// The refinement pass ([`crate::passes`]): offsets every first sample by
    /// [`pass_offset`] of a step; 0 is the plain frame.
    pass: u32,
    /// The pixels whose rays may meet the volume's box ([`crate::screen::footprint`]): every
    /// other pixel is a miss without a ray.
    footprint: PixelRect,
}

impl RaySetup {
    #[must_use]
    pub fn new(volume: &Volume, view: View, step: f32, jitter: bool) -> Self {
        let (box_lo, box_hi) = volume.voxel_box();
        let o = volume.orientation();
        let corners: [Vec3; 8] = std::array::from_fn(|c| {
            let pick = |bit: usize, lo: f32, hi: f32| if c >> bit & 1 == 0 { lo } else { hi };
            volume.world_from_voxel(Vec3::new(
                pick(0, box_lo.x, box_hi.x),
                pick(1, box_lo.y, box_hi.y),
                pick(2, box_lo.z, box_hi.z),
            ))
        });
        Self {
            footprint: footprint(&view, &corners),
            view,
            axes_from_world: (!o.is_identity_direction()).then(|| o.rigid().transpose()),
            centre_voxel: volume.centre_voxel(),
            inv_spacing: volume.spacing().recip(),
            box_lo,
            box_hi,
            dt: step * volume.min_spacing(),
            jitter,
            crop: None,
            pass: 0,
        }
    }

    /// World direction `v` in the volume's axes (where gradients are taken): unchanged for a
    /// volume with identity direction.
    #[inline]
    #[must_use]
    pub fn to_volume_axes(&self, v: Vec3) -> Vec3 {
        self.axes_from_world.map_or(v, |m| m * v)
    }

    /// These rays cropped by `crop` ([`crate::Crop::to_voxel`]).
    #[must_use]
    pub fn with_crop(self, crop: Option<VoxelCrop>) -> Self {
        Self { crop, ..self }
    }

    /// These rays for refinement pass `pass` ([`crate::passes`]).
    #[must_use]
    pub fn with_pass(self, pass: u32) -> Self {
        Self { pass, ..self }
    }

    /// The clipped ray of pixel `(px, py)`, or `None` when it misses the volume. A camera inside
    /// the volume starts its rays at the eye (`t_near` clamped to 0).
    #[inline]
    #[must_use]
    pub fn segment(&self, px: u32, py: u32) -> Option<RaySegment> {
        if !self.footprint.contains(px, py) {
            return None;
        }
        self.segment_unbounded(px, py)
    }

    /// [`RaySetup::segment`], always inlined: the wide paths' bands call it, so that the set-up
    /// compiles into their target-feature function (its `ceil` is then an instruction, not a
    /// libm call). The scalar loop and the four-lane path call [`RaySetup::segment`], whose
    /// unbounded part stays a function of its own: inlined beside the scalar loop it made LLVM
    /// compile the loop's gathers apart. Measurements: docs/decisions.md.
    #[inline(always)]
    #[must_use]
    pub(crate) fn segment_in_line(&self, px: u32, py: u32) -> Option<RaySegment> {
        if !self.footprint.contains(px, py) {
            return None;
        }
        self.segment_unbounded_in_line(px, py)
    }

    /// The pixels outside which [`RaySetup::segment`] answers `None` without casting a ray.
    #[must_use]
    pub fn footprint(&self) -> PixelRect {
        self.footprint
    }

    /// [`RaySetup::segment`] without its footprint test (for the test that the footprint drops
    /// no ray).
    #[inline(never)]
    #[must_use]
    pub fn segment_unbounded(&self, px: u32, py: u32) -> Option<RaySegment> {
        self.segment_unbounded_in_line(px, py)
    }

    #[inline(always)]
    fn segment_unbounded_in_line(&self, px: u32, py: u32) -> Option<RaySegment> {
        let (o, d) = self.view.ray(px, py);
        let (o, d) = (self.to_volume_axes(o), self.to_volume_axes(d));
        let o = o * self.inv_spacing + self.centre_voxel;
        let d = d * self.inv_spacing;
        let (t_near, t_far) = intersect_box(o, d, self.box_lo, self.box_hi)?;
        let (t_near, t_far) = match &self.crop {
            None => (t_near, t_far),
            Some(crop) => crop.clip(o, d, t_near, t_far)?,
        };
        let mut t_near = t_near.max(0.0);
        if self.pass > 0 {
            let base = if self.jitter { jitter_fraction(px, py) } else { 0.0 };
            t_near += (base + pass_offset(self.pass)).fract() * self.dt;
        } else if self.jitter {
            t_near += jitter_fraction(px, py) * self.dt;
        }
        let samples = ((t_far - t_near) / self.dt).ceil();
        (samples >= 1.0).then(|| RaySegment {
            start: o + d * t_near,
            delta: d * self.dt,
            // Bounded: the domain's diagonal over the smallest step (0.05 voxel) fits easily.
            samples: samples.min(u32::MAX as f32) as u32,
        })
    }
}

/// A fixed pseudo-random fraction in `[0, 1)` per pixel (a 32-bit integer hash, "lowbias32"), so
/// jittered images are reproducible and identical across builds and thread counts.
#[must_use]
pub fn jitter_fraction(px: u32, py: u32) -> f32 {
    let mut x = px.wrapping_mul(0x9E37_79B9) ^ py.wrapping_mul(0x85EB_CA6B) ^ 0x5EED_1234;
    x ^= x >> 16;
    x = x.wrapping_mul(0x7FEB_352D);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846C_A68B);
    x ^= x >> 16;
    (x >> 8) as f32 / (1u32 << 24) as f32
}

/// `1 / phi`, the R1 sequence's increment.
const INV_PHI: f64 = 0.618_033_988_749_894_8;

/// Refinement pass `pass`'s offset of every ray's first sample ([`crate::passes`]), in steps, in
/// `[0, 1)`: `frac(pass / phi)` (0 for pass 0), computed in f64 and rounded once, so every build
/// gets the same f32.
#[must_use]
pub fn pass_offset(pass: u32) -> f32 {
    let v = (f64::from(pass) * INV_PHI).fract() as f32;
    // Rounding to f32 can reach 1.0 just below it; keep the half-open interval.
    if v >= 1.0 { 0.0 } else { v }
}

/// A pipeline's per-ray work, monomorphised per voxel type and pipeline (no dynamic dispatch in
/// the sample loop).
pub(crate) trait Kernel: Sync {
    /// Marches one clipped ray, counting into `stats`, in batches of up to `N` samples where the
    /// kernel has a batched path ([`voxcast_simd::dispatch`] picks `N` per SIMD path: 4, 8 or
    /// 16; the image and counters do not depend on it). Implementations are
    /// `#[inline(always)]`, so that they compile into the dispatch's target-feature function.
    fn march<const N: usize>(&self, ray: &RaySegment, from: Entry, stats: &mut RenderStats) -> Accum;

    /// The empty space and lattice the kernel's rays walk with [`walk_ray`]: a band may walk a
    /// packet of rays' first leaps over them ([`crate::leap::first_leaps`], spans of
    /// [`span`]`(N)` samples) and hand each ray's [`Entry`] to [`Kernel::march`]. `None` for a
    /// kernel that takes no packets (whose `march` takes the default entry). A walk whose span
    /// length differs (a kernel that batches fewer lanes than its path's `N`) joins its first
    /// span itself: the same samples, only slower.
    fn leaps(&self) -> Option<(&EmptySpace, &Lattice)>;
}

/// A classified sample: premultiplied colour and opacity, or `None` when skipped as transparent.
pub(crate) type Classified = Option<(Vec3, f32)>;

/// The sample loop both pipelines share: stepping, leaping over empty macrocells, compositing,
/// early ray termination and the sample counters. `sample(p, stats)` classifies (and shades) the
/// sample at voxel position `p` (it counts its own skips and shading).
///
/// With empty-space skipping the ray walks macrocell by macrocell: the emptiness test and the exit
/// computation run once per macrocell the ray enters ([`EmptySpace::run`]), and the samples of a
/// non-empty macrocell are taken without further tests. The samples taken and leapt are exactly
/// those of a test at every sample (asserted against it in the tests).
#[inline(always)]
pub(crate) fn march_ray(
    ray: &RaySegment,
    stats: &mut RenderStats,
    empty: Option<Leaps<'_>>,
    early_termination: f32,
    mut sample: impl FnMut(Vec3, &mut RenderStats) -> Classified,
) -> Accum {
    walk_ray(
        ray,
        stats,
        empty,
        SPAN,
        #[inline(always)]
        |k, end, acc, stats| take_each(ray, k, end, acc, stats, early_termination, &mut sample),
    )
}

/// Takes samples `k .. end` one at a time; returns the next sample index and whether the ray
/// terminated.
#[inline(always)]
fn take_each(
    ray: &RaySegment,
    mut k: u32,
    end: u32,
    acc: &mut Accum,
    stats: &mut RenderStats,
    early_termination: f32,
    sample: &mut impl FnMut(Vec3, &mut RenderStats) -> Classified,
) -> (u32, bool) {
    while k < end {
        let p = ray.start + ray.delta * k as f32;
        k += 1;
        let classified = sample(p, stats);
        if composite(acc, stats, classified, early_termination) {
            return (k, true);
        }
    }
    (k, false)
}

/// [`march_ray`] `N` samples at a time (see [`crate::batch`] and [`crate::wide`]):
/// `classify(k)` evaluates samples `k .. k + N` together (position, cell, trilinear value, table
/// index), then `finish(&lanes, lane, stats)` completes them one by one, in order, so that
/// compositing, early termination and every counter are those of the scalar loop. `classify`
/// answers `None` when every lane fails section 3.2's first test (its opacity at or below the
/// skip threshold): `finish` would skip each one, so the batch only counts `N` skipped samples.
/// The last samples of a run that do not fill a batch go through `sample`. Images and counters
/// equal [`march_ray`]'s (asserted).
#[inline(always)]
pub(crate) fn march_ray_n<const N: usize, const PARTIAL: bool, L>(
    ray: &RaySegment,
    stats: &mut RenderStats,
    empty: Option<Leaps<'_>>,
    early_termination: f32,
    mut sample: impl FnMut(Vec3, &mut RenderStats) -> Classified,
    mut classify: impl FnMut(u32) -> Option<L>,
    mut finish: impl FnMut(&L, usize, &mut RenderStats) -> Classified,
) -> Accum {
    // `inline(always)` on the closure too: otherwise LLVM may compile it on its own, without the
    // target features of the dispatch function (a large finish made it do so).
    walk_ray(
        ray,
        stats,
        empty,
        span(N),
        #[inline(always)]
        |mut k, end, acc, stats| {
            // Full batches, then (with `PARTIAL`, not in wasm32, [`partial_batch`]) the run's last
            // samples as one partial batch, its first `take` lanes finished, when at least half a
            // batch is left
            // and the batch's lanes are still samples of the ray (inside the domain); the rest one
            // at a time. One call each of `classify` and `finish`: a second copy made LLVM compile
            // the kernel apart from the dispatch function, outside its target features.
            #[cfg(not(target_arch = "wasm32"))]
            while k < end {
                let take = (end - k).min(N as u32);
                if take < N as u32 && (!PARTIAL || take < partial_batch(N) || k + N as u32 > ray.samples) {
                    break;
                }
                let Some(lanes) = classify(k) else {
                    stats.samples_skipped += u64::from(take);
                    k += take;
                    continue;
                };
                for lane in 0..take as usize {
                    k += 1;
                    let classified = finish(&lanes, lane, stats);
                    if composite(acc, stats, classified, early_termination) {
                        return (k, true);
                    }
                }
            }
            // wasm32: full batches only, over a fixed count of lanes (in V8 the loop above made
            // the fused frames slower, and the same loop without partial batches Levoy's;
            // measured with `web/bench-node.cjs`, docs/decisions.md).
            #[cfg(target_arch = "wasm32")]
            while k + N as u32 <= end {
                let Some(lanes) = classify(k) else {
                    stats.samples_skipped += N as u64;
                    k += N as u32;
                    continue;
                };
                for lane in 0..N {
                    k += 1;
                    let classified = finish(&lanes, lane, stats);
                    if composite(acc, stats, classified, early_termination) {
                        return (k, true);
                    }
                }
            }
            take_each(ray, k, end, acc, stats, early_termination, &mut sample)
        },
    )
}

/// The fewest samples a run's end takes as a partial batch of `n` lanes in [`march_ray_n`] (with
/// `PARTIAL`: the trilinear-valued kernels and Levoy's, whose batches are cheap): half a batch
/// (fewer go one at a time, which costs less for them). Not in wasm32, where that loop made V8's
/// fused frames slower. Measurements: docs/decisions.md.
#[cfg(not(target_arch = "wasm32"))]
const fn partial_batch(n: usize) -> u32 {
    (n / 2) as u32
}

/// Adds a classified sample to the ray; true when the ray is now opaque enough to stop.
#[inline(always)]
fn composite(acc: &mut Accum, stats: &mut RenderStats, sample: Classified, early_termination: f32) -> bool {
    let Some((premul_rgb, alpha)) = sample else { return false };
    stats.samples_composited += 1;
    acc.add(premul_rgb, alpha);
    if acc.alpha >= early_termination {
        stats.rays_terminated += 1;
        return true;
    }
    false
}

/// Samples a walk gathers (over consecutive non-empty macrocells) before taking them, when the
/// ray has that many: long spans fill [`march_ray_n`]'s batches, where single macrocell runs are
/// often shorter than a batch (a ray clips a macrocell's corner).
const SPAN: u32 = 16;

/// The span for batches of `n` samples: [`SPAN`], or two batches where that is more.
pub(crate) const fn span(n: usize) -> u32 {
    let two = 2 * n as u32;
    if two > SPAN { two } else { SPAN }
}

/// The macrocell walk: `take(k, end, acc, stats)` takes samples `k .. end` (all in non-empty
/// macrocells, or the whole ray without empty-space skipping) and returns the next sample index
/// and whether the ray terminated. Empty runs are leapt one after another in a loop of their own;
/// consecutive non-empty runs are joined into spans of at least `span` samples where the ray
/// allows.
#[inline(always)]
fn walk_ray(
    ray: &RaySegment,
    stats: &mut RenderStats,
    empty: Option<Leaps<'_>>,
    span: u32,
    mut take: impl FnMut(u32, u32, &mut Accum, &mut RenderStats) -> (u32, bool),
) -> Accum {
    let mut acc = Accum::default();
    let n = ray.samples;
    let walk = empty.map(|l| (l.es, l.es.walk(l.lattice, ray)));
    let from = empty.map_or(Entry::default(), |l| l.from);
    // A function, not a closure: a closure may be compiled on its own, without the target
    // features of the dispatch function.
    #[inline(always)]
    fn run_at(es: &EmptySpace, walk: &Walk, ray: &RaySegment, k: u32) -> MacrocellRun {
        es.run(walk, ray.start + ray.delta * k as f32, ray, k)
    }
    // The walk goes on from `from`: the ray's first sample, or where a packet's first leaps
    // left it ([`crate::leap::first_leaps`]), with the first span, when it was joined to this
    // walk's span length.
    let (mut k, mut leapt, mut known) = (from.k, from.leapt, from.span.filter(|s| s.len == span));
    'ray: while k < n {
        // Samples k .. end lie in non-empty macrocells; `after` is an empty run found at `end`.
        // One call of `take` only: a second copy of the kernel made LLVM compile it apart from
        // the dispatch function.
        let (end, after) = match (&walk, known.take()) {
            (None, _) => (n, None),
            (Some(_), Some(first)) => (first.end, first.after),
            (Some((es, walk)), None) => {
                let mut run = run_at(es, walk, ray, k);
                while run.empty {
                    leapt += run.end - k;
                    k = run.end;
                    if k >= n {
                        break 'ray;
                    }
                    run = run_at(es, walk, ray, k);
                }
                let (mut end, mut after) = (run.end, None);
                while end < n && end - k < span {
                    let next = run_at(es, walk, ray, end);
                    if next.empty {
                        after = Some(next);
                        break;
                    }
                    end = next.end;
                }
                (end, after)
            }
        };
        let (next, terminated) = take(k, end, &mut acc, stats);
        k = next;
        if terminated {
            break;
        }
        if let Some(run) = after {
            leapt += run.end - k;
            k = run.end;
        }
    }
    stats.samples += u64::from(k - leapt);
    stats.samples_leapt += u64::from(leapt);
    acc
}
