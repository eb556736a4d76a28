//! `GET` and `POST /api/render`: pixels, stats headers, ETags, the RGBO cache.

use crate::common::{config, get, post, router, send, small_phantom, state, state_with};
use axum::body::Body;
use axum::http::{Request, StatusCode};
use voxcast_core::{
    ColourPoint, Light, OpacityPoint, OrbitCamera, Pipeline, Preset, Projection, RenderSettings, TransferFunction,
    UpAxis, render,
};

/// The core's own render of the small phantom, for comparison.
fn core_render(tf: &TransferFunction, camera: &OrbitCamera, settings: &RenderSettings) -> voxcast_core::Frame {
    render(&small_phantom().volume, tf, camera, settings).unwrap()
}

#[tokio::test]
async fn png_equals_the_core_render_pixel_for_pixel() {
    let (_, app) = router();
    for pipeline in ["fused", "levoy"] {
        let uri = format!(
            "/api/render?width=96&height=64&azimuth=75&elevation=-15&zoom=1.3&projection=orthographic\
             &pipeline={pipeline}&step=0.7&preset=head-phantom&shading=on&threshold=0.01&specular=0.8\
             &light=1,0,2&background=0.1,0.2,0.3,1"
        );
        let r = get(&app, &uri).await;
        assert_eq!(r.status, StatusCode::OK, "{}", String::from_utf8_lossy(&r.body));
        let (w, h, rgba) = r.rgba();
        let camera = OrbitCamera {
            azimuth_deg: 75.0,
            elevation_deg: -15.0,
            zoom: 1.3,
            projection: Projection::Orthographic,
            ..OrbitCamera::default()
        };
        let mut settings = RenderSettings {
            width: 96,
            height: 64,
            pipeline: Pipeline::from_name(pipeline).unwrap(),
            step: 0.7,
            skip_threshold: 0.01,
            background: [0.1, 0.2, 0.3, 1.0],
            ..RenderSettings::default()
        };
        settings.lighting.material.specular = 0.8;
        settings.lighting.light = Light::Directional(glam::Vec3::new(1.0, 0.0, 2.0));
        let frame = core_render(&Preset::HeadPhantom.transfer_function(), &camera, &settings);
        assert_eq!((w, h), (96, 64));
        assert!(rgba == frame.image.rgba, "{pipeline}: the served PNG differs from the core's image");
        assert_eq!(r.header("x-samples"), frame.stats.samples.to_string(), "{pipeline}");
        assert_eq!(r.header("x-samples-shaded"), frame.stats.samples_shaded.to_string(), "{pipeline}");
        assert_eq!(r.header("x-rgbo-bytes"), frame.stats.intermediate_bytes.to_string(), "{pipeline}");
        assert_eq!(r.header("x-pipeline"), pipeline);
        let expect_built = if pipeline == "levoy" { "true" } else { "false" };
        assert_eq!(r.header("x-rgbo-built"), expect_built);
        assert!(r.header("x-render-time-ms").parse::<f64>().unwrap() >= 0.0);
    }
}

#[tokio::test]
async fn defaults_render_the_default_volume_with_its_preset() {
    let (_, app) = router();
    let r = get(&app, "/api/render?width=40&height=40").await;
    assert_eq!(r.status, StatusCode::OK);
    let settings = RenderSettings { width: 40, height: 40, ..RenderSettings::default() };
    let frame = core_render(&Preset::HeadPhantom.transfer_function(), &OrbitCamera::default(), &settings);
    assert!(r.rgba().2 == frame.image.rgba);
    assert_eq!(r.header("x-volume"), "head-phantom");
}

#[tokio::test]
async fn post_with_a_full_transfer_function_equals_the_core_render() {
    let (_, app) = router();
    let tf = TransferFunction {
        colour: vec![ColourPoint { x: 0.0, rgb: [0.0, 0.2, 1.0] }, ColourPoint { x: 1.0, rgb: [1.0, 0.8, 0.0] }],
        opacity: vec![OpacityPoint { x: 0.1, alpha: 0.0 }, OpacityPoint { x: 0.5, alpha: 0.3 }],
        gradient_opacity: Some(0.05),
    };
    let body = serde_json::json!({
        "width": 48, "height": 48, "pipeline": "fused", "azimuth": -40, "shading": false,
        "transfer_function": tf,
    });
    let r = post(&app, "/api/render", "application/json", body.to_string()).await;
    assert_eq!(r.status, StatusCode::OK, "{}", String::from_utf8_lossy(&r.body));
    let camera = OrbitCamera { azimuth_deg: -40.0, ..OrbitCamera::default() };
    let mut settings = RenderSettings { width: 48, height: 48, ..RenderSettings::default() };
    settings.lighting.enabled = false;
    let frame = core_render(&tf, &camera, &settings);
    assert!(r.rgba().2 == frame.image.rgba);
    assert_eq!(r.header("x-samples-shaded"), "0");
}

#[tokio::test]
async fn get_and_post_of_the_same_parameters_share_an_etag() {
    let (_, app) = router();
    let g = get(&app, "/api/render?width=32&height=32&preset=ramp&zoom=2&target=0.1,0,0").await;
    let p = post(
        &app,
        "/api/render",
        "application/json",
        r#"{"width": 32, "height": 32, "preset": "ramp", "zoom": 2, "target": [0.1, 0, 0]}"#,
    )
    .await;
    assert_eq!(g.status, StatusCode::OK);
    assert_eq!(g.header("etag"), p.header("etag"));
    // The preset written out as a transfer function is the same render.
    let body = serde_json::json!({"width": 32, "height": 32, "zoom": 2, "target": [0.1, 0, 0],
                                  "transfer_function": Preset::Ramp.transfer_function()});
    let t = post(&app, "/api/render", "application/json", body.to_string()).await;
    assert_eq!(g.header("etag"), t.header("etag"));
    assert_eq!(g.body, t.body);
}

#[tokio::test]
async fn if_none_match_answers_304_without_rendering() {
    let (s, app) = router();
    let uri = "/api/render?width=32&height=32";
    let first = get(&app, uri).await;
    let tag = first.header("etag").to_owned();
    assert!(tag.starts_with("\"r-") && tag.ends_with('"'), "{tag}");
    let renders_before = s.metrics.render_text(&gauges(&s));
    for value in [tag.clone(), format!("W/{tag}"), format!("\"other\", {tag}"), "*".to_owned()] {
        let r = send(&app, Request::get(uri).header("if-none-match", &value).body(Body::empty()).unwrap()).await;
        assert_eq!(r.status, StatusCode::NOT_MODIFIED, "{value}");
        assert_eq!(r.header("etag"), tag);
        assert!(r.body.is_empty());
    }
    assert_eq!(
        count(&renders_before, "voxcast_render_seconds_count{pipeline=\"fused\"}"),
        count(&s.metrics.render_text(&gauges(&s)), "voxcast_render_seconds_count{pipeline=\"fused\"}"),
        "a 304 renders nothing"
    );
    let stale = send(&app, Request::get(uri).header("if-none-match", "\"r-stale\"").body(Body::empty()).unwrap()).await;
    assert_eq!(stale.status, StatusCode::OK);
    let other = get(&app, "/api/render?width=32&height=32&azimuth=31").await;
    assert_ne!(other.header("etag"), tag, "a different view has a different ETag");
}

fn gauges(s: &voxcast_server::AppState) -> voxcast_server::metrics::Gauges {
    voxcast_server::metrics::Gauges {
        renders_running: 0,
        renders_waiting: 0,
        render_slots: 1,
        volumes: 1,
        volume_bytes: 0,
        volume_cache_bytes: 0,
        cache: s.cache.stats(),
        uptime_seconds: 0.0,
    }
}

fn count(text: &str, series: &str) -> f64 {
    text.lines().find_map(|l| l.strip_prefix(series)).map_or(0.0, |v| v.trim().parse().unwrap())
}

#[tokio::test]
async fn levoy_pays_t1_once_per_rgbo_key() {
    let (s, app) = router();
    let base = "/api/render?pipeline=levoy&width=32";
    let first = get(&app, &format!("{base}&height=32")).await;
    assert_eq!(first.status, StatusCode::OK, "{}", String::from_utf8_lossy(&first.body));
    assert_eq!(first.header("x-rgbo-built"), "true");
    assert!(first.header("x-voxels-classified").parse::<u64>().unwrap() > 0);
    let bytes: u64 = first.header("x-rgbo-bytes").parse().unwrap();
    assert_eq!(bytes, 32 * 32 * 16 * 4, "four bytes a voxel");
    // Same view, other image size and zoom: the RGBO volume is reused and the image is still exact.
    let again = get(&app, &format!("{base}&zoom=1.7&height=40")).await;
    assert_eq!(again.header("x-rgbo-built"), "false");
    assert_eq!(again.header("x-rgbo-build-ms"), "0.000");
    assert_eq!(again.header("x-voxels-classified"), "0");
    let settings = RenderSettings { width: 32, height: 40, pipeline: Pipeline::Levoy, ..RenderSettings::default() };
    let camera = OrbitCamera { zoom: 1.7, ..OrbitCamera::default() };
    assert!(again.rgba().2 == core_render(&Preset::HeadPhantom.transfer_function(), &camera, &settings).image.rgba);
    // A headlight follows the view: a new azimuth reshades the voxels.
    assert_eq!(get(&app, &format!("{base}&height=32&azimuth=100")).await.header("x-rgbo-built"), "true");
    // Other transfer function, other key.
    assert_eq!(get(&app, &format!("{base}&height=32&preset=ramp")).await.header("x-rgbo-built"), "true");
    let f32 = get(&app, &format!("{base}&height=32&rgbo=f32")).await;
    assert_eq!(f32.header("x-rgbo-built"), "true");
    assert_eq!(f32.header("x-rgbo-bytes"), (32 * 32 * 16 * 16).to_string());
    let st = s.cache.stats();
    assert_eq!((st.hits, st.misses, st.entries), (1, 4, 4));
}

#[tokio::test]
async fn rgbo_cache_stays_within_its_byte_budget() {
    // 32*32*16*4 = 64 KiB a volume; a budget of 100 KiB holds one.
    let s =
        crate::common::state_with(voxcast_server::Config { rgbo_cache_bytes: 100 << 10, ..crate::common::config() });
    let app = voxcast_server::app(s.clone());
    for az in [0, 10, 20, 0] {
        let r = get(&app, &format!("/api/render?pipeline=levoy&width=16&height=16&azimuth={az}")).await;
        assert_eq!(r.header("x-rgbo-built"), "true", "azimuth {az}: evicted, so built again");
    }
    let st = s.cache.stats();
    assert_eq!(st.entries, 1);
    assert!(st.bytes <= st.budget);
    assert_eq!(st.evictions, 3);
    // An RGBO volume bigger than the whole budget is refused before it is built (issue 17: it
    // used to be built for the one frame, outside any bound), and the cache is unchanged.
    let big = get(&app, "/api/render?pipeline=levoy&width=16&height=16&rgbo=f32").await;
    assert_eq!(big.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(big.error(), ("too_large".to_owned(), Some("pipeline".to_owned())));
    assert_eq!((s.cache.stats().entries, s.cache.stats().misses), (1, 4));
}

#[tokio::test]
async fn every_named_choice_renders() {
    let (_, app) = router();
    for q in [
        "projection=perspective",
        "projection=orthographic",
        "reconstruction=eq6",
        "reconstruction=central",
        "reconstruction=bspline",
        "reconstruction=catmull-rom",
        "reconstruction=bspline-prefiltered",
        "jitter=on",
        "empty_space=off",
        "shading=off",
        "light=headlight",
        "background=%23ff8000",
        "gradient_opacity=0.1",
        "gradient_opacity=off",
        "preset=ct-skin",
        "preset=ct-bone",
        "preset=ct-skin-bone",
        "preset=ml-iso",
        "fov=60",
        "early_termination=0.5",
        "step=0.05",
        "step=4",
        "threshold=0.998",
    ] {
        let r = get(&app, &format!("/api/render?width=16&height=16&{q}")).await;
        assert_eq!(r.status, StatusCode::OK, "{q}: {}", String::from_utf8_lossy(&r.body));
    }
}

#[tokio::test]
async fn the_up_axis_turns_the_view_and_keys_the_etag() {
    let (_, app) = router();
    let base = "/api/render?width=40&height=32&preset=head-phantom";
    let z = get(&app, base).await;
    let minus_z = get(&app, &format!("{base}&up=-z")).await;
    assert_eq!(minus_z.status, StatusCode::OK, "{}", String::from_utf8_lossy(&minus_z.body));
    assert_ne!(z.header("etag"), minus_z.header("etag"));
    let camera = OrbitCamera { up: UpAxis::MinusZ, ..OrbitCamera::default() };
    let settings = RenderSettings { width: 40, height: 32, ..RenderSettings::default() };
    let expected = core_render(&Preset::HeadPhantom.transfer_function(), &camera, &settings);
    assert!(minus_z.rgba().2 == expected.image.rgba, "the server renders the core's -z view");
    assert!(z.rgba().2 != minus_z.rgba().2);
}

#[tokio::test]
async fn the_scalar_loop_renders_the_same_png_as_the_four_lane_path() {
    let (_, app) = router();
    for pipeline in ["fused", "levoy"] {
        let base = format!("/api/render?width=48&height=40&preset=head-phantom&pipeline={pipeline}&step=0.7");
        let lanes = get(&app, &base).await;
        let scalar = get(&app, &format!("{base}&simd=off")).await;
        assert_eq!(scalar.status, StatusCode::OK, "{}", String::from_utf8_lossy(&scalar.body));
        assert!(scalar.body == lanes.body, "{pipeline}: simd=off changes the image");
        assert_eq!(scalar.header("x-samples"), lanes.header("x-samples"));
        assert_eq!(scalar.header("etag"), lanes.header("etag"), "same image, same ETag");
    }
}

#[tokio::test]
async fn the_prefiltered_bspline_renders_and_its_coefficients_are_accounted() {
    let s = state();
    let app = voxcast_server::app(s.clone());
    let metric = |text: &str, series: &str| -> f64 {
        text.lines().find_map(|l| l.strip_prefix(series).and_then(|v| v.strip_prefix(' '))).unwrap().parse().unwrap()
    };
    let before = String::from_utf8(get(&app, "/metrics").await.body).unwrap();
    let before = metric(&before, "voxcast_volume_cache_bytes");
    let r = get(&app, "/api/render?width=24&height=24&reconstruction=bspline-prefiltered").await;
    assert_eq!(r.status, StatusCode::OK, "{}", String::from_utf8_lossy(&r.body));
    let entry = s.volumes.resolve(None).unwrap();
    assert!(entry.volume.bspline_built());
    let after = String::from_utf8(get(&app, "/metrics").await.body).unwrap();
    let coefficients = voxcast_core::prefilter::BSplineCoefficients::bytes_for(entry.volume.dims()) as f64;
    assert!(metric(&after, "voxcast_volume_cache_bytes") >= before + coefficients, "{after}");
    // The service's pixels are the core's.
    let (cam, settings) = (
        voxcast_core::OrbitCamera::default(),
        voxcast_core::RenderSettings {
            width: 24,
            height: 24,
            reconstruction: voxcast_core::Reconstruction::CubicBSplinePrefiltered,
            ..voxcast_core::RenderSettings::default()
        },
    );
    let tf = entry.preset_tf(entry.default_preset).unwrap();
    let frame = voxcast_core::render(&entry.volume, &tf, &cam, &settings).unwrap();
    assert_eq!(r.rgba().2, frame.image.rgba);
}

#[tokio::test]
async fn coefficients_beyond_the_volume_budget_are_refused_and_change_nothing() {
    // A budget that holds the phantom's voxels (16 KiB) but not its coefficients (64 KiB more).
    let s = state_with(voxcast_server::Config { max_volume_bytes: 40 << 10, ..config() });
    let app = voxcast_server::app(s.clone());
    let r = get(&app, "/api/render?width=16&height=16&reconstruction=bspline-prefiltered").await;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(r.error(), ("too_large".to_owned(), Some("reconstruction".to_owned())));
    assert!(!s.volumes.resolve(None).unwrap().volume.bspline_built(), "nothing was built");
    // The other methods still render.
    assert_eq!(get(&app, "/api/render?width=16&height=16&reconstruction=bspline").await.status, StatusCode::OK);
}

/// A label map (u8 labels 0, 1, 2, 7 in blocks) named `labels`, as an upload.
fn label_map() -> voxcast_server::entry::VolumeEntry {
    let n = 16;
    let data = (0..n * n * n).map(|i| [0u8, 1, 2, 7][(i / n / 3) % 4]).collect();
    let volume = voxcast_core::Volume::new([n; 3], [1.0; 3], voxcast_core::VoxelData::U8(data)).unwrap();
    voxcast_server::entry::VolumeEntry::new(
        "labels".into(),
        voxcast_server::entry::Source::Upload,
        "raw".into(),
        volume,
        vec![],
    )
}

#[tokio::test]
async fn a_label_map_renders_by_levoys_pipeline_unless_the_request_names_one() {
    let s = state();
    s.volumes.insert(label_map()).unwrap();
    let app = voxcast_server::app(s);
    let listed = get(&app, "/api/volumes/labels").await.json();
    assert_eq!((&listed["defaults"]["preset"], &listed["defaults"]["pipeline"]), (&"labels".into(), &"levoy".into()));
    let phantom = get(&app, "/api/volumes/head-phantom").await.json();
    assert_eq!(phantom["defaults"]["pipeline"], "fused");
    let r = get(&app, "/api/render?volume=labels&width=24&height=24").await;
    assert_eq!((r.status, r.header("x-pipeline")), (StatusCode::OK, "levoy"));
    let named = get(&app, "/api/render?volume=labels&width=24&height=24&pipeline=levoy").await;
    assert_eq!((named.body == r.body, named.header("etag") == r.header("etag")), (true, true), "the same render");
    let fused = get(&app, "/api/render?volume=labels&width=24&height=24&pipeline=fused").await;
    assert_eq!(fused.header("x-pipeline"), "fused");
    assert_ne!(fused.header("etag"), r.header("etag"));
    // quality=auto chooses among the fused reconstructions.
    let auto = get(&app, "/api/render?volume=labels&width=24&height=24&quality=auto").await;
    assert_eq!(auto.header("x-pipeline"), "fused");
    // Other volumes keep the resample-first default.
    assert_eq!(get(&app, "/api/render?width=24&height=24").await.header("x-pipeline"), "fused");
}
