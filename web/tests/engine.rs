//! The wasm bindings, exercised in wasm32 (Node, or headless Chromium with
//! `WASM_BINDGEN_USE_BROWSER=1`): bands through the JavaScript-facing API equal the core's frame,
//! and the clock from `performance.now()` gives real times (the core's own clock is 0 there).
#![cfg(target_arch = "wasm32")]

use voxcast_core::procedural::head_phantom;
use voxcast_core::render;
use voxcast_web::bindings::{Engine, bench_params, default_params, presets};
use voxcast_web::params::ViewFrame;
use voxcast_web::session::Session;
use wasm_bindgen_test::wasm_bindgen_test;

fn small_engine() -> Engine {
    let volume = head_phantom([24, 24, 12]);
    let spacing = volume.spacing().to_array();
    let session = Session::new(volume, "small", vec![]);
    Engine::from_voxels("small", &[24, 24, 12], &spacing, "u8", &session.voxel_bytes(), &[]).unwrap()
}

#[wasm_bindgen_test]
fn bands_through_the_bindings_equal_the_cores_frame() {
    let mut engine = small_engine();
    for pipeline in ["fused", "levoy"] {
        let tf = voxcast_core::Preset::HeadPhantom.transfer_function();
        let json = format!(
            r#"{{"request": {{"width": 30, "height": 21, "pipeline": "{pipeline}", "transfer_function": {}}}}}"#,
            serde_json::to_string(&tf).unwrap()
        );
        let r = ViewFrame::from_json(&json).unwrap().request;
        let full = render(&head_phantom([24, 24, 12]), &tf, &r.camera, &r.settings).unwrap();
        let mut rgba = engine.render_rows(&json, 0, 11).unwrap();
        rgba.extend(engine.render_rows(&json, 11, 21).unwrap());
        assert!(rgba == full.image.rgba, "{pipeline}");
        let stats: serde_json::Value = serde_json::from_str(&engine.last_stats()).unwrap();
        assert_eq!(stats["y0"], 11);
        assert!(stats["render_seconds"].as_f64().unwrap() >= 0.0);
    }
}

#[wasm_bindgen_test]
fn an_attached_engine_renders_the_shared_volume_and_a_released_token_is_an_error() {
    let tf = serde_json::to_string(&voxcast_core::Preset::HeadPhantom.transfer_function()).unwrap();
    let json = format!(r#"{{"request": {{"width": 20, "height": 12, "transfer_function": {tf}}}}}"#);
    let mut page = small_engine();
    let token = page.share();
    let mut worker = Engine::attach(token, "worker").unwrap();
    let rows = worker.render_rows(&json, 0, 12).unwrap();
    assert!(rows == page.render_rows(&json, 0, 12).unwrap());
    let info: serde_json::Value = serde_json::from_str(&worker.info()).unwrap();
    assert_eq!((info["name"].as_str(), info["dims"].clone()), (Some("worker"), serde_json::json!([24, 24, 12])));
    drop(page);
    assert!(worker.render_rows(&json, 0, 12).unwrap() == rows, "the worker's hold keeps the volume");
    drop(worker);
    assert!(Engine::attach(token, "late").is_err(), "no engine holds the volume any more");
}

#[wasm_bindgen_test]
fn the_wasm_clock_measures_time() {
    let mut engine = small_engine();
    let json = r#"{"request": {"width": 64, "height": 64}}"#;
    let _ = engine.render_rows(json, 0, 64).unwrap();
    let stats: serde_json::Value = serde_json::from_str(&engine.last_stats()).unwrap();
    assert!(stats["samples"].as_u64().unwrap() > 0);
    assert!(stats["render_seconds"].as_f64().unwrap() > 0.0, "performance.now() clock: {stats}");
}

#[wasm_bindgen_test]
fn bad_input_is_an_error_not_a_trap() {
    let mut engine = small_engine();
    assert!(engine.render_rows("{not json", 0, 1).is_err());
    assert!(engine.render_rows(r#"{"request": {"width": 4, "height": 4}}"#, 0, 5).is_err());
    assert!(engine.render_rows(r#"{"request": {"step": 99}}"#, 0, 1).is_err());
    assert!(engine.render_rows(r#"{"width": 4}"#, 0, 1).is_err(), "request fields belong in `request`");
    assert!(Engine::from_voxels("x", &[2, 2, 2], &[1.0; 3], "u16", &[0; 15], &[]).is_err());
    assert!(Engine::from_voxels("x", &[2, 2], &[1.0; 3], "u8", &[0; 4], &[]).is_err());
    assert!(Engine::from_voxels("x", &[2, 2, 2], &[1.0; 3], "i64", &[0; 8], &[]).is_err());
}

#[wasm_bindgen_test]
fn the_page_gets_defaults_presets_and_the_bench_view() {
    let defaults: serde_json::Value = serde_json::from_str(&default_params()).unwrap();
    assert_eq!((defaults["width"].as_u64(), defaults["rgbo"].as_str()), (Some(512), Some("u8")));
    let list: serde_json::Value = serde_json::from_str(&presets()).unwrap();
    assert_eq!(list.as_array().unwrap().len(), voxcast_core::TransferFunction::PRESETS.len());
    let bench = ViewFrame::from_json(&bench_params("fused").unwrap()).unwrap().request.settings;
    assert_eq!((bench.width, bench.height, bench.step), (512, 512, 0.5));
}
