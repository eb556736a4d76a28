//! Volume borders: no dark rim. The bounds asserted here are the ones stated in docs/decisions.md
//! ("Borders"): opacity follows each ray's chord through the domain box for every method and both
//! pipelines, face-on and oblique; shading at the silhouette equals the interior's; one-sided
//! differences at border voxels are exact on linear fields, and the cubics' clamped outer taps
//! are off by at most the bound stated below.

use crate::common::{Rng, ortho_along_x};
use glam::Vec3;
use voxcast_core::procedural::{Field, sample_field};
use voxcast_core::sampling::Grid;
use voxcast_core::{
    ColourPoint, OpacityPoint, OrbitCamera, Pipeline, Prepared, Projection, Reconstruction, RenderSettings,
    RgboPrecision, TransferFunction, Volume, VoxelData, intersect_box, system_clock,
};

/// Opacity per reference step of the test transfer function (constant over the value range).
const ALPHA: f32 = 0.1;
/// Grey of the test transfer function.
const GREY: f32 = 0.8;
const STEP: f32 = 0.5;

fn constant_tf() -> TransferFunction {
    TransferFunction {
        colour: vec![ColourPoint { x: 0.0, rgb: [GREY; 3] }],
        opacity: vec![OpacityPoint { x: 0.0, alpha: ALPHA }],
        gradient_opacity: None,
    }
}

/// How far below its chord's Beer–Lambert opacity a pixel may fall (8-bit output rounding), in
/// /255. Above it, one step's opacity more is allowed: a ray takes `ceil(chord / step)` samples.
const OPACITY_SLACK: f32 = 1.5;

/// Every method of both pipelines.
fn methods() -> Vec<RenderSettings> {
    let base = RenderSettings {
        width: 40,
        height: 40,
        step: STEP,
        early_termination: 1.0,
        background: [0.0; 4],
        parallel: false,
        ..RenderSettings::default()
    };
    let mut out: Vec<RenderSettings> = Reconstruction::ALL
        .into_iter()
        .map(|reconstruction| RenderSettings { pipeline: Pipeline::Fused, reconstruction, ..base })
        .collect();
    for rgbo_precision in [RgboPrecision::F32, RgboPrecision::U8] {
        out.push(RenderSettings { pipeline: Pipeline::Levoy, rgbo_precision, ..base });
    }
    out
}

fn grid_of(volume: &Volume) -> Grid<'_, f32> {
    let VoxelData::F32(d) = volume.data() else { panic!("f32 volume expected") };
    Grid::new(volume, d)
}

both! {
    fn silhouette_opacity_follows_the_chord_for_every_method_face_on_and_oblique() {
        // A linear field right up to the border, a transfer function of constant opacity: every
        // pixel's opacity is Beer–Lambert over its chord through the domain box. A rim (reads
        // outside the data, samples lost at the faces) would fall below it.
        let volume = sample_field(&Field::Linear { coeffs: Vec3::new(0.6, 0.3, 0.2), offset: 0.0 }, [10, 12, 8]);
        let tf = constant_tf();
        let oblique = OrbitCamera {
            azimuth_deg: 30.0,
            elevation_deg: 20.0,
            projection: Projection::Orthographic,
            ..OrbitCamera::default()
        };
        let per_step = 1.0 - (1.0 - ALPHA).powf(STEP);
        for camera in [ortho_along_x(), oblique] {
            for settings in methods() {
                let settings = RenderSettings { lighting: voxcast_core::Lighting { enabled: false, ..settings.lighting }, ..settings };
                let prepared = Prepared::new(&volume, &tf, &camera, &settings).unwrap();
                let frame = prepared.render(None, system_clock).unwrap();
                let (lo, hi) = volume.voxel_box();
                let (mut covered, mut edge) = (0, 0);
                let interior = frame.image.pixel(settings.width / 2, settings.height / 2);
                assert!(interior[3] > 150, "the centre pixel sees the volume: {interior:?}");
                for y in 0..settings.height {
                    for x in 0..settings.width {
                        let px = frame.image.pixel(x, y);
                        let (o, d) = prepared.rays.view.ray(x, y);
                        let inv = volume.spacing().recip();
                        let (o, d) = (o * inv + volume.centre_voxel(), d * inv);
                        let Some((t0, t1)) = intersect_box(o, d, lo, hi) else {
                            assert_eq!(px[3], 0, "{settings:?} pixel ({x}, {y}) misses the box");
                            continue;
                        };
                        // `t` is in world units (the direction is a unit world vector); opacity
                        // is per reference step of one smallest spacing.
                        let chord = (t1 - t0) / volume.spacing().min_element();
                        let expected = 1.0 - (1.0 - ALPHA).powf(chord);
                        let got = f32::from(px[3]) / 255.0;
                        let slack = OPACITY_SLACK / 255.0;
                        assert!(
                            got >= expected - slack && got <= expected + per_step + slack,
                            "{:?}/{:?} {camera:?} pixel ({x}, {y}): opacity {got} against {expected} over a chord of {chord} voxels",
                            settings.pipeline,
                            settings.reconstruction
                        );
                        covered += 1;
                        // Straight colour: the interior's wherever there is enough opacity for 8
                        // bits to carry it (8-bit RGBO storage darkens faint colour everywhere
                        // alike, docs/decisions.md "RGBO storage", so the interior is the yardstick).
                        if got > 0.05 {
                            for (c, r) in px[..3].iter().zip(&interior[..3]) {
                                assert!(
                                    (f32::from(*c) - f32::from(*r)).abs() <= 1.5 / got,
                                    "{:?}/{:?} pixel ({x}, {y}) colour {px:?} against the interior's {interior:?}",
                                    settings.pipeline,
                                    settings.reconstruction
                                );
                            }
                        }
                        if chord < 2.0 {
                            edge += 1;
                        }
                    }
                }
                assert!(covered > 400, "{covered} pixels cover the volume");
                if camera.azimuth_deg != 0.0 {
                    assert!(edge > 20, "the oblique view has {edge} pixels with chords under 2 voxels");
                }
            }
        }
    }

    fn shaded_silhouette_pixels_equal_the_interior_face_on() {
        // A field linear along the view axis, constant across the silhouette's faces: clamp-to-edge
        // and the one-sided differences keep the gradient exact there, so every covered pixel is
        // shaded like the centre one (a zero-padded read would tilt the normals at the rim).
        let volume = sample_field(&Field::Linear { coeffs: Vec3::new(1.0, 0.0, 0.0), offset: 0.0 }, [10, 12, 8]);
        let tf = constant_tf();
        for settings in methods() {
            let frame = Prepared::new(&volume, &tf, &ortho_along_x(), &settings).unwrap().render(None, system_clock).unwrap();
            let interior = frame.image.pixel(settings.width / 2, settings.height / 2);
            let mut covered = 0;
            for y in 0..settings.height {
                for x in 0..settings.width {
                    let px = frame.image.pixel(x, y);
                    if px[3] == 0 {
                        continue;
                    }
                    covered += 1;
                    let worst = px.iter().zip(&interior).map(|(a, b)| a.abs_diff(*b)).max().unwrap_or(0);
                    assert!(
                        worst <= 1,
                        "{:?}/{:?} pixel ({x}, {y}) {px:?} against the interior's {interior:?}",
                        settings.pipeline,
                        settings.reconstruction
                    );
                }
            }
            assert!(covered > 400, "{covered} pixels cover the volume");
        }
    }

    fn one_sided_differences_at_border_voxels_are_exact_on_linear_fields() {
        let coeffs = Vec3::new(0.5, -1.25, 2.0);
        let volume = sample_field(&Field::Linear { coeffs, offset: 0.1 }, [7, 6, 5]);
        let grid = grid_of(&volume);
        let [nx, ny, nz] = volume.dims();
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    // Eq. 3 at every voxel, faces, edges and corners included (Levoy's gradient).
                    let g = grid.grad_to_world(grid.central_difference(i, j, k));
                    assert!((g - coeffs).abs().max_element() < 1e-4, "voxel ({i}, {j}, {k}): {g}");
                }
            }
        }
        // Between the voxel centres, the border cells included: eq. 6 and the interpolated
        // central differences are exact; the cubics' outer tap is clamped, so within one voxel of
        // a face their derivative along its normal is off by up to half the true one and their
        // value by up to a sixth of a voxel's change (BORDER_BOUND).
        let n = Vec3::new(nx as f32, ny as f32, nz as f32) - Vec3::ONE;
        // Up to the last voxel centre itself (the limit from inside); beyond it the outer half
        // voxel's rule applies (tested below).
        let top = n;
        let per_voxel = coeffs * volume.spacing();
        for a in 0..=12 {
            for b in 0..=12 {
                for c in 0..=12 {
                    let p = Vec3::new(a as f32, b as f32, c as f32) / 12.0 * top;
                    let truth = coeffs.dot(volume.world_from_voxel(p)) + 0.1;
                    let in_border_cell = p.cmplt(Vec3::ONE) | p.cmpgt(n - Vec3::ONE);
                    for method in Reconstruction::ALL {
                        let (v, g) = method.value_grad(&grid, p);
                        let cubic = matches!(method, Reconstruction::CubicBSpline | Reconstruction::CatmullRom);
                        let (v_tol, g_tol) = if method == Reconstruction::CubicBSplinePrefiltered {
                            // Its mirror extension folds the ramp at each face: off by at most
                            // |per voxel| |z|^d at d whole voxels from a face, per axis and face
                            // (asserted in `prefilter.rs`).
                            let z = |d: Vec3| Vec3::new(0.268f32.powf(d.x), 0.268f32.powf(d.y), 0.268f32.powf(d.z));
                            let fold = per_voxel.abs() * (z(p.floor()) + z((n - p).floor()));
                            (fold.element_sum() * 1.05 + 1e-4, fold * 1.05 + Vec3::splat(1e-4))
                        } else if cubic && in_border_cell.any() {
                            let axes = Vec3::select(in_border_cell, per_voxel.abs(), Vec3::ZERO);
                            (axes.element_sum() / 6.0 + 1e-4, axes * 0.5 + Vec3::splat(1e-4))
                        } else {
                            (1e-4, Vec3::splat(1e-4))
                        };
                        assert!((v - truth).abs() <= v_tol, "{method:?} at {p}: value {v} against {truth}");
                        let err = (g - per_voxel).abs();
                        assert!(err.cmple(g_tol).all(), "{method:?} at {p}: gradient {g} against {per_voxel}");
                    }
                }
            }
        }
    }

    fn every_method_obeys_the_border_rule_on_both_faces_of_every_axis() {
        // The rule (core/src/sampling.rs, docs/decisions.md "Borders"): inside [0, n-1] the method's
        // own value and gradient, continuous up to the faces (at p = 0 and p = n-1 the limit from
        // inside); in the outer half voxel [-0.5, 0) and (n-1, n-0.5] the clamp-to-edge value, the
        // gradient component along that face's normal 0 and the other components those at the
        // clamped position. Probed on both faces of every axis, at random tangential positions.
        let mut rng = Rng::new(31);
        let dims = [7usize, 6, 5];
        let data = (0..dims[0] * dims[1] * dims[2]).map(|_| rng.range(0.0, 1.0)).collect();
        let volume = Volume::new(dims, [1.0; 3], VoxelData::F32(data)).unwrap();
        let grid = grid_of(&volume);
        let eps = 1e-4;
        for method in Reconstruction::ALL {
            let mut normal_at_faces = [0usize; 2];
            for axis in 0..3 {
                let n = dims[axis] as f32 - 1.0;
                for _ in 0..40 {
                    let base = Vec3::new(rng.range(0.0, 6.0), rng.range(0.0, 5.0), rng.range(0.0, 4.0));
                    let at = |x: f32| {
                        let mut p = base;
                        p[axis] = x;
                        method.value_grad(&grid, p)
                    };
                    for (face, edge, inward, outside) in
                        [(0, 0.0, eps, [-1e-3, -0.25, -0.5]), (1, n, n - eps, [n + 1e-3, n + 0.25, n + 0.5])]
                    {
                        let (v_edge, g_edge) = at(edge);
                        let (v_in, g_in) = at(inward);
                        let what = format!("{method:?} axis {axis} face {face} at {base}");
                        // Continuous up to the face: the value and the whole gradient (the normal
                        // component included) are the limits from inside.
                        assert!((v_edge - v_in).abs() < 1e-3, "{what}: value {v_edge} against {v_in} just inside");
                        assert!((g_edge - g_in).abs().max_element() < 1e-2, "{what}: gradient {g_edge} against {g_in} just inside");
                        if g_edge[axis].abs() > 1e-3 {
                            normal_at_faces[face] += 1;
                        }
                        for x in outside {
                            let (v, g) = at(x);
                            assert_eq!(g[axis], 0.0, "{what}, {x}: gradient {g} along the normal");
                            assert!((v - v_edge).abs() < 1e-5, "{what}, {x}: value {v} against {v_edge} at the face");
                            for t in (0..3).filter(|&t| t != axis) {
                                assert!((g[t] - g_edge[t]).abs() < 1e-4, "{what}, {x}: gradient {g} against {g_edge} at the face");
                            }
                        }
                    }
                }
            }
            // The normal component at the faces is the method's own (random data: rarely 0), on
            // the low and the high face alike; the prefiltered B-spline's mirrored taps make its
            // own exactly 0 at the border voxel centre (core/src/prefilter.rs).
            for (face, count) in normal_at_faces.into_iter().enumerate() {
                if method == Reconstruction::CubicBSplinePrefiltered {
                    assert_eq!(count, 0, "{method:?} face {face}: {count} of 120 probes have a normal gradient");
                } else {
                    assert!(count > 100, "{method:?} face {face}: {count} of 120 probes have a normal gradient");
                }
            }
        }
    }

    fn a_mirrored_volume_samples_and_renders_mirrored_for_every_method() {
        // Low/high symmetry: flipping an axis of the data mirrors every value and gradient
        // (the component along that axis negated), the outer half voxels included, within 1e-3
        // (`a + t (b - a)` and `b + (1 - t)(a - b)` round differently), and mirrors the 8-bit
        // image exactly (u8 data, every method of both pipelines).
        let mut rng = Rng::new(41);
        let dims = [6usize, 7, 5];
        let index = |i: usize, j: usize, k: usize| i + dims[0] * (j + dims[1] * k);
        let data: Vec<u8> = (0..dims[0] * dims[1] * dims[2]).map(|_| (rng.range(0.0, 255.0)) as u8).collect();
        for axis in 0..3 {
            let mut flipped = vec![0u8; data.len()];
            for k in 0..dims[2] {
                for j in 0..dims[1] {
                    for i in 0..dims[0] {
                        let mut m = [i, j, k];
                        m[axis] = dims[axis] - 1 - m[axis];
                        flipped[index(m[0], m[1], m[2])] = data[index(i, j, k)];
                    }
                }
            }
            let (a, b) = (
                Volume::new(dims, [1.0; 3], VoxelData::U8(data.clone())).unwrap(),
                Volume::new(dims, [1.0; 3], VoxelData::U8(flipped)).unwrap(),
            );
            let (VoxelData::U8(da), VoxelData::U8(db)) = (a.data(), b.data()) else { unreachable!() };
            let (ga, gb) = (Grid::new(&a, da), Grid::new(&b, db));
            let n = dims[axis] as f32 - 1.0;
            let flip = Vec3::select(glam::BVec3::new(axis == 0, axis == 1, axis == 2), Vec3::splat(-1.0), Vec3::ONE);
            for method in Reconstruction::ALL {
                for _ in 0..60 {
                    let mut p = Vec3::new(rng.range(-0.5, 5.5), rng.range(-0.5, 6.5), rng.range(-0.5, 4.5));
                    for x in [-0.5, -0.3, 0.0, 0.4, n - 0.4, n, n + 0.3, n + 0.5, p[axis]] {
                        p[axis] = x;
                        let mut q = p;
                        q[axis] = n - x;
                        let (va, gradient_a) = method.value_grad(&ga, p);
                        let (vb, gradient_b) = method.value_grad(&gb, q);
                        assert!((va - vb).abs() < 1e-3, "{method:?} axis {axis} at {p}: {va} against mirrored {vb}");
                        let err = (gradient_a - gradient_b * flip).abs().max_element();
                        assert!(err < 1e-3, "{method:?} axis {axis} at {p}: {gradient_a} against mirrored {gradient_b}");
                    }
                }
            }
            // Rendered: looking down -x (image right is +y), the y-flipped volume gives the image
            // mirrored left to right. A 32-pixel-wide image keeps the pixel positions' mirror
            // exact (dyadic fractions).
            if axis != 1 {
                continue;
            }
            let mut tf = constant_tf();
            tf.opacity = vec![OpacityPoint { x: 0.0, alpha: 0.0 }, OpacityPoint { x: 0.5, alpha: 0.6 }, OpacityPoint { x: 1.0, alpha: 0.0 }];
            for settings in methods() {
                let settings = RenderSettings { width: 32, height: 32, ..settings };
                let frame = |v: &Volume| Prepared::new(v, &tf, &ortho_along_x(), &settings).unwrap().render(None, system_clock).unwrap();
                let (fa, fb) = (frame(&a), frame(&b));
                let (mut worst, mut differ) = (0u8, 0usize);
                for y in 0..32 {
                    for x in 0..32 {
                        let (pa, pb) = (fa.image.pixel(x, y), fb.image.pixel(31 - x, y));
                        let d = pa.iter().zip(&pb).map(|(u, v)| u.abs_diff(*v)).max().unwrap_or(0);
                        worst = worst.max(d);
                        differ += usize::from(d > 0);
                    }
                }
                assert!(fa.stats.samples_composited > 0);
                assert_eq!(worst, 0, "{:?}/{:?}: the mirrored image differs by {worst} levels ({differ} pixels)", settings.pipeline, settings.reconstruction);
            }
        }
    }
}
