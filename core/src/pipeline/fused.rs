//! The resample-first pipeline (Zuffo & Lopes, section 3): resample the original scalar volume,
//! classify the sample, and only when it is visible evaluate its gradient from the same eight
//! corners (eq. 6) and shade it. No intermediate volume.

use super::{Kernel, RaySegment, march_ray};
use crate::composite::Accum;
use crate::empty_space::EmptySpace;
use crate::reconstruction::Reconstruct;
use crate::sampling::Grid;
use crate::shading::Shader;
use crate::stats::RenderStats;
use crate::transfer::Lut;
use crate::volume::Voxel;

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

impl<T: Voxel, R: Reconstruct> Kernel for FusedKernel<'_, T, R> {
    #[inline]
    fn march(&self, ray: &RaySegment, stats: &mut RenderStats) -> Accum {
        let needs_grad = self.shader.enabled || self.lut.gradient_reference.is_some();
        let empty = self.empty.map(|e| (e, &self.grid.lattice));
        march_ray(ray, stats, empty, self.early_termination, |p, stats| {
            let (value, at) = R::value(&self.grid, p);
            let entry = self.lut.lookup(value);
            // Section 3.2: a transparent sample costs no gradient, no shading, no compositing.
            // With eq. 1 the gradient can only lower opacity, so the test is conservative.
            if entry.alpha <= self.skip_threshold {
                stats.samples_skipped += 1;
                return None;
            }
            if !needs_grad {
                return Some((entry.rgb * entry.alpha, entry.alpha));
            }
            let grad = self.grid.grad_to_world(R::grad(&self.grid, &at));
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
        })
    }
}
