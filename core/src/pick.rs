//! Picking: the point of the volume a pixel of a frame shows, for a click on the 3D view to place
//! the slices (and a measurement) there.
//!
//! The pixel's ray is the frame's own ([`crate::pipeline::RaySetup::segment`]: the same view,
//! step, crop and clip plane), sampled front to back with the trilinear value. By the frame's
//! mode: compositing hits at the first sample at which the accumulated opacity (the frame's
//! table with its opacity correction) reaches [`HIT_SHARE`] of the opacity the whole ray
//! composites (up to its early termination): the depth at which half of what the pixel shows is
//! in front, which is the surface of an opaque material and the middle of a translucent one, so
//! a faint layer in front is gone through (gradient opacity and shading do not move it). A pixel
//! whose ray composites less than one 8-bit level of opacity shows nothing. The isosurface at its first sample at or above the iso value; the maximum intensity
//! projection at the ray's largest value (its first sample of it). The minimum and average
//! projections show no one point: no hit.

use crate::RenderMode;
use crate::render::Prepared;
use crate::sampling::Grid;
use crate::volume::{Voxel, VoxelData};
use glam::Vec3;

/// The share of a ray's composited opacity in front of its hit (module docs).
pub const HIT_SHARE: f32 = 0.5;

/// Less opacity than this on the whole ray shows nothing (under one 8-bit level).
pub const MIN_OPACITY: f32 = 1.0 / 255.0;

/// Where a pixel's ray reaches [`HIT_SHARE`] of its opacity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Voxel coordinates (voxel centres at whole numbers).
    pub voxel: Vec3,
    /// The same point in patient space (mm, LPS).
    pub patient: Vec3,
    /// The trilinear value there.
    pub value: f32,
}

/// The point pixel `(px, py)` of `frame` shows (module docs), `share` of its opacity in front
/// ([`HIT_SHARE`]), or `None` when its ray misses the volume or shows nothing.
#[must_use]
pub fn first_hit(frame: &Prepared<'_>, px: u32, py: u32, share: f32) -> Option<Hit> {
    if px >= frame.settings.width || py >= frame.settings.height {
        return None;
    }
    let volume = frame.volume;
    match volume.data() {
        VoxelData::U8(d) => march(frame, &Grid::new(volume, d), px, py, share),
        VoxelData::U16(d) => march(frame, &Grid::new(volume, d), px, py, share),
        VoxelData::F32(d) => march(frame, &Grid::new(volume, d), px, py, share),
    }
}

fn march<T: Voxel>(frame: &Prepared<'_>, grid: &Grid<'_, T>, px: u32, py: u32, share: f32) -> Option<Hit> {
    let seg = frame.rays.segment(px, py)?;
    let hit = |p: Vec3, value: f32| Some(Hit { voxel: p, patient: frame.volume.patient_from_voxel(p), value });
    let samples = (0..seg.samples).map(|i| {
        let p = seg.start + seg.delta * i as f32;
        (p, grid.trilinear(p))
    });
    match frame.settings.mode {
        RenderMode::Composite => {
            // The accumulated opacity after each sample, up to the frame's early termination.
            let mut transmittance = 1.0f32;
            let mut path = Vec::new();
            for (p, value) in samples {
                transmittance *= 1.0 - frame.lut.lookup(value).alpha;
                path.push((p, value, 1.0 - transmittance));
                if 1.0 - transmittance >= frame.settings.early_termination {
                    break;
                }
            }
            let total = path.last().map_or(0.0, |s| s.2);
            if total < MIN_OPACITY {
                return None;
            }
            path.into_iter().find(|s| s.2 >= share * total).and_then(|(p, v, _)| hit(p, v))
        }
        RenderMode::Isosurface => {
            let iso = frame.settings.iso_value;
            samples.into_iter().find(|&(_, v)| v >= iso).and_then(|(p, v)| hit(p, v))
        }
        RenderMode::Mip => {
            let best = samples.fold(None, |best: Option<(Vec3, f32)>, (p, v)| match best {
                Some((_, b)) if b >= v => best,
                _ => Some((p, v)),
            });
            best.and_then(|(p, v)| hit(p, v))
        }
        RenderMode::MinIp | RenderMode::Average => None,
    }
}
