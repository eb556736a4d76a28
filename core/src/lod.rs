//! Level of detail for multiscale (pyramid) volumes: which level a view needs, the coarsest whose
//! voxel spans at most about a pixel where the volume is nearest the eye, and which box of that
//! level the view can see, so a frame reads only what it shows.

use crate::camera::{Projection, View};
use glam::Vec3;

/// The world length one pixel of `view` spans `depth` in front of the eye (everywhere alike in
/// an orthographic view).
#[must_use]
pub fn pixel_size(view: &View, depth: f32) -> f32 {
    let h = view.height.max(1) as f32;
    match view.projection {
        Projection::Orthographic => 2.0 * view.scale / h,
        Projection::Perspective => 2.0 * depth.max(0.0) * view.scale / h,
    }
}

/// The level to render `view` from: the coarsest of `spacings` (each level's finest voxel
/// spacing, in world units, finest first) whose voxel spans at most `detail` pixels at the point
/// of a sphere of `radius` around the world origin (the volume's bounding sphere) nearest the
/// eye; level 0 when none is that fine, or when the eye is inside the sphere (a perspective view
/// from within needs the finest level).
#[must_use]
pub fn level_for(view: &View, radius: f32, spacings: &[f32], detail: f32) -> usize {
    let depth = match view.projection {
        Projection::Orthographic => 0.0,
        Projection::Perspective => (view.eye.length() - radius).max(0.0),
    };
    let pixel = pixel_size(view, depth) * detail.max(0.0);
    spacings.iter().rposition(|&s| s <= pixel).unwrap_or(0)
}

/// The box (low and high voxel coordinates) around every point of the domain box `lo..hi` (voxel
/// coordinates) that a ray of `view` can reach: the domain clipped by the four side planes of the
/// view (and, in perspective, by the plane of the eye), as a convex polytope, bounded by its
/// vertices. `None` when the view misses the domain. `to_world` and `to_voxel` are the volume's
/// affine maps between voxel and world coordinates (inverse to each other).
#[must_use]
pub fn visible_box(
    view: &View,
    lo: Vec3,
    hi: Vec3,
    to_world: impl Fn(Vec3) -> Vec3,
    to_voxel: impl Fn(Vec3) -> Vec3,
) -> Option<(Vec3, Vec3)> {
    let aspect = view.width.max(1) as f32 / view.height.max(1) as f32;
    let (sx, sy) = (view.scale * aspect, view.scale);
    // The view's half-spaces in world coordinates, each `dot(n, p) <= d`.
    let mut planes: Vec<(Vec3, f32)> = Vec::with_capacity(5);
    let e = view.eye;
    match view.projection {
        Projection::Orthographic => {
            for (axis, half) in [(view.right, sx), (view.up, sy)] {
                planes.push((axis, axis.dot(e) + half));
                planes.push((-axis, -axis.dot(e) + half));
            }
        }
        Projection::Perspective => {
            for (axis, half) in [(view.right, sx), (view.up, sy)] {
                for n in [axis - view.forward * half, -axis - view.forward * half] {
                    planes.push((n, n.dot(e)));
                }
            }
        }
    }
    planes.push((-view.forward, -view.forward.dot(e)));
    let tolerance = |p: Vec3| 1e-4 * (1.0 + p.length() + e.length());
    let inside = |p: Vec3| planes.iter().all(|&(n, d)| n.dot(p) <= d + tolerance(p) * n.length());
    let corners: Vec<Vec3> =
        (0..8).map(|c| Vec3::new(pick(c & 1, lo.x, hi.x), pick(c & 2, lo.y, hi.y), pick(c & 4, lo.z, hi.z))).collect();
    let mut points: Vec<Vec3> = Vec::new();
    // The domain's corners inside the view.
    for &c in &corners {
        if inside(to_world(c)) {
            points.push(c);
        }
    }
    // Where the domain's edges cross the view's planes, inside the other planes.
    for a in 0..8usize {
        for axis in [1usize, 2, 4] {
            if a & axis != 0 {
                continue;
            }
            let (p, q) = (to_world(corners[a]), to_world(corners[a | axis]));
            for &(n, d) in &planes {
                let (dp, dq) = (n.dot(p) - d, n.dot(q) - d);
                if (dp < 0.0) != (dq < 0.0) && dp != dq {
                    let x = p + (q - p) * (dp / (dp - dq));
                    if inside(x) {
                        points.push(to_voxel(x));
                    }
                }
            }
        }
    }
    // Where the view's edges (its corner rays) enter and leave the domain.
    for (u, v) in [(-1.0f32, -1.0f32), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        let (origin, dir) = match view.projection {
            Projection::Orthographic => (e + view.right * (u * sx) + view.up * (v * sy), view.forward),
            Projection::Perspective => (e, view.forward + view.right * (u * sx) + view.up * (v * sy)),
        };
        let (o, d) = (to_voxel(origin), to_voxel(origin + dir) - to_voxel(origin));
        if let Some((t0, t1)) = crate::camera::intersect_box(o, d, lo, hi) {
            for t in [t0.max(0.0), t1] {
                if t >= 0.0 {
                    points.push(o + d * t);
                }
            }
        }
    }
    // A perspective eye inside the domain.
    if view.projection == Projection::Perspective {
        let v = to_voxel(e);
        if v.cmpge(lo).all() && v.cmple(hi).all() {
            points.push(v);
        }
    }
    let first = *points.first()?;
    let (mut a, mut b) = (first, first);
    for p in points {
        a = a.min(p);
        b = b.max(p);
    }
    Some((a.max(lo), b.min(hi)))
}

fn pick(bit: usize, a: f32, b: f32) -> f32 {
    if bit == 0 { a } else { b }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{OrbitCamera, Projection};
    use crate::volume::{Volume, VoxelData};

    /// Every point any pixel's ray reaches inside the domain lies in the visible box; and the box
    /// is no bigger than those points' own box by more than a voxel and a bit.
    #[test]
    fn the_visible_box_holds_every_ray_and_little_else() {
        let volume = Volume::new([40, 30, 20], [1.0, 1.5, 2.0], VoxelData::U8(vec![0; 40 * 30 * 20])).unwrap();
        let (lo, hi) = volume.voxel_box();
        let radius = volume.world_half_extent().length();
        for projection in [Projection::Orthographic, Projection::Perspective] {
            for (az, el, zoom, target) in [
                (0.0, 0.0, 1.0, Vec3::ZERO),
                (30.0, 20.0, 3.0, Vec3::new(5.0, -3.0, 2.0)),
                (-70.0, 60.0, 8.0, Vec3::new(-12.0, 10.0, -8.0)),
                (120.0, -30.0, 0.5, Vec3::ZERO),
                (45.0, 10.0, 20.0, Vec3::new(15.0, 20.0, 15.0)),
            ] {
                let cam = OrbitCamera {
                    azimuth_deg: az,
                    elevation_deg: el,
                    zoom,
                    target,
                    projection,
                    ..OrbitCamera::default()
                };
                let view = cam.view(radius, 64, 48).unwrap();
                let got = visible_box(&view, lo, hi, |p| volume.world_from_voxel(p), |w| volume.voxel_from_world(w));
                let (mut a, mut b) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
                for py in 0..48 {
                    for px in 0..64 {
                        let (o, d) = view.ray(px, py);
                        let (vo, vd) =
                            (volume.voxel_from_world(o), volume.voxel_from_world(o + d) - volume.voxel_from_world(o));
                        if let Some((t0, t1)) = crate::camera::intersect_box(vo, vd, lo, hi) {
                            for k in 0..=64 {
                                let t = t0.max(0.0) + (t1 - t0.max(0.0)) * k as f32 / 64.0;
                                if t >= 0.0 && t <= t1 {
                                    let p = vo + vd * t;
                                    a = a.min(p);
                                    b = b.max(p);
                                }
                            }
                        }
                    }
                }
                let ctx = format!("{projection:?} az {az} el {el} zoom {zoom}");
                match got {
                    None => assert!(a.x.is_infinite(), "{ctx}: no box, but rays hit"),
                    Some((ga, gb)) => {
                        assert!(
                            a.cmpge(ga - 1e-3).all() && b.cmple(gb + 1e-3).all(),
                            "{ctx}: rays at {a}..{b} outside {ga}..{gb}"
                        );
                        // The pixel rays pass through pixel centres: the box may reach half a
                        // pixel further, at most a couple of voxels here.
                        assert!(
                            (ga - a).abs().max_element() < 3.0 && (gb - b).abs().max_element() < 3.0,
                            "{ctx}: {ga}..{gb} against {a}..{b}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_level_is_the_coarsest_whose_voxel_fits_a_pixel() {
        let cam = OrbitCamera { projection: Projection::Orthographic, ..OrbitCamera::default() };
        // A radius of 100: the view is 220 high; at 220 pixels one pixel is 1.
        let view = cam.view(100.0, 220, 220).unwrap();
        assert!((pixel_size(&view, 0.0) - 1.0).abs() < 1e-5);
        let spacings = [0.5, 1.0, 2.0, 4.0];
        assert_eq!(level_for(&view, 100.0, &spacings, 1.0), 1);
        assert_eq!(level_for(&view, 100.0, &spacings, 4.0), 3);
        assert_eq!(level_for(&view, 100.0, &spacings, 0.1), 0);
        let zoomed = OrbitCamera { zoom: 4.0, ..cam }.view(100.0, 220, 220).unwrap();
        assert_eq!(level_for(&zoomed, 100.0, &spacings, 1.0), 0);
        let small = cam.view(100.0, 55, 55).unwrap();
        assert_eq!(level_for(&small, 100.0, &spacings, 1.0), 3);
    }
}
