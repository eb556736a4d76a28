//! Where a world point lands in an image: the inverse of [`View::ray`], for overlays (the slice
//! planes drawn over the 3D view) and for framing a volume (its default zoom).

use crate::camera::{Projection, View};
use glam::Vec3;

/// The image position of world point `p` in pixels (`x` right, `y` down, `(0, 0)` the top-left
/// corner of the image, pixel `(i, j)`'s centre at `(i + 0.5, j + 0.5)`), or `None` when `p` is
/// at or behind a perspective eye.
#[must_use]
pub fn screen_from_world(view: &View, p: Vec3) -> Option<[f32; 2]> {
    let rel = p - view.eye;
    let (u, v) = match view.projection {
        Projection::Perspective => {
            let z = rel.dot(view.forward);
            if z.is_nan() || z <= 0.0 {
                return None;
            }
            (rel.dot(view.right) / (z * view.scale), rel.dot(view.up) / (z * view.scale))
        }
        Projection::Orthographic => (rel.dot(view.right) / view.scale, rel.dot(view.up) / view.scale),
    };
    let aspect = view.width as f32 / view.height as f32;
    Some([(u / aspect + 1.0) * 0.5 * view.width as f32, (1.0 - v) * 0.5 * view.height as f32])
}
