use crate::common::{constant_volume, ortho_along_x};
use voxcast_core::{ColourPoint, OpacityPoint, OrbitCamera, Pipeline, RenderSettings, TransferFunction, render};

both! {
    fn samples_taken_equal_what_step_and_ray_lengths_imply() {
        // Orthographic along x through a 24 x 10 x 6 box with spacing 1: every ray that meets the
        // box crosses 24 world units, so takes ceil(24 / step) samples; the rays that meet it are
        // the pixels whose centres fall inside its 10 x 6 silhouette.
        let volume = constant_volume([24, 10, 6], [1.0; 3], 1.0);
        let tf = TransferFunction {
            colour: vec![ColourPoint { x: 0.0, rgb: [1.0; 3] }],
            opacity: vec![OpacityPoint { x: 0.0, alpha: 0.01 }],
            gradient_opacity: None,
        };
        let cam = ortho_along_x();
        let (w, h) = (64u32, 48u32);
        let radius = volume.world_half_extent().length();
        let scale = 1.1 * radius; // orthographic half-height at zoom 1
        let aspect = w as f32 / h as f32;
        let mut expected_rays = 0u64;
        for py in 0..h {
            for px in 0..w {
                let u = (2.0 * (px as f32 + 0.5) / w as f32 - 1.0) * aspect * scale;
                let v = (1.0 - 2.0 * (py as f32 + 0.5) / h as f32) * scale;
                if u.abs() < 5.0 && v.abs() < 3.0 {
                    expected_rays += 1;
                }
            }
        }
        for pipeline in Pipeline::ALL {
            for step in [0.3f32, 0.5, 1.0, 2.5] {
                let settings = RenderSettings { width: w, height: h, pipeline, step, early_termination: 1.0, ..RenderSettings::default() };
                let s = render(&volume, &tf, &cam, &settings).unwrap().stats;
                assert_eq!(s.pixels, u64::from(w * h));
                assert_eq!(s.rays, expected_rays, "{pipeline:?} step {step}");
                assert_eq!(s.samples, expected_rays * (24.0f32 / step).ceil() as u64, "{pipeline:?} step {step}");
                assert_eq!(s.samples, s.samples_skipped + s.samples_composited);
                assert_eq!(s.rays_terminated, 0);
            }
        }
    }

    fn counters_add_up_and_report_intermediate_data() {
        let volume = voxcast_core::procedural::head_phantom([32, 32, 16]);
        let tf = voxcast_core::Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera::default();
        for pipeline in Pipeline::ALL {
            let settings = RenderSettings { width: 40, height: 30, pipeline, ..RenderSettings::default() };
            let s = render(&volume, &tf, &cam, &settings).unwrap().stats;
            assert_eq!(s.samples, s.samples_skipped + s.samples_composited);
            assert!(s.samples_skipped > 0 && s.samples_composited > 0);
            match pipeline {
                Pipeline::Levoy => {
                    assert!(s.rgbo_built);
                    assert_eq!(s.intermediate_bytes, 4 * 32 * 32 * 16);
                    assert_eq!(s.voxels_classified, 32 * 32 * 16);
                    assert!(s.voxels_shaded > 0 && s.voxels_shaded < s.voxels_classified);
                    assert_eq!(s.samples_shaded, 0);
                }
                Pipeline::Fused => {
                    assert!(!s.rgbo_built);
                    assert_eq!(s.intermediate_bytes, 0);
                    assert_eq!(s.voxels_classified, 0);
                    assert_eq!(s.samples_shaded, s.samples_composited, "every visible sample is shaded");
                    assert_eq!(s.samples_gradient, s.samples_shaded);
                }
            }
        }
    }

    fn the_skip_threshold_only_removes_work() {
        let volume = voxcast_core::procedural::head_phantom([32, 32, 16]);
        let tf = voxcast_core::Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera::default();
        let base = RenderSettings { width: 40, height: 40, pipeline: Pipeline::Fused, ..RenderSettings::default() };
        let exact = render(&volume, &tf, &cam, &base).unwrap();
        let skipping = render(&volume, &tf, &cam, &RenderSettings { skip_threshold: 0.02, ..base }).unwrap();
        assert!(skipping.stats.samples_shaded < exact.stats.samples_shaded);
        let (mean, _) = exact.image.difference(&skipping.image);
        assert!(mean < 4.0, "mean difference {mean}");
    }
}
