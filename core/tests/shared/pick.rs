//! Picking against a sphere whose surface is known: the centre pixel's hit lies on the surface
//! facing the camera, a pixel beside the sphere hits nothing, a crop moves the hit to the cut
//! face, and a translucent shell is seen through until the opacity adds up.

use crate::common::ortho_along_x;
use voxcast_core::crop::Crop;
use voxcast_core::pick::{HIT_SHARE, first_hit};
use voxcast_core::{ColourPoint, OpacityPoint, Prepared, RenderSettings, TransferFunction, Volume, VoxelData};

const N: usize = 33;
const R: f32 = 10.0;

/// A sphere of radius `R` voxels around the centre voxel (16, 16, 16): 1 inside, 0 outside,
/// ramped over one voxel at the surface.
fn sphere() -> Volume {
    let c = (N / 2) as f32;
    let data = (0..N * N * N)
        .map(|i| {
            let p = glam::Vec3::new((i % N) as f32, (i / N % N) as f32, (i / N / N) as f32);
            (R + 0.5 - p.distance(glam::Vec3::splat(c))).clamp(0.0, 1.0)
        })
        .collect();
    Volume::new([N; 3], [1.0; 3], VoxelData::F32(data)).unwrap()
}

/// Opaque from value 0.5 (the surface) up, `alpha` a reference step.
fn opaque_above_half(alpha: f32) -> TransferFunction {
    TransferFunction {
        colour: vec![ColourPoint { x: 0.0, rgb: [1.0; 3] }, ColourPoint { x: 1.0, rgb: [1.0; 3] }],
        opacity: vec![
            OpacityPoint { x: 0.0, alpha: 0.0 },
            OpacityPoint { x: 0.49, alpha: 0.0 },
            OpacityPoint { x: 0.51, alpha },
            OpacityPoint { x: 1.0, alpha },
        ],
        gradient_opacity: None,
    }
}

both! {
    fn a_click_on_a_sphere_hits_its_surface_facing_the_camera() {
        let volume = sphere();
        let tf = opaque_above_half(1.0);
        let cam = ortho_along_x();
        let s = RenderSettings { width: 64, height: 64, ..RenderSettings::default() };
        let frame = Prepared::new(&volume, &tf, &cam, &s).unwrap();
        let hit = first_hit(&frame, 32, 32, HIT_SHARE).expect("the centre pixel shows the sphere");
        let c = 16.0;
        // The camera looks down -x: the surface it sees is at x = c + R (within a step).
        assert!((hit.voxel.x - (c + R)).abs() <= 0.75, "{hit:?}");
        assert!((hit.voxel.y - c).abs() < 0.6 && (hit.voxel.z - c).abs() < 0.6, "{hit:?}");
        assert!(hit.value >= 0.5, "{hit:?}");
        assert_eq!(hit.patient, volume.patient_from_voxel(hit.voxel));
        // Every pixel: a hit exactly where the rendered image is lit.
        let image = voxcast_core::render(&volume, &tf, &cam, &s).unwrap().image;
        for y in 0..64 {
            for x in 0..64 {
                let lit = image.pixel(x, y)[0] > 0;
                let picked = first_hit(&frame, x, y, HIT_SHARE);
                if let Some(h) = picked {
                    assert!((h.voxel - glam::Vec3::splat(c)).length() <= R + 1.0, "({x}, {y}): {h:?}");
                }
                assert!(picked.is_none() || lit, "({x}, {y}): picked where nothing shows");
            }
        }
        assert_eq!(first_hit(&frame, 0, 0, HIT_SHARE), None, "beside the sphere");
        assert_eq!(first_hit(&frame, 64, 10, HIT_SHARE), None, "outside the frame");
    }

    fn a_crop_moves_the_hit_to_the_cut_face_and_a_translucent_shell_is_seen_through() {
        let volume = sphere();
        let cam = ortho_along_x();
        let crop = Crop { hi: [0.5, 1.0, 1.0], ..Crop::default() };
        let s = RenderSettings { width: 64, height: 64, crop, ..RenderSettings::default() };
        let tf = opaque_above_half(1.0);
        let hit = first_hit(&Prepared::new(&volume, &tf, &cam, &s).unwrap(), 32, 32, HIT_SHARE).unwrap();
        // The crop keeps x up to half the box (16.5 in voxel coordinates, the box being
        // [-0.5, 32.5]): the cut face.
        assert!((hit.voxel.x - 16.0).abs() <= 0.75, "{hit:?}");
        // At 0.05 a reference step (0.025 a sample at step 0.5) the centre ray composites
        // 1 - 0.975^40 = 0.64 through the sphere's 40 samples; half of that is in front after
        // about 15 samples, 7.5 voxels in (the surface's ramp aside).
        let faint = opaque_above_half(0.05);
        let s = RenderSettings { width: 64, height: 64, ..RenderSettings::default() };
        let deep = first_hit(&Prepared::new(&volume, &faint, &cam, &s).unwrap(), 32, 32, HIT_SHARE).unwrap();
        let depth = 16.0 + R - deep.voxel.x;
        assert!((6.5..9.0).contains(&depth), "{deep:?}: {depth} voxels in");
        // A table that shows nothing: no hit anywhere.
        let clear = opaque_above_half(0.0);
        assert_eq!(first_hit(&Prepared::new(&volume, &clear, &cam, &s).unwrap(), 32, 32, HIT_SHARE), None);
    }
}

both! {
    fn the_isosurface_and_the_maximum_projection_hit_where_they_show() {
        use voxcast_core::RenderMode;
        let volume = sphere();
        let cam = ortho_along_x();
        let tf = opaque_above_half(1.0);
        let base = RenderSettings { width: 64, height: 64, ..RenderSettings::default() };
        let iso = RenderSettings { mode: RenderMode::Isosurface, iso_value: 0.5, ..base };
        let hit = first_hit(&Prepared::new(&volume, &tf, &cam, &iso).unwrap(), 32, 32, HIT_SHARE).unwrap();
        assert!((hit.voxel.x - 26.0).abs() <= 0.75 && hit.value >= 0.5, "{hit:?}");
        // The maximum (1, inside) is first met just inside the surface.
        let mip = RenderSettings { mode: RenderMode::Mip, ..base };
        let hit = first_hit(&Prepared::new(&volume, &tf, &cam, &mip).unwrap(), 32, 32, HIT_SHARE).unwrap();
        assert!(hit.value == 1.0 && hit.voxel.x <= 26.0 && hit.voxel.x > 24.0, "{hit:?}");
        let minip = RenderSettings { mode: RenderMode::MinIp, ..base };
        assert_eq!(first_hit(&Prepared::new(&volume, &tf, &cam, &minip).unwrap(), 32, 32, HIT_SHARE), None);
    }
}
