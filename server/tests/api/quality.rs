//! `quality=auto`: the service renders exactly what the core's model picks for the budget.

use crate::common::{get, router, small_phantom};
use axum::http::StatusCode;
use voxcast_core::quality::{self, AutoChoice};
use voxcast_core::{OrbitCamera, Preset, RenderSettings, render};

fn core_choice(budget_db: f32) -> AutoChoice {
    quality::choose(&small_phantom().volume, &Preset::HeadPhantom.transfer_function(), budget_db).unwrap()
}

#[tokio::test]
async fn auto_renders_the_cores_choice_pixel_for_pixel_and_says_what_it_chose() {
    let (_, app) = router();
    // 60 dB is beyond any method on the phantom: the knee is served, with its shortfall.
    for budget in [20.0f32, 35.0, 60.0] {
        let r =
            get(&app, &format!("/api/render?width=48&height=40&preset=head-phantom&quality=auto&budget_db={budget}"))
                .await;
        assert_eq!(r.status, StatusCode::OK, "{}", String::from_utf8_lossy(&r.body));
        let choice = core_choice(budget);
        assert_eq!(r.header("x-auto-reconstruction"), choice.reconstruction.name());
        assert_eq!(r.header("x-auto-step").parse::<f32>().unwrap(), choice.step);
        assert_eq!(r.header("x-auto-meets-budget"), choice.meets_budget.to_string());
        let shortfall: f64 = r.header("x-auto-shortfall-db").parse().unwrap();
        assert!((shortfall - choice.shortfall_db).abs() < 0.006, "{shortfall} {choice:?}");
        assert_eq!(choice.meets_budget, shortfall == 0.0, "{choice:?}");
        if budget == 60.0 {
            assert!(!choice.meets_budget && shortfall > 0.0, "{choice:?}");
        }
        assert!(r.header("x-auto-predicted-psnr").parse::<f64>().unwrap().is_finite());
        assert_eq!(r.header("x-pipeline"), "fused");
        let settings = choice.apply(&RenderSettings { width: 48, height: 40, ..RenderSettings::default() });
        let frame = render(
            &small_phantom().volume,
            &Preset::HeadPhantom.transfer_function(),
            &OrbitCamera::default(),
            &settings,
        )
        .unwrap();
        let (_, _, rgba) = r.rgba();
        assert!(
            rgba == frame.image.rgba,
            "budget {budget}: the served PNG differs from the core's render of its choice"
        );
    }
}

#[tokio::test]
async fn the_default_budget_is_documented_and_etags_follow_the_resolved_settings() {
    let (_, app) = router();
    let implicit = get(&app, "/api/render?width=32&height=32&quality=auto").await;
    let explicit = get(
        &app,
        &format!("/api/render?width=32&height=32&quality=auto&budget_db={}", voxcast_request::DEFAULT_BUDGET_DB),
    )
    .await;
    assert_eq!(implicit.status, StatusCode::OK);
    assert_eq!(implicit.header("etag"), explicit.header("etag"));
    // The same image by hand has the same tag: the tag is of what renders, not of how it was asked.
    let c = core_choice(voxcast_request::DEFAULT_BUDGET_DB);
    let manual = get(
        &app,
        &format!(
            "/api/render?width=32&height=32&pipeline=fused&reconstruction={}&step={}",
            c.reconstruction.name(),
            c.step
        ),
    )
    .await;
    assert_eq!(manual.header("etag"), implicit.header("etag"));
    assert!(manual.headers.get("x-auto-step").is_none());
}

#[tokio::test]
async fn scene_features_are_measured_once_per_volume_and_transfer_function() {
    let (state, app) = router();
    let ask = |query: &str| format!("/api/render?width=24&height=20&quality=auto&{query}");
    let first = get(&app, &ask("preset=head-phantom&budget_db=25")).await;
    assert_eq!(first.status, StatusCode::OK, "{}", String::from_utf8_lossy(&first.body));
    assert_eq!(first.header("x-auto-features"), "measured");
    // Another view and another budget: the same scene.
    let again = get(&app, &ask("preset=head-phantom&budget_db=40&azimuth=120")).await;
    assert_eq!(again.header("x-auto-features"), "cached");
    let other = get(&app, &ask("preset=ct-bone&budget_db=25")).await;
    assert_eq!(other.header("x-auto-features"), "measured", "another transfer function");
    assert_eq!(state.features.len(), 2);
    // The cached features choose what fresh ones do.
    assert_eq!(again.header("x-auto-step").parse::<f32>().unwrap(), core_choice(40.0).step);
}
