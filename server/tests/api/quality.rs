//! `quality=auto`: the service renders exactly what the core's probes choose for the budget.

use crate::common::{get, router, small_phantom};
use axum::http::StatusCode;
use voxcast_core::quality::{AutoChoice, SceneFeatures};
use voxcast_core::quality_probe::choose_by_probe;
use voxcast_core::{OrbitCamera, Preset, RenderSettings, render};

/// The core's choice for a frame of the small phantom under its preset.
fn core_choice_for(budget_db: f32, width: u32, height: u32, camera: &OrbitCamera) -> AutoChoice {
    let (volume, tf) = (small_phantom().volume, Preset::HeadPhantom.transfer_function());
    let s = RenderSettings { width, height, ..RenderSettings::default() };
    choose_by_probe(&volume, &tf, camera, &s, &SceneFeatures::measure(&volume, &tf), budget_db).unwrap().choice
}

fn core_choice(budget_db: f32) -> AutoChoice {
    core_choice_for(budget_db, 32, 32, &OrbitCamera::default())
}

#[tokio::test]
async fn auto_renders_the_cores_choice_pixel_for_pixel_and_says_what_it_chose() {
    let (_, app) = router();
    // Whether a budget is reachable is the probes' finding (the core's tests cover the knee).
    for budget in [20.0f32, 35.0, 60.0] {
        let r =
            get(&app, &format!("/api/render?width=48&height=40&preset=head-phantom&quality=auto&budget_db={budget}"))
                .await;
        assert_eq!(r.status, StatusCode::OK, "{}", String::from_utf8_lossy(&r.body));
        let choice = core_choice_for(budget, 48, 40, &OrbitCamera::default());
        assert_eq!(r.header("x-auto-reconstruction"), choice.reconstruction.name());
        assert_eq!(r.header("x-auto-step").parse::<f32>().unwrap(), choice.step);
        assert_eq!(r.header("x-auto-meets-budget"), choice.meets_budget.to_string());
        let shortfall: f64 = r.header("x-auto-shortfall-db").parse().unwrap();
        assert!((shortfall - choice.shortfall_db).abs() < 0.006, "{shortfall} {choice:?}");
        assert_eq!(choice.meets_budget, shortfall == 0.0, "{choice:?}");
        let psnr: f64 = r.header("x-auto-predicted-psnr").parse().unwrap();
        assert!((psnr - choice.predicted_psnr).abs() < 0.006, "the probes' measured PSNR: {psnr} {choice:?}");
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
    let az120 = OrbitCamera { azimuth_deg: 120.0, ..OrbitCamera::default() };
    assert_eq!(again.header("x-auto-step").parse::<f32>().unwrap(), core_choice_for(40.0, 24, 20, &az120).step);
}

#[tokio::test]
async fn probes_are_kept_per_view_bucket_and_a_cached_choice_is_the_fresh_one() {
    let (state, app) = router();
    let ask = |query: &str| format!("/api/render?width=96&height=72&quality=auto&budget_db=30&{query}");
    let first = get(&app, &ask("azimuth=30")).await;
    assert_eq!(first.status, StatusCode::OK, "{}", String::from_utf8_lossy(&first.body));
    assert_eq!(first.header("x-auto-probes"), "measured");
    // 3 degrees away, at twice the size (the same aspect): the same bucket, the same choice.
    let near = get(&app, "/api/render?width=192&height=144&quality=auto&budget_db=30&azimuth=33").await;
    assert_eq!(near.header("x-auto-probes"), "cached");
    for h in ["x-auto-reconstruction", "x-auto-step", "x-auto-predicted-psnr"] {
        assert_eq!(near.header(h), first.header(h), "{h}");
    }
    let cam = OrbitCamera { azimuth_deg: 33.0, ..OrbitCamera::default() };
    let fresh = core_choice_for(30.0, 192, 144, &cam);
    assert_eq!(near.header("x-auto-reconstruction"), fresh.reconstruction.name());
    assert_eq!(near.header("x-auto-step").parse::<f32>().unwrap(), fresh.step);
    let far = get(&app, &ask("azimuth=90")).await;
    assert_eq!(far.header("x-auto-probes"), "measured", "another view bucket");
    assert_eq!(state.probes.len(), 2);
}
