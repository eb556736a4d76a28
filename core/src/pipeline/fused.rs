//! The resample-first pipeline (Zuffo & Lopes, section 3): resample the original scalar volume,
//! classify the sample, and only when it is visible evaluate its gradient (eq. 6: from the same
//! eight corners; or another [`crate::reconstruction`]) and shade it. No intermediate volume.

use super::{Classified, Kernel, RaySegment, march_ray, march_ray_n};
use crate::batch::Cells4;
use crate::composite::Accum;
use crate::empty_space::EmptySpace;
use crate::lanes::{Mask, any, mask};
use crate::leap::{Entry, Leaps};
use crate::reconstruction::{Reconstruct, TrilinearValued};
use crate::sampling::Grid;
use crate::shading::Shader;
use crate::stats::RenderStats;
use crate::transfer::{Lut, LutEntry};
use crate::volume::Voxel;
use crate::wide::{CellsN, F32s};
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
    /// Section 3.2's test: an opacity at or below the skip threshold is skipped (its negation
    /// is visibility, whatever the value).
    #[inline(always)]
    fn transparent(&self, alpha: f32) -> bool {
        alpha <= self.skip_threshold
    }

    /// Everything after resampling, for a sample whose table entry is `entry`: section 3.2's
    /// skip, then (for a visible sample only) the gradient `grad()` in value units per voxel,
    /// eq. 1 and shading.
    #[inline(always)]
    fn classify(&self, entry: &LutEntry, grad: impl FnOnce() -> Vec3, stats: &mut RenderStats) -> Classified {
        // Section 3.2: a transparent sample costs no gradient, no shading, no compositing.
        // With eq. 1 the gradient can only lower opacity, so the test is conservative.
        if self.transparent(entry.alpha) {
            stats.samples_skipped += 1;
            return None;
        }
        if !self.needs_gradient() {
            return Some((entry.rgb * entry.alpha, entry.alpha));
        }
        let grad = self.grid.grad_to_world(grad());
        self.lit(
            entry,
            grad.length_squared(),
            #[inline(always)]
            || self.shader.shade(entry.rgb, grad),
            stats,
        )
    }

    /// Whether a visible sample needs its gradient (for shading or eq. 1).
    #[inline(always)]
    fn needs_gradient(&self) -> bool {
        self.shader.enabled || self.lut.gradient_reference.is_some()
    }

    /// A visible sample from its squared world gradient `g2` on: eq. 1, the second skip test,
    /// and its shaded colour `shade()` (called only when shading is on and the sample stays
    /// visible), premultiplied.
    #[inline(always)]
    fn lit(&self, entry: &LutEntry, g2: f32, shade: impl FnOnce() -> Vec3, stats: &mut RenderStats) -> Classified {
        stats.samples_gradient += 1;
        let alpha = self.lut.alpha_with_gradient(entry, g2);
        if self.transparent(alpha) {
            stats.samples_skipped += 1;
            return None;
        }
        let rgb = if self.shader.enabled {
            stats.samples_shaded += 1;
            shade()
        } else {
            entry.rgb
        };
        Some((rgb * alpha, alpha))
    }

    /// The mask of the lanes whose table entries (`index`) pass section 3.2's first test.
    #[inline(always)]
    fn visible_lanes<const N: usize>(&self, index: &[u32; N]) -> Mask<N> {
        let mut alpha = [0.0; N];
        for (a, &i) in alpha.iter_mut().zip(index) {
            *a = self.lut.entry(i as usize).alpha;
        }
        mask(|l| !self.transparent(alpha[l]))
    }

    /// The gradients and shaded colours of a batch's lanes at once, before the lanes are taken
    /// one by one ([`FusedKernel::finish_lane`]): `None` when no lane needs a gradient.
    /// `visible` holds the lanes that pass section 3.2's test (at least one); `grad(needed)`
    /// gives the gradients (value units per voxel) of at least those lanes.
    ///
    /// All lanes are shaded however few are visible: keeping the cells for a lane-by-lane
    /// finish of sparse batches costs more than it saves (docs/decisions.md, "The shaded finish
    /// on lanes").
    #[inline(always)]
    fn lit_lanes<const N: usize>(
        &self,
        index: &[u32; N],
        visible: Mask<N>,
        grad: impl FnOnce(&[bool; N]) -> [F32s<N>; 3],
    ) -> Option<LitLanes<N>> {
        if !self.needs_gradient() {
            return None;
        }
        let needed = visible.map(|m| m != 0);
        let mut rgb = [F32s::splat(0.0); 3];
        for (lane, &i) in index.iter().enumerate() {
            for (c, v) in rgb.iter_mut().zip(self.lut.entry(i as usize).rgb.to_array()) {
                c.0[lane] = v;
            }
        }
        let g = self.grid.grad_to_world_n(grad(&needed));
        let g2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
        let rgb = if self.shader.enabled { self.shader.shade_n(&rgb, &g, g2, &needed) } else { rgb };
        Some(LitLanes { rgb, g2 })
    }

    /// Whether the table entries `index` of four lanes all fail section 3.2's first test (the
    /// four-lane batches' `None`, [`super::march_ray_n`]).
    #[inline(always)]
    fn all_transparent4(&self, index: &[usize; 4]) -> bool {
        index.iter().all(|&i| self.transparent(self.lut.entry(i).alpha))
    }

    /// Lane `lane` of a batch whose lanes `lit` finished ([`FusedKernel::lit_lanes`]): the same
    /// result and counters as [`FusedKernel::classify`] of that sample.
    #[inline(always)]
    fn finish_lane<const N: usize>(
        &self,
        entry: &LutEntry,
        lit: Option<&LitLanes<N>>,
        lane: usize,
        stats: &mut RenderStats,
    ) -> Classified {
        if self.transparent(entry.alpha) {
            stats.samples_skipped += 1;
            return None;
        }
        // `None` with a visible lane: no gradient needed.
        let Some(lit) = lit else { return Some((entry.rgb * entry.alpha, entry.alpha)) };
        self.lit(
            entry,
            lit.g2.0[lane],
            #[inline(always)]
            || F32s::lane3(&lit.rgb, lane),
            stats,
        )
    }

    #[inline(always)]
    fn sample(&self, p: Vec3, stats: &mut RenderStats) -> Classified {
        let (value, at) = R::value(&self.grid, p);
        self.classify(
            self.lut.lookup(value),
            #[inline(always)]
            || R::grad(&self.grid, &at),
            stats,
        )
    }
}

impl<T: Voxel, R: Reconstruct> Kernel for FusedKernel<'_, T, R> {
    fn leaps(&self) -> Option<(&EmptySpace, &crate::sampling::Lattice)> {
        self.empty.map(|es| (es, &self.grid.lattice))
    }

    #[inline(always)]
    fn march<const N: usize>(&self, ray: &RaySegment, from: Entry, stats: &mut RenderStats) -> Accum {
        let empty = self.empty.map(|es| Leaps { es, lattice: &self.grid.lattice, from });
        march_ray(ray, stats, empty, self.early_termination, |p, stats| self.sample(p, stats))
    }
}

impl<T: Voxel, R: TrilinearValued> FusedKernel<'_, T, R> {
    /// A batch of the trilinear-valued methods from its table indices on: `None` when no lane
    /// passes section 3.2's first test, else the indices and the batch's gradients and shading
    /// ([`FusedKernel::lit_lanes`]) from the cells `cells()` gives (asked only then; a
    /// reference where the batch has them, a conversion in wasm).
    #[inline(always)]
    #[allow(clippy::type_complexity)] // the batch march_ray_n hands to finish_lane
    fn lit_batch<const N: usize, C: std::borrow::Borrow<CellsN<N>>>(
        &self,
        index: [u32; N],
        cells: impl FnOnce() -> C,
    ) -> Option<([u32; N], Option<LitLanes<N>>)> {
        let visible = self.visible_lanes(&index);
        if !any(visible) {
            return None;
        }
        let cells = cells();
        let lit = self.lit_lanes(&index, visible, |needed| R::grad_n(&self.grid, cells.borrow(), needed));
        Some((index, lit))
    }

    /// [`march_ray_n`] of `M` lanes whose batches `classify` gives as [`FusedKernel::lit_batch`]
    /// does, finished lane by lane ([`FusedKernel::finish_lane`]).
    #[inline(always)]
    fn march_lit<const M: usize>(
        &self,
        ray: &RaySegment,
        stats: &mut RenderStats,
        empty: Option<Leaps<'_>>,
        classify: impl FnMut(u32) -> Option<([u32; M], Option<LitLanes<M>>)>,
    ) -> Accum {
        march_ray_n::<M, true, _>(
            ray,
            stats,
            empty,
            self.early_termination,
            |p, stats| self.sample(p, stats),
            classify,
            |(index, lit), lane, stats| {
                self.finish_lane(self.lut.entry(index[lane] as usize), lit.as_ref(), lane, stats)
            },
        )
    }
}

/// Whether the four-lane path ([`voxcast_simd::Path::Baseline`]) takes the `N`-lane cells
/// ([`CellsN`]) for everything rather than [`Cells4`] (glam's `Vec4`) to locate and
/// interpolate: everywhere but wasm32, though only x86-64 was measured (the images are the same
/// either way). On x86-64's SSE2 the `N`-lane cells are the cheaper. In wasm (V8, simd128) a
/// transparent sample costs less on [`Cells4`] and a shaded one less on lanes, so wasm locates
/// and interpolates on [`Cells4`] and shades a batch's visible lanes on [`CellsN`]
/// ([`CellsN::from_cells4`]). The measurements (`scripts/wasm-bench.sh 3 ceiling`) are in
/// docs/decisions.md, "The shaded finish on lanes".
const FOUR_AS_N: bool = !cfg!(target_arch = "wasm32");

/// A batch's visible lanes, finished together ([`FusedKernel::lit_lanes`]): the shaded colours
/// (the table's colours when shading is off) and the squared world gradients, one lane a sample.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LitLanes<const N: usize> {
    rgb: [F32s<N>; 3],
    g2: F32s<N>,
}

/// The fused pipeline four samples at a time ([`crate::batch`]), for any reconstruction: the
/// method's [`Reconstruct::value4`] and the table index on four lanes, then section 3.2, the
/// gradient and shading per visible lane. Images and counters equal [`FusedKernel`]'s.
#[derive(Debug)]
pub(crate) struct FusedKernel4<'a, T, R>(pub FusedKernel<'a, T, R>);

impl<T: Voxel, R: Reconstruct> Kernel for FusedKernel4<'_, T, R> {
    /// No packets for the cubics: with them the prefiltered B-spline measured slower for the
    /// same instructions (not explained) and Catmull–Rom gained little (docs/decisions.md,
    /// "Coherent packets for the walk's first runs"). Their rays walk whole, as before packets.
    fn leaps(&self) -> Option<(&EmptySpace, &crate::sampling::Lattice)> {
        None
    }

    /// Four lanes on every path (the cubics' 64 taps weigh on `Vec4`s), compiled for the path.
    #[inline(always)]
    fn march<const N: usize>(&self, ray: &RaySegment, from: Entry, stats: &mut RenderStats) -> Accum {
        let k = &self.0;
        let empty = k.empty.map(|es| Leaps { es, lattice: &k.grid.lattice, from });
        // No partial batches: a cubic batch costs about four samples' work, so a half-empty one
        // costs more than its samples one at a time (measured on the accuracy study's
        // prefiltered B-spline frames; docs/decisions.md).
        march_ray_n::<4, false, _>(
            ray,
            stats,
            empty,
            k.early_termination,
            |p, stats| k.sample(p, stats),
            |i| {
                let (values, at) = R::value4(&k.grid, ray, i);
                let index = k.lut.index4(values);
                (!k.all_transparent4(&index)).then_some((index, at))
            },
            |(index, at), lane, stats| {
                k.classify(
                    k.lut.entry(index[lane]),
                    #[inline(always)]
                    || R::grad(&k.grid, &at[lane]),
                    stats,
                )
            },
        )
    }
}

/// [`FusedKernel4`] for the trilinear-valued methods (eq. 6, interpolated central differences):
/// position, cell, the 7 trilinear lerps and the table index on `N` lanes ([`CellsN`]; in wasm
/// on [`Cells4`], [`FOUR_AS_N`]), then the gradient and shading of a batch's lanes together
/// ([`FusedKernel::lit_lanes`]), from the same corners. Volumes too large for `u32` lanes
/// ([`crate::wide::fits`]) take [`Cells4`] and shade lane by lane. Images and counters equal
/// [`FusedKernel`]'s.
#[derive(Debug)]
pub(crate) struct FusedCells4<'a, T, R> {
    pub kernel: FusedKernel<'a, T, R>,
    /// The volume's linear indices fit the wide path's `u32` lanes ([`crate::wide::fits`]).
    pub wide: bool,
}

impl<T: Voxel, R: TrilinearValued> Kernel for FusedCells4<'_, T, R> {
    fn leaps(&self) -> Option<(&EmptySpace, &crate::sampling::Lattice)> {
        self.kernel.leaps()
    }

    #[inline(always)]
    fn march<const N: usize>(&self, ray: &RaySegment, from: Entry, stats: &mut RenderStats) -> Accum {
        let k = &self.kernel;
        let empty = k.empty.map(|es| Leaps { es, lattice: &k.grid.lattice, from });
        if self.wide && (N > 4 || FOUR_AS_N) {
            return k.march_lit::<N>(ray, stats, empty, |i| {
                let cells = CellsN::<N>::gather(k.grid.data, &k.grid.lattice, ray, i);
                k.lit_batch(
                    k.lut.index_n(cells.value),
                    #[inline(always)]
                    || &cells,
                )
            });
        }
        if self.wide {
            // wasm's four lanes (FOUR_AS_N): located and interpolated on `Vec4`s, the visible
            // batches' gradients and shading on lanes.
            return k.march_lit::<4>(ray, stats, empty, |i| {
                let cells = Cells4::gather(k.grid.data, &k.grid.lattice, ray, i);
                let mut index = [0u32; 4];
                for (to, &from) in index.iter_mut().zip(&k.lut.index4(cells.value)) {
                    *to = from as u32;
                }
                k.lit_batch(
                    index,
                    #[inline(always)]
                    || CellsN::from_cells4(&cells),
                )
            });
        }
        march_ray_n::<4, true, _>(
            ray,
            stats,
            empty,
            k.early_termination,
            |p, stats| k.sample(p, stats),
            |i| {
                let cells = Cells4::gather(k.grid.data, &k.grid.lattice, ray, i);
                let index = k.lut.index4(cells.value);
                (!k.all_transparent4(&index)).then_some((index, cells))
            },
            |(index, cells), lane, stats| {
                k.classify(
                    k.lut.entry(index[lane]),
                    #[inline(always)]
                    || R::grad_lane(&k.grid, cells, lane),
                    stats,
                )
            },
        )
    }
}
