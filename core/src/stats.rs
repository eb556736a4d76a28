//! Exact counters of a frame's work: the inputs of the paper's analytical model (eq. 7 to 11).

/// What one frame did. Counts are exact and identical whatever the thread count; times come from
/// the caller's clock (zero where none is available, as on bare wasm32).
///
/// Invariants: `samples = samples_skipped + samples_composited`, and
/// `samples_shaded <= samples_composited`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct RenderStats {
    /// Pixels in the image.
    pub pixels: u64,
    /// Rays that met the volume's domain (a pixel whose ray misses gets the background).
    pub rays: u64,
    /// Rays stopped by early ray termination.
    pub rays_terminated: u64,
    /// Samples taken along rays (each resampled once).
    pub samples: u64,
    /// Sample positions leapt over in empty macrocells (not taken): with leaping,
    /// `samples + samples_leapt` is what the step and ray lengths imply.
    pub samples_leapt: u64,
    /// Samples whose classified opacity was at or below the skip threshold (section 3.2): no
    /// gradient, no shading, no compositing (Levoy: no R, G, B resampling).
    pub samples_skipped: u64,
    /// Samples added to their ray.
    pub samples_composited: u64,
    /// Samples at which a gradient was evaluated (fused pipeline only).
    pub samples_gradient: u64,
    /// Samples shaded (fused pipeline only; Levoy's shades voxels instead).
    pub samples_shaded: u64,
    /// Voxels classified while building the RGBO volume (Levoy only, and only when built).
    pub voxels_classified: u64,
    /// Voxels shaded while building the RGBO volume.
    pub voxels_shaded: u64,
    /// Bytes of intermediate data the frame used (the RGBO volume; 0 for the fused pipeline).
    pub intermediate_bytes: u64,
    /// True when this frame built its RGBO volume (paid T1); false when it reused a cached one
    /// or needs none.
    pub rgbo_built: bool,
    /// T1: seconds spent building the RGBO volume in this frame.
    pub rgbo_build_seconds: f64,
    /// Seconds spent casting rays (excluding T1).
    pub render_seconds: f64,
}

impl RenderStats {
    /// Adds the ray-casting counters of `other` (a tile's) to `self`.
    pub(crate) fn add_rays(&mut self, other: &Self) {
        self.rays += other.rays;
        self.rays_terminated += other.rays_terminated;
        self.samples += other.samples;
        self.samples_leapt += other.samples_leapt;
        self.samples_skipped += other.samples_skipped;
        self.samples_composited += other.samples_composited;
        self.samples_gradient += other.samples_gradient;
        self.samples_shaded += other.samples_shaded;
    }

    /// Samples per second of ray casting, or 0 without a clock.
    #[must_use]
    pub fn samples_per_second(&self) -> f64 {
        if self.render_seconds > 0.0 { self.samples as f64 / self.render_seconds } else { 0.0 }
    }

    /// T1 plus ray casting.
    #[must_use]
    pub fn total_seconds(&self) -> f64 {
        self.rgbo_build_seconds + self.render_seconds
    }
}
