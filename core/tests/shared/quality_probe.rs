//! `quality = auto` by probing: the probe frame, its PSNR, and a choice that is the cheapest
//! candidate measured to meet the budget.

use voxcast_core::procedural::head_phantom;
use voxcast_core::quality::{KNEE_DB, MODEL, Model, SceneFeatures};
use voxcast_core::quality_probe::{
    self, MARGIN_DB, PROBE_PIXELS, PSNR_EQUAL, ProbeConfig, REFERENCE, REFERENCE_STEP, STEPS, probe_settings, psnr_rgb,
    view_bucket,
};
use voxcast_core::{Image, OrbitCamera, Preset, RenderSettings, TransferFunction, Volume, defaults, render};

fn scene() -> (Volume, TransferFunction, OrbitCamera) {
    let volume = head_phantom([40, 40, 24]);
    let cam = OrbitCamera { azimuth_deg: 30.0, elevation_deg: 20.0, ..OrbitCamera::default() };
    let cam = OrbitCamera { zoom: defaults::default_zoom(&volume, &cam), ..cam };
    (volume, Preset::CtSkin.transfer_function(), cam)
}

fn probe_of(
    volume: &Volume,
    tf: &TransferFunction,
    cam: &OrbitCamera,
    base: &RenderSettings,
    r: voxcast_core::Reconstruction,
    step: f32,
) -> Image {
    let cam = view_bucket(cam);
    render(volume, tf, &cam, &RenderSettings { reconstruction: r, step, ..probe_settings(base) }).unwrap().image
}

both! {
    fn psnr_over_rgb_ignores_alpha_and_is_psnr_equal_for_equal_images() {
        let a = Image { width: 2, height: 1, rgba: vec![10, 20, 30, 255, 0, 0, 0, 0] };
        let mut b = a.clone();
        assert_eq!(psnr_rgb(&a, &b), PSNR_EQUAL);
        b.rgba[3] = 0;
        assert_eq!(psnr_rgb(&a, &b), PSNR_EQUAL, "alpha does not count");
        // Every channel of every pixel off by one: MSE 1, PSNR 20 log10(255).
        b.rgba = vec![11, 21, 31, 255, 1, 1, 1, 0];
        assert!((psnr_rgb(&a, &b) - 20.0 * 255f64.log10()).abs() < 1e-12);
    }

    fn the_probe_frame_keeps_the_aspect_and_never_grows() {
        let s = |width, height| RenderSettings { width, height, ..RenderSettings::default() };
        let p = probe_settings(&s(512, 256));
        assert_eq!((p.width, p.height), (PROBE_PIXELS, PROBE_PIXELS / 2));
        let p = probe_settings(&s(300, 1000));
        assert_eq!((p.width, p.height), ((0.3 * PROBE_PIXELS as f64).round() as u32, PROBE_PIXELS));
        let p = probe_settings(&s(16, 8));
        assert_eq!((p.width, p.height), (16, 8), "a frame smaller than a probe is probed as it is");
    }

    fn the_choice_is_the_cheapest_candidate_measured_to_meet_the_budget() {
        let (volume, tf, cam) = scene();
        let features = SceneFeatures::measure(&volume, &tf);
        let base = RenderSettings { width: 256, height: 192, ..RenderSettings::default() };
        let reference = probe_of(&volume, &tf, &cam, &base, REFERENCE, REFERENCE_STEP);
        for budget in [25.0f32, 30.0, 35.0] {
            let p = quality_probe::choose_by_probe(&volume, &tf, &cam, &base, &features, budget).unwrap();
            assert_eq!(p, quality_probe::choose_by_probe(&volume, &tf, &cam, &base, &features, budget).unwrap());
            let c = p.choice;
            let target = f64::from(budget) + MARGIN_DB;
            let chosen = probe_of(&volume, &tf, &cam, &base, c.reconstruction, c.step);
            let measured = psnr_rgb(&chosen, &reference);
            assert_eq!(measured, c.predicted_psnr, "{budget} dB: the PSNR reported is the probe's");
            assert!(c.meets_budget && measured >= target, "{budget} dB: {c:?}");
            // Every candidate the model prices below it measures short of the budget.
            for m in MODEL.methods.iter() {
                for step in ProbeConfig::SHIPPED.steps() {
                    if Model::cost(m, &features, step) >= c.relative_cost {
                        continue;
                    }
                    let other = probe_of(&volume, &tf, &cam, &base, m.reconstruction, step);
                    let psnr = psnr_rgb(&other, &reference);
                    assert!(psnr < target, "{budget} dB: {} at {step} is cheaper and measures {psnr:.2}", m.reconstruction.name());
                }
            }
            assert!(p.frames >= 2 && p.cost_samples > 0.0, "{p:?}");
        }
    }

    fn an_unreachable_budget_says_so_and_takes_the_cheapest_near_the_best() {
        let (volume, tf, cam) = scene();
        let features = SceneFeatures::measure(&volume, &tf);
        let base = RenderSettings { width: 64, height: 64, ..RenderSettings::default() };
        let p = quality_probe::choose_by_probe(&volume, &tf, &cam, &base, &features, 60.0).unwrap();
        assert!(!p.choice.meets_budget, "{p:?}");
        assert_eq!(p.choice.shortfall_db, 60.0 - p.choice.predicted_psnr);
        // Every candidate measured: the choice is the cheapest within the knee of the best.
        let reference = probe_of(&volume, &tf, &cam, &base, REFERENCE, REFERENCE_STEP);
        let all: Vec<(f64, f64)> = MODEL
            .methods
            .iter()
            .flat_map(|m| ProbeConfig::SHIPPED.steps().into_iter().map(move |s| (m, s)))
            .filter(|(m, s)| !(m.reconstruction == REFERENCE && *s <= REFERENCE_STEP))
            .map(|(m, s)| {
                let psnr = psnr_rgb(&probe_of(&volume, &tf, &cam, &base, m.reconstruction, s), &reference);
                (psnr, Model::cost(m, &features, s))
            })
            .collect();
        assert_eq!(p.frames as usize, 1 + all.len(), "every candidate was probed");
        let best = all.iter().map(|a| a.0).fold(f64::NEG_INFINITY, f64::max);
        let knee = all.iter().filter(|a| a.0 >= best - KNEE_DB).map(|a| a.1).fold(f64::INFINITY, f64::min);
        assert_eq!(p.choice.relative_cost, knee, "{p:?}");
        assert!(p.choice.predicted_psnr >= best - KNEE_DB, "{p:?}");
    }

    fn an_empty_scene_takes_the_cheapest_candidate() {
        let (volume, _, cam) = scene();
        let nothing = Preset::CtSkin.transfer_function();
        let empty = voxcast_core::Volume::new([8, 8, 8], [1.0; 3], voxcast_core::VoxelData::U8(vec![0; 512])).unwrap();
        let features = SceneFeatures::measure(&empty, &nothing);
        let base = RenderSettings { width: 64, height: 64, ..RenderSettings::default() };
        let p = quality_probe::choose_by_probe(&empty, &nothing, &cam, &base, &features, 40.0).unwrap();
        let cheapest = MODEL
            .methods
            .iter()
            .flat_map(|m| ProbeConfig::SHIPPED.steps().into_iter().map(move |s| (m, s)))
            .filter(|(m, s)| !(m.reconstruction == REFERENCE && *s <= REFERENCE_STEP))
            .map(|(m, s)| Model::cost(m, &features, s))
            .fold(f64::INFINITY, f64::min);
        assert_eq!(p.choice.relative_cost, cheapest, "{p:?}");
        assert_eq!(p.choice.predicted_psnr, PSNR_EQUAL, "every candidate equals the reference");
        assert_eq!(p.frames, 2, "the reference and one candidate");
        let _ = volume;
    }
}

both! {
    fn the_candidate_steps_are_the_octave_grid_and_its_geometric_divisions() {
        let with = |k| ProbeConfig { steps_per_octave: k, ..ProbeConfig::SHIPPED }.steps();
        assert_eq!(with(1), STEPS.to_vec(), "one a halving: the octave grid, exactly");
        let two = with(2);
        assert_eq!(two.len(), 2 * (STEPS.len() - 1) + 1);
        for (i, s) in STEPS.iter().enumerate() {
            assert_eq!(two[2 * i], *s, "the octave grid's steps are among them exactly");
        }
        for w in two.windows(3).step_by(2) {
            assert!((w[1] - (w[0] * w[2]).sqrt()).abs() < 1e-6, "{w:?}: the geometric mean between");
        }
        assert_eq!(with(0), with(1), "clamped to one a halving");
        assert_eq!(with(1000).len(), with(quality_probe::MOST_STEPS_PER_OCTAVE).len());
        assert!(two.windows(2).all(|w| w[0] > w[1]), "coarsest first: {two:?}");
    }

    fn a_view_bucket_rounds_the_orbit_and_is_its_own_bucket() {
        let cam = OrbitCamera { azimuth_deg: 33.0, elevation_deg: -26.0, zoom: 1.3, ..OrbitCamera::default() };
        let b = view_bucket(&cam);
        assert_eq!((b.azimuth_deg, b.elevation_deg), (30.0, -30.0));
        assert!((b.zoom.log2() * 8.0 - (1.3f32.log2() * 8.0).round()).abs() < 1e-4, "{}", b.zoom);
        assert_eq!(view_bucket(&b), b, "idempotent");
        assert_eq!((b.projection, b.up, b.target, b.fov_y_deg), (cam.projection, cam.up, cam.target, cam.fov_y_deg));
    }
}
