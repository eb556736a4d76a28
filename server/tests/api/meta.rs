//! `/healthz`, `/metrics`, `/api/openapi.json`, `/api/presets` and `/` (static files or the
//! placeholder page).

use crate::common::{config, get, router, state_with};
use axum::http::StatusCode;
use voxcast_server::app;

#[tokio::test]
async fn healthz_is_ok() {
    let (_, app) = router();
    let r = get(&app, "/healthz").await;
    assert_eq!(r.status, StatusCode::OK);
    assert_eq!(r.json()["status"], "ok");
    assert_eq!(r.json()["volumes"], 1);
}

#[tokio::test]
async fn metrics_count_requests_errors_renders_and_samples() {
    let (_, app) = router();
    let ok = get(&app, "/api/render?width=16&height=16").await;
    let samples: u64 = ok.header("x-samples").parse().unwrap();
    let _ = get(&app, "/api/render?zoom=0").await;
    let _ = get(&app, "/api/render?pipeline=levoy&width=16&height=16").await;
    let r = get(&app, "/metrics").await;
    assert_eq!(r.status, StatusCode::OK);
    assert!(r.header("content-type").starts_with("text/plain; version=0.0.4"));
    let text = String::from_utf8(r.body).unwrap();
    let value = |series: &str| -> f64 {
        text.lines()
            .find_map(|l| l.strip_prefix(series).and_then(|v| v.strip_prefix(' ')))
            .unwrap_or_else(|| panic!("no series {series} in\n{text}"))
            .parse()
            .unwrap()
    };
    assert_eq!(value(r#"voxcast_http_requests_total{route="/api/render",method="GET",status="200"}"#), 2.0);
    assert_eq!(value(r#"voxcast_http_requests_total{route="/api/render",method="GET",status="400"}"#), 1.0);
    assert_eq!(value(r#"voxcast_http_errors_total{route="/api/render",class="4xx"}"#), 1.0);
    assert_eq!(value(r#"voxcast_render_seconds_count{pipeline="fused"}"#), 1.0);
    assert_eq!(value(r#"voxcast_render_seconds_bucket{pipeline="fused",le="+Inf"}"#), 1.0);
    assert_eq!(value(r#"voxcast_samples_total{pipeline="fused"}"#), samples as f64);
    assert_eq!(value(r#"voxcast_rgbo_builds_total{pipeline="levoy"}"#), 1.0);
    assert_eq!(value("voxcast_rgbo_cache_entries"), 1.0);
    assert_eq!(value(r#"voxcast_renders_rejected_total{reason="overloaded"}"#), 0.0);
    // Every sample line belongs to a declared family.
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let name = line.split(['{', ' ']).next().unwrap();
        let family = name.trim_end_matches("_bucket").trim_end_matches("_sum").trim_end_matches("_count");
        assert!(text.contains(&format!("# TYPE {family} ")), "{name} has no TYPE line");
    }
}

#[tokio::test]
async fn openapi_documents_every_route_and_parameter() {
    let (_, app) = router();
    let r = get(&app, "/api/openapi.json").await;
    assert_eq!(r.status, StatusCode::OK);
    let doc = r.json();
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."));
    // Every method each route serves, with the statuses it answers.
    for (path, method, statuses) in [
        ("/api/volumes/{id}", "get", &["200", "404"][..]),
        ("/api/volumes/{id}", "delete", &["204", "401", "403", "404", "507"][..]),
        ("/api/volumes/{id}/data", "get", &["200", "404"][..]),
        ("/api/volumes", "get", &["200"][..]),
        ("/api/volumes", "post", &["200", "201", "400", "413", "507"][..]),
    ] {
        let op = &doc["paths"][path][method];
        assert!(op.is_object(), "{method} {path} is not documented");
        for status in statuses {
            assert!(op["responses"][*status].is_object(), "{method} {path} does not document {status}");
        }
    }
    for path in [
        "/api/volumes",
        "/api/volumes/{id}",
        "/api/volumes/{id}/data",
        "/api/render",
        "/api/presets",
        "/api/slice",
        "/api/openapi.json",
        "/healthz",
        "/metrics",
    ] {
        assert!(doc["paths"][path].is_object(), "{path} is not documented");
    }
    let get_params: Vec<&str> = doc["paths"]["/api/render"]["get"]["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    for name in voxcast_request::PARAMETERS {
        assert!(get_params.contains(&name), "GET /api/render does not document `{name}`");
    }
    // Every reconstruction the core has is a documented choice, and the documented default is the
    // one a request without it renders with.
    let recon = doc["paths"]["/api/render"]["get"]["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "reconstruction")
        .expect("reconstruction is documented");
    let names: Vec<&str> = recon["schema"]["enum"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(names, voxcast_core::Reconstruction::ALL.map(|r| r.name()));
    assert_eq!(
        recon["schema"]["default"].as_str(),
        Some(voxcast_core::RenderSettings::default().reconstruction.name())
    );
    // Every named preset is a documented choice, and every slice parameter is documented.
    let preset = doc["paths"]["/api/render"]["get"]["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "preset")
        .expect("preset is documented");
    let names: Vec<&str> = preset["schema"]["enum"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(names, voxcast_core::presets::NamedPreset::ALL.map(|p| p.name()));
    let slice_params: Vec<&str> = doc["paths"]["/api/slice"]["get"]["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p["name"].as_str())
        .collect();
    for name in voxcast_server::slice::SLICE_PARAMETERS {
        assert!(slice_params.contains(&name), "GET /api/slice does not document `{name}`");
    }
    let text = String::from_utf8(r.body).unwrap();
    for header in ["X-Render-Time-Ms", "X-Samples", "X-Samples-Shaded", "X-Rgbo-Bytes", "X-Rgbo-Built", "ETag"] {
        assert!(text.contains(header), "{header} is not documented");
    }
    for upload in voxcast_server::load::UPLOAD_PARAMETERS {
        assert!(text.contains(&format!("\"name\": \"{upload}\"")), "upload parameter {upload} is not documented");
    }
}

#[tokio::test]
async fn presets_list_the_cores_presets() {
    let (_, app) = router();
    let j = get(&app, "/api/presets").await.json();
    let names: Vec<&str> = j["presets"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, voxcast_core::presets::NamedPreset::ALL.map(|p| p.name()));
    assert!(j["presets"][0]["transfer_function"]["opacity"].is_array());
    // Presets placed per volume carry no transfer function without a volume.
    let hu = j["presets"].as_array().unwrap().iter().find(|p| p["name"] == "ct-hu-bone").unwrap();
    assert_eq!(hu["placement"], "hounsfield");
    assert!(hu.get("transfer_function").is_none());
}

#[tokio::test]
async fn placeholder_page_lists_volumes_with_previews() {
    let (_, app) = router();
    let r = get(&app, "/").await;
    assert_eq!(r.status, StatusCode::OK);
    assert!(r.header("content-type").starts_with("text/html"));
    let html = String::from_utf8(r.body).unwrap();
    assert!(html.contains("<code>head-phantom</code>"));
    assert!(html.contains("<img id=\"preview\""));
    assert!(html.contains("src=\"/api/render?volume=head-phantom"));
}

#[tokio::test]
async fn web_dir_is_served_when_it_has_an_index() {
    let dir = std::env::temp_dir().join(format!("voxcast-web-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("js")).unwrap();
    std::fs::write(dir.join("index.html"), "<!doctype html><title>viewer</title>").unwrap();
    std::fs::write(dir.join("js/app.js"), "console.log(1)").unwrap();
    let app = app(state_with(voxcast_server::Config { web_dir: Some(dir.clone()), ..config() }));
    let r = get(&app, "/").await;
    assert_eq!(r.status, StatusCode::OK);
    assert_eq!(r.body, b"<!doctype html><title>viewer</title>");
    let r = get(&app, "/js/app.js").await;
    assert_eq!(r.status, StatusCode::OK);
    assert!(r.header("content-type").contains("javascript"));
    // Cross-origin isolated, so the viewer can share a SharedArrayBuffer with its workers.
    for path in ["/", "/js/app.js", "/api/volumes", "/missing.js"] {
        let r = get(&app, path).await;
        assert_eq!(r.header("cross-origin-opener-policy"), "same-origin", "{path}");
        assert_eq!(r.header("cross-origin-embedder-policy"), "require-corp", "{path}");
    }
    for escape in ["/../Cargo.toml", "/js/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/missing.js"] {
        let r = get(&app, escape).await;
        assert_eq!(r.status, StatusCode::NOT_FOUND, "{escape}");
    }
    // The API still answers JSON beside the static files.
    assert_eq!(get(&app, "/api/nothing").await.error().0, "no_such_endpoint");
    assert_eq!(get(&app, "/api/volumes").await.status, StatusCode::OK);
    std::fs::remove_dir_all(dir).unwrap();
}
