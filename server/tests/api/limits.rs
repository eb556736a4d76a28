//! Load shedding and deadlines: 503 with `Retry-After` instead of queueing forever.

use crate::common::{config, get, state_with};
use axum::http::StatusCode;
use std::time::Duration;
use voxcast_server::{Config, app};

/// One render slot; no cheap lane, so every render goes through that slot.
fn one_slot(queue: usize) -> Config {
    Config {
        max_concurrent_renders: 1,
        max_queued_renders: queue,
        retry_after_secs: 2,
        cheap_render: std::time::Duration::ZERO,
        ..config()
    }
}

#[tokio::test]
async fn a_held_slot_turns_the_next_render_away_with_503() {
    let s = state_with(one_slot(0));
    let app = app(s.clone());
    let held = s.limiter.acquire().await.unwrap();
    let r = get(&app, "/api/render?width=16&height=16").await;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE);
    assert_eq!(r.header("retry-after"), "2");
    assert_eq!(r.error().0, "overloaded");
    drop(held);
    assert_eq!(get(&app, "/api/render?width=16&height=16").await.status, StatusCode::OK);
    let m = String::from_utf8(get(&app, "/metrics").await.body).unwrap();
    assert!(m.contains("voxcast_renders_rejected_total{reason=\"overloaded\"} 1"), "{m}");
    assert!(m.contains("voxcast_http_errors_total{route=\"/api/render\",class=\"5xx\"} 1"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_render_in_its_only_slot_sheds_the_next_one() {
    let s = state_with(one_slot(0));
    let app = app(s.clone());
    let slow = {
        let app = app.clone();
        tokio::spawn(async move { get(&app, "/api/render?width=400&height=400&step=0.05&empty_space=off").await })
    };
    let t0 = std::time::Instant::now();
    while s.limiter.running() == 0 {
        assert!(!slow.is_finished(), "the slow render finished before it was seen running");
        assert!(t0.elapsed() < Duration::from_secs(20));
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let shed = get(&app, "/api/render?width=16&height=16").await;
    assert_eq!(shed.status, StatusCode::SERVICE_UNAVAILABLE);
    assert_eq!(shed.header("retry-after"), "2");
    assert_eq!(slow.await.unwrap().status, StatusCode::OK, "the slow render itself completes");
    // Uploads share the CPU slots.
    let held = s.limiter.acquire().await.unwrap();
    let r = crate::common::post(&app, "/api/volumes?name=a_2x2x2_uint8.raw", "x/y", vec![1u8; 8]).await;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE);
    drop(held);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_queue_is_bounded() {
    let s = state_with(one_slot(1));
    let app = app(s.clone());
    let held = s.limiter.acquire().await.unwrap();
    let waiting = {
        let app = app.clone();
        tokio::spawn(async move { get(&app, "/api/render?width=16&height=16").await })
    };
    while s.limiter.waiting() == 0 {
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let third = get(&app, "/api/render?width=16&height=16&azimuth=1").await;
    assert_eq!(third.status, StatusCode::SERVICE_UNAVAILABLE, "queue full");
    drop(held);
    assert_eq!(waiting.await.unwrap().status, StatusCode::OK, "the queued request is served");
}

#[tokio::test]
async fn a_render_past_its_deadline_gets_503() {
    // At 0 ns a sample the cost model admits every render: the deadline itself is tested.
    let s = state_with(Config { render_timeout: Duration::from_millis(1), render_ns_per_sample: 0.0, ..one_slot(4) });
    let app = app(s.clone());
    let held = s.limiter.acquire().await.unwrap();
    // Waiting for a slot counts against the deadline too.
    let r = get(&app, "/api/render?width=16&height=16").await;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE);
    assert_eq!(r.error().0, "deadline_exceeded");
    assert_eq!(r.header("retry-after"), "2");
    drop(held);
    let r = get(&app, "/api/render?width=256&height=256&step=0.05&empty_space=off").await;
    assert_eq!(r.error().0, "deadline_exceeded");
    let m = String::from_utf8(get(&app, "/metrics").await.body).unwrap();
    assert!(m.contains("voxcast_renders_rejected_total{reason=\"deadline\"} 2"), "{m}");
}
