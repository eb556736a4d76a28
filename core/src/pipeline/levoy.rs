//! Levoy's pipeline: classify and shade every voxel into an RGBO volume (central-difference
//! gradients, eq. 3; opacity optionally scaled by gradient magnitude, eq. 1), then resample R, G,
//! B and O trilinearly along rays (28 lerps) and composite.
//!
//! # Storage
//! Opacity-weighted (premultiplied) R, G, B and the opacity, the opacity already corrected for the
//! frame's step. Premultiplied colours interpolate without bleeding the colour of transparent
//! voxels into visible ones (Wittenbrink et al. 1998). Two precisions ([`RgboPrecision`]):
//! - `U8`: four bytes a voxel, as in the paper (64 MB for 256^3). Quantisation limits the smallest
//!   stored opacity to 1/255 and makes faint, premultiplied colours coarse: a translucent tissue
//!   with opacity 0.01 per step keeps only two or three levels per channel, visible as mottling.
//! - `F32`: sixteen bytes a voxel, no quantisation: the pipeline's own error, without storage's.

use super::{Classified, Kernel, RaySegment, march_ray, march_ray_n};
use crate::batch::{gather4, trilerp4};
use crate::composite::Accum;
use crate::empty_space::EmptySpace;
use crate::leap::{Entry, Leaps};
use crate::macrocell;
use crate::sampling::{Grid, Lattice, trilerp};
use crate::shading::Shader;
use crate::stats::RenderStats;
use crate::transfer::{Lut, TransferFunction};
use crate::volume::{Volume, Voxel, VoxelData};
use crate::wide::{F32s, trilerp_n};
use glam::Vec3;

/// Precision of the stored RGBO voxels (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum RgboPrecision {
    /// 4 x 8 bits, as in the paper.
    #[default]
    U8,
    /// 4 x 32-bit floats.
    F32,
}

impl RgboPrecision {
    pub const ALL: [Self; 2] = [Self::U8, Self::F32];

    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::U8 => "u8",
            Self::F32 => "f32",
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Bytes a voxel.
    #[must_use]
    pub const fn voxel_bytes(self) -> usize {
        match self {
            Self::U8 => 4,
            Self::F32 => 16,
        }
    }
}

/// A stored RGBO voxel type.
pub(crate) trait Texel: Copy + Default + Send + Sync + 'static {
    /// Multiplier from a stored channel to `[0, 1]`.
    const SCALE: f32;
    fn encode(rgba: [f32; 4]) -> Self;
    fn channel(self, ch: usize) -> f32;
}

impl Texel for [u8; 4] {
    const SCALE: f32 = 1.0 / 255.0;
    #[inline(always)]
    fn encode(rgba: [f32; 4]) -> Self {
        rgba.map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
    }
    #[inline(always)]
    fn channel(self, ch: usize) -> f32 {
        f32::from(self[ch])
    }
}

impl Texel for [f32; 4] {
    const SCALE: f32 = 1.0;
    #[inline(always)]
    fn encode(rgba: [f32; 4]) -> Self {
        rgba
    }
    #[inline(always)]
    fn channel(self, ch: usize) -> f32 {
        self[ch]
    }
}

/// RGBO voxels of either precision.
#[derive(Clone, Debug)]
pub(crate) enum RgboData {
    U8(Vec<[u8; 4]>),
    F32(Vec<[f32; 4]>),
}

/// Everything an RGBO volume depends on; a cached volume is reusable only for an equal key.
#[derive(Clone, Debug, PartialEq)]
pub struct RgboKey {
    pub precision: RgboPrecision,
    pub dims: [usize; 3],
    pub transfer: TransferFunction,
    pub shader: Shader,
    pub step_ratio: f32,
    pub skip_threshold: f32,
}

/// Levoy's intermediate volume of classified and shaded voxels.
#[derive(Clone, Debug)]
pub struct RgboVolume {
    pub key: RgboKey,
    pub(crate) lattice: Lattice,
    /// Premultiplied R, G, B and step-corrected opacity.
    pub(crate) voxels: RgboData,
    /// The volume's macrocell grid, and per macrocell the maximum of the stored opacity, for
    /// empty-space skipping.
    pub(crate) grid: crate::macrocell::MacroGrid,
    pub(crate) max_alpha: Vec<f32>,
    /// Voxels classified and shaded during the build.
    pub voxels_classified: u64,
    pub voxels_shaded: u64,
    /// T1 of the build, seconds by the caller's clock.
    pub build_seconds: f64,
}

impl RgboVolume {
    /// Bytes of RGBO storage: 4 or 16 a voxel.
    #[must_use]
    pub fn byte_size(&self) -> usize {
        let [x, y, z] = self.lattice.dims;
        x * y * z * self.key.precision.voxel_bytes()
    }

    /// The stored voxel `(i, j, k)`: premultiplied RGB and opacity in `[0, 1]`.
    #[must_use]
    pub fn voxel(&self, i: usize, j: usize, k: usize) -> [f32; 4] {
        let at = self.lattice.index(i, j, k);
        match &self.voxels {
            RgboData::U8(v) => v[at].map(|c| f32::from(c) / 255.0),
            RgboData::F32(v) => v[at],
        }
    }

    /// Classifies and shades every voxel of `volume` (T1). Voxels whose classified opacity is at
    /// or below `key.skip_threshold` are stored transparent without a gradient or shading
    /// (section 3.2, applied to both pipelines as in the paper). `parallel` spreads z-slices over
    /// rayon's pool; the result is identical either way.
    #[must_use]
    pub fn build(volume: &Volume, key: RgboKey, lut: &Lut, parallel: bool, clock: crate::Clock) -> Self {
        let started = clock();
        let lattice = Lattice::new(volume.dims());
        let (voxels, classified, shaded) = match key.precision {
            RgboPrecision::U8 => {
                let (v, c, s) = build_typed::<[u8; 4]>(volume, &key, lut, parallel);
                (RgboData::U8(v), c, s)
            }
            RgboPrecision::F32 => {
                let (v, c, s) = build_typed::<[f32; 4]>(volume, &key, lut, parallel);
                (RgboData::F32(v), c, s)
            }
        };
        let dims = volume.dims();
        let grid = macrocell::MacroGrid::of(dims);
        let max_alpha: Vec<f32> = match &voxels {
            RgboData::U8(v) => macrocell::ranges(dims, grid, 0, |i| f32::from(v[i][3]) / 255.0),
            RgboData::F32(v) => macrocell::ranges(dims, grid, 0, |i| v[i][3]),
        }
        .into_iter()
        .map(|r| r.1)
        .collect();
        Self {
            key,
            lattice,
            voxels,
            grid,
            max_alpha,
            voxels_classified: classified,
            voxels_shaded: shaded,
            build_seconds: clock() - started,
        }
    }
}

fn build_typed<X: Texel>(volume: &Volume, key: &RgboKey, lut: &Lut, parallel: bool) -> (Vec<X>, u64, u64) {
    let mut voxels = vec![X::default(); volume.voxel_count()];
    let needs_grad = key.shader.enabled || lut.gradient_reference.is_some();
    let slice = volume.dims()[0] * volume.dims()[1];
    let (classified, shaded) = match volume.data() {
        VoxelData::U8(d) => build_slices(&Grid::new(volume, d), key, lut, needs_grad, &mut voxels, slice, parallel),
        VoxelData::U16(d) => build_slices(&Grid::new(volume, d), key, lut, needs_grad, &mut voxels, slice, parallel),
        VoxelData::F32(d) => build_slices(&Grid::new(volume, d), key, lut, needs_grad, &mut voxels, slice, parallel),
    };
    (voxels, classified, shaded)
}

#[allow(clippy::too_many_arguments)]
fn build_slices<T: Voxel, X: Texel>(
    grid: &Grid<'_, T>,
    key: &RgboKey,
    lut: &Lut,
    needs_grad: bool,
    out: &mut [X],
    slice: usize,
    parallel: bool,
) -> (u64, u64) {
    let one = |(k, dst): (usize, &mut [X])| build_slice(grid, key, lut, needs_grad, k, dst);
    #[cfg(all(feature = "parallel", not(target_arch = "wasm32")))]
    if parallel {
        use rayon::prelude::*;
        return out.par_chunks_mut(slice).enumerate().map(one).reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    }
    let _ = parallel;
    out.chunks_mut(slice).enumerate().map(one).fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
}

fn build_slice<T: Voxel, X: Texel>(
    grid: &Grid<'_, T>,
    key: &RgboKey,
    lut: &Lut,
    needs_grad: bool,
    k: usize,
    dst: &mut [X],
) -> (u64, u64) {
    let [nx, ny, _] = grid.lattice.dims;
    let mut shaded = 0;
    for j in 0..ny {
        for i in 0..nx {
            let entry = lut.lookup(grid.data[grid.lattice.index(i, j, k)].to_f32());
            if entry.alpha <= key.skip_threshold {
                continue;
            }
            let (rgb, alpha) = if needs_grad {
                let grad = grid.grad_to_world(grid.central_difference(i, j, k));
                let alpha = lut.alpha_with_gradient(entry, grad.length_squared());
                if key.shader.enabled {
                    shaded += 1;
                    (key.shader.shade(entry.rgb, grad), alpha)
                } else {
                    (entry.rgb, alpha)
                }
            } else {
                (entry.rgb, entry.alpha)
            };
            let c = rgb * alpha;
            dst[i + nx * j] = X::encode([c.x, c.y, c.z, alpha]);
        }
    }
    ((nx * ny) as u64, shaded)
}

#[derive(Debug)]
pub(crate) struct LevoyKernel<'a, X> {
    pub voxels: &'a [X],
    pub lattice: Lattice,
    pub skip_threshold: f32,
    pub early_termination: f32,
    pub empty: Option<&'a EmptySpace>,
    /// Four samples at a time ([`crate::batch`]), or `N` on the wider paths
    /// ([`crate::wide`]); the image and counters are the same.
    pub simd: bool,
    /// The volume's linear indices fit the wide path's `u32` lanes ([`crate::wide::fits`]).
    pub wide: bool,
}

impl<X: Texel> LevoyKernel<'_, X> {
    /// Premultiplied colour of a sample from its corners, once its opacity is known visible.
    #[inline(always)]
    fn colour(corners: &[X; 8], f: Vec3) -> Vec3 {
        // Loops, not `array::map`: in wasm the map was compiled as a function of its own, a
        // call per visible sample.
        let mut rgb = [[0.0; 8]; 3];
        for (i, c) in corners.iter().enumerate() {
            for (ch, v) in rgb.iter_mut().enumerate() {
                v[i] = c.channel(ch);
            }
        }
        Vec3::new(trilerp(&rgb[0], f) * X::SCALE, trilerp(&rgb[1], f) * X::SCALE, trilerp(&rgb[2], f) * X::SCALE)
    }

    /// Section 3.2's test on a resampled opacity: at or below the skip threshold it is skipped.
    #[inline(always)]
    fn transparent(&self, alpha: f32) -> bool {
        alpha <= self.skip_threshold
    }

    #[inline(always)]
    fn sample(&self, p: Vec3, stats: &mut RenderStats) -> Classified {
        let at = self.lattice.locate(p);
        // Loops, not `array::map`: the map was compiled as a function of its own (`try_map`)
        // once the ray set-up was inlined beside it.
        // Two loops, loads first: one loop of load and opacity took more instructions
        // (docs/decisions.md).
        let index = at.corners();
        let mut corners = [self.voxels[index[0]]; 8];
        let mut opacity = [0.0; 8];
        for c in 1..8 {
            corners[c] = self.voxels[index[c]];
        }
        for c in 0..8 {
            opacity[c] = corners[c].channel(3);
        }
        // Opacity first (7 lerps): a transparent sample skips the 21 colour lerps.
        let alpha = trilerp(&opacity, at.f) * X::SCALE;
        if self.transparent(alpha) {
            stats.samples_skipped += 1;
            return None;
        }
        Some((Self::colour(&corners, at.f), alpha))
    }
}

impl<X: Texel> Kernel for LevoyKernel<'_, X> {
    fn leaps(&self) -> Option<(&EmptySpace, &Lattice)> {
        self.empty.map(|es| (es, &self.lattice))
    }

    #[inline(always)]
    fn march<const N: usize>(&self, ray: &RaySegment, from: Entry, stats: &mut RenderStats) -> Accum {
        let empty = self.empty.map(|es| Leaps { es, lattice: &self.lattice, from });
        if !self.simd {
            return march_ray(ray, stats, empty, self.early_termination, |p, stats| self.sample(p, stats));
        }
        let finish = |at_f: Vec3, texels: &[X; 8], alpha: f32, stats: &mut RenderStats| {
            if self.transparent(alpha) {
                stats.samples_skipped += 1;
                return None;
            }
            Some((Self::colour(texels, at_f), alpha))
        };
        if N > 4 && self.wide {
            return march_ray_n::<N, true, _>(
                ray,
                stats,
                empty,
                self.early_termination,
                |p, stats| self.sample(p, stats),
                |k| {
                    // Opacity of N samples on N lanes; colour only for the visible ones.
                    let at = self.lattice.locate_n::<N>(ray, k);
                    let mut texels = [[X::default(); 8]; N];
                    // Inside already; the `min` with the last index of a slice known not to be
                    // empty spares a bounds check per load (as `gather_n`).
                    if let Some(last) = self.voxels.len().checked_sub(1) {
                        for (corner, index) in at.corners().iter().enumerate() {
                            for (lane, t) in texels.iter_mut().enumerate() {
                                t[corner] = self.voxels[(index[lane] as usize).min(last)];
                            }
                        }
                    }
                    let mut c = [F32s([0.0; N]); 8];
                    for (corner, lanes) in c.iter_mut().enumerate() {
                        for (lane, t) in texels.iter().enumerate() {
                            lanes.0[lane] = t[corner].channel(3);
                        }
                    }
                    let alpha = trilerp_n(&c, &at.f) * F32s::splat(X::SCALE);
                    (!alpha.0.iter().all(|&a| self.transparent(a))).then_some((at, texels, alpha))
                },
                |(at, texels, alpha), lane, stats| finish(at.f_lane(lane), &texels[lane], alpha.0[lane], stats),
            );
        }
        march_ray_n::<4, true, _>(
            ray,
            stats,
            empty,
            self.early_termination,
            |p, stats| self.sample(p, stats),
            |k| {
                // Opacity of four samples on four lanes; colour only for the visible ones.
                let at = self.lattice.locate4(ray, k);
                let mut texels = [[X::default(); 8]; 4];
                for (lane, corners) in texels.iter_mut().enumerate() {
                    for (texel, &i) in corners.iter_mut().zip(&at.corners(lane)) {
                        *texel = self.voxels[i];
                    }
                }
                let alpha = trilerp4(&gather4(|lane, corner| texels[lane][corner].channel(3)), &at.f) * X::SCALE;
                (!alpha.to_array().iter().all(|&a| self.transparent(a))).then_some((at, texels, alpha))
            },
            |(at, texels, alpha), lane, stats| finish(at.f_lane(lane), &texels[lane], alpha[lane], stats),
        )
    }
}
