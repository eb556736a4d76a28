//! `quality = auto` against analytic truth: on scenes the model was fitted to, at a smaller image
//! than the study's, the configuration the committed model picks meets the budget when measured
//! against the analytic reference.

use voxcast_accuracy::measure::{self, Picture};
use voxcast_accuracy::scenes::{Method, Scene};
use voxcast_core::quality;

#[test]
fn the_committed_models_picks_meet_their_budgets_against_the_analytic_reference() {
    let (w, h) = (128, 128);
    for (scene, budgets) in [(Scene::sphere(), [30.0, 40.0]), (Scene::marschner_lobb(81), [20.0, 25.0])] {
        let reference = measure::reference(&scene, 0, w, h, 0.05);
        for budget in budgets {
            let choice = quality::choose(&scene.volume, &scene.transfer, budget).unwrap();
            assert!(choice.meets_budget, "{}: {choice:?}", scene.slug);
            let settings = Method::Fused(choice.reconstruction).settings(w, h, choice.step);
            let timing = measure::time_frames(&scene, &scene.views[0], &settings, 1).unwrap();
            let psnr = measure::psnr(Picture::from_image(&timing.image).rmse(&reference));
            assert!(psnr >= f64::from(budget), "{} at {budget} dB: {choice:?} measures {psnr:.2} dB", scene.slug);
        }
    }
}
