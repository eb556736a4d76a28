//! Fair rendering: a cheap render is not starved by an expensive one, and renders stop when
//! their client leaves or their deadline passes (counted in the metrics).

use crate::common::{config, get, state_with};
use crate::socket::gauges;
use std::time::{Duration, Instant};
use voxcast_server::{Config, app};

/// An expensive render: seconds of Catmull–Rom at the finest step, no leaping.
const EXPENSIVE: &str = "/api/render?width=512&height=512&step=0.05&empty_space=off&reconstruction=catmull-rom";
const CHEAP: &str = "/api/render?width=256&height=256";

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cheap_render_is_not_starved_by_an_expensive_one_which_stops_when_its_client_leaves() {
    let s = state_with(Config { render_timeout: Duration::from_secs(120), ..config() });
    let router = app(s.clone());
    let mut idle = Vec::new();
    for i in 0..5 {
        let t0 = Instant::now();
        let r = get(&router, &format!("{CHEAP}&azimuth={i}")).await;
        assert_eq!(r.status, 200);
        idle.push(t0.elapsed().as_secs_f64());
    }
    let idle = median(idle);
    let expensive = {
        let router = router.clone();
        tokio::spawn(async move { get(&router, EXPENSIVE).await })
    };
    while s.limiter.running() == 0 {
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut busy = Vec::new();
    for i in 0..5 {
        let t0 = Instant::now();
        let r = get(&router, &format!("{CHEAP}&azimuth={}", 10 + i)).await;
        assert_eq!(r.status, 200);
        busy.push(t0.elapsed().as_secs_f64());
    }
    let busy = median(busy);
    assert!(!expensive.is_finished(), "the expensive render should still be running");
    // Functional bound only (the machine is shared): the measured ratio is in docs/reliability.md.
    assert!(busy < (idle * 6.0).max(idle + 0.5), "cheap render: {busy:.3} s busy against {idle:.3} s idle");
    // The client leaves: the render stops within a tile, its slot is freed, it is counted.
    expensive.abort();
    let t0 = Instant::now();
    while s.limiter.running() > 0 {
        assert!(t0.elapsed() < Duration::from_secs(3), "the abandoned render kept running");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let m = s.metrics.render_text(&gauges(&s));
    assert!(m.contains("voxcast_renders_cancelled_total{reason=\"client_gone\"} 1"), "{m}");
    assert!(m.contains("voxcast_render_seconds_count{pipeline=\"fused\"} 11"), "every render that ran is timed: {m}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_render_past_its_deadline_is_stopped_and_counted() {
    // The cost model would refuse this render at admission; at 0 ns a sample it admits it, so
    // the deadline's cancellation is what is tested (through the render slots: no cheap lane).
    let s = state_with(Config {
        render_timeout: Duration::from_millis(300),
        render_ns_per_sample: 0.0,
        cheap_render: Duration::ZERO,
        ..config()
    });
    let router = app(s.clone());
    let t0 = Instant::now();
    let r = get(&router, EXPENSIVE).await;
    assert_eq!(r.status, 503);
    assert_eq!(r.error().0, "deadline_exceeded");
    assert!(t0.elapsed() < Duration::from_secs(2), "answered after {:?}", t0.elapsed());
    let t0 = Instant::now();
    while s.limiter.running() > 0 {
        assert!(t0.elapsed() < Duration::from_secs(2), "the late render kept running");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let m = s.metrics.render_text(&gauges(&s));
    assert!(m.contains("voxcast_renders_cancelled_total{reason=\"deadline\"} 1"), "{m}");
    assert!(m.contains("voxcast_render_seconds_count{pipeline=\"fused\"} 1"), "{m}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_interrupt_that_never_stops_renders_the_same_image_and_counters() {
    use voxcast_core::{Interrupt, OrbitCamera, Prepared, Preset, RenderSettings, procedural, system_clock};
    let volume = procedural::head_phantom([32, 32, 16]);
    let tf = Preset::HeadPhantom.transfer_function();
    let settings = RenderSettings { width: 67, height: 41, ..RenderSettings::default() };
    let cam = OrbitCamera::default();
    let plain = Prepared::new(&volume, &tf, &cam, &settings).unwrap().render(None, system_clock).unwrap();
    let yes = || true;
    let with = Prepared::new(&volume, &tf, &cam, &settings)
        .unwrap()
        .with_interrupt(Interrupt(&yes))
        .render(None, system_clock)
        .unwrap();
    assert_eq!(plain.image, with.image);
    assert_eq!(plain.stats.samples, with.stats.samples);
    assert_eq!(plain.stats.samples_shaded, with.stats.samples_shaded);
    assert_eq!(plain.stats.rays, with.stats.rays);
    let no = || false;
    let stopped =
        Prepared::new(&volume, &tf, &cam, &settings).unwrap().with_interrupt(Interrupt(&no)).render(None, system_clock);
    assert_eq!(stopped.unwrap_err(), voxcast_core::RenderError::Cancelled);
}
