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

/// A rectangle of pixels, `x0 .. x1` by `y0 .. y1` (exclusive ends).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    pub x0: u32,
    pub x1: u32,
    pub y0: u32,
    pub y1: u32,
}

impl PixelRect {
    /// The whole image of `view`.
    #[must_use]
    pub const fn whole(view: &View) -> Self {
        Self { x0: 0, x1: view.width, y0: 0, y1: view.height }
    }

    /// Whether pixel `(x, y)` is inside.
    #[inline(always)]
    #[must_use]
    pub const fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }
}

/// Pixels farther than this from the projected bounding rectangle of a box are certainly missed
/// by their rays ([`footprint`]): float rounding of the projection and of the ray–box test is a
/// few millionths of a pixel on any image this renderer takes.
pub const FOOTPRINT_MARGIN_PX: f32 = 2.0;

/// The pixels of `view` whose rays may meet the convex body with world-space corners `corners`
/// (a box): the bounding rectangle of the projected corners, widened by [`FOOTPRINT_MARGIN_PX`].
/// A ray that meets the body meets it at a point in front of the eye, whose projection is its
/// pixel's centre and lies in the convex hull of the projected corners, so every pixel outside is
/// a miss. When a corner is at or behind a perspective eye (or a projection is not finite) the
/// answer is the whole image.
#[must_use]
pub fn footprint(view: &View, corners: &[Vec3]) -> PixelRect {
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    for &c in corners {
        let Some(s) = screen_from_world(view, c) else { return PixelRect::whole(view) };
        if !(s[0].is_finite() && s[1].is_finite()) {
            return PixelRect::whole(view);
        }
        for a in 0..2 {
            lo[a] = lo[a].min(s[a]);
            hi[a] = hi[a].max(s[a]);
        }
    }
    // Pixel i's centre is at i + 0.5: it may be hit when i + 0.5 lies in [lo - m, hi + m].
    let first = |v: f32, n: u32| (v - FOOTPRINT_MARGIN_PX - 0.5).ceil().clamp(0.0, n as f32) as u32;
    let end = |v: f32, n: u32| ((v + FOOTPRINT_MARGIN_PX - 0.5).floor() + 1.0).clamp(0.0, n as f32) as u32;
    let (w, h) = (view.width, view.height);
    let (x0, y0) = (first(lo[0], w), first(lo[1], h));
    let (x1, y1) = (end(hi[0], w).max(x0), end(hi[1], h).max(y0));
    PixelRect { x0, x1, y0, y1 }
}
