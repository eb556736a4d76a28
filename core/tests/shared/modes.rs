//! Render modes (`voxcast_core::pipeline::projection`): projections and the isosurface against
//! analytic answers and a plain per-sample implementation; the four-lane path and leaping exact.

use crate::common::ortho_along_x;
use glam::Vec3;
use voxcast_core::pipeline::projection::refine_crossing;
use voxcast_core::procedural::{Field, head_phantom, sample_field};
use voxcast_core::sampling::Grid;
use voxcast_core::{
    Lighting, Material, OrbitCamera, Pipeline, Prepared, Preset, Reconstruction, RenderMode, RenderSettings,
    RenderStats, Volume, VoxelData, Window, render, to_rgba8,
};

const PROJECTIONS: [RenderMode; 3] = [RenderMode::Mip, RenderMode::MinIp, RenderMode::Average];

/// A ball of radius `r` (world units, the `[-1, 1]^3` grid of `sample_field`) as the solid
/// `{v >= 0}` of `v = r - |p - centre|`.
fn ball(dims: [usize; 3], centre: Vec3, r: f32) -> Volume {
    let d = sample_field(&Field::SphereDistance { centre }, dims);
    let VoxelData::F32(v) = d.data() else { unreachable!() };
    Volume::new(dims, d.spacing().to_array(), VoxelData::F32(v.iter().map(|x| r - x).collect())).unwrap()
}

/// The plain projection: every sample of every ray by `Reconstruction::value_grad`, folded in f64.
fn plain_projection(volume: &Volume, cam: &OrbitCamera, s: &RenderSettings) -> Vec<u8> {
    let tf = Preset::HeadPhantom.transfer_function();
    let prepared = Prepared::new(volume, &tf, cam, s).unwrap();
    let VoxelData::F32(data) = volume.data() else { panic!("f32 volumes only") };
    let grid = Grid::new(volume, data);
    let (vmin, vmax) = volume.value_range();
    let window = s.window.unwrap_or_else(|| Window::spanning(vmin, vmax));
    let mut out = Vec::new();
    for py in 0..s.height {
        for px in 0..s.width {
            let px_rgba = match prepared.rays.segment(px, py) {
                None => to_rgba8(s.background),
                Some(ray) => {
                    let values: Vec<f64> = (0..ray.samples)
                        .map(|k| f64::from(s.reconstruction.value_grad(&grid, ray.start + ray.delta * k as f32).0))
                        .collect();
                    // MinIP: from the first sample the transfer function shows to the last.
                    let shown = |v: f64| prepared.lut.lookup(v as f32).alpha > s.skip_threshold;
                    let span = values.iter().position(|&v| shown(v)).zip(values.iter().rposition(|&v| shown(v)));
                    let v = match s.mode {
                        RenderMode::Mip => Some(values.iter().copied().fold(f64::NEG_INFINITY, f64::max) as f32),
                        RenderMode::MinIp => {
                            span.map(|(a, b)| values[a..=b].iter().copied().fold(f64::INFINITY, f64::min) as f32)
                        }
                        _ => {
                            let sum: f64 = values.iter().map(|&v| f64::from(v as f32 - vmin)).sum();
                            Some((sum / values.len() as f64) as f32 + vmin)
                        }
                    };
                    match v {
                        Some(v) => {
                            let g = window.grey(v);
                            to_rgba8([g, g, g, 1.0])
                        }
                        None => to_rgba8(s.background),
                    }
                }
            };
            out.extend_from_slice(&px_rgba);
        }
    }
    out
}

/// The counters with the leapt samples put back where they would have gone had they been
/// taken: a projection composites every sample, an isosurface ray skips every one before its
/// hit (and a leapt sample is never the hit).
fn without_leapt(mode: RenderMode, s: RenderStats) -> RenderStats {
    let mut s = RenderStats { samples: s.samples + s.samples_leapt, samples_leapt: 0, render_seconds: 0.0, ..s };
    if mode == RenderMode::Isosurface {
        s.samples_skipped += s.samples - s.samples_skipped - s.samples_composited;
    } else {
        s.samples_composited += s.samples - s.samples_skipped - s.samples_composited;
    }
    s
}

both! {
    fn minip_spans_the_body_the_transfer_function_shows() {
        // A ball of tissue (100) in air (-1000) with an air pocket (0) inside it; the transfer
        // function shows values from 50 up. Looking down x, a ray through the pocket shows its
        // 0 (air inside the body counts), a ray through tissue only its tissue, a ray past the
        // ball the background, not the air's -1000.
        let dims = [33, 33, 33];
        let n = 48;
        let r = |c: Vec3| sample_field(&Field::SphereDistance { centre: c }, dims);
        let (outer, inner) = (r(Vec3::ZERO), r(Vec3::new(0.0, 0.3, 0.0)));
        let (VoxelData::F32(a), VoxelData::F32(b)) = (outer.data(), inner.data()) else { unreachable!() };
        let v: Vec<f32> =
            a.iter().zip(b).map(|(&a, &b)| if a > 0.8 { -1000.0 } else if b < 0.3 { 0.0 } else { 100.0 }).collect();
        let volume = Volume::new(dims, outer.spacing().to_array(), VoxelData::F32(v)).unwrap();
        let (lo, hi) = volume.value_range();
        let at = |x: f32| (x - lo) / (hi - lo);
        let tf = voxcast_core::TransferFunction {
            opacity: vec![
                voxcast_core::OpacityPoint { x: 0.0, alpha: 0.0 },
                voxcast_core::OpacityPoint { x: at(50.0), alpha: 0.0 },
                voxcast_core::OpacityPoint { x: at(51.0), alpha: 0.5 },
                voxcast_core::OpacityPoint { x: 1.0, alpha: 0.5 },
            ],
            ..Preset::Ramp.transfer_function()
        };
        let window = Window { level: 50.0, width: 100.0 };
        let background = [0.2, 0.3, 0.4, 1.0];
        let s = RenderSettings { width: n, height: n, mode: RenderMode::MinIp, window: Some(window), background, ..RenderSettings::default() };
        let cam = ortho_along_x();
        let frame = render(&volume, &tf, &cam, &s).unwrap();
        let prepared = Prepared::new(&volume, &tf, &cam, &s).unwrap();
        let (mut pocket, mut tissue, mut outside) = (0, 0, 0);
        for py in 0..n {
            for px in 0..n {
                let (o, _) = prepared.rays.view.ray(px, py);
                let (y, z) = (o.y, o.z);
                let got = frame.image.pixel(px, py);
                // Within 0.15 of the pocket's axis every corner of a sample's cell is in it.
                if ((y - 0.3).powi(2) + z * z).sqrt() < 0.15 {
                    assert_eq!(got[0], 0, "({px}, {py}) through the pocket: its 0 is black in the window");
                    pocket += 1;
                } else if (y * y + z * z).sqrt() < 0.6 && ((y - 0.3).powi(2) + z * z).sqrt() > 0.42 {
                    assert!(got[0] >= 126, "({px}, {py}) through tissue only: {got:?}");
                    tissue += 1;
                } else if (y * y + z * z).sqrt() > 1.0 && y.abs() <= 1.0 && z.abs() <= 1.0 {
                    assert_eq!(got, to_rgba8(background), "({px}, {py}) past the ball: the background");
                    outside += 1;
                }
            }
        }
        assert!(pocket >= 8 && tissue > 60 && outside > 50, "{pocket} {tissue} {outside}");
        // Without the span every ray would take the air's -1000 (black): the point of it.
        assert!(frame.image.rgba.chunks(4).filter(|p| p[0] == 0).count() < (n * n / 4) as usize);
    }

    fn minip_leaps_keep_the_air_between_shown_samples() {
        // Tissue (100) on both sides of an air gap (0) along x, the gap's last voxel on the ray's
        // way (x descending) one past a macrocell's first voxel (macrocells of 4 voxels, sharing
        // their faces), so that at some sample phases the first shown sample after the gap lies
        // in a macrocell of tissue alone: a leap there must not drop the gap's 0.
        let dims = [33, 5, 5];
        let v: Vec<f32> = (0..33 * 25).map(|n| if (13..=18).contains(&(n % 33)) { 0.0 } else { 100.0 }).collect();
        let volume = Volume::new(dims, [1.0; 3], VoxelData::F32(v)).unwrap();
        let tf = voxcast_core::TransferFunction {
            opacity: vec![
                voxcast_core::OpacityPoint { x: 0.0, alpha: 0.0 },
                voxcast_core::OpacityPoint { x: 0.5, alpha: 0.0 },
                voxcast_core::OpacityPoint { x: 0.51, alpha: 0.5 },
                voxcast_core::OpacityPoint { x: 1.0, alpha: 0.5 },
            ],
            ..Preset::Ramp.transfer_function()
        };
        let cam = ortho_along_x();
        let window = Window { level: 50.0, width: 100.0 };
        let mut steps_tried = 0;
        for step in [0.7, 0.9, 1.0, 1.1, 1.3, 1.6, 1.9, 2.3, 2.9] {
            let s = RenderSettings { width: 12, height: 12, mode: RenderMode::MinIp, window: Some(window), step, ..RenderSettings::default() };
            let plain = render(&volume, &tf, &cam, &RenderSettings { empty_space_skipping: false, simd: false, ..s }).unwrap();
            for (simd, ess) in [(false, true), (true, true)] {
                let f = render(&volume, &tf, &cam, &RenderSettings { simd, empty_space_skipping: ess, ..s }).unwrap();
                assert_eq!(f.image, plain.image, "step {step} simd {simd}");
            }
            // Every ray through the volume crosses the gap, whose 0 is black at this window.
            let through: Vec<&[u8]> = plain.image.rgba.chunks(4).filter(|p| p[3] == 255 && p[0] != 0).collect();
            assert!(through.iter().all(|p| p[0] < 40), "step {step}: {:?}", &through[..through.len().min(4)]);
            steps_tried += 1;
        }
        assert_eq!(steps_tried, 9);
    }

    fn mip_and_minip_of_a_linear_field_along_x_are_its_values_on_the_faces() {
        // v = 0.5 x + 0.25 y - 0.2 z + 1 on [-1, 1]^3; looking down -x (image right +y, up +z) the
        // first sample lies in the outer half voxel of x = +1 (clamped: exactly the face's value)
        // and the last in that of x = -1.
        let field = Field::Linear { coeffs: Vec3::new(0.5, 0.25, -0.2), offset: 1.0 };
        let volume = sample_field(&field, [17, 17, 17]);
        let cam = ortho_along_x();
        let window = Window { level: 1.0, width: 2.0 };
        // Every value shown, so that MinIP's span is the whole ray.
        let tf = voxcast_core::TransferFunction {
            opacity: vec![voxcast_core::OpacityPoint { x: 0.0, alpha: 0.5 }, voxcast_core::OpacityPoint { x: 1.0, alpha: 0.5 }],
            ..Preset::Ramp.transfer_function()
        };
        for (mode, x) in [(RenderMode::Mip, 1.0), (RenderMode::MinIp, -1.0)] {
            let s = RenderSettings { width: 48, height: 48, mode, window: Some(window), ..RenderSettings::default() };
            let frame = render(&volume, &tf, &cam, &s).unwrap();
            let prepared = Prepared::new(&volume, &tf, &cam, &s).unwrap();
            let mut checked = 0;
            for py in 0..48 {
                for px in 0..48 {
                    let (o, _) = prepared.rays.view.ray(px, py);
                    // Only rays through the voxel centres' cube, where no y or z clamping occurs.
                    if o.y.abs() > 1.0 || o.z.abs() > 1.0 {
                        continue;
                    }
                    let v = field.value(Vec3::new(x, o.y, o.z));
                    let g = window.grey(v);
                    let want = to_rgba8([g, g, g, 1.0]);
                    let got = frame.image.pixel(px, py);
                    assert!(got[0].abs_diff(want[0]) <= 1, "{mode:?} at ({px}, {py}): {got:?} against {want:?}");
                    assert_eq!(got[3], 255);
                    checked += 1;
                }
            }
            assert!(checked > 500, "{checked}");
        }
    }

    fn projections_equal_a_plain_per_sample_implementation() {
        let volume = sample_field(&Field::MARSCHNER_LOBB, [21, 19, 23]);
        let cams = [OrbitCamera::default(), OrbitCamera { azimuth_deg: 200.0, elevation_deg: -40.0, zoom: 1.6, ..OrbitCamera::default() }];
        let tf = Preset::HeadPhantom.transfer_function();
        for cam in cams {
            for mode in PROJECTIONS {
                for reconstruction in [Reconstruction::TrilinearCentral, Reconstruction::CatmullRom] {
                    for window in [None, Some(Window { level: 0.45, width: 0.3 })] {
                        let s = RenderSettings { width: 32, height: 28, mode, reconstruction, window, step: 0.7, ..RenderSettings::default() };
                        let frame = render(&volume, &tf, &cam, &s).unwrap();
                        assert_eq!(frame.image.rgba, plain_projection(&volume, &cam, &s), "{mode:?} {reconstruction:?}");
                    }
                }
            }
        }
    }

    fn isosurface_of_a_ball_has_its_silhouette_and_its_normals() {
        // Solid {r - |p| >= 0}: a ball of radius 0.6. Orthographic along x, lit by the headlight
        // with ambient 0 and no highlight: each hit pixel is |N.L| = sqrt(1 - rho^2 / r^2).
        let r = 0.6;
        let volume = ball([41, 41, 41], Vec3::ZERO, r);
        let mut tf = Preset::HeadPhantom.transfer_function();
        for c in &mut tf.colour {
            c.rgb = [1.0, 1.0, 1.0];
        }
        let lighting = Lighting {
            material: Material { ambient: 0.0, diffuse: 1.0, specular: 0.0, shininess: 8.0 },
            ..Lighting::default()
        };
        let cam = ortho_along_x();
        let (w, h) = (64, 64);
        let s = RenderSettings { width: w, height: h, mode: RenderMode::Isosurface, iso_value: 0.0, lighting, step: 1.0, ..RenderSettings::default() };
        let frame = render(&volume, &tf, &cam, &s).unwrap();
        let prepared = Prepared::new(&volume, &tf, &cam, &s).unwrap();
        let (mut hits, mut inside) = (0, 0.0f64);
        let mut worst: f32 = 0.0;
        for py in 0..h {
            for px in 0..w {
                let (o, _) = prepared.rays.view.ray(px, py);
                let rho = (o.y * o.y + o.z * o.z).sqrt();
                let p = frame.image.pixel(px, py);
                let hit = p[0] > 0;
                hits += u32::from(hit);
                if rho < r {
                    inside += 1.0;
                }
                // Away from the rim (where a ray can slip between samples), hit exactly inside.
                if rho < r - 0.05 {
                    assert!(hit, "missed ({px}, {py}) at rho {rho}");
                    let want = (1.0 - (rho / r).powi(2)).sqrt();
                    worst = worst.max((f32::from(p[0]) / 255.0 - want).abs());
                } else if rho > r + 0.05 {
                    assert_eq!(p, [0, 0, 0, 255], "({px}, {py}) at rho {rho}");
                }
            }
        }
        // Silhouette radius from the hit area, within 2 % of r.
        let radius_ratio = (f64::from(hits) / inside).sqrt();
        assert!((radius_ratio - 1.0).abs() < 0.02, "silhouette radius ratio {radius_ratio}");
        assert!(worst < 0.03, "shading off the analytic |N.L| by {worst}");
        assert_eq!(frame.stats.samples_composited, u64::from(hits));
        assert_eq!(frame.stats.rays_terminated, u64::from(hits));
    }

    fn a_refined_hit_lies_on_the_sphere_where_the_sample_does_not() {
        // Along the ray p(t) = (1 - 0.3 t, 0.2, 0.1) the field r - |p| crosses 0 where
        // |p| = r; one step brackets it, refinement lands within 1e-4 of the root.
        let r = 0.6f32;
        let value = |t: f32| r - Vec3::new(1.0 - 0.3 * t, 0.2, 0.1).length();
        let root = 1.0 - (r * r - 0.05f32).sqrt();
        let t_root = root / 0.3;
        let (a, b) = (t_root.floor(), t_root.floor() + 1.0);
        assert!(value(a) < 0.0 && value(b) >= 0.0);
        let t = refine_crossing(value, a, b, 0.0);
        assert!((t - t_root).abs() < 1e-4, "{t} against {t_root}");
        assert!((b - t_root).abs() > 0.05, "the test needs a root away from the sample");
    }

    fn four_lanes_equal_the_scalar_loop_and_leaping_is_exact_in_every_mode() {
        let phantom = head_phantom([40, 36, 20]);
        let ml = sample_field(&Field::MARSCHNER_LOBB, [25, 25, 25]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cams = [OrbitCamera::default(), OrbitCamera { azimuth_deg: 100.0, elevation_deg: -30.0, zoom: 1.4, ..OrbitCamera::default() }];
        let mut leapt = [0u64; 5];
        for (volume, iso) in [(&phantom, 100.0), (&ml, 0.55)] {
            for cam in cams {
                for (m, mode) in RenderMode::ALL.into_iter().enumerate().skip(1) {
                    for reconstruction in Reconstruction::ALL {
                        for (jitter, step) in [(false, 0.5), (true, 0.9)] {
                            let s = RenderSettings {
                                width: 36, height: 30, mode, reconstruction, jitter, step, iso_value: iso, ..RenderSettings::default()
                            };
                            let base = render(volume, &tf, &cam, &RenderSettings { simd: false, empty_space_skipping: false, ..s }).unwrap();
                            for (simd, ess) in [(true, false), (false, true), (true, true)] {
                                let f = render(volume, &tf, &cam, &RenderSettings { simd, empty_space_skipping: ess, ..s }).unwrap();
                                let what = format!("{mode:?} {reconstruction:?} jitter {jitter} simd {simd} ess {ess}");
                                assert_eq!(f.image, base.image, "{what}");
                                assert_eq!(without_leapt(mode, f.stats), without_leapt(mode, base.stats), "{what}");
                                assert_eq!(f.stats.samples + f.stats.samples_leapt, base.stats.samples, "{what}");
                                assert_eq!(f.stats.samples, f.stats.samples_skipped + f.stats.samples_composited, "{what}");
                                if !ess {
                                    assert_eq!(f.stats.samples, base.stats.samples, "{what}");
                                }
                                if ess {
                                    leapt[m] += f.stats.samples_leapt;
                                }
                            }
                        }
                    }
                }
            }
        }
        // MIP, MinIP, the average (the phantom's air is exactly its minimum, 0) and the
        // isosurface all leap somewhere.
        for (m, mode) in RenderMode::ALL.into_iter().enumerate().skip(1) {
            assert!(leapt[m] > 0, "{mode:?} never leapt");
        }
    }

    fn the_modes_ignore_the_pipeline_and_the_default_mode_is_compositing() {
        let volume = head_phantom([24, 24, 16]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera::default();
        for mode in [RenderMode::Mip, RenderMode::Isosurface] {
            let s = RenderSettings { width: 24, height: 24, mode, iso_value: 120.0, ..RenderSettings::default() };
            let fused = render(&volume, &tf, &cam, &s).unwrap();
            let levoy = render(&volume, &tf, &cam, &RenderSettings { pipeline: Pipeline::Levoy, ..s }).unwrap();
            assert_eq!(fused.image, levoy.image);
            assert!(!levoy.stats.rgbo_built);
        }
        assert_eq!(RenderSettings::default().mode, RenderMode::Composite);
        let s = RenderSettings { width: 24, height: 24, ..RenderSettings::default() };
        let mip = render(&volume, &tf, &cam, &RenderSettings { mode: RenderMode::Mip, ..s }).unwrap();
        assert_ne!(render(&volume, &tf, &cam, &s).unwrap().image, mip.image);
    }

    fn bad_mode_settings_are_errors() {
        let volume = head_phantom([8, 8, 8]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera::default();
        let s = RenderSettings { width: 8, height: 8, ..RenderSettings::default() };
        for bad in [
            RenderSettings { mode: RenderMode::Isosurface, iso_value: f32::NAN, ..s },
            RenderSettings { mode: RenderMode::Mip, window: Some(Window { level: 0.0, width: 0.0 }), ..s },
            RenderSettings { mode: RenderMode::Mip, window: Some(Window { level: f32::INFINITY, width: 1.0 }), ..s },
        ] {
            assert!(render(&volume, &tf, &cam, &bad).is_err(), "{bad:?}");
        }
        for name in ["composite", "mip", "minip", "average", "isosurface"] {
            assert_eq!(RenderMode::from_name(name).unwrap().name(), name);
        }
        assert!(RenderMode::from_name("xray").is_none());
    }
}
