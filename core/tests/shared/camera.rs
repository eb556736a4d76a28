use crate::common::ortho_along_x;
use voxcast_core::procedural::head_phantom;
use voxcast_core::{OrbitCamera, Preset, RenderSettings, UpAxis, render};

both! {
    fn every_up_axis_gives_a_right_handed_frame_with_that_axis_up() {
        for up in UpAxis::ALL {
            assert_eq!(UpAxis::from_name(up.name()), Some(up));
            let (axis, _, _) = up.frame();
            for elevation_deg in [-90.0, -60.0, 0.0, 45.0, 90.0] {
                for azimuth_deg in [0.0, 37.0, 180.0, 300.0] {
                    let cam = OrbitCamera { azimuth_deg, elevation_deg, up, ..OrbitCamera::default() };
                    let v = cam.view(1.0, 8, 8).unwrap();
                    for (name, w) in [("forward", v.forward), ("right", v.right), ("up", v.up)] {
                        assert!((w.length() - 1.0).abs() < 1e-5, "{up:?} {elevation_deg} {azimuth_deg}: |{name}|");
                    }
                    assert!(v.right.cross(v.up).dot(-v.forward) > 0.999, "{up:?}: right x up is towards the eye");
                    assert!(v.forward.dot(v.up).abs() < 1e-5 && v.forward.dot(v.right).abs() < 1e-5);
                    // The eye sits at the stated elevation above the orbit plane.
                    let height = (-v.forward).dot(axis);
                    assert!((height - elevation_deg.to_radians().sin()).abs() < 1e-5, "{up:?} {elevation_deg}");
                    if elevation_deg.abs() < 89.0 {
                        assert!(v.up.dot(axis) > 0.0, "{up:?} {elevation_deg}: the axis is up on screen");
                        assert!(v.right.dot(axis).abs() < 1e-5, "{up:?}: no roll");
                    }
                }
            }
        }
        assert_eq!(UpAxis::from_name("+z"), None);
        assert_eq!(OrbitCamera::default().up, UpAxis::PlusZ);
    }

    fn minus_z_up_shows_the_volume_turned_half_a_turn_in_the_image() {
        // Looking along -x, `-z` up flips both screen axes (right becomes -y): the same image
        // rotated by 180°, up to the rounding of the mirrored pixel centres.
        let volume = head_phantom([40, 40, 20]);
        let tf = Preset::HeadPhantom.transfer_function();
        let s = RenderSettings { width: 48, height: 48, ..RenderSettings::default() };
        let plus = render(&volume, &tf, &ortho_along_x(), &s).unwrap().image;
        let minus =
            render(&volume, &tf, &OrbitCamera { up: UpAxis::MinusZ, ..ortho_along_x() }, &s).unwrap().image;
        let (w, h) = (48usize, 48usize);
        let (mut sum, mut max, mut ink) = (0u64, 0u8, 0u64);
        for y in 0..h {
            for x in 0..w {
                for c in 0..4 {
                    let a = plus.rgba[(y * w + x) * 4 + c];
                    let b = minus.rgba[((h - 1 - y) * w + (w - 1 - x)) * 4 + c];
                    sum += u64::from(a.abs_diff(b));
                    max = max.max(a.abs_diff(b));
                    ink += u64::from(a);
                }
            }
        }
        let mean = sum as f64 / (w * h * 4) as f64;
        assert!(ink > 0, "the phantom is in view");
        assert!(mean < 0.05 && max <= 8, "mean {mean}, max {max}");
        assert!(plus.rgba != minus.rgba, "the up axis changes the picture");
    }
}

both! {
    fn the_footprint_drops_no_ray_and_skips_pixels_beside_the_volume() {
        // Every pixel outside the footprint must be a miss of the unbounded ray-box test, over
        // boxes of several shapes, spacings and orientations, both projections, near and far
        // cameras and one inside the box.
        use voxcast_core::{Orientation, Projection, Prepared};
        let (c, s) = (0.6f32.cos(), 0.6f32.sin());
        let oblique = Orientation::new([[c, s, 0.0], [-s * 0.8, c * 0.8, 0.6], [s * 0.6, -c * 0.6, 0.8]], [0.0; 3]).unwrap();
        let volumes = [
            crate::common::constant_volume([24, 16, 9], [1.0, 1.0, 2.0], 1.0),
            crate::common::constant_volume([7, 30, 12], [0.5, 0.9, 1.3], 1.0).with_orientation(oblique),
        ];
        let tf = Preset::CtSkin.transfer_function();
        let mut skipped = 0u64;
        for volume in &volumes {
            for projection in [Projection::Perspective, Projection::Orthographic] {
                for (azimuth_deg, elevation_deg, zoom) in
                    [(-90.0, 20.0, 1.0), (33.0, -61.0, 2.5), (180.0, 89.0, 0.4), (271.0, 5.0, 8.0), (10.0, 40.0, 30.0)]
                {
                    let camera = OrbitCamera { azimuth_deg, elevation_deg, zoom, projection, ..OrbitCamera::default() };
                    let settings = RenderSettings { width: 61, height: 47, ..RenderSettings::default() };
                    let prepared = Prepared::new(volume, &tf, &camera, &settings).unwrap();
                    let rays = &prepared.rays;
                    let rect = rays.footprint();
                    for y in 0..settings.height {
                        for x in 0..settings.width {
                            let (bounded, unbounded) = (rays.segment(x, y), rays.segment_unbounded(x, y));
                            assert_eq!(bounded, unbounded, "{projection:?} {azimuth_deg} {zoom}: pixel ({x}, {y}), {rect:?}");
                            skipped += u64::from(!rect.contains(x, y));
                        }
                    }
                }
            }
        }
        assert!(skipped > 10_000, "the footprint skipped only {skipped} pixels");
    }
}
