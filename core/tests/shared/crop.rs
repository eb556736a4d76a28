//! Cropping (`voxcast_core::crop`): the box and the plane cut the ray segments, leaping stays
//! exact, the cut face is lit, bad crops are errors.

use crate::common::ortho_along_x;
use glam::Vec3;
use voxcast_core::procedural::{Field, head_phantom, sample_field};
use voxcast_core::{
    ClipPlane, Crop, Frame, OrbitCamera, Pipeline, Prepared, Preset, Reconstruction, RenderMode, RenderSettings,
    Volume, VoxelData, Window, render,
};

/// A ball of constant value 1 (radius 0.7, a one-voxel ramp) in 0: homogeneous inside.
fn solid_ball(n: usize) -> Volume {
    let d = sample_field(&Field::SphereDistance { centre: Vec3::ZERO }, [n; 3]);
    let VoxelData::F32(v) = d.data() else { unreachable!() };
    let ramp = 2.0 / (n - 1) as f32;
    let data = v.iter().map(|x| ((0.7 - x) / ramp + 0.5).clamp(0.0, 1.0)).collect();
    Volume::new([n; 3], d.spacing().to_array(), VoxelData::F32(data)).unwrap()
}

fn counters(f: &Frame, all_samples: u64) -> [u64; 6] {
    let t = &f.stats;
    [
        t.rays,
        t.rays_terminated,
        t.samples_skipped + (all_samples - t.samples),
        t.samples_composited,
        t.samples_gradient,
        t.samples_shaded,
    ]
}

both! {
    fn a_crop_box_and_a_clip_plane_start_the_rays_on_the_cut() {
        // The MIP of v = 0.5 x + 0.25 y - 0.2 z + 1 looking down -x, with x > 0 removed: the first
        // sample sits on the cut x = 0, so the pixel is the value there.
        let field = Field::Linear { coeffs: Vec3::new(0.5, 0.25, -0.2), offset: 1.0 };
        let volume = sample_field(&field, [17, 17, 17]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = ortho_along_x();
        let window = Window { level: 1.0, width: 2.0 };
        let s = RenderSettings { width: 40, height: 40, mode: RenderMode::Mip, window: Some(window), ..RenderSettings::default() };
        let by_box = RenderSettings { crop: Crop { hi: [0.5, 1.0, 1.0], ..Crop::FULL }, ..s };
        let by_plane = RenderSettings { crop: Crop { plane: Some(ClipPlane { normal: [2.0, 0.0, 0.0], offset: 0.0 }), ..Crop::FULL }, ..s };
        let whole = render(&volume, &tf, &cam, &s).unwrap();
        let prepared = Prepared::new(&volume, &tf, &cam, &s).unwrap();
        for crop in [by_box, by_plane] {
            let frame = render(&volume, &tf, &cam, &crop).unwrap();
            assert_ne!(frame.image, whole.image);
            let mut checked = 0;
            for py in 0..40 {
                for px in 0..40 {
                    let (o, _) = prepared.rays.view.ray(px, py);
                    if o.y.abs() > 1.0 || o.z.abs() > 1.0 {
                        continue;
                    }
                    let want = (window.grey(field.value(Vec3::new(0.0, o.y, o.z))) * 255.0 + 0.5) as u8;
                    let got = frame.image.pixel(px, py)[0];
                    assert!(got.abs_diff(want) <= 1, "({px}, {py}): {got} against {want}");
                    checked += 1;
                }
            }
            assert!(checked > 300);
        }
    }

    fn a_crop_that_removes_nothing_renders_the_uncropped_image_exactly() {
        let volume = head_phantom([30, 28, 20]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera::default();
        let s = RenderSettings { width: 32, height: 32, ..RenderSettings::default() };
        let plain = render(&volume, &tf, &cam, &s).unwrap();
        // The plane tangent to the bounding sphere, outside the domain box.
        let far = Crop { plane: Some(ClipPlane { normal: [0.3, -0.5, 0.8], offset: 1.0 }), ..Crop::FULL };
        let f = render(&volume, &tf, &cam, &RenderSettings { crop: far, ..s }).unwrap();
        assert_eq!(f.image, plain.image);
        assert_eq!(f.stats.samples, plain.stats.samples);
    }

    fn leaping_stays_exact_under_a_crop_in_every_pipeline_and_mode() {
        let volume = head_phantom([40, 36, 20]);
        let tf = Preset::HeadPhantom.transfer_function();
        let crops = [
            Crop { lo: [0.2, 0.0, 0.1], hi: [0.8, 0.6, 1.0], plane: None },
            Crop { plane: Some(ClipPlane { normal: [0.4, 1.0, -0.3], offset: 0.1 }), ..Crop::FULL },
            Crop { lo: [0.0, 0.3, 0.0], hi: [1.0, 1.0, 0.7], plane: Some(ClipPlane { normal: [-1.0, 0.2, 0.1], offset: -0.2 }) },
        ];
        let cams = [OrbitCamera::default(), OrbitCamera { azimuth_deg: 140.0, elevation_deg: -25.0, zoom: 1.5, ..OrbitCamera::default() }];
        for crop in crops {
            for cam in cams {
                for (pipeline, mode, reconstruction) in [
                    (Pipeline::Fused, RenderMode::Composite, Reconstruction::TrilinearCentral),
                    (Pipeline::Fused, RenderMode::Composite, Reconstruction::CatmullRom),
                    (Pipeline::Levoy, RenderMode::Composite, Reconstruction::TrilinearEq6),
                    (Pipeline::Fused, RenderMode::Mip, Reconstruction::TrilinearEq6),
                    (Pipeline::Fused, RenderMode::Isosurface, Reconstruction::CubicBSpline),
                ] {
                    for jitter in [false, true] {
                        let s = RenderSettings { width: 36, height: 30, pipeline, mode, reconstruction, jitter, crop, iso_value: 90.0, ..RenderSettings::default() };
                        let all = render(&volume, &tf, &cam, &RenderSettings { empty_space_skipping: false, ..s }).unwrap();
                        let leap = render(&volume, &tf, &cam, &s).unwrap();
                        let what = format!("{crop:?} {pipeline:?} {mode:?} {reconstruction:?} jitter {jitter}");
                        assert_eq!(all.image, leap.image, "{what}");
                        assert_eq!(all.stats.samples, leap.stats.samples + leap.stats.samples_leapt, "{what}");
                        if mode == RenderMode::Composite {
                            assert_eq!(counters(&all, all.stats.samples), counters(&leap, all.stats.samples), "{what}");
                        }
                        let uncropped = render(&volume, &tf, &cam, &RenderSettings { crop: Crop::FULL, empty_space_skipping: false, ..s }).unwrap();
                        assert!(all.stats.samples < uncropped.stats.samples, "{what}: the crop removes samples");
                    }
                }
            }
        }
    }

    fn the_cut_face_of_a_homogeneous_solid_is_lit_not_black() {
        let volume = solid_ball(33);
        let mut tf = Preset::HeadPhantom.transfer_function();
        tf.colour = vec![voxcast_core::ColourPoint { x: 0.0, rgb: [0.9, 0.8, 0.7] }];
        tf.opacity = vec![voxcast_core::OpacityPoint { x: 0.0, alpha: 0.0 }, voxcast_core::OpacityPoint { x: 0.9, alpha: 0.0 }, voxcast_core::OpacityPoint { x: 0.95, alpha: 1.0 }];
        tf.gradient_opacity = None;
        let cam = ortho_along_x();
        let cut = Crop { plane: Some(ClipPlane { normal: [1.0, 0.0, 0.0], offset: 0.0 }), ..Crop::FULL };
        let s = RenderSettings { width: 33, height: 33, crop: cut, ..RenderSettings::default() };
        let m = s.lighting.material;
        // Compositing: inside the ball the gradient is exactly 0, so the cut shows the flat
        // colour rgb (ambient + diffuse), opaque at the first sample.
        let frame = render(&volume, &tf, &cam, &s).unwrap();
        let flat = [0.9f32, 0.8, 0.7].map(|c| (c * (m.ambient + m.diffuse)).min(1.0));
        let want = voxcast_core::to_rgba8([flat[0], flat[1], flat[2], 1.0]);
        for (px, py) in [(16, 16), (14, 17), (18, 15)] {
            assert_eq!(frame.image.pixel(px, py), want, "({px}, {py})");
        }
        // The isosurface of the same solid, cut: the cap is shaded with the plane's normal, which
        // faces the headlight, as the uncut ball's front does at its centre.
        let iso = RenderSettings { mode: RenderMode::Isosurface, iso_value: 0.5, ..s };
        let capped = render(&volume, &tf, &cam, &iso).unwrap();
        let front = render(&volume, &tf, &cam, &RenderSettings { crop: Crop::FULL, ..iso }).unwrap();
        let centre = front.image.pixel(16, 16);
        assert!(centre[0] > 200, "{centre:?}");
        for (px, py) in [(16, 16), (14, 17), (18, 15)] {
            assert_eq!(capped.image.pixel(px, py), centre, "({px}, {py})");
        }
    }

    fn bad_crops_are_errors_naming_the_problem() {
        let volume = head_phantom([8, 8, 8]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera::default();
        let s = RenderSettings { width: 8, height: 8, ..RenderSettings::default() };
        for (crop, needle) in [
            (Crop { lo: [0.5, 0.0, 0.0], hi: [0.5, 1.0, 1.0], plane: None }, "crop x"),
            (Crop { lo: [0.0, -0.1, 0.0], ..Crop::FULL }, "crop y"),
            (Crop { hi: [1.0, 1.0, f32::NAN], ..Crop::FULL }, "crop z"),
            (Crop { plane: Some(ClipPlane { normal: [0.0; 3], offset: 0.0 }), ..Crop::FULL }, "normal"),
            (Crop { plane: Some(ClipPlane { normal: [1.0, 0.0, 0.0], offset: 1.5 }), ..Crop::FULL }, "offset"),
        ] {
            let e = render(&volume, &tf, &cam, &RenderSettings { crop, ..s }).unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        }
        // A crop that leaves a ray nothing shows the background there.
        let gone = Crop { plane: Some(ClipPlane { normal: [1.0, 1.0, 1.0], offset: -1.0 }), ..Crop::FULL };
        let f = render(&volume, &tf, &cam, &RenderSettings { crop: gone, ..s }).unwrap();
        assert_eq!(f.stats.rays, 0);
        assert!(f.image.rgba.chunks(4).all(|p| p == [0, 0, 0, 255]));
    }
}
