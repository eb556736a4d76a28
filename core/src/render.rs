//! Frame rendering: settings, validation, tile scheduling and the output image.

use crate::camera::{CameraError, OrbitCamera};
use crate::clock::Clock;
use crate::composite::to_rgba8;
use crate::crop::{Crop, CropError, VoxelCrop};
use crate::empty_space::{ClassKey, EmptySpace, MinMax};
use crate::leap::{Entry, PACKET, first_leaps, fits_packet};
use crate::pipeline::fused::{FusedCells4, FusedKernel, FusedKernel4};
use crate::pipeline::levoy::{LevoyKernel, RgboData, RgboKey, RgboPrecision, RgboVolume};
use crate::pipeline::projection::{ModeBounds, ModeKernel, RenderMode, Window};
use crate::pipeline::{Kernel, Pipeline, RaySetup, span};
use crate::reconstruction::{MethodJob, Reconstruct, Reconstruction, TrilinearValued};
use crate::sampling::Grid;
use crate::shading::{Lighting, LightingError, Shader};
use crate::stats::RenderStats;
use crate::transfer::{Lut, TransferError, TransferFunction};
use crate::volume::{Volume, Voxel};
use glam::Vec3;
use voxcast_simd::Path as SimdPath;

/// Smallest and largest step, in voxels (the paper's SR).
pub const STEP_RANGE: (f32, f32) = (0.05, 4.0);
/// Largest image side the core renders.
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// Rows of one scheduling band; bands are rendered in 8-pixel-wide tiles for ray coherence.
const BAND_ROWS: u32 = 8;
/// A tile's columns: one packet of rays ([`crate::leap`]) a tile row.
const TILE_COLS: u32 = PACKET as u32;

/// Everything about a frame except the volume, transfer function and camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub pipeline: Pipeline,
    /// Distance between samples in voxels (of the smallest spacing), in [`STEP_RANGE`].
    pub step: f32,
    /// A ray stops once its opacity reaches this, in `[0, 1]`; 1 stops only at full opacity.
    pub early_termination: f32,
    /// Samples whose classified opacity is at or below this are skipped, in `[0, 1)`. The default
    /// 0 skips only exactly transparent samples, which changes no pixel.
    pub skip_threshold: f32,
    /// Straight RGBA behind the volume.
    pub background: [f32; 4],
    pub lighting: Lighting,
    /// Value and gradient reconstruction of the fused pipeline (Levoy's always uses central
    /// differences at voxels and trilinear RGBO resampling).
    pub reconstruction: Reconstruction,
    /// Offset each ray's first sample by a fixed pseudo-random fraction of a step (a hash of the
    /// pixel), trading wood-grain rings for fine noise; reproducible image for image.
    pub jitter: bool,
    /// Leap over macrocells that the transfer function makes fully transparent (exact: no pixel
    /// changes; see [`crate::empty_space`]).
    pub empty_space_skipping: bool,
    /// Storage of Levoy's RGBO volume (ignored by the fused pipeline).
    pub rgbo_precision: RgboPrecision,
    /// Evaluate four consecutive samples of a ray at a time on SIMD lanes ([`crate::batch`]):
    /// both pipelines, every reconstruction. The image and the counters are identical either
    /// way; off selects the scalar loop (kept, and tested against).
    pub simd: bool,
    /// The SIMD path of the batched sample loops (`simd: true`): `None` picks
    /// [`SimdPath::detect`]'s (AVX2 where the CPU has it, else the baseline SSE2 / simd128),
    /// `Some` forces one, AVX-512F included (an unsupported one is an error). The image and the counters are identical on every
    /// path (asserted); only the speed differs.
    pub simd_path: Option<SimdPath>,
    /// Spread tiles over rayon's pool (native builds with the `parallel` feature); the image and
    /// the counters are identical either way.
    pub parallel: bool,
    /// What the frame shows: compositing (the default), a projection or an isosurface
    /// ([`crate::pipeline::projection`]).
    pub mode: RenderMode,
    /// The isosurface mode's value, in the volume's value units (finite).
    pub iso_value: f32,
    /// Window/level of the projections, in value units; `None`: the volume's value range.
    pub window: Option<Window>,
    /// Crop box and clip plane ([`crate::crop`]); the default crops nothing.
    pub crop: Crop,
    /// Refinement pass ([`crate::passes`]): 0, the default, is the plain frame.
    pub pass: u32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            width: 512,
            height: 512,
            pipeline: Pipeline::Fused,
            step: 0.5,
            early_termination: 0.99,
            skip_threshold: 0.0,
            background: [0.0, 0.0, 0.0, 1.0],
            lighting: Lighting::default(),
            reconstruction: Reconstruction::default(),
            jitter: false,
            empty_space_skipping: true,
            rgbo_precision: RgboPrecision::U8,
            simd: true,
            simd_path: None,
            parallel: true,
            mode: RenderMode::Composite,
            iso_value: 0.0,
            window: None,
            crop: Crop::FULL,
            pass: 0,
        }
    }
}

/// Why a frame cannot be rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    #[error("{field} = {value} is outside [{min}, {max}]")]
    OutOfRange { field: &'static str, value: f64, min: f64, max: f64 },
    #[error("camera: {0}")]
    Camera(#[from] CameraError),
    #[error("transfer function: {0}")]
    Transfer(#[from] TransferError),
    #[error("lighting: {0}")]
    Lighting(#[from] LightingError),
    #[error("crop: {0}")]
    Crop(#[from] CropError),
    #[error("the RGBO volume given was built for other parameters")]
    RgboMismatch,
    /// The [`Interrupt`] said stop (deadline passed, client gone, shutdown).
    #[error("the render was cancelled")]
    Cancelled,
    /// [`RenderSettings::simd_path`] names a path this CPU does not have.
    #[error("simd_path = {0}: this CPU does not support it (supported: {1})")]
    SimdPathUnsupported(&'static str, String),
}

/// A caller's hook into the band loop ([`Prepared::with_interrupt`]): [`Gate::go_on`] is asked
/// before every tile of every band whether the frame should go on (`false` stops it and
/// [`Prepared::render`] answers [`RenderError::Cancelled`]); it may block, e.g. a scheduler lending
/// the CPU to another frame. [`Gate::band_done`] is told when a thread ends a band (its next call,
/// if any, starts another band). Neither changes a pixel of a frame that ends.
pub trait Gate: Sync {
    fn go_on(&self) -> bool;
    fn band_done(&self) {}
}

/// Any `Fn() -> bool` is a gate that only answers `go_on`.
impl<F: Fn() -> bool + Sync> Gate for F {
    fn go_on(&self) -> bool {
        self()
    }
}

/// The gate a frame consults.
#[derive(Clone, Copy)]
pub struct Interrupt<'a>(pub &'a dyn Gate);

impl std::fmt::Debug for Interrupt<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Interrupt")
    }
}

impl RenderSettings {
    pub fn validate(&self) -> Result<(), RenderError> {
        let range = |field, value: f64, min: f64, max: f64| {
            if (min..=max).contains(&value) { Ok(()) } else { Err(RenderError::OutOfRange { field, value, min, max }) }
        };
        range("width", f64::from(self.width), 1.0, f64::from(MAX_IMAGE_SIDE))?;
        range("height", f64::from(self.height), 1.0, f64::from(MAX_IMAGE_SIDE))?;
        range("step", f64::from(self.step), f64::from(STEP_RANGE.0), f64::from(STEP_RANGE.1))?;
        range("early_termination", f64::from(self.early_termination), 0.0, 1.0)?;
        range("skip_threshold", f64::from(self.skip_threshold), 0.0, f64::from(0.999f32))?;
        for (field, v) in
            ["background.r", "background.g", "background.b", "background.a"].into_iter().zip(self.background)
        {
            range(field, f64::from(v), 0.0, 1.0)?;
        }
        self.lighting.validate()?;
        if let Some(path) = self.simd_path.filter(|p| !p.supported()) {
            let names: Vec<&str> = SimdPath::available().into_iter().map(SimdPath::name).collect();
            return Err(RenderError::SimdPathUnsupported(path.name(), names.join(", ")));
        }
        self.crop.validate()?;
        if !self.iso_value.is_finite() {
            return Err(RenderError::OutOfRange {
                field: "iso",
                value: f64::from(self.iso_value),
                min: -3.4e38,
                max: 3.4e38,
            });
        }
        if let Some(w) = self.window {
            range("level", f64::from(w.level), -3.4e38, 3.4e38)?;
            range("window", f64::from(w.width), f64::from(f32::MIN_POSITIVE), 3.4e38)?;
        }
        Ok(())
    }
}

/// An RGBA8 image, rows top to bottom, straight alpha.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Image {
    /// The pixel at `(x, y)`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the image.
    #[must_use]
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        assert!(x < self.width && y < self.height, "pixel outside the image");
        let i = 4 * (y as usize * self.width as usize + x as usize);
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }

    /// Mean absolute difference per channel (0..255) over R, G, B and A, and the largest single
    /// channel difference.
    ///
    /// # Panics
    /// If the sizes differ.
    #[must_use]
    pub fn difference(&self, other: &Self) -> (f64, u8) {
        assert_eq!((self.width, self.height), (other.width, other.height), "image sizes differ");
        let (sum, max) = self.rgba.iter().zip(&other.rgba).fold((0u64, 0u8), |(s, m), (a, b)| {
            let d = a.abs_diff(*b);
            (s + u64::from(d), m.max(d))
        });
        (sum as f64 / self.rgba.len() as f64, max)
    }
}

/// A rendered frame.
#[derive(Clone, Debug)]
pub struct Frame {
    pub image: Image,
    pub stats: RenderStats,
}

/// A frame's inputs checked and resolved: view, lookup table, shader.
#[derive(Debug)]
pub struct Prepared<'a> {
    pub volume: &'a Volume,
    pub transfer: &'a TransferFunction,
    pub settings: RenderSettings,
    pub rays: RaySetup,
    pub lut: Lut,
    pub shader: Shader,
    /// The SIMD path the sample loops run on: [`RenderSettings::simd_path`], or
    /// [`SimdPath::detect`]'s; the baseline for the scalar loop (`simd: false`).
    pub simd_path: SimdPath,
    /// Checked per tile when set ([`Prepared::with_interrupt`]).
    pub interrupt: Option<Interrupt<'a>>,
    /// Set when the interrupt stopped a tile.
    stopped: std::sync::atomic::AtomicBool,
    /// A classification of macrocells kept from an earlier frame ([`Prepared::with_empty_space`]).
    classified: Option<Classified>,
}

/// A scalar classification of macrocells and its key ([`Prepared::classify`]).
pub type Classified = std::sync::Arc<(ClassKey, EmptySpace)>;

impl<'a> Prepared<'a> {
    /// Validates everything and resolves camera, table and lighting for one frame.
    pub fn new(
        volume: &'a Volume,
        transfer: &'a TransferFunction,
        camera: &OrbitCamera,
        settings: &RenderSettings,
    ) -> Result<Self, RenderError> {
        settings.validate()?;
        transfer.validate()?;
        let radius = volume.world_half_extent().length();
        let view = camera.view(radius, settings.width, settings.height)?;
        let range = volume.value_range();
        let min_spacing = volume.min_spacing();
        let lut = Lut::bake(transfer, range, settings.step, min_spacing);
        let rays = RaySetup::new(volume, view, settings.step, settings.jitter);
        // Gradients are taken along the volume's axes: light and view turn with the rays.
        let mut lighting = settings.lighting;
        if let crate::shading::Light::Directional(d) = lighting.light {
            lighting.light = crate::shading::Light::Directional(rays.to_volume_axes(d));
        }
        let shader = Shader::new(&lighting, rays.to_volume_axes(view.forward), range.1 - range.0, min_spacing);
        Ok(Self {
            volume,
            transfer,
            settings: *settings,
            rays: rays.with_crop(settings.crop.to_voxel(volume)).with_pass(settings.pass),
            lut,
            shader,
            simd_path: if settings.simd {
                settings.simd_path.unwrap_or_else(SimdPath::detect)
            } else {
                SimdPath::Baseline
            },
            interrupt: None,
            stopped: std::sync::atomic::AtomicBool::new(false),
            classified: None,
        })
    }

    /// The macrocell ranges this frame's reconstruction leaps by (the prefiltered B-spline's
    /// are its coefficients'), and whether they are the coefficients'.
    fn scalar_ranges(&self) -> (&'a MinMax, bool) {
        match self.settings.reconstruction {
            Reconstruction::CubicBSplinePrefiltered => (&self.volume.bspline().macrocells, true),
            _ => (self.volume.macrocells(), false),
        }
    }

    /// The key of this frame's classification of macrocells: `None` when it classifies none from
    /// the scalar field (leaping off, Levoy's pipeline, or a mode other than compositing).
    #[must_use]
    pub fn class_key(&self) -> Option<ClassKey> {
        let s = &self.settings;
        let scalar = s.empty_space_skipping && s.pipeline == Pipeline::Fused && s.mode == RenderMode::Composite;
        scalar.then(|| {
            let (minmax, coefficients) = self.scalar_ranges();
            ClassKey::new(minmax, coefficients, &self.lut, s.skip_threshold, s.reconstruction.value_bound())
        })
    }

    /// Classifies this frame's macrocells (as [`Prepared::render_rows`] does unless it was given
    /// a classification of the same key), for a caller to keep: `None` when it classifies none.
    #[must_use]
    pub fn classify(&self) -> Option<Classified> {
        self.class_key().map(|key| self.classify_under(key))
    }

    /// This frame's classification under `key` (its [`Prepared::class_key`]).
    pub(crate) fn classify_under(&self, key: ClassKey) -> Classified {
        let es = EmptySpace::classify_keyed(
            self.scalar_ranges().0,
            &self.lut,
            &key,
            self.settings.reconstruction.value_bound(),
        );
        std::sync::Arc::new((key, es))
    }

    /// This frame, leaping by `classified` when its key is this frame's (else it classifies
    /// anew, as without it): the image and counters are the same either way.
    #[must_use]
    pub fn with_empty_space(mut self, classified: Classified) -> Self {
        self.classified = Some(classified);
        self
    }

    /// This frame, asking `interrupt` before every tile whether to go on.
    #[must_use]
    pub fn with_interrupt(mut self, interrupt: Interrupt<'a>) -> Self {
        self.interrupt = Some(interrupt);
        self
    }

    /// The key an RGBO volume for this frame must have.
    #[must_use]
    pub fn rgbo_key(&self) -> RgboKey {
        RgboKey {
            precision: self.settings.rgbo_precision,
            dims: self.volume.dims(),
            transfer: self.transfer.clone(),
            shader: self.shader,
            step_ratio: self.settings.step,
            skip_threshold: self.settings.skip_threshold,
        }
    }

    /// Builds this frame's RGBO volume (T1), for Levoy's pipeline or a cache.
    #[must_use]
    pub fn build_rgbo(&self, clock: Clock) -> RgboVolume {
        RgboVolume::build(self.volume, self.rgbo_key(), &self.lut, self.settings.parallel, clock)
    }

    /// Renders the frame. Levoy's pipeline uses `rgbo` when given (it must match
    /// [`Prepared::rgbo_key`]) and otherwise builds one, paying T1 in this frame.
    pub fn render(&self, rgbo: Option<&RgboVolume>, clock: Clock) -> Result<Frame, RenderError> {
        self.render_rows(0, self.settings.height, rgbo, clock)
    }

    /// Renders only rows `y0 .. y1` of the frame (for callers that spread bands over workers):
    /// the image is `width x (y1 - y0)` and its pixels equal those rows of [`Prepared::render`]'s;
    /// the counters are those of these rows' rays (`pixels` counts the band's).
    pub fn render_rows(&self, y0: u32, y1: u32, rgbo: Option<&RgboVolume>, clock: Clock) -> Result<Frame, RenderError> {
        let s = &self.settings;
        if y1 > s.height || y0 >= y1 {
            return Err(RenderError::OutOfRange {
                field: "rows",
                value: f64::from(y1),
                min: f64::from(y0) + 1.0,
                max: f64::from(s.height),
            });
        }
        let mut stats = RenderStats { pixels: u64::from(s.width) * u64::from(y1 - y0), ..RenderStats::default() };
        let (image, ray_stats) = match s.pipeline {
            // Projections and the isosurface resample the scalar field whatever the pipeline.
            _ if s.mode != RenderMode::Composite => {
                let started = clock();
                let out = self.cast_mode(y0, y1);
                stats.render_seconds = clock() - started;
                out
            }
            Pipeline::Fused => {
                let started = clock();
                // Every method leaps, within the value bound of what it reads; the prefiltered
                // B-spline reads its coefficients, so it leaps by their ranges.
                let own;
                let empty = match (self.class_key(), &self.classified) {
                    (Some(key), Some(kept)) if kept.0 == key => Some(&kept.1),
                    (Some(key), _) => {
                        own = self.classify_under(key);
                        Some(&own.1)
                    }
                    (None, _) => None,
                };
                let out = s.reconstruction.on_volume(self.volume, FusedRows { frame: self, empty, y0, y1 });
                stats.render_seconds = clock() - started;
                out
            }
            Pipeline::Levoy => {
                let built;
                let rgbo = match rgbo {
                    Some(r) if r.key == self.rgbo_key() => r,
                    Some(_) => return Err(RenderError::RgboMismatch),
                    None => {
                        built = self.build_rgbo(clock);
                        stats.rgbo_built = true;
                        stats.rgbo_build_seconds = built.build_seconds;
                        stats.voxels_classified = built.voxels_classified;
                        stats.voxels_shaded = built.voxels_shaded;
                        &built
                    }
                };
                stats.intermediate_bytes = rgbo.byte_size() as u64;
                let (skip_threshold, early_termination, simd) = (s.skip_threshold, s.early_termination, s.simd);
                let lattice = rgbo.lattice;
                let wide = crate::wide::fits(&lattice);
                let es = s
                    .empty_space_skipping
                    .then(|| EmptySpace::from_max_alpha(rgbo.grid, &rgbo.max_alpha, skip_threshold));
                let empty = es.as_ref();
                let started = clock();
                let out = match &rgbo.voxels {
                    RgboData::U8(voxels) => self.cast(
                        &LevoyKernel { voxels, lattice, skip_threshold, early_termination, empty, simd, wide },
                        y0,
                        y1,
                    ),
                    RgboData::F32(voxels) => self.cast(
                        &LevoyKernel { voxels, lattice, skip_threshold, early_termination, empty, simd, wide },
                        y0,
                        y1,
                    ),
                };
                stats.render_seconds = clock() - started;
                out
            }
        };
        if self.stopped.load(std::sync::atomic::Ordering::Relaxed) {
            return Err(RenderError::Cancelled);
        }
        stats.add_rays(&ray_stats);
        Ok(Frame { image, stats })
    }

    /// Rows `y0 .. y1` of a frame in a mode other than compositing, monomorphised for the voxel
    /// type and the reconstruction ([`ModeRows`]).
    fn cast_mode(&self, y0: u32, y1: u32) -> (Image, RenderStats) {
        let s = &self.settings;
        let volume = self.volume;
        let bound = s.reconstruction.value_bound();
        let (minmax, _) = self.scalar_ranges();
        let raw = if bound.apron { &minmax.range_apron } else { &minmax.range };
        let (vmin, vmax) = volume.value_range();
        let exact_constants = !bound.apron || vmin == 0.0;
        let shown = (s.mode == RenderMode::MinIp).then_some((&self.lut, s.skip_threshold));
        let bounds = ModeBounds::new(minmax.grid, raw, bound.overshoot, exact_constants, vmin, shown);
        let ctx = ModeContext {
            bounds: &bounds,
            window: s.window.unwrap_or_else(|| Window::spanning(vmin, vmax)),
            vmin,
            iso_rgb: self.lut.lookup(s.iso_value).rgb,
            faces: self.rays.crop.unwrap_or_else(|| VoxelCrop::domain(volume)),
        };
        s.reconstruction.on_volume(volume, ModeRows { frame: self, ctx: &ctx, y0, y1 })
    }

    /// A reconstruction on the four-lane path (`simd`) or the scalar loop.
    fn cast_lanes<T: crate::Voxel, R: Reconstruct>(
        &self,
        grid: Grid<'a, T>,
        empty: Option<&EmptySpace>,
        y0: u32,
        y1: u32,
    ) -> (Image, RenderStats) {
        let kernel = self.fused::<T, R>(grid, empty);
        if self.settings.simd { self.cast(&FusedKernel4(kernel), y0, y1) } else { self.cast(&kernel, y0, y1) }
    }

    /// A trilinear-valued reconstruction on the four-lane cells (`simd`) or the scalar loop.
    fn cast_cells<T: crate::Voxel, R: TrilinearValued>(
        &self,
        grid: Grid<'a, T>,
        empty: Option<&EmptySpace>,
        y0: u32,
        y1: u32,
    ) -> (Image, RenderStats) {
        let wide = crate::wide::fits(&grid.lattice);
        let kernel = self.fused::<T, R>(grid, empty);
        if self.settings.simd { self.cast(&FusedCells4 { kernel, wide }, y0, y1) } else { self.cast(&kernel, y0, y1) }
    }

    fn fused<'k, T: crate::Voxel, R: Reconstruct>(
        &'k self,
        grid: Grid<'a, T>,
        empty: Option<&'k EmptySpace>,
    ) -> FusedKernel<'k, T, R> {
        let s = &self.settings;
        FusedKernel {
            grid,
            empty,
            reconstruction: std::marker::PhantomData,
            lut: &self.lut,
            shader: &self.shader,
            skip_threshold: s.skip_threshold,
            early_termination: s.early_termination,
        }
    }

    /// Casts the rays of rows `y0 .. y1` with `kernel`, band by band (in parallel when asked and
    /// available).
    pub(crate) fn cast<K: Kernel>(&self, kernel: &K, y0: u32, y1: u32) -> (Image, RenderStats) {
        let (w, h) = (self.settings.width, y1 - y0);
        let mut rgba = vec![0u8; 4 * w as usize * h as usize];
        let band_bytes = 4 * w as usize * BAND_ROWS as usize;
        let one = |(b, dst): (usize, &mut [u8])| self.band(kernel, y0 + b as u32 * BAND_ROWS, dst);
        #[cfg(all(feature = "parallel", not(target_arch = "wasm32")))]
        let stats = if self.settings.parallel {
            use rayon::prelude::*;
            rgba.par_chunks_mut(band_bytes).enumerate().map(one).reduce(RenderStats::default, |mut a, b| {
                a.add_rays(&b);
                a
            })
        } else {
            sum_serial(rgba.chunks_mut(band_bytes).enumerate().map(one))
        };
        #[cfg(not(all(feature = "parallel", not(target_arch = "wasm32"))))]
        let stats = sum_serial(rgba.chunks_mut(band_bytes).enumerate().map(one));
        (Image { width: w, height: h, rgba }, stats)
    }

    /// Renders rows `y0 ..` of one band into `dst` on the frame's SIMD path: the one place that
    /// chooses it ([`voxcast_simd::dispatch`] compiles [`Prepared::band_on`] for each path).
    fn band<K: Kernel>(&self, kernel: &K, y0: u32, dst: &mut [u8]) -> RenderStats {
        voxcast_simd::dispatch(self.simd_path, Band { frame: self, kernel, y0, dst })
    }

    /// Renders rows `y0 ..` of one band into `dst`, in tiles of [`TILE_COLS`] columns, batches
    /// of up to `N` samples.
    #[inline(always)]
    fn band_on<K: Kernel, const N: usize>(&self, kernel: &K, y0: u32, dst: &mut [u8]) -> RenderStats {
        let w = self.settings.width;
        let rows = (dst.len() / (4 * w as usize)) as u32;
        let bg = self.settings.background;
        let miss = to_rgba8(crate::composite::Accum::default().over(bg));
        let mut stats = RenderStats::default();
        // Packets only on the batched paths: the scalar loop (`simd: false`) walks each ray on
        // its own, the plain walk the packets are checked against.
        let packets = kernel.leaps().filter(|(es, _)| self.settings.simd && fits_packet(es));
        for x0 in (0..w).step_by(TILE_COLS as usize) {
            if let Some(Interrupt(gate)) = self.interrupt {
                if self.stopped.load(std::sync::atomic::Ordering::Relaxed) || !gate.go_on() {
                    self.stopped.store(true, std::sync::atomic::Ordering::Relaxed);
                    gate.band_done();
                    return stats;
                }
            }
            let x1 = (x0 + TILE_COLS).min(w);
            for dy in 0..rows {
                // The tile row's rays, then (on the batched paths, with empty-space skipping)
                // their first leaps as one packet, then each ray's march from there.
                let mut rays = [None; PACKET];
                for (ray, x) in rays.iter_mut().zip(x0..x1) {
                    *ray = if N > 4 { self.rays.segment_in_line(x, y0 + dy) } else { self.rays.segment(x, y0 + dy) };
                }
                let from = match packets {
                    Some((es, lattice)) if rays.iter().any(Option::is_some) => first_leaps(es, lattice, &rays, span(N)),
                    _ => [Entry::default(); PACKET],
                };
                for ((ray, from), x) in rays.iter().zip(from).zip(x0..x1) {
                    let px = match ray {
                        Some(ray) => {
                            stats.rays += 1;
                            to_rgba8(kernel.march::<N>(ray, from, &mut stats).over(bg))
                        }
                        None => miss,
                    };
                    let i = 4 * (dy as usize * w as usize + x as usize);
                    dst[i..i + 4].copy_from_slice(&px);
                }
            }
        }
        if let Some(Interrupt(gate)) = self.interrupt {
            gate.band_done();
        }
        stats
    }
}

/// One band as a [`voxcast_simd::Job`].
struct Band<'f, 'a, 'k, 'd, K> {
    frame: &'f Prepared<'a>,
    kernel: &'k K,
    y0: u32,
    dst: &'d mut [u8],
}

impl<K: Kernel> voxcast_simd::Job for Band<'_, '_, '_, '_, K> {
    type Output = RenderStats;
    #[inline(always)]
    fn run<const N: usize>(self) -> RenderStats {
        self.frame.band_on::<K, N>(self.kernel, self.y0, self.dst)
    }
}

/// The fused pipeline's rows `y0 .. y1`, monomorphised for the voxel type and the
/// reconstruction ([`Reconstruction::on_volume`]).
struct FusedRows<'p, 'a> {
    frame: &'p Prepared<'a>,
    empty: Option<&'p EmptySpace>,
    y0: u32,
    y1: u32,
}

impl<'a> MethodJob<'a> for FusedRows<'_, 'a> {
    type Output = (Image, RenderStats);
    fn run<T: Voxel, R: Reconstruct>(self, grid: Grid<'a, T>) -> Self::Output {
        self.frame.cast_lanes::<T, R>(grid, self.empty, self.y0, self.y1)
    }
    fn run_trilinear<T: Voxel, R: TrilinearValued>(self, grid: Grid<'a, T>) -> Self::Output {
        self.frame.cast_cells::<T, R>(grid, self.empty, self.y0, self.y1)
    }
}

/// A mode's rows `y0 .. y1`, monomorphised for the voxel type and the reconstruction
/// ([`Reconstruction::on_volume`]).
struct ModeRows<'p, 'a> {
    frame: &'p Prepared<'a>,
    ctx: &'p ModeContext<'p>,
    y0: u32,
    y1: u32,
}

impl<'a> MethodJob<'a> for ModeRows<'_, 'a> {
    type Output = (Image, RenderStats);
    fn run<T: Voxel, R: Reconstruct>(self, grid: Grid<'a, T>) -> Self::Output {
        self.frame.cast(&self.ctx.kernel::<T, R>(self.frame, grid), self.y0, self.y1)
    }
}

/// What every mode kernel of a frame shares.
struct ModeContext<'a> {
    bounds: &'a ModeBounds,
    window: Window,
    vmin: f32,
    iso_rgb: Vec3,
    faces: VoxelCrop,
}

impl<'a> ModeContext<'a> {
    fn kernel<'k, T: Voxel, R: Reconstruct>(
        &'k self,
        prepared: &'k Prepared<'_>,
        grid: Grid<'k, T>,
    ) -> ModeKernel<'k, T, R> {
        let s = &prepared.settings;
        ModeKernel {
            grid,
            reconstruction: std::marker::PhantomData,
            mode: s.mode,
            bounds: self.bounds,
            leap: s.empty_space_skipping,
            simd: s.simd,
            window: self.window,
            vmin: self.vmin,
            iso: s.iso_value,
            iso_rgb: self.iso_rgb,
            lut: &prepared.lut,
            threshold: s.skip_threshold,
            shader: &prepared.shader,
            faces: self.faces,
        }
    }
}

fn sum_serial(bands: impl Iterator<Item = RenderStats>) -> RenderStats {
    bands.fold(RenderStats::default(), |mut a, b| {
        a.add_rays(&b);
        a
    })
}

/// Renders one frame with the system clock: validation, Levoy's RGBO build when that pipeline is
/// chosen (T1 reported separately), ray casting. See [`Prepared`] to reuse an RGBO volume.
pub fn render(
    volume: &Volume,
    transfer: &TransferFunction,
    camera: &OrbitCamera,
    settings: &RenderSettings,
) -> Result<Frame, RenderError> {
    Prepared::new(volume, transfer, camera, settings)?.render(None, crate::clock::system_clock)
}
