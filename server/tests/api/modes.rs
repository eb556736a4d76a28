//! `mode`, `iso`, `window`/`level`, `crop`, `clip` and `passes` on `/api/render`: the core's
//! pixels, ETags that tell them apart, and clear errors.

use crate::common::{get, router, small_phantom};
use axum::http::StatusCode;
use voxcast_core::passes::render_passes;
use voxcast_core::{ClipPlane, Crop, OrbitCamera, Preset, RenderMode, RenderSettings, Window, render, system_clock};

fn settings(mode: RenderMode) -> RenderSettings {
    RenderSettings { width: 48, height: 40, mode, ..RenderSettings::default() }
}

#[tokio::test]
async fn modes_crops_and_passes_serve_the_cores_pixels() {
    let (_, app) = router();
    let volume = small_phantom().volume;
    let tf = Preset::HeadPhantom.transfer_function();
    let cam = OrbitCamera::default();
    let plane = ClipPlane { normal: [1.0, -0.5, 0.2], offset: 0.1 };
    let crop = Crop { lo: [0.1, 0.0, 0.2], hi: [0.9, 0.7, 1.0], plane: Some(plane) };
    let cases = [
        ("mode=mip", RenderSettings { ..settings(RenderMode::Mip) }, 1),
        (
            "mode=minip&window=120&level=60",
            RenderSettings { window: Some(Window { level: 60.0, width: 120.0 }), ..settings(RenderMode::MinIp) },
            1,
        ),
        ("mode=average", settings(RenderMode::Average), 1),
        ("mode=isosurface&iso=100", RenderSettings { iso_value: 100.0, ..settings(RenderMode::Isosurface) }, 1),
        ("crop=0.1,0.9,0,0.7,0.2,1&clip=1,-0.5,0.2,0.1", RenderSettings { crop, ..settings(RenderMode::Composite) }, 1),
        (
            "mode=mip&crop=0.1,0.9,0,0.7,0.2,1&clip=1,-0.5,0.2,0.1",
            RenderSettings { crop, ..settings(RenderMode::Mip) },
            1,
        ),
        (
            "passes=6&jitter=on&step=1.5",
            RenderSettings { jitter: true, step: 1.5, ..settings(RenderMode::Composite) },
            6,
        ),
        (
            "passes=4&pipeline=levoy",
            RenderSettings { pipeline: voxcast_core::Pipeline::Levoy, ..settings(RenderMode::Composite) },
            4,
        ),
    ];
    let mut etags = Vec::new();
    for (query, s, passes) in cases {
        let r = get(&app, &format!("/api/render?width=48&height=40&{query}")).await;
        assert_eq!(r.status, StatusCode::OK, "{query}: {}", String::from_utf8_lossy(&r.body));
        let want = if passes > 1 {
            render_passes(&volume, &tf, &cam, &s, passes, system_clock).unwrap()
        } else {
            render(&volume, &tf, &cam, &s).unwrap()
        };
        let (_, _, rgba) = r.rgba();
        assert!(rgba == want.image.rgba, "{query}: the served PNG differs from the core's image");
        assert_eq!(r.header("x-samples"), want.stats.samples.to_string(), "{query}");
        etags.push(r.header("etag").to_owned());
    }
    let plain = get(&app, "/api/render?width=48&height=40").await;
    etags.push(plain.header("etag").to_owned());
    let mut unique = etags.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), etags.len(), "every case has its own ETag: {etags:?}");
    // Defaults spelt out keep the plain request's ETag; a different pass count does not.
    let spelt = get(&app, "/api/render?width=48&height=40&mode=composite&passes=1&crop=0,1,0,1,0,1").await;
    assert_eq!(spelt.header("etag"), plain.header("etag"));
    let p5 = get(&app, "/api/render?width=48&height=40&passes=5&jitter=on&step=1.5").await;
    assert_ne!(p5.header("etag"), etags[6]);
}

#[tokio::test]
async fn bad_mode_crop_clip_and_passes_are_400s_naming_the_field() {
    let (_, app) = router();
    for (query, field) in [
        ("mode=xray", "mode"),
        ("mode=isosurface", "iso"),
        ("iso=3", "iso"),
        ("mode=mip&window=10", "level"),
        ("mode=mip&level=10", "window"),
        ("window=10&level=3", "window"),
        ("mode=mip&window=0&level=3", "window"),
        ("crop=0,1,0,1", "crop"),
        ("crop=0.5,0.4,0,1,0,1", "crop"),
        ("crop=0,1,0,1,0,1.5", "crop"),
        ("crop=0,1,0,nan,0,1", "crop"),
        ("clip=0,0,0,0", "clip"),
        ("clip=1,0,0,2", "clip"),
        ("clip=1,0,0", "clip"),
        ("passes=0", "passes"),
        ("passes=65", "passes"),
        ("passes=2.5", "passes"),
        ("passes=64&width=512&height=512", "passes"),
    ] {
        let r = get(&app, &format!("/api/render?{query}")).await;
        assert_eq!(r.status, StatusCode::BAD_REQUEST, "{query}");
        let (_, f) = r.error();
        assert_eq!(f.as_deref(), Some(field), "{query}");
    }
}
