//! Fair rendering: a cheap render is not starved by an expensive one, and renders stop when
//! their client leaves or their deadline passes (counted in the metrics).

use crate::common::{config, get, state_with};
use crate::socket::gauges;
use std::time::{Duration, Instant};
use voxcast_server::{Config, app};

/// An expensive render: a minute or more of CPU (Catmull–Rom at a fine step, no leaping), so the
/// cheap renders below finish long before it could, however loaded the machine is.
const EXPENSIVE: &str =
    "/api/render?width=512&height=512&step=0.05&passes=8&empty_space=off&reconstruction=bspline-prefiltered";
/// A cheap render: predicted far under the cheap-render threshold, so it takes the cheap lane.
const CHEAP: &str = "/api/render?width=64&height=64";

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cheap_render_is_not_starved_by_an_expensive_one_which_stops_when_its_client_leaves() {
    // A deadline far beyond the expensive render's predicted time: it is admitted to the
    // expensive lane and runs.
    let s = state_with(Config { render_timeout: Duration::from_secs(600), ..config() });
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
    // Until it renders (holds a slot and is registered with the scheduler).
    while s.limiter.running() == 0 || s.scheduler.active() == 0 {
        if expensive.is_finished() {
            let r = expensive.await.unwrap();
            panic!(
                "the expensive render was answered before it ran: {} {}",
                r.status,
                String::from_utf8_lossy(&r.body)
            );
        }
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    let mut busy = Vec::new();
    for i in 0..5 {
        let t0 = Instant::now();
        let r = get(&router, &format!("{CHEAP}&azimuth={}", 10 + i)).await;
        assert_eq!(r.status, 200);
        busy.push(t0.elapsed().as_secs_f64());
    }
    // Not starved: all five came while the expensive render was still at work. (The times are
    // printed, not asserted: the machine is shared; docs/reliability.md has the measured ratio.)
    assert!(!expensive.is_finished(), "the expensive render is still running after the cheap ones");
    println!("cheap render: {:.3} s beside the expensive render, {idle:.3} s alone", median(busy));
    // The client leaves: the render stops within a tile, its slot is freed, it is counted.
    expensive.abort();
    let t0 = Instant::now();
    while s.limiter.running() > 0 {
        assert!(t0.elapsed() < Duration::from_secs(60), "the abandoned render kept running");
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
