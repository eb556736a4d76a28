//! The absolute test: a homogeneous, unshaded slab, every covered pixel's colour and opacity
//! against the transfer function's colour and Beer–Lambert, written out here from the formulas
//! (not from the core's compositing, shading or opacity correction).
//!
//! Transfer function: colour `c` and opacity `a` per reference step (one voxel of the smallest
//! spacing), the same at every value. A ray whose chord through the domain box is `L` reference
//! steps takes `N = ceil(L / step)` samples, each of opacity `1 - (1 - a)^step`, so
//! - opacity `= 1 - (1 - a)^(N step)` (Beer–Lambert over the samples taken),
//! - premultiplied colour `= c * opacity` (seen over opaque black), straight colour `= c`.
//!
//! A premultiply that squared alpha, a missing or doubled opacity correction, or a compositing
//! slip each break one of these.

use voxcast_core::{
    ColourPoint, Lighting, OpacityPoint, OrbitCamera, Pipeline, Prepared, Projection, Reconstruction, RenderSettings,
    RgboPrecision, TransferFunction, Volume, VoxelData, intersect_box, system_clock,
};

const COLOUR: [f32; 3] = [0.9, 0.6, 0.3];
const ALPHA: f32 = 0.2;
/// Half a level of 8-bit output.
const HALF_LEVEL: f32 = 0.5 / 255.0;

fn slab() -> Volume {
    // Anisotropic so that no chord is a whole number of steps face-on (9 x 1.37 = 12.33 reference
    // steps along x; the smallest spacing is 1).
    let dims = [9, 14, 12];
    Volume::new(dims, [1.37, 1.0, 1.0], VoxelData::F32(vec![40.0; dims[0] * dims[1] * dims[2]])).unwrap()
}

fn tf() -> TransferFunction {
    TransferFunction {
        colour: vec![ColourPoint { x: 0.0, rgb: COLOUR }],
        opacity: vec![OpacityPoint { x: 0.0, alpha: ALPHA }],
        gradient_opacity: None,
    }
}

/// What a pipeline's per-sample opacity and premultiplied colour are: exact (fused, f32 RGBO), or
/// rounded to 8 bits per channel when Levoy's RGBO volume is stored in u8.
fn per_sample(step: f32, u8_storage: bool) -> (f32, [f32; 3]) {
    let a = 1.0 - (1.0 - ALPHA).powf(step);
    let premul = COLOUR.map(|c| c * a);
    if u8_storage {
        let q = |v: f32| (v * 255.0).round() / 255.0;
        (q(a), premul.map(q))
    } else {
        (a, premul)
    }
}

both! {
    fn a_homogeneous_unshaded_slab_has_the_transfer_functions_colour_and_beer_lambert_opacity() {
        let volume = slab();
        let tf = tf();
        let face_on = OrbitCamera { azimuth_deg: 0.0, elevation_deg: 0.0, projection: Projection::Orthographic, ..OrbitCamera::default() };
        let oblique = OrbitCamera { azimuth_deg: 35.0, elevation_deg: 25.0, projection: Projection::Orthographic, ..OrbitCamera::default() };
        let perspective = OrbitCamera { azimuth_deg: -50.0, elevation_deg: -15.0, ..OrbitCamera::default() };
        let mut configs: Vec<(Pipeline, Reconstruction, RgboPrecision)> =
            Reconstruction::ALL.map(|r| (Pipeline::Fused, r, RgboPrecision::U8)).to_vec();
        configs.push((Pipeline::Levoy, Reconstruction::TrilinearEq6, RgboPrecision::F32));
        configs.push((Pipeline::Levoy, Reconstruction::TrilinearEq6, RgboPrecision::U8));
        let mut checked = 0u64;
        for (camera_name, camera) in [("face-on", face_on), ("oblique", oblique), ("perspective", perspective)] {
            for step in [0.1f32, 0.5, 1.0, 2.0] {
                for &(pipeline, reconstruction, rgbo_precision) in &configs {
                    let u8_storage = pipeline == Pipeline::Levoy && rgbo_precision == RgboPrecision::U8;
                    let (a, premul) = per_sample(step, u8_storage);
                    for background in [[0.0f32; 4], [0.0, 0.0, 0.0, 1.0]] {
                        let settings = RenderSettings {
                            width: 40,
                            height: 36,
                            pipeline,
                            reconstruction,
                            rgbo_precision,
                            step,
                            early_termination: 1.0,
                            background,
                            lighting: Lighting { enabled: false, ..Lighting::default() },
                            parallel: false,
                            ..RenderSettings::default()
                        };
                        let what = format!("{camera_name} step {step} {pipeline:?}/{reconstruction:?}/{rgbo_precision:?} background {background:?}");
                        let prepared = Prepared::new(&volume, &tf, &camera, &settings).unwrap();
                        let frame = prepared.render(None, system_clock).unwrap();
                        let (lo, hi) = volume.voxel_box();
                        let inv = volume.spacing().recip();
                        let dt = step * volume.min_spacing();
                        let (mut covered, mut samples) = (0u64, 0u64);
                        for y in 0..settings.height {
                            for x in 0..settings.width {
                                let px = frame.image.pixel(x, y).map(|v| f32::from(v) / 255.0);
                                let (o, d) = prepared.rays.view.ray(x, y);
                                let Some((t0, t1)) = intersect_box(o * inv + volume.centre_voxel(), d * inv, lo, hi) else {
                                    assert_eq!(px, background, "{what}: pixel ({x}, {y}) misses the slab");
                                    continue;
                                };
                                // `t` is in world units; the samples taken, ceil(chord / step).
                                let steps = (t1 - t0.max(0.0)) / dt;
                                let n = steps.ceil();
                                if n < 1.0 {
                                    continue;
                                }
                                // A chord within rounding of a whole number of steps may take
                                // either count; every other pixel must take exactly n.
                                let knife_edge = (steps - steps.round()).abs() < 1e-4;
                                let counts: &[f32] = if knife_edge { &[steps.round(), steps.round() + 1.0] } else { &[n] };
                                let fits = counts.iter().any(|&n| {
                                    // Beer–Lambert over n samples: 1 - (1 - a)^(n step) for the exact
                                    // per-sample opacity; the 8-bit store's own (rounded) a otherwise.
                                    let opacity = 1.0 - (1.0 - a).powf(n);
                                    // Premultiplied colour: the per-sample premultiplied colour summed
                                    // over the samples, each behind the transmittance of those before:
                                    // premul * (1 - (1 - a)^n) / a, which is c * opacity when premul = c a.
                                    let colour = premul.map(|p| p * opacity / a);
                                    let tol = HALF_LEVEL + 1e-5;
                                    if background[3] == 0.0 {
                                        // Straight colour over a transparent background.
                                        (px[3] - opacity).abs() <= tol
                                            && (0..3).all(|i| (px[i] - colour[i] / opacity).abs() <= tol)
                                    } else {
                                        px[3] == 1.0 && (0..3).all(|i| (px[i] - colour[i]).abs() <= tol)
                                    }
                                });
                                assert!(fits, "{what}: pixel ({x}, {y}) {px:?}, chord {steps} steps, per-sample a {a}, premul {premul:?}");
                                if !u8_storage {
                                    // The formulas of the module docs, literally.
                                    let opacity = 1.0 - (1.0 - ALPHA).powf(counts[0] * step);
                                    let expect = if background[3] == 0.0 {
                                        [COLOUR[0], COLOUR[1], COLOUR[2], opacity]
                                    } else {
                                        [COLOUR[0] * opacity, COLOUR[1] * opacity, COLOUR[2] * opacity, 1.0]
                                    };
                                    for i in 0..4 {
                                        let tol = HALF_LEVEL + 1e-5;
                                        assert!(knife_edge || (px[i] - expect[i]).abs() <= tol, "{what}: pixel ({x}, {y}) channel {i}: {} vs {}", px[i], expect[i]);
                                    }
                                } else {
                                    // Levoy's 8-bit store: a and premul are each within half a level
                                    // of the exact ones, so the opacity lies between Beer–Lambert
                                    // for a -/+ half a level (the stated quantisation tolerance).
                                    let exact = 1.0 - (1.0 - ALPHA).powf(step);
                                    let bounds = [exact - HALF_LEVEL, exact + HALF_LEVEL].map(|a| 1.0 - (1.0 - a).powf(n));
                                    // (Its colour is the rounded premul's, asserted above: faint
                                    // premultiplied colours lose up to half a level per channel.)
                                    let alpha = px[3];
                                    assert!(
                                        background[3] == 1.0 || knife_edge || (alpha >= bounds[0] - HALF_LEVEL && alpha <= bounds[1] + HALF_LEVEL),
                                        "{what}: {alpha} outside {bounds:?}"
                                    );
                                }
                                covered += 1;
                                samples += counts[0] as u64;
                            }
                        }
                        assert!(covered > 300, "{what}: {covered} pixels cover the slab");
                        if camera_name != "perspective" {
                            // Every covered ray took its ceil(chord / step) samples (no leaping:
                            // every value is visible; no early termination).
                            let knife = frame.stats.samples.abs_diff(samples);
                            assert!(knife <= covered / 50, "{what}: {} samples taken, {samples} implied", frame.stats.samples);
                        }
                        assert_eq!(frame.stats.samples_leapt, 0);
                        checked += covered;
                    }
                }
            }
        }
        assert!(checked > 50_000, "{checked} pixels checked");
    }
}
