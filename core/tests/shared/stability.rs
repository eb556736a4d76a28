//! Where methods fail: degenerate volumes and grazing rays, for every pipeline and reconstruction.

use crate::common::ortho_along_x;
use voxcast_core::{
    OrbitCamera, Pipeline, Preset, Projection, Reconstruction, RenderSettings, TransferFunction, Volume, VoxelData,
    render,
};

/// Every (pipeline, reconstruction) pair the renderer offers.
fn methods() -> Vec<(Pipeline, Reconstruction)> {
    let mut all = vec![(Pipeline::Levoy, Reconstruction::TrilinearEq6)];
    all.extend(Reconstruction::ALL.map(|r| (Pipeline::Fused, r)));
    all
}

fn visible_tf() -> TransferFunction {
    let mut tf = Preset::Ramp.transfer_function();
    tf.opacity =
        vec![voxcast_core::OpacityPoint { x: 0.0, alpha: 0.3 }, voxcast_core::OpacityPoint { x: 1.0, alpha: 0.6 }];
    tf.colour[0].rgb = [0.4, 0.4, 0.4];
    tf
}

both! {
    fn one_voxel_thick_and_two_by_two_by_two_volumes_render() {
        let thin = Volume::new([1, 6, 5], [1.0; 3], VoxelData::U8((0..30).map(|v| v as u8 * 8).collect())).unwrap();
        let tiny = Volume::new([2, 2, 2], [1.0, 1.0, 3.0], VoxelData::F32(vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])).unwrap();
        for volume in [&thin, &tiny] {
            for (pipeline, reconstruction) in methods() {
                for projection in [Projection::Perspective, Projection::Orthographic] {
                    let cam = OrbitCamera { azimuth_deg: 10.0, elevation_deg: 5.0, projection, ..OrbitCamera::default() };
                    let s = RenderSettings { width: 24, height: 24, pipeline, reconstruction, ..RenderSettings::default() };
                    let frame = render(volume, &visible_tf(), &cam, &s).unwrap();
                    let what = format!("{:?} {pipeline:?} {reconstruction:?} {projection:?}", volume.dims());
                    assert!(frame.stats.rays > 0 && frame.stats.samples_composited > 0, "{what}");
                    assert!(frame.image.rgba.chunks(4).any(|p| p[0] > 0), "{what}: visible");
                }
            }
        }
    }

    fn grazing_rays_along_a_face_are_inside_and_finite() {
        // Orthographic rays along -x whose image row lies exactly in the plane of the box's
        // z faces: the slab test must keep them (faces are inside), with no 0 * inf NaN.
        let volume = Volume::new([4, 4, 4], [1.0; 3], VoxelData::F32(vec![1.0; 64])).unwrap();
        let tf = visible_tf();
        // Choose the zoom so that a pixel row's centre lands on z = +2 (the top face, world units):
        // row v = 1 - 2 (py + 0.5) / h = 2 / scale, scale = 1.1 R / zoom, R = |(2, 2, 2)|.
        let radius = 12f32.sqrt();
        let h = 40u32;
        let py = 5u32;
        let v = 1.0 - 2.0 * (py as f32 + 0.5) / h as f32;
        let zoom = v * 1.1 * radius / 2.0;
        let cam = OrbitCamera { zoom, ..ortho_along_x() };
        for (pipeline, reconstruction) in methods() {
            let s = RenderSettings { width: h, height: h, pipeline, reconstruction, ..RenderSettings::default() };
            let frame = render(&volume, &tf, &cam, &s).unwrap();
            let edge = frame.image.pixel(h / 2, py);
            let inner = frame.image.pixel(h / 2, py + 2);
            assert!(edge[0] > 0, "{pipeline:?} {reconstruction:?}: the grazing row sees the face");
            assert!(edge[0].abs_diff(inner[0]) <= 2, "{pipeline:?} {reconstruction:?}: {edge:?} vs {inner:?}");
        }
    }

    fn steep_transfer_functions_and_low_rates_stay_finite_and_bounded() {
        // A step-like opacity (0 to 1 over 0.1 % of the range) at 4 voxels a step: the worst
        // aliasing the settings allow. Images must stay finite and counters consistent.
        let volume = voxcast_core::procedural::sample_field(&voxcast_core::procedural::Field::MARSCHNER_LOBB, [33, 33, 33]);
        let mut tf = Preset::MlIso.transfer_function();
        tf.opacity = vec![
            voxcast_core::OpacityPoint { x: 0.0, alpha: 0.0 },
            voxcast_core::OpacityPoint { x: 0.5, alpha: 0.0 },
            voxcast_core::OpacityPoint { x: 0.501, alpha: 1.0 },
            voxcast_core::OpacityPoint { x: 1.0, alpha: 1.0 },
        ];
        for (pipeline, reconstruction) in methods() {
            for (step, jitter) in [(4.0, false), (4.0, true), (0.25, false)] {
                let s = RenderSettings { width: 32, height: 32, pipeline, reconstruction, step, jitter, ..RenderSettings::default() };
                let st = render(&volume, &tf, &OrbitCamera::default(), &s).unwrap().stats;
                assert_eq!(st.samples, st.samples_skipped + st.samples_composited, "{pipeline:?} {reconstruction:?} {step}");
                assert!(st.samples_composited > 0);
            }
        }
    }
}
