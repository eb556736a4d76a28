//! Memory bounded by budgets and fair admission (issue 27, items 3 and 6): slice sizes, output
//! buffers, renders the cost model says cannot finish, volumes pinned by downloads, uploads that
//! evict stored volumes, and the paged listing.

use crate::common::*;
use crate::store::TempDir;
use axum::body::Body;
use axum::http::{Request, StatusCode};
use std::time::Duration;
use tower::ServiceExt;
use voxcast_server::fair::{Lane, Need};
use voxcast_server::store::Store;
use voxcast_server::{AppState, Config, DeletePolicy, app};

/// An attached NRRD of `dims` u8 voxels, distinct per `seed`.
fn nrrd_u8(dims: [usize; 3], seed: u8) -> Vec<u8> {
    let n = dims.iter().product::<usize>();
    let mut bytes = format!(
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: {} {} {}\nspacings: 1 1 1\nencoding: raw\n\n",
        dims[0], dims[1], dims[2]
    )
    .into_bytes();
    bytes.extend((0..n).map(|i| (i as u8).wrapping_mul(31).wrapping_add(seed)));
    bytes
}

fn metric(text: &str, line_start: &str) -> f64 {
    text.lines()
        .find(|l| l.starts_with(line_start))
        .and_then(|l| l.rsplit(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no metric {line_start}"))
}

async fn metrics(app: &axum::Router) -> String {
    String::from_utf8(get(app, "/metrics").await.body).unwrap()
}

#[tokio::test]
async fn a_slice_past_the_pixel_limit_is_a_413_naming_the_limit() {
    // The small phantom is 32 x 32 x 16: across k a slice is 1024 pixels, across i 512.
    let app = app(state_with(Config { max_slice_pixels: 600, ..config() }));
    let r = get(&app, "/api/slice?axis=k").await;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(r.error(), ("too_large".into(), Some("axis".into())));
    let msg = r.json()["error"]["message"].as_str().unwrap().to_owned();
    assert!(msg.contains("32 x 32 = 1024 pixels") && msg.contains("--max-slice-pixels of 600"), "{msg}");
    assert_eq!(get(&app, "/api/slice?axis=i").await.status, StatusCode::OK);
}

#[tokio::test]
async fn output_buffers_past_the_work_budget_are_refused_before_rendering() {
    // 64 x 64 RGBA and its PNG need 32 KiB; the budget is 16 KiB.
    let app = app(state_with(Config { max_work_bytes: 16 << 10, ..config() }));
    let r = get(&app, "/api/render?width=64&height=64").await;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(r.error(), ("too_large".into(), Some("width".into())));
    assert!(r.json()["error"]["message"].as_str().unwrap().contains("--max-work-mb"));
    // A slice of 1024 pixels needs 2 KiB: admitted.
    assert_eq!(get(&app, "/api/slice").await.status, StatusCode::OK);
    assert_eq!(get(&app, "/api/render?width=32&height=32").await.status, StatusCode::OK);
    let m = metrics(&app).await;
    assert_eq!(metric(&m, "voxcast_render_seconds_count{pipeline=\"fused\"}"), 1.0, "only the small render ran");
}

/// Found at 7560a40: 16 expensive renders ran until the 30 s deadline and then failed. A render
/// the cost model predicts past the deadline is now refused before any work (checked by the
/// render counter, not by time).
#[tokio::test]
async fn a_render_predicted_past_its_deadline_is_refused_before_any_work() {
    let cfg = Config { render_timeout: Duration::from_millis(50), max_pixels: 2048 * 2048, ..config() };
    let app = app(state_with(cfg));
    let r = get(&app, "/api/render?width=2048&height=2048&reconstruction=catmull-rom&step=0.05&passes=8").await;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.error().0, "deadline_unreachable");
    let msg = r.json()["error"]["message"].as_str().unwrap().to_owned();
    assert!(msg.contains("predicts") && msg.contains("deadline of 50 ms"), "{msg}");
    let m = metrics(&app).await;
    assert_eq!(metric(&m, "voxcast_renders_rejected_total{reason=\"predicted\"}"), 1.0);
    assert!(!m.contains("voxcast_render_seconds_count{pipeline=\"fused\"}"), "no render ran:\n{m}");
}

/// A server whose configured time per sample admits every render, with a 5 s deadline: what it
/// refuses, it refuses from a learned rate.
fn learning_state() -> AppState {
    state_with(Config {
        render_timeout: Duration::from_secs(5),
        max_pixels: 2048 * 2048,
        render_ns_per_sample: 1e-6,
        ..config()
    })
}

/// The calibration key of the fused pipeline with `r`.
fn fused(r: voxcast_core::Reconstruction) -> voxcast_server::calibration::Method {
    voxcast_server::calibration::method(voxcast_core::Pipeline::Fused, r)
}

/// Found at 7560a40 (and still on the first version of the admission check): the configured time
/// per sample under-predicted cubic renders several times over, so 1024² B-spline renders were
/// admitted and ran to their deadline. The rate is now learned from the renders that ran: after
/// one small render of a method, a render of it ten million times larger is refused at
/// admission, even with a configured rate that admits everything. (A render taking more than
/// about a microsecond is all this relies on.)
#[tokio::test]
async fn the_cost_model_learns_its_rate_from_the_renders_it_ran() {
    let state = learning_state();
    let app = app(state.clone());
    let method = fused(voxcast_core::Reconstruction::CubicBSpline);
    assert_eq!(state.calibration.rate(method, 1e-6), 1e-6, "nothing learned yet");
    let small = get(&app, "/api/render?width=8&height=8&reconstruction=bspline&step=1").await;
    assert_eq!(small.status, StatusCode::OK);
    assert!(state.calibration.rate(method, 1e-6) > 1e-6, "the small render taught a rate");
    let big = get(&app, "/api/render?width=2048&height=2048&reconstruction=bspline&step=0.05&passes=8").await;
    assert_eq!(big.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", String::from_utf8_lossy(&big.body));
    assert_eq!(big.error().0, "deadline_unreachable");
    let m = metrics(&app).await;
    assert_eq!(metric(&m, "voxcast_renders_rejected_total{reason=\"predicted\"}"), 1.0);
    assert_eq!(metric(&m, "voxcast_render_seconds_count{pipeline=\"fused\"}"), 1.0, "only the small render ran");
    // Another method has not run: it is still predicted with the configured rate.
    let other = fused(voxcast_core::Reconstruction::CatmullRom);
    assert_eq!(state.calibration.rate(other, 1e-6), 1e-6);
}

/// The first render of a method is predicted from a probe of the method, not from the configured
/// rate: at a configured rate that admits everything, a first render 32768 times a probe's size
/// (its pixels and passes) is refused at admission (the probe is no render of the API's: nothing
/// is counted).
#[tokio::test]
async fn the_first_render_of_a_method_is_predicted_from_a_probe() {
    let state = learning_state();
    let app = app(state.clone());
    let method = fused(voxcast_core::Reconstruction::CatmullRom);
    assert!(!state.calibration.knows(method));
    let big = get(&app, "/api/render?width=2048&height=2048&reconstruction=catmull-rom&step=0.05&passes=8").await;
    assert_eq!(big.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", String::from_utf8_lossy(&big.body));
    assert_eq!(big.error().0, "deadline_unreachable");
    assert!(state.calibration.knows(method), "the probe taught the rate");
    let m = metrics(&app).await;
    assert!(!m.contains("voxcast_render_seconds_count{pipeline=\"fused\"}"), "no render ran:\n{m}");
}

/// Found at 7560a40: slow downloads held evicted or deleted volumes past the memory budget. What
/// a download pins now counts against the budget until it ends.
#[tokio::test]
async fn a_download_pins_a_deleted_volume_against_the_budget_until_it_ends() {
    let tmp = TempDir::new("pin");
    let unit = 64 * 64 * 64 + 4096;
    let budget = unit + unit / 2;
    let cfg = Config { max_volume_bytes: budget, delete: DeletePolicy::Anyone, ..config() };
    let s = AppState::with_store(cfg, Some(Store::open(&tmp.0, u64::MAX).unwrap()));
    let app = app(s.clone());
    let upload = |name: &'static str, seed: u8| {
        let app = app.clone();
        async move {
            let uri = format!("/api/volumes?name={name}.nrrd");
            post(&app, &uri, "application/octet-stream", nrrd_u8([64, 64, 64], seed)).await
        }
    };
    assert_eq!(upload("a", 1).await.status, StatusCode::CREATED);
    // A download that is not read: it holds volume a, which eviction could otherwise drop.
    let held = app.clone().oneshot(Request::get("/api/volumes/a/data").body(Body::empty()).unwrap()).await.unwrap();
    assert_eq!(held.status(), StatusCode::OK);
    let b = upload("b", 2).await;
    assert_eq!(b.status, StatusCode::SERVICE_UNAVAILABLE, "{}", String::from_utf8_lossy(&b.body));
    assert_eq!(b.error().0, "memory_busy");
    assert!(b.headers.contains_key("retry-after"));
    let del = send(&app, Request::delete("/api/volumes/a").body(Body::empty()).unwrap()).await;
    assert_eq!(del.status, StatusCode::NO_CONTENT);
    let bytes = metric(&metrics(&app).await, "voxcast_volume_bytes");
    assert_eq!(bytes, unit as f64, "the deleted volume still counts while it is downloaded");
    assert_eq!(upload("b", 2).await.status, StatusCode::SERVICE_UNAVAILABLE);
    drop(held);
    let b = upload("b", 2).await;
    assert_eq!(b.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&b.body));
    assert_eq!(s.volumes.bytes(), unit);
}

/// Found at 7560a40: with memory full of stored volumes every upload got 413, even after a
/// restart. Uploads now evict stored volumes (they reload from the store).
#[tokio::test]
async fn uploads_evict_stored_volumes_instead_of_refusing_even_after_a_restart() {
    let tmp = TempDir::new("evict");
    let cfg = || Config { max_volume_bytes: 64 * 64 * 64 + 4096 + 1000, ..config() };
    let s = AppState::with_store(cfg(), Some(Store::open(&tmp.0, u64::MAX).unwrap()));
    let app1 = app(s.clone());
    for seed in 1..=3 {
        let name = format!("/api/volumes?name=v{seed}.nrrd");
        let r = post(&app1, &name, "application/octet-stream", nrrd_u8([64, 64, 64], seed)).await;
        assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    }
    assert_eq!(s.volumes.list().len(), 1, "one volume fits in memory");
    // A restart loads what fits; the next upload still evicts.
    let s2 = AppState::with_store(cfg(), Some(Store::open(&tmp.0, u64::MAX).unwrap()));
    s2.volumes.load_store();
    let app2 = app(s2.clone());
    let r = post(&app2, "/api/volumes?name=v4.nrrd", "application/octet-stream", nrrd_u8([64, 64, 64], 4)).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    // Every volume is still served (loaded back on demand).
    for id in ["v1", "v2", "v3", "v4"] {
        assert_eq!(get(&app2, &format!("/api/slice?volume={id}")).await.status, StatusCode::OK, "{id}");
    }
    // What can never fit is still a 413.
    let big = post(&app2, "/api/volumes?name=big.nrrd", "application/octet-stream", nrrd_u8([80, 80, 80], 5)).await;
    assert_eq!(big.status, StatusCode::PAYLOAD_TOO_LARGE);
}

async fn page(app: &axum::Router, query: &str) -> (Vec<String>, Option<String>) {
    let r = get(app, &format!("/api/volumes?{query}")).await;
    assert_eq!(r.status, StatusCode::OK, "{}", String::from_utf8_lossy(&r.body));
    let j = r.json();
    let ids = j["volumes"].as_array().unwrap().iter().map(|v| v["id"].as_str().unwrap().to_owned()).collect();
    (ids, j["next"].as_str().map(str::to_owned))
}

#[tokio::test]
async fn the_listing_pages_in_a_stable_order_without_gaps_or_duplicates_while_volumes_are_added() {
    let (s, app) = router();
    let add = |name: String, seed: u8| {
        let e = voxcast_server::entry::VolumeEntry::new(
            name,
            voxcast_server::entry::Source::Upload,
            "NRRD".into(),
            voxcast_core::Volume::new([2, 2, 2], [1.0; 3], voxcast_core::VoxelData::U8(vec![seed; 8])).unwrap(),
            vec![],
        );
        s.volumes.insert(e).unwrap();
    };
    for i in 0..23u8 {
        add(format!("scan-{i:02}"), i);
    }
    let before: Vec<String> = page(&app, "limit=1000").await.0;
    assert_eq!(before.len(), 24);
    assert!(before.windows(2).all(|w| w[0] < w[1]), "in order of id");
    let (mut seen, mut next) = page(&app, "limit=5").await;
    let mut added = 0u8;
    while let Some(after) = next {
        // Volumes arrive between pages, before and after the cursor.
        add(format!("aaa-{added}"), 100 + added);
        add(format!("zzz-{added}"), 150 + added);
        added += 1;
        let (ids, n) = page(&app, &format!("limit=5&after={after}")).await;
        assert!(ids.len() <= 5);
        assert!(ids.iter().all(|id| id.as_str() > after.as_str()), "after the cursor");
        seen.extend(ids);
        next = n;
    }
    let mut dedup = seen.clone();
    dedup.dedup();
    assert_eq!(dedup, seen, "no duplicates, in order");
    for id in &before {
        assert!(seen.contains(id), "no gap: {id}");
    }
    assert!(seen.iter().any(|id| id.starts_with("zzz-")), "volumes added after the cursor are listed");
    // Bad parameters are 400s naming them.
    for (q, field) in [
        ("limit=0", "limit"),
        ("limit=1001", "limit"),
        ("limit=x", "limit"),
        ("limit=2&limit=3", "limit"),
        ("after=", "after"),
        ("after=..%2Fetc", "after"),
    ] {
        let r = get(&app, &format!("/api/volumes?{q}")).await;
        assert_eq!(r.status, StatusCode::BAD_REQUEST, "{q}");
        assert_eq!(r.error().1.as_deref(), Some(field), "{q}");
    }
    let r = get(&app, "/api/volumes?page=2").await;
    assert_eq!(r.error(), ("unknown_parameter".into(), Some("page".into())));
    // Without limit or after: the whole list, as before.
    let all = get(&app, "/api/volumes").await.json();
    assert!(all["next"].is_null() && all["volumes"].as_array().unwrap().len() > 24);
}

/// Found at 7560a40: cheap renders waited for slots behind expensive ones. A render the cost
/// model predicts cheap takes a slot of the cheap lane, even with every render slot held.
#[tokio::test]
async fn a_cheap_render_is_admitted_while_every_render_slot_is_held() {
    let cfg = Config { max_concurrent_renders: 1, max_queued_renders: 0, ..config() };
    let s = state_with(cfg);
    let app = app(s.clone());
    let held = s.limiter.acquire().await.unwrap();
    assert_eq!(get(&app, "/api/render?width=32&height=32").await.status, StatusCode::OK);
    assert_eq!(get(&app, "/api/slice").await.status, StatusCode::OK);
    // An expensive one finds the held slot and no queue.
    let r = get(&app, "/api/render?width=512&height=512&step=0.05&reconstruction=catmull-rom").await;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.error().0, "overloaded");
    drop(held);
}

/// Found at 7560a40: 16 expensive renders shared the cores until all of them missed the
/// deadline. An expensive render is admitted only when it and the expensive renders in flight
/// are predicted within the deadline together (a sum of predictions: no timing involved).
#[tokio::test]
async fn an_expensive_render_beside_committed_work_past_the_deadline_is_refused() {
    let s = state_with(Config { render_timeout: Duration::from_secs(10), ..config() });
    // A known rate for the method (20 ns a relative sample), so no probe measures it: the
    // prediction, about 2 s, does not depend on the machine's load.
    let catmull_rom = fused(voxcast_core::Reconstruction::CatmullRom);
    s.calibration.finished(catmull_rom, 2.0, 1e8);
    let app = app(s.clone());
    let in_flight = s.committed.commit(9.9, 10.0).unwrap();
    let r = get(&app, "/api/render?width=512&height=512&step=0.05&reconstruction=catmull-rom").await;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.error().0, "overloaded");
    let msg = r.json()["error"]["message"].as_str().unwrap().to_owned();
    assert!(msg.contains("beside 9.9 s of renders in flight") && msg.contains("deadline of 10000 ms"), "{msg}");
    // A cheap render is not held back by it.
    assert_eq!(get(&app, "/api/render?width=32&height=32").await.status, StatusCode::OK);
    let m = metrics(&app).await;
    assert_eq!(metric(&m, "voxcast_renders_rejected_total{reason=\"predicted\"}"), 1.0);
    drop(in_flight);
    assert_eq!(s.committed.seconds(), 0.0);
}

/// An expensive render is refused at admission when the expensive renders registered with
/// earlier deadlines and its own predicted work do not fit before its deadline; one admitted
/// before they came stops at its first tile with 503 `overloaded`, instead of running until the
/// deadline. The render ahead is a registration holding 30 s of predicted work: 30 s ahead and
/// its own exceed 10 s on every core however fast the machine is, and the admitted render waits
/// for a held render slot (a state the test waits for, not a time) while it is registered.
#[tokio::test]
async fn renders_behind_slower_renders_are_refused_or_stop_late_with_503() {
    let cfg = Config {
        render_timeout: Duration::from_secs(10),
        max_concurrent_renders: 1,
        max_queued_renders: 1,
        ..config()
    };
    let s = state_with(cfg);
    let catmull_rom = fused(voxcast_core::Reconstruction::CatmullRom);
    s.calibration.finished(catmull_rom, 2.0, 1e8);
    let app = app(s.clone());
    let url = "/api/render?width=512&height=512&step=0.05&reconstruction=catmull-rom";
    let register_ahead = || {
        s.scheduler
            .job(Lane::Expensive, 1, std::time::Instant::now() + Duration::from_secs(5), Default::default())
            .needing(Need(Box::new(|| Duration::from_secs(30))))
    };
    // Registered before: refused at admission.
    let ahead = register_ahead();
    let r = get(&app, url).await;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.error().0, "overloaded");
    assert!(
        r.json()["error"]["message"].as_str().unwrap().contains("behind the renders in flight with earlier deadlines"),
        "{:?}",
        r.json()
    );
    assert_eq!(metric(&metrics(&app).await, "voxcast_renders_rejected_total{reason=\"predicted\"}"), 1.0);
    drop(ahead);
    // Registered after its admission, while it waits for the one render slot: stopped late.
    let held = s.limiter.acquire().await.unwrap();
    let request = tokio::spawn({
        let app = app.clone();
        async move { get(&app, url).await }
    });
    while s.limiter.waiting() == 0 {
        tokio::task::yield_now().await;
    }
    let ahead = register_ahead();
    drop(held);
    let r = request.await.unwrap();
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.error().0, "overloaded");
    assert!(r.headers.contains_key("retry-after"));
    let msg = r.json()["error"]["message"].as_str().unwrap().to_owned();
    assert!(msg.contains("took longer than predicted") && msg.contains("deadline of 10000 ms"), "{msg}");
    let m = metrics(&app).await;
    assert_eq!(metric(&m, "voxcast_renders_rejected_total{reason=\"late\"}"), 1.0);
    assert_eq!(metric(&m, "voxcast_renders_cancelled_total{reason=\"late\"}"), 1.0);
    assert_eq!(s.committed.seconds(), 0.0, "its commitment went back");
    drop(ahead);
    assert_eq!(s.scheduler.active(), 0);
}
