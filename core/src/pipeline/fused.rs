//! The resample-first pipeline (Zuffo & Lopes, section 3): resample the original scalar volume,
//! classify the sample, and only when it is visible evaluate its gradient (eq. 6: from the same
//! eight corners; or another [`crate::reconstruction`]) and shade it. No intermediate volume.

use super::{Classified, Kernel, RaySegment, march_ray, march_ray_n};
use crate::batch::Cells4;
use crate::composite::Accum;
use crate::empty_space::EmptySpace;
use crate::reconstruction::{Reconstruct, TrilinearValued};
use crate::sampling::Grid;
use crate::shading::Shader;
use crate::stats::RenderStats;
use crate::transfer::{Lut, LutEntry};
use crate::volume::Voxel;
use crate::wide::CellsN;
use glam::Vec3;

#[derive(Debug)]
pub(crate) struct FusedKernel<'a, T, R> {
    pub grid: Grid<'a, T>,
    pub reconstruction: std::marker::PhantomData<R>,
    pub lut: &'a Lut,
    pub shader: &'a Shader,
    pub skip_threshold: f32,
    pub early_termination: f32,
    pub empty: Option<&'a EmptySpace>,
}

impl<T: Voxel, R: Reconstruct> FusedKernel<'_, T, R> {
    /// Everything after resampling, for a sample whose table entry is `entry`: section 3.2's
    /// skip, then (for a visible sample only) the gradient `grad()` in value units per voxel,
    /// eq. 1 and shading.
    #[inline(always)]
    fn classify(&self, entry: &LutEntry, grad: impl FnOnce() -> Vec3, stats: &mut RenderStats) -> Classified {
        // Section 3.2: a transparent sample costs no gradient, no shading, no compositing.
        // With eq. 1 the gradient can only lower opacity, so the test is conservative.
        if entry.alpha <= self.skip_threshold {
            stats.samples_skipped += 1;
            return None;
        }
        if !(self.shader.enabled || self.lut.gradient_reference.is_some()) {
            return Some((entry.rgb * entry.alpha, entry.alpha));
        }
        let grad = self.grid.grad_to_world(grad());
        stats.samples_gradient += 1;
        let alpha = self.lut.alpha_with_gradient(entry, grad.length_squared());
        if alpha <= self.skip_threshold {
            stats.samples_skipped += 1;
            return None;
        }
        let rgb = if self.shader.enabled {
            stats.samples_shaded += 1;
            self.shader.shade(entry.rgb, grad)
        } else {
            entry.rgb
        };
        Some((rgb * alpha, alpha))
    }

    #[inline(always)]
    fn sample(&self, p: Vec3, stats: &mut RenderStats) -> Classified {
        let (value, at) = R::value(&self.grid, p);
        self.classify(self.lut.lookup(value), || R::grad(&self.grid, &at), stats)
    }
}

impl<T: Voxel, R: Reconstruct> Kernel for FusedKernel<'_, T, R> {
    #[inline(always)]
    fn march<const N: usize>(&self, ray: &RaySegment, stats: &mut RenderStats) -> Accum {
        let empty = self.empty.map(|e| (e, &self.grid.lattice));
        march_ray(ray, stats, empty, self.early_termination, |p, stats| self.sample(p, stats))
    }
}

/// The fused pipeline four samples at a time ([`crate::batch`]), for any reconstruction: the
/// method's [`Reconstruct::value4`] and the table index on four lanes, then section 3.2, the
/// gradient and shading per visible lane. Images and counters equal [`FusedKernel`]'s.
#[derive(Debug)]
pub(crate) struct FusedKernel4<'a, T, R>(pub FusedKernel<'a, T, R>);

impl<T: Voxel, R: Reconstruct> Kernel for FusedKernel4<'_, T, R> {
    /// Four lanes on every path (the cubics' 64 taps weigh on `Vec4`s), compiled for the path.
    #[inline(always)]
    fn march<const N: usize>(&self, ray: &RaySegment, stats: &mut RenderStats) -> Accum {
        let k = &self.0;
        let empty = k.empty.map(|e| (e, &k.grid.lattice));
        march_ray_n::<4, _>(
            ray,
            stats,
            empty,
            k.early_termination,
            |p, stats| k.sample(p, stats),
            |i| {
                let (values, at) = R::value4(&k.grid, ray, i);
                (k.lut.index4(values), at)
            },
            |(index, at), lane, stats| k.classify(k.lut.entry(index[lane]), || R::grad(&k.grid, &at[lane]), stats),
        )
    }
}

/// [`FusedKernel4`] for the trilinear-valued methods (eq. 6, interpolated central differences):
/// position, cell, the 7 trilinear lerps and the table index on `N` lanes ([`Cells4`] for four,
/// [`CellsN`] for the wider paths); the gradient per visible lane from the same corners. Images
/// and counters equal [`FusedKernel`]'s.
#[derive(Debug)]
pub(crate) struct FusedCells4<'a, T, R> {
    pub kernel: FusedKernel<'a, T, R>,
    /// The volume's linear indices fit the wide path's `u32` lanes ([`crate::wide::fits`]).
    pub wide: bool,
}

impl<T: Voxel, R: TrilinearValued> Kernel for FusedCells4<'_, T, R> {
    #[inline(always)]
    fn march<const N: usize>(&self, ray: &RaySegment, stats: &mut RenderStats) -> Accum {
        let k = &self.kernel;
        let empty = k.empty.map(|e| (e, &k.grid.lattice));
        if N > 4 && self.wide {
            return march_ray_n::<N, _>(
                ray,
                stats,
                empty,
                k.early_termination,
                |p, stats| k.sample(p, stats),
                |i| {
                    let cells = CellsN::<N>::gather(k.grid.data, &k.grid.lattice, ray, i);
                    (k.lut.index_n(cells.value), cells)
                },
                |(index, cells), lane, stats| {
                    k.classify(
                        k.lut.entry(index[lane] as usize),
                        || {
                            let (at, cell, it) = cells.lane(lane);
                            R::grad_parts(&k.grid, &at, &cell, &it)
                        },
                        stats,
                    )
                },
            );
        }
        march_ray_n::<4, _>(
            ray,
            stats,
            empty,
            k.early_termination,
            |p, stats| k.sample(p, stats),
            |i| {
                let cells = Cells4::gather(k.grid.data, &k.grid.lattice, ray, i);
                (k.lut.index4(cells.value), cells)
            },
            |(index, cells), lane, stats| {
                k.classify(k.lut.entry(index[lane]), || R::grad_lane(&k.grid, cells, lane), stats)
            },
        )
    }
}
