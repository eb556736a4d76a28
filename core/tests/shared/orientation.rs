//! Patient space: a volume's orientation places it in LPS, rays are turned into its voxel axes,
//! and the same anatomy renders the same image however it is stored.

use glam::{Mat3, Vec3};
use voxcast_core::{
    ColourPoint, Image, Light, Lighting, OpacityPoint, OrbitCamera, Orientation, Pipeline, Prepared, Projection,
    RenderSettings, TransferFunction, Volume, VoxelData, render,
};

/// An asymmetric "head" in patient mm about the volume's centre: a skull-sized blob, a nose
/// anterior (`-y`), a crown superior (`+z`) and an ear on the patient's left (`+x`). It is 0 far
/// out and has a plateau of 0.85 in the middle, so every grid that covers it has the value range
/// [0, 0.85] exactly (the transfer function is relative to the range).
fn anatomy(p: Vec3) -> f32 {
    let blob = |c: Vec3, sigma: f32, a: f32| a * (-(p - c).length_squared() / (2.0 * sigma * sigma)).exp();
    let v = blob(Vec3::ZERO, 6.0, 1.0)
        + blob(Vec3::new(0.0, -8.0, 2.0), 2.5, 0.5)
        + blob(Vec3::new(0.0, 0.0, 9.0), 3.0, 0.4)
        + blob(Vec3::new(7.0, 1.0, -3.0), 2.5, 0.45);
    (v - 0.05).clamp(0.0, 0.85)
}

/// `anatomy` sampled on a grid of `dims` and `spacing` whose voxel axes point along the columns
/// of `rigid` (an orthogonal matrix), centred on the patient origin.
fn sampled(dims: [usize; 3], spacing: [f32; 3], rigid: Mat3) -> Volume {
    let c = (Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) - Vec3::ONE) * 0.5;
    let s = Vec3::from(spacing);
    let mut data = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = Vec3::new(i as f32, j as f32, k as f32);
                data.push(anatomy(rigid * ((p - c) * s)));
            }
        }
    }
    let origin = rigid * (-c * s);
    let o = Orientation::new(
        [rigid.x_axis.to_array(), rigid.y_axis.to_array(), rigid.z_axis.to_array()],
        origin.to_array(),
    )
    .unwrap();
    Volume::new(dims, spacing, VoxelData::F32(data)).unwrap().with_orientation(o)
}

fn tf() -> TransferFunction {
    TransferFunction {
        colour: vec![
            ColourPoint { x: 0.2, rgb: [0.9, 0.6, 0.4] },
            ColourPoint { x: 0.5, rgb: [1.0, 1.0, 0.9] },
            ColourPoint { x: 0.85, rgb: [0.4, 0.6, 1.0] },
        ],
        opacity: vec![
            OpacityPoint { x: 0.2, alpha: 0.0 },
            OpacityPoint { x: 0.35, alpha: 0.5 },
            OpacityPoint { x: 0.6, alpha: 0.1 },
            OpacityPoint { x: 1.0, alpha: 0.9 },
        ],
        gradient_opacity: None,
    }
}

fn cameras() -> Vec<OrbitCamera> {
    vec![
        OrbitCamera::default(),
        OrbitCamera {
            azimuth_deg: 35.0,
            elevation_deg: -25.0,
            projection: Projection::Orthographic,
            ..OrbitCamera::default()
        },
        OrbitCamera { azimuth_deg: 170.0, elevation_deg: 60.0, zoom: 1.3, ..OrbitCamera::default() },
    ]
}

fn settings() -> Vec<RenderSettings> {
    let base = RenderSettings { width: 40, height: 40, parallel: false, ..RenderSettings::default() };
    let directional = Lighting { light: Light::Directional(Vec3::new(0.3, -1.0, 0.5)), ..Lighting::default() };
    vec![
        base,
        RenderSettings { pipeline: Pipeline::Levoy, ..base },
        RenderSettings { lighting: directional, ..base },
        RenderSettings { simd: false, jitter: true, ..base },
    ]
}

fn image(volume: &Volume, camera: &OrbitCamera, s: &RenderSettings) -> Image {
    render(volume, &tf(), camera, s).unwrap().image
}

/// `(mean, max)` absolute difference per channel, and how many pixels differ at all.
fn compare(a: &Image, b: &Image) -> (f64, u8, usize) {
    let (mean, max) = a.difference(b);
    let differing = a.rgba.chunks(4).zip(b.rgba.chunks(4)).filter(|(x, y)| x != y).count();
    (mean, max, differing)
}

fn covered(a: &Image) -> usize {
    a.rgba.chunks(4).filter(|p| p[0] > 10 || p[1] > 10 || p[2] > 10).count()
}

/// Signed permutations: every permutation of the axes with every sign pattern.
fn signed_permutations() -> Vec<Mat3> {
    let perms = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
    let mut out = Vec::new();
    for p in perms {
        for signs in 0..8u32 {
            let col = |a: usize| {
                let mut v = Vec3::ZERO;
                v[p[a]] = if signs >> a & 1 == 1 { -1.0 } else { 1.0 };
                v
            };
            out.push(Mat3::from_cols(col(0), col(1), col(2)));
        }
    }
    out
}

fn rotation(axis: Vec3, degrees: f32) -> Mat3 {
    Mat3::from_axis_angle(axis.normalize(), degrees.to_radians())
}

both! {
    fn patient_positions_of_a_permuted_flipped_volume_are_the_files() {
        // Voxel axes: i towards anterior (-y), j towards the patient's right (-x), k superior.
        let o = Orientation::new([[0.0, -1.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 0.5]], [10.0, 20.0, -5.0]).unwrap();
        assert_eq!(o.code(), "ARS");
        assert_eq!(o.rigid(), o.direction());
        let v = Volume::new([3, 4, 5], [0.5, 2.0, 1.5], VoxelData::U8(vec![0; 60])).unwrap().with_orientation(o);
        assert_eq!(v.patient_from_voxel(Vec3::ZERO), Vec3::new(10.0, 20.0, -5.0));
        // One voxel along i is 0.5 mm anterior; along j 2 mm to the right; along k 1.5 mm up.
        assert_eq!(v.patient_from_voxel(Vec3::X), Vec3::new(10.0, 19.5, -5.0));
        assert_eq!(v.patient_from_voxel(Vec3::Y), Vec3::new(8.0, 20.0, -5.0));
        assert_eq!(v.patient_from_voxel(Vec3::Z), Vec3::new(10.0, 20.0, -3.5));
        assert_eq!(v.patient_from_voxel(Vec3::new(2.0, 3.0, 4.0)), Vec3::new(4.0, 19.0, 1.0));
        assert_eq!(v.patient_centre(), Vec3::new(7.0, 19.5, -2.0));
        for p in [Vec3::ZERO, Vec3::new(2.0, 3.0, 4.0), Vec3::new(0.25, 1.5, 3.75)] {
            // The world frame is patient space about the centre, and voxel_from_world inverts it.
            let w = v.world_from_voxel(p);
            assert!((w - (v.patient_from_voxel(p) - v.patient_centre())).abs().max_element() < 1e-5, "{p}");
            assert!((v.voxel_from_world(w) - p).abs().max_element() < 1e-5, "{p}");
        }
        // The orientation's letters for the identity and a NIfTI-like RAS frame.
        assert_eq!(Orientation::IDENTITY.code(), "LPS");
        assert_eq!(Orientation::from_code("RAS", [0.0; 3]).unwrap().direction(), Mat3::from_diagonal(Vec3::new(-1.0, -1.0, 1.0)));
        assert_eq!(Orientation::from_code("lpi", [0.0; 3]).unwrap().code(), "LPI");
        for bad in ["", "LP", "LPSS", "LLS", "XPS", "RLS"] {
            assert!(Orientation::from_code(bad, [0.0; 3]).is_none(), "{bad}");
        }
    }

    fn a_regridded_volume_stays_where_the_volume_is() {
        // Another grid over the same box: the same axes, the same patient box and centre; the
        // same counts keep spacing and orientation exactly.
        let o = Orientation::new([[0.0, -1.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 0.5]], [10.0, 20.0, -5.0]).unwrap();
        let v = Volume::new([9, 6, 5], [0.5, 2.0, 1.5], VoxelData::U8(vec![3; 270])).unwrap().with_orientation(o);
        let r = v.regridded([5, 3, 5], VoxelData::U8(vec![1; 75])).unwrap();
        assert_eq!((r.dims(), r.orientation().direction()), ([5, 3, 5], o.direction()));
        assert_eq!(r.spacing(), Vec3::new(0.9, 4.0, 1.5));
        for (a, b) in [(Vec3::splat(-0.5), Vec3::splat(-0.5)), (Vec3::new(8.5, 5.5, 4.5), Vec3::new(4.5, 2.5, 4.5))] {
            assert!((v.patient_from_voxel(a) - r.patient_from_voxel(b)).abs().max_element() < 1e-5, "{a} {b}");
        }
        assert!((v.patient_centre() - r.patient_centre()).abs().max_element() < 1e-5);
        let same = v.regridded(v.dims(), VoxelData::U8(vec![1; 270])).unwrap();
        assert_eq!((same.spacing(), *same.orientation()), (v.spacing(), o));
        assert!(v.regridded([0, 3, 5], VoxelData::U8(vec![])).is_err());
    }

    fn every_ray_sample_lies_on_the_world_ray_of_its_pixel() {
        for rigid in [rotation(Vec3::new(1.0, 2.0, 0.5), 37.0), Mat3::from_cols(Vec3::NEG_Z, Vec3::X, Vec3::NEG_Y)] {
            let v = sampled([12, 10, 14], [1.0, 1.5, 0.8], rigid);
            let transfer = tf();
            for camera in cameras() {
                let p = Prepared::new(&v, &transfer, &camera, &RenderSettings { width: 9, height: 7, ..RenderSettings::default() })
                    .unwrap();
                let mut hits = 0;
                for (px, py) in (0..9).flat_map(|x| (0..7).map(move |y| (x, y))) {
                    let Some(seg) = p.rays.segment(px, py) else { continue };
                    hits += 1;
                    let (o, d) = p.rays.view.ray(px, py);
                    for k in [0, seg.samples / 2, seg.samples - 1] {
                        let w = v.world_from_voxel(seg.start + seg.delta * k as f32);
                        let t = (w - o).dot(d);
                        assert!((o + d * t - w).length() < 1e-3, "sample {k} of pixel ({px}, {py}) is off the ray");
                        // Inside the domain box, within rounding.
                        let q = seg.start + seg.delta * k as f32;
                        let (lo, hi) = v.voxel_box();
                        assert!(q.cmpge(lo - 1e-3).all() && q.cmple(hi + 1e-3).all(), "{q}");
                    }
                    // The step is the world step: orientation never stretches it.
                    let step = (v.world_from_voxel(seg.delta) - v.world_from_voxel(Vec3::ZERO)).length();
                    assert!((step - p.rays.dt).abs() < 1e-5, "{step} vs {}", p.rays.dt);
                }
                assert!(hits >= 10, "{hits}");
            }
        }
    }

    fn nearest_rotation_is_exact_for_permutations_and_orthonormal_for_sheared_axes() {
        for m in signed_permutations() {
            let o = Orientation::new([m.x_axis.to_array(), m.y_axis.to_array(), m.z_axis.to_array()], [0.0; 3]).unwrap();
            assert_eq!(o.rigid(), m);
            assert_eq!(o.shear(), 0.0);
            assert!(o.is_axis_aligned());
        }
        // Rounding of an oblique matrix as a file prints it (6 digits): orthonormalised, no note.
        let r = rotation(Vec3::new(0.2, -1.0, 0.7), 23.0);
        let printed = |c: Vec3| c.to_array().map(|x| (x * 1e6).round() / 1e6);
        let o = Orientation::new([printed(r.x_axis), printed(r.y_axis), printed(r.z_axis)], [0.0; 3]).unwrap();
        assert!(o.shear() < 1e-5 && o.shear() < Orientation::SHEAR_NOTE, "{}", o.shear());
        assert!((o.rigid().transpose() * o.rigid() - Mat3::IDENTITY).to_cols_array().iter().all(|x| x.abs() < 1e-6));
        // A gantry-tilt-like shear: k leans 10 degrees towards j.
        let tilt = 10f32.to_radians();
        let o = Orientation::new([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, tilt.sin(), tilt.cos()]], [0.0; 3]).unwrap();
        let q = o.rigid();
        assert!((q.transpose() * q - Mat3::IDENTITY).to_cols_array().iter().all(|x| x.abs() < 1e-6));
        assert!(q.determinant() > 0.999);
        assert!(o.shear() > Orientation::SHEAR_NOTE);
        // A left-handed oblique frame keeps its reflection.
        let o = Orientation::new([[0.0, 0.0, 1.0], [0.6, 0.8, 0.0], [0.8, -0.6, 0.0]], [0.0; 3]).unwrap();
        assert!(o.rigid().determinant() < -0.999, "{}", o.rigid().determinant());
    }

    fn identity_orientation_renders_the_unoriented_volume_exactly() {
        let plain = sampled([16, 18, 14], [1.0, 1.2, 0.9], Mat3::IDENTITY);
        let placed = plain.clone().with_orientation(Orientation::new(
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [100.0, -50.0, 30.0],
        ).unwrap());
        let bare = Volume::new(plain.dims(), plain.spacing().to_array(), plain.data().clone()).unwrap();
        for camera in cameras() {
            for s in settings() {
                let a = render(&bare, &tf(), &camera, &s).unwrap();
                let b = render(&placed, &tf(), &camera, &s).unwrap();
                assert_eq!(a.image, b.image);
                assert_eq!(a.stats.samples, b.stats.samples);
            }
        }
    }

    fn a_permuted_or_flipped_volume_renders_the_same_image_as_the_axis_aligned_anatomy() {
        let dims = [14usize, 16, 18];
        let spacing = [1.0f32, 1.25, 1.5];
        let reference = sampled(dims, spacing, Mat3::IDENTITY);
        let mut worst = (0.0f64, 0u8);
        for (n, m) in signed_permutations().into_iter().enumerate() {
            if n % 3 != 0 && n != 47 {
                continue; // 17 of the 48, keeping the test short; every sign pattern occurs
            }
            // The stored grid whose axis a points along column a of m: dims and spacing follow.
            let axis_of = |c: Vec3| (0..3).find(|&i| c[i] != 0.0).unwrap();
            let cols = [m.x_axis, m.y_axis, m.z_axis];
            let d = cols.map(|c| dims[axis_of(c)]);
            let s = cols.map(|c| spacing[axis_of(c)]);
            let stored = sampled(d, s, m);
            for camera in cameras() {
                for settings in settings() {
                    let (a, b) = (image(&reference, &camera, &settings), image(&stored, &camera, &settings));
                    assert!(covered(&a) > 100, "{}", covered(&a));
                    let (mean, max, _) = compare(&a, &b);
                    worst = (worst.0.max(mean), worst.1.max(max));
                    assert!(max <= 1 && mean < 0.02, "{m}: {mean} {max} ({camera:?}, {settings:?})");
                }
            }
        }
        eprintln!("signed permutations: worst mean {:.4}, max {} levels", worst.0, worst.1);
    }

    fn an_oblique_volume_renders_the_axis_aligned_anatomy_within_a_few_levels() {
        let reference = sampled([32, 32, 32], [1.0; 3], Mat3::IDENTITY);
        let flip = Mat3::from_diagonal(Vec3::new(1.0, -1.0, 1.0));
        let mut worst = (0.0f64, 0u8, f64::INFINITY);
        for rigid in [rotation(Vec3::new(1.0, 0.4, -0.3), 30.0), rotation(Vec3::new(-0.2, 1.0, 0.9), 63.0) * flip] {
            let stored = sampled([32, 32, 32], [1.0; 3], rigid);
            // The same voxels read without their orientation: what dropping it rendered before.
            let dropped = Volume::new(stored.dims(), stored.spacing().to_array(), stored.data().clone()).unwrap();
            for camera in cameras() {
                for settings in settings().into_iter().take(3) {
                    let a = image(&reference, &camera, &settings);
                    let (mean, max, _) = compare(&a, &image(&stored, &camera, &settings));
                    let (mean_dropped, _, _) = compare(&a, &image(&dropped, &camera, &settings));
                    worst = (worst.0.max(mean), worst.1.max(max), worst.2.min(mean_dropped));
                    assert!(mean < 0.25 && max <= 16, "{rigid}: mean {mean}, max {max}");
                    assert!(mean_dropped > 0.5 && mean_dropped > 10.0 * mean, "dropped: {mean_dropped} vs {mean}");
                }
            }
        }
        eprintln!("oblique: worst mean {:.4}, max {} levels; orientation dropped: at least {:.3}", worst.0, worst.1, worst.2);
    }
}
