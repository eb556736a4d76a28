//! Helpers shared by the test modules.

use voxcast_core::{OrbitCamera, Projection, Volume, VoxelData};

/// A small deterministic generator (xorshift64*), so every run draws the same points.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.max(1))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
}

/// A volume of constant value.
pub fn constant_volume(dims: [usize; 3], spacing: [f32; 3], value: f32) -> Volume {
    Volume::new(dims, spacing, VoxelData::F32(vec![value; dims[0] * dims[1] * dims[2]])).unwrap()
}

/// An orthographic camera looking down `-x` (azimuth 0, elevation 0): image right is `+y`,
/// image up is `+z`.
pub fn ortho_along_x() -> OrbitCamera {
    OrbitCamera { azimuth_deg: 0.0, elevation_deg: 0.0, projection: Projection::Orthographic, ..OrbitCamera::default() }
}
