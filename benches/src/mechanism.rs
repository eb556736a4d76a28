//! The mechanism: what each pipeline actually does per sample, from the exact counters, and what
//! each part costs on this machine, from micro-timings of the core's own kernels on the
//! workload's volume.
//!
//! Operations per sample follow the kernels in `core/src/pipeline/{levoy,fused}.rs`:
//!
//! | | Levoy (ray casting; T1 does classify, gradient, shade per voxel) | fused |
//! |---|---|---|
//! | gathers | 8 RGBO texels (4 bytes) per sample | 8 voxels per sample |
//! | lerps | 7 (opacity) per sample + 21 (R, G, B) per composited sample | 7 (value) per sample + 5 (eq. 6) per gradient |
//! | classifications | 0 | 1 per sample (+1 eq. 1 per gradient when on) |
//! | gradients | 0 | `samples_gradient` |
//! | shadings | 0 | `samples_shaded` |
//! | composites | `samples_composited` | `samples_composited` |

use crate::bootstrap::Rng;
use crate::measure::median;
use crate::workload::Workload;
use glam::Vec3;
use std::hint::black_box;
use std::time::Instant;
use voxcast_core::sampling::{Grid, Lattice, lerp_counts, trilerp};
use voxcast_core::{Accum, Lighting, Lut, Pipeline, RenderStats, Shader, VoxelData};

/// Operations per sample of one frame, from its counters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpsPerSample {
    pub gathers: f64,
    pub lerps: f64,
    pub classifications: f64,
    pub gradients: f64,
    pub shadings: f64,
    pub composites: f64,
    /// The paper's count for this pipeline: 28 (Levoy) or 15 (its fused value + gradient).
    pub paper_lerps: u32,
    /// This implementation's count with nothing skipped: 28, or 12 for eq. 6 here.
    pub full_lerps: u32,
}

/// Counts `stats` (one frame of `pipeline`; `eq1`: gradient opacity on) per sample.
#[must_use]
pub fn ops_per_sample(pipeline: Pipeline, stats: &RenderStats, eq1: bool) -> OpsPerSample {
    let n = (stats.samples as f64).max(1.0);
    let per = |v: u64| v as f64 / n;
    let tri = f64::from(lerp_counts::TRILINEAR);
    match pipeline {
        Pipeline::Levoy => OpsPerSample {
            gathers: 8.0,
            lerps: tri + f64::from(lerp_counts::RGBO - lerp_counts::TRILINEAR) * per(stats.samples_composited),
            classifications: 0.0,
            gradients: 0.0,
            shadings: 0.0,
            composites: per(stats.samples_composited),
            paper_lerps: 28,
            full_lerps: lerp_counts::RGBO,
        },
        Pipeline::Fused => OpsPerSample {
            gathers: 8.0,
            lerps: tri
                + f64::from(lerp_counts::FUSED_VALUE_GRAD - lerp_counts::TRILINEAR) * per(stats.samples_gradient),
            classifications: 1.0 + if eq1 { per(stats.samples_gradient) } else { 0.0 },
            gradients: per(stats.samples_gradient),
            shadings: per(stats.samples_shaded),
            composites: per(stats.samples_composited),
            paper_lerps: 15,
            full_lerps: lerp_counts::FUSED_VALUE_GRAD,
        },
    }
}

/// Nanoseconds per call of each part of a sample, single thread, median of repeated batches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KernelCosts {
    /// Fused: cell location, 8 gathers, 7 lerps and the table lookup (a skipped sample).
    pub fused_value_classify: f64,
    /// Fused: the eq. 6 gradient from the same corners (5 lerps) and its conversion to world.
    pub gradient: f64,
    /// Eq. 1: the gradient-opacity factor and opacity correction (a `powf`).
    pub eq1: f64,
    /// Blinn-Phong.
    pub shade: f64,
    /// Front-to-back compositing.
    pub composite: f64,
    /// Levoy: cell location, 8 RGBO gathers and 7 opacity lerps (a skipped sample).
    pub levoy_opacity: f64,
    /// Levoy: the 21 colour lerps of a visible sample.
    pub levoy_colour: f64,
    /// Repetitions per kernel.
    pub repeats: usize,
    pub batch: usize,
}

/// Positions along straight walks between seeded random points of the volume, `step` voxels
/// apart (the access pattern of ray casting, not random gathers).
fn ray_walk(rng: &mut Rng, hi: Vec3, count: usize, step: f32) -> Vec<Vec3> {
    let mut unit = || (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let a = Vec3::new(unit() * hi.x, unit() * hi.y, unit() * hi.z);
        let b = Vec3::new(unit() * hi.x, unit() * hi.y, unit() * hi.z);
        let n = ((b - a).length() / step) as usize;
        let d = (b - a).normalize_or_zero() * step;
        out.extend((0..n).map(|k| a + d * k as f32).take(count - out.len()));
    }
    out
}

/// Median nanoseconds per element of `f` over a batch of `batch` elements, `repeats` times
/// (after one untimed call).
fn time_per(batch: usize, repeats: usize, mut f: impl FnMut() -> f32) -> f64 {
    black_box(f());
    let v: Vec<f64> = (0..repeats)
        .map(|_| {
            let t = Instant::now();
            black_box(f());
            t.elapsed().as_secs_f64() * 1e9 / batch as f64
        })
        .collect();
    median(&v)
}

/// Times the kernels on `workload`'s volume (u8 voxels; other types fall back to the phantom's
/// layout costs being unmeasured: returns `None`), at step `step`.
#[must_use]
pub fn measure_kernels(workload: &Workload, step: f32, repeats: usize) -> Option<KernelCosts> {
    const BATCH: usize = 8192;
    let volume = &workload.volume;
    let VoxelData::U8(data) = volume.data() else { return None };
    let grid = Grid::new(volume, data);
    let dims = volume.dims();
    let hi = Vec3::new(dims[0] as f32 - 1.0, dims[1] as f32 - 1.0, dims[2] as f32 - 1.0);
    let mut rng = Rng::new(0x5EED_0F00);
    let tf = workload.transfer_for(crate::config::Run::Paper);
    let range = volume.value_range();
    let lut = Lut::bake(&tf, range, step, volume.min_spacing());
    let forward = Vec3::new(-1.0, -0.5, -0.3).normalize();
    let shader = Shader::new(&Lighting::default(), forward, range.1 - range.0, volume.min_spacing());
    let positions = ray_walk(&mut rng, hi, BATCH, step);
    // Visible positions (classified opacity above 0), for gradient and shading inputs that
    // exercise the branches a visible sample takes.
    let mut visible = Vec::with_capacity(BATCH);
    for _ in 0..64 {
        for p in ray_walk(&mut rng, hi, BATCH, step) {
            if visible.len() < BATCH && lut.lookup(grid.trilinear(p)).alpha > 0.0 {
                visible.push(p);
            }
        }
        if visible.len() == BATCH {
            break;
        }
    }
    if visible.is_empty() {
        visible = positions.clone();
    }
    let grads: Vec<Vec3> = visible.iter().map(|&p| grid.grad_to_world(grid.value_grad(p).grad)).collect();
    let entries: Vec<_> = visible.iter().map(|&p| *lut.lookup(grid.trilinear(p))).collect();
    let alphas: Vec<f32> = entries.iter().map(|e| e.alpha.max(1e-3) * 0.1).collect();
    let colours: Vec<Vec3> = entries.iter().map(|e| e.rgb).collect();

    let lattice = Lattice::new(dims);
    // An RGBO volume laid out as Levoy's kernel reads it (4 bytes a voxel, seeded contents: the
    // kernel's cost does not depend on the values).
    let rgbo: Vec<[u8; 4]> = (0..volume.voxel_count())
        .map(|_| {
            let v = rng.next_u64().to_le_bytes();
            [v[0], v[1], v[2], v[3]]
        })
        .collect();
    let nv = visible.len();
    let value_classify = time_per(BATCH, repeats, || {
        black_box(&positions).iter().map(|&p| lut.lookup(grid.cell(p).interpolate().value).alpha).sum()
    });
    let value_grad = time_per(nv, repeats, || {
        black_box(&visible)
            .iter()
            .map(|&p| {
                let cell = grid.cell(p);
                let it = cell.interpolate();
                let e = lut.lookup(it.value);
                let g = grid.grad_to_world(cell.grad_from(&it));
                e.alpha + g.x + g.y + g.z
            })
            .sum()
    });
    let value_only_visible = time_per(nv, repeats, || {
        black_box(&visible).iter().map(|&p| lut.lookup(grid.cell(p).interpolate().value).alpha).sum()
    });
    let eq1 = time_per(nv, repeats, || {
        black_box(&entries)
            .iter()
            .zip(black_box(&grads))
            .map(|(e, g)| lut.alpha_with_gradient(e, g.length_squared()))
            .sum()
    });
    let shade = time_per(nv, repeats, || {
        black_box(&colours).iter().zip(black_box(&grads)).fold(Vec3::ZERO, |acc, (&c, &g)| acc + shader.shade(c, g)).x
    });
    let composite = time_per(nv, repeats, || {
        let mut acc = Accum::default();
        for (&c, &a) in black_box(&colours).iter().zip(black_box(&alphas)) {
            acc.add(c * a, a);
            acc.alpha *= 0.5;
        }
        acc.alpha
    });
    let levoy_opacity = time_per(BATCH, repeats, || {
        black_box(&positions)
            .iter()
            .map(|&p| {
                let at = lattice.locate(p);
                let corners = at.corners().map(|i| rgbo[i]);
                trilerp(&corners.map(|c| f32::from(c[3])), at.f)
            })
            .sum()
    });
    let levoy_full = time_per(BATCH, repeats, || {
        black_box(&positions)
            .iter()
            .map(|&p| {
                let at = lattice.locate(p);
                let corners = at.corners().map(|i| rgbo[i]);
                let ch = |k: usize| trilerp(&corners.map(|c| f32::from(c[k])), at.f);
                ch(3) + ch(0) + ch(1) + ch(2)
            })
            .sum()
    });
    Some(KernelCosts {
        fused_value_classify: value_classify,
        gradient: (value_grad - value_only_visible).max(0.0),
        eq1,
        shade,
        composite,
        levoy_opacity,
        levoy_colour: (levoy_full - levoy_opacity).max(0.0),
        repeats,
        batch: BATCH,
    })
}

/// T2 and T3 rebuilt from the kernels and the operation counts, nanoseconds: what the parts add
/// up to; the fitted T2, T3 minus these is the loop (stepping, bookkeeping, stalls) the parts do
/// not include.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rebuilt {
    pub levoy_ns: f64,
    pub fused_ns: f64,
    /// Fused split: value + classify, gradient (+ eq. 1), shade, composite.
    pub fused_parts: [f64; 4],
    /// Levoy split: opacity (7 lerps + gathers), colour (21 lerps), composite.
    pub levoy_parts: [f64; 3],
}

/// See [`Rebuilt`].
#[must_use]
pub fn rebuild(k: &KernelCosts, levoy: &OpsPerSample, fused: &OpsPerSample, eq1: bool) -> Rebuilt {
    let fused_parts = [
        k.fused_value_classify,
        fused.gradients * (k.gradient + if eq1 { k.eq1 } else { 0.0 }),
        fused.shadings * k.shade,
        fused.composites * k.composite,
    ];
    let levoy_parts = [k.levoy_opacity, levoy.composites * k.levoy_colour, levoy.composites * k.composite];
    Rebuilt { levoy_ns: levoy_parts.iter().sum(), fused_ns: fused_parts.iter().sum(), fused_parts, levoy_parts }
}

/// What it would take to reach case 3 (T3 < T2) from fitted `t2_ns`, `t3_ns`: the largest
/// cost, ns, of gradient + shading per visible fused sample at which the fused sample would be
/// cheaper than Levoy's, given the fused sample's other costs unchanged; `None` when even free
/// gradients and shading would not do it.
#[must_use]
pub fn case3_budget(t2_ns: f64, t3_ns: f64, fused: &OpsPerSample, current_grad_shade_ns: f64) -> Option<f64> {
    let visible = fused.gradients.max(1e-12);
    let rest = t3_ns - visible * current_grad_shade_ns;
    let budget = (t2_ns - rest) / visible;
    (budget > 0.0).then_some(budget)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operations_per_sample_follow_the_counters() {
        let stats = RenderStats {
            samples: 100,
            samples_skipped: 90,
            samples_composited: 10,
            samples_gradient: 12,
            samples_shaded: 10,
            ..RenderStats::default()
        };
        let l = ops_per_sample(Pipeline::Levoy, &stats, false);
        assert!((l.lerps - (7.0 + 21.0 * 0.1)).abs() < 1e-12, "{l:?}");
        let f = ops_per_sample(Pipeline::Fused, &stats, true);
        assert!((f.lerps - (7.0 + 5.0 * 0.12)).abs() < 1e-12, "{f:?}");
        assert!((f.classifications - 1.12).abs() < 1e-12 && (f.shadings - 0.1).abs() < 1e-12);
        // Nothing skipped: the full counts, 28 and 12.
        let all = RenderStats { samples: 10, samples_composited: 10, samples_gradient: 10, ..RenderStats::default() };
        assert_eq!(ops_per_sample(Pipeline::Levoy, &all, false).lerps, 28.0);
        assert_eq!(ops_per_sample(Pipeline::Fused, &all, false).lerps, 12.0);
    }

    #[test]
    fn the_case_3_budget_is_where_the_fused_sample_drops_to_levoys() {
        let f = OpsPerSample {
            gathers: 8.0,
            lerps: 7.5,
            classifications: 1.0,
            gradients: 0.1,
            shadings: 0.1,
            composites: 0.1,
            paper_lerps: 15,
            full_lerps: 12,
        };
        // T3 = 24 = 14 + 0.1 * 100; T2 = 20: gradient + shading must fall to 60 ns.
        let b = case3_budget(20.0, 24.0, &f, 100.0).unwrap();
        assert!((b - 60.0).abs() < 1e-9, "{b}");
        assert_eq!(case3_budget(10.0, 24.0, &f, 100.0), None, "the rest alone (14 ns) is above T2");
    }
}
