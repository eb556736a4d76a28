//! `/healthz`, `/metrics`, `/api/presets` and `/` (static files or the placeholder page); the
//! OpenAPI document is checked in `openapi.rs`.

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

/// The metric names `text` spells out: every word `voxcast_...`, with a group `{a,b}` inside a
/// name expanded (`voxcast_x_{a,b}_total`: `voxcast_x_a_total`, `voxcast_x_b_total`); a group at
/// a name's end is its labels.
fn named_metrics(text: &str) -> std::collections::BTreeSet<String> {
    let mut out = std::collections::BTreeSet::new();
    for (at, _) in text.match_indices("voxcast_") {
        let rest = &text[at..];
        let end = rest.find(|c: char| !(c.is_ascii_alphanumeric() || "_{},".contains(c))).unwrap_or(rest.len());
        let word = &rest[..end];
        match (word.find('{'), word.find('}')) {
            (Some(open), Some(close)) if close + 1 < word.len() && word[close + 1..].starts_with('_') => {
                let tail: String =
                    word[close + 1..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                for alt in word[open + 1..close].split(',') {
                    out.insert(format!("{}{alt}{tail}", &word[..open]));
                }
            }
            _ => {
                out.insert(word.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect());
            }
        }
    }
    out
}

#[tokio::test]
async fn every_metric_family_is_documented_in_openapi_json_and_api_md() {
    let tmp = crate::store::TempDir::new("metrics-docs");
    let s = voxcast_server::AppState::with_store(
        config(),
        Some(voxcast_server::store::Store::open(&tmp.0, u64::MAX).unwrap()),
    );
    s.volumes.insert(crate::common::small_phantom()).unwrap();
    let app = app(s);
    let _ = get(&app, "/api/render?width=8&height=8").await;
    let text = String::from_utf8(get(&app, "/metrics").await.body).unwrap();
    let families: Vec<&str> = text.lines().filter_map(|l| l.strip_prefix("# TYPE ")?.split(' ').next()).collect();
    assert!(families.contains(&"voxcast_store_corrupt_total") && families.len() > 30, "{families:?}");
    let doc = crate::openapi::document();
    let in_openapi = named_metrics(doc["paths"]["/metrics"]["get"]["description"].as_str().unwrap());
    let api_md = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/api.md")).unwrap();
    let in_api_md = named_metrics(api_md.split("\n## Metrics").nth(1).unwrap());
    for family in families {
        assert!(in_openapi.contains(family), "{family} is not in the /metrics description of server/openapi.json");
        assert!(in_api_md.contains(family), "{family} is not in docs/api.md, \"Metrics\"");
    }
    let expanded = named_metrics("`voxcast_a_{b,c}_total`, `voxcast_d_total{route,class}`");
    assert_eq!(expanded.into_iter().collect::<Vec<_>>(), ["voxcast_a_b_total", "voxcast_a_c_total", "voxcast_d_total"]);
}
