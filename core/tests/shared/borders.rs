//! Volume borders: no dark rim. The bounds asserted here are the ones stated in ARCHITECTURE.md
//! ("Borders"): opacity follows each ray's chord through the domain box for every method and both
//! pipelines, face-on and oblique; shading at the silhouette equals the interior's; one-sided
//! differences at border voxels are exact on linear fields, and the cubics' clamped outer taps
//! are off by at most the bound stated below.

use crate::common::ortho_along_x;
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
                        // alike, ARCHITECTURE.md "RGBO storage", so the interior is the yardstick).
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
        // Up to just short of the last voxel centre: from it on, the outer half voxel's
        // clamp-to-edge convention (constant along the face normal) applies.
        let top = n - Vec3::splat(1e-3);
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
}
