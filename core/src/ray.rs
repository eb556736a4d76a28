//! A ray clipped to the volume, as the sample loops, the lanes and the macrocell walk take it:
//! below all of them ([`crate::pipeline::RaySetup::segment`] makes it).

use glam::Vec3;

/// One ray clipped to the volume: first sample position and per-sample increment (voxel space)
/// and the sample count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RaySegment {
    pub start: Vec3,
    pub delta: Vec3,
    pub samples: u32,
}
