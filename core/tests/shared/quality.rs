//! `quality = auto`: the scene features it reads and the choices it makes.

use glam::Vec3;
use voxcast_core::procedural::{Field, sample_field};
use voxcast_core::quality::{self, BUDGET_RANGE_DB, MODEL, STEP_DIVISIONS, SceneFeatures};
use voxcast_core::{Preset, RenderError, STEP_RANGE};

both! {
    fn features_of_linear_data_have_no_roughness_and_no_turning() {
        let volume = sample_field(&Field::Linear { coeffs: Vec3::new(0.3, -0.5, 0.8), offset: 0.0 }, [16, 12, 10]);
        let f = SceneFeatures::measure(&volume, &Preset::Ramp.transfer_function());
        assert!(f.visible > 1000, "{f:?}");
        assert!(f.roughness < 1e-4 && f.turning < 1e-3 && f.curvature < 1e-4, "{f:?}");
        assert!(f.slope > 0.0 && f.occupied == 1.0, "{f:?}");
    }

    fn a_smoother_scene_gets_a_cheaper_and_coarser_choice_than_a_rough_one() {
        // The same Marschner–Lobb shell at two ring frequencies on the same grid.
        let tf = Preset::MlIso.transfer_function();
        let smooth = sample_field(&Field::MarschnerLobb { fm: 2.0, alpha: 0.25 }, [41; 3]);
        let rough = sample_field(&Field::MarschnerLobb { fm: 6.0, alpha: 0.25 }, [41; 3]);
        let (fs, fr) = (SceneFeatures::measure(&smooth, &tf), SceneFeatures::measure(&rough, &tf));
        assert!(fs.roughness < fr.roughness && fs.turning < fr.turning, "{fs:?} {fr:?}");
        for budget in [18.0, 20.0] {
            let (cs, cr) = (MODEL.choose_for(&fs, budget), MODEL.choose_for(&fr, budget));
            assert!(cs.meets_budget, "{budget} dB: {cs:?}");
            assert!(cs.relative_cost < cr.relative_cost, "{budget} dB: smooth {cs:?} rough {cr:?}");
            if cs.reconstruction == cr.reconstruction {
                assert!(cs.step > cr.step, "{budget} dB: smooth {cs:?} rough {cr:?}");
            }
        }
    }

    fn a_higher_budget_never_costs_less_and_steps_are_whole_twentieths() {
        let volume = sample_field(&Field::SphereDistance { centre: Vec3::ZERO }, [32; 3]);
        let tf = Preset::Ramp.transfer_function();
        let f = SceneFeatures::measure(&volume, &tf);
        let mut last = 0.0;
        for b in 0..=30 {
            let budget = 15.0 + b as f32;
            let c = MODEL.choose_for(&f, budget);
            assert!((STEP_RANGE.0..=MODEL.max_step).contains(&c.step), "{c:?}");
            let n = c.step * STEP_DIVISIONS;
            assert!((n - n.round()).abs() < 1e-4, "{c:?}");
            if c.meets_budget {
                assert!(c.relative_cost >= last, "{budget} dB: {c:?} costs less than the last {last}");
                assert!(c.predicted_psnr >= f64::from(budget), "{c:?}");
                last = c.relative_cost;
            }
        }
    }

    fn budgets_outside_the_range_are_errors() {
        let volume = sample_field(&Field::SphereDistance { centre: Vec3::ZERO }, [8; 3]);
        let tf = Preset::Ramp.transfer_function();
        for budget in [BUDGET_RANGE_DB.0 - 0.5, BUDGET_RANGE_DB.1 + 0.5, f32::NAN] {
            let err = quality::choose(&volume, &tf, budget).unwrap_err();
            assert!(matches!(err, RenderError::OutOfRange { field: "budget_db", .. }), "{err}");
        }
        assert!(quality::choose(&volume, &tf, 30.0).is_ok());
    }
}

both! {
    fn an_unreachable_budget_picks_the_knee_inside_the_fitted_step_range() {
        // Rough data at a budget no method reaches.
        let volume = sample_field(&Field::MarschnerLobb { fm: 6.0, alpha: 0.25 }, [41; 3]);
        let f = SceneFeatures::measure(&volume, &Preset::MlIso.transfer_function());
        let budget = 59.0;
        let c = MODEL.choose_for(&f, budget);
        assert!(!c.meets_budget, "{c:?}");
        assert!((c.shortfall_db - (f64::from(budget) - c.predicted_psnr)).abs() < 1e-9, "{c:?}");
        assert!(c.step >= MODEL.min_step - 1e-6 && c.step <= MODEL.max_step + 1e-6, "outside the fitted range: {c:?}");
        // Brute force over every method and every twentieth of the fitted range: the best
        // prediction, and the cheapest configuration within KNEE_DB of it.
        let (lo, hi) = ((MODEL.min_step * STEP_DIVISIONS).ceil() as u32, (MODEL.max_step * STEP_DIVISIONS).floor() as u32);
        let all: Vec<(f64, f64)> = MODEL
            .methods
            .iter()
            .flat_map(|m| {
                (lo..=hi).map(move |n| {
                    let s = n as f32 / STEP_DIVISIONS;
                    (quality::psnr_of(MODEL.predict(m, &f, s)), quality::Model::cost(m, &f, s))
                })
            })
            .collect();
        let best = all.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
        assert!(best < f64::from(budget), "the budget must be unreachable for this test: best {best}");
        assert!(c.predicted_psnr >= best - quality::KNEE_DB - 1e-9, "{c:?} against best {best}");
        let knee = all.iter().filter(|p| p.0 >= best - quality::KNEE_DB).map(|p| p.1).fold(f64::INFINITY, f64::min);
        assert!((c.relative_cost - knee).abs() <= 1e-9 * knee, "{c:?} costs more than the knee {knee}");
    }

    fn a_met_budget_has_no_shortfall_and_stays_in_the_fitted_range() {
        let volume = sample_field(&Field::SphereDistance { centre: Vec3::ZERO }, [32; 3]);
        let f = SceneFeatures::measure(&volume, &Preset::Ramp.transfer_function());
        for budget in [15.0, 25.0, 35.0] {
            let c = MODEL.choose_for(&f, budget);
            assert!(c.step >= MODEL.min_step - 1e-6 && c.step <= MODEL.max_step + 1e-6, "{c:?}");
            if c.meets_budget {
                assert_eq!(c.shortfall_db, 0.0, "{c:?}");
            }
        }
    }
}
