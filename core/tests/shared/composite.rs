use crate::common::{Rng, constant_volume, ortho_along_x};
use glam::Vec3;
use voxcast_core::{
    Accum, ColourPoint, OpacityPoint, Pipeline, RenderSettings, RgboPrecision, TransferFunction, back_to_front,
    correct_opacity, render,
};

fn flat_tf(alpha: f32) -> TransferFunction {
    TransferFunction {
        colour: vec![ColourPoint { x: 0.0, rgb: [1.0, 0.5, 0.25] }],
        opacity: vec![OpacityPoint { x: 0.0, alpha }],
        gradient_opacity: None,
    }
}

both! {
    fn front_to_back_equals_back_to_front_and_alpha_is_one_minus_transmittance() {
        let mut rng = Rng::new(3);
        for _ in 0..100 {
            let n = 1 + (rng.next_u64() % 40) as usize;
            let samples: Vec<(Vec3, f32)> = (0..n)
                .map(|_| {
                    let a = rng.unit();
                    (Vec3::new(rng.unit(), rng.unit(), rng.unit()) * a, a)
                })
                .collect();
            let mut ftb = Accum::default();
            for &(c, a) in &samples {
                ftb.add(c, a);
            }
            let btf = back_to_front(&samples);
            assert!((ftb.rgb - btf.rgb).abs().max_element() < 1e-5);
            assert!((ftb.alpha - btf.alpha).abs() < 1e-5);
            let transmittance: f32 = samples.iter().map(|s| 1.0 - s.1).product();
            assert!((ftb.alpha - (1.0 - transmittance)).abs() < 1e-5);
        }
    }

    fn opacity_correction_matches_beer_lambert_on_a_slab_at_every_step() {
        // A homogeneous slab 20 voxels deep along x, seen straight on: its opacity must be
        // 1 - (1 - a)^20 whatever the step (Beer–Lambert: transmittance exp(-tau), tau = 20 sigma).
        let a0: f32 = 0.05;
        let volume = constant_volume([20, 8, 8], [1.0; 3], 0.5);
        let expected = 1.0 - (1.0 - a0).powf(20.0);
        for pipeline in Pipeline::ALL {
            for precision in RgboPrecision::ALL {
                for step in [0.2, 0.5, 0.8, 1.0] {
                    let settings = RenderSettings {
                        width: 16,
                        height: 16,
                        pipeline,
                        step,
                        early_termination: 1.0,
                        background: [0.0; 4],
                        rgbo_precision: precision,
                        ..RenderSettings::default()
                    };
                    let frame = render(&volume, &flat_tf(a0), &ortho_along_x(), &settings).unwrap();
                    let alpha = f32::from(frame.image.pixel(8, 8)[3]) / 255.0;
                    // The ray's samples cover ceil(20 / step) steps.
                    let samples = (20.0f32 / step).ceil();
                    let mut per_sample = correct_opacity(a0, step);
                    let quantised = pipeline == Pipeline::Levoy && precision == RgboPrecision::U8;
                    if quantised {
                        // The paper's 8-bit RGBO storage rounds the corrected opacity.
                        per_sample = (per_sample * 255.0).round() / 255.0;
                    }
                    let covered = 1.0 - (1.0 - per_sample).powf(samples);
                    assert!((alpha - covered).abs() <= 1.0 / 255.0, "{pipeline:?} {precision:?} step {step}: {alpha} vs {covered}");
                    // Unquantised, the result is Beer–Lambert's to within the 8-bit output. 8-bit
                    // storage departs from it by up to 0.06 at step 0.2 (0.0102 stored as 3/255).
                    let bound = if quantised { 0.06 } else { 1.0 / 255.0 + 1e-4 };
                    assert!((alpha - expected).abs() <= bound, "{pipeline:?} {precision:?} step {step}: {alpha} vs Beer–Lambert {expected}");
                }
            }
        }
    }

    fn early_termination_changes_no_pixel_more_than_its_threshold_allows() {
        let volume = voxcast_core::procedural::head_phantom([32, 32, 16]);
        let tf = voxcast_core::Preset::CtSkinBone.transfer_function();
        let cam = voxcast_core::OrbitCamera::default();
        for pipeline in Pipeline::ALL {
            let base = RenderSettings { width: 48, height: 48, pipeline, early_termination: 1.0, ..RenderSettings::default() };
            let full = render(&volume, &tf, &cam, &base).unwrap();
            for threshold in [0.9f32, 0.95, 0.99] {
                let cut = render(&volume, &tf, &cam, &RenderSettings { early_termination: threshold, ..base }).unwrap();
                let (_, max) = full.image.difference(&cut.image);
                // What is left behind a terminated ray weighs at most 1 - threshold.
                let bound = ((1.0 - threshold) * 255.0).ceil() as u8 + 1;
                assert!(max <= bound, "{pipeline:?} at {threshold}: {max} > {bound}");
                assert!(cut.stats.samples <= full.stats.samples);
            }
        }
    }
}
