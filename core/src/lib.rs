//! voxcast core: direct volume rendering by Levoy's pipeline and by the resample-first pipeline.
#![forbid(unsafe_code)]

mod volume;

pub use volume::{Voxel, VoxelData, VoxelType, Volume, VolumeError};
