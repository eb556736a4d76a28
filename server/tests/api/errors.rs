//! Every class of bad request gets a 4xx JSON error naming the field and what it accepts.

use crate::common::{get, post, router, send};
use axum::body::Body;
use axum::http::{Request, StatusCode};

/// `(query, status, code, field)`.
const BAD_QUERIES: &[(&str, u16, &str, &str)] = &[
    ("foo=1", 400, "unknown_parameter", "foo"),
    ("zoom=0", 400, "out_of_range", "zoom"),
    ("zoom=NaN", 400, "out_of_range", "zoom"),
    ("step=inf", 400, "out_of_range", "step"),
    ("step=5", 400, "out_of_range", "step"),
    ("step=0.01", 400, "out_of_range", "step"),
    ("elevation=91", 400, "out_of_range", "elevation"),
    ("up=w", 400, "invalid_parameter", "up"),
    ("azimuth=abc", 400, "invalid_parameter", "azimuth"),
    ("width=0", 400, "out_of_range", "width"),
    ("width=12.5", 400, "invalid_parameter", "width"),
    ("width=-3", 400, "out_of_range", "width"),
    ("height=99999999999", 400, "out_of_range", "height"),
    ("width=1024&height=1024", 400, "invalid_parameter", "width*height"),
    ("pipeline=raytrace", 400, "invalid_parameter", "pipeline"),
    ("projection=fisheye", 400, "invalid_parameter", "projection"),
    ("reconstruction=sinc", 400, "invalid_parameter", "reconstruction"),
    ("rgbo=u16", 400, "invalid_parameter", "rgbo"),
    ("shading=maybe", 400, "invalid_parameter", "shading"),
    ("simd=maybe", 400, "invalid_parameter", "simd"),
    ("preset=rainbow", 400, "invalid_parameter", "preset"),
    ("threshold=1", 400, "out_of_range", "threshold"),
    ("early_termination=-0.1", 400, "out_of_range", "early_termination"),
    ("ambient=5", 400, "out_of_range", "ambient"),
    ("shininess=0", 400, "out_of_range", "shininess"),
    ("surface_gradient=0", 400, "out_of_range", "surface_gradient"),
    ("fov=0", 400, "out_of_range", "fov"),
    ("target=1,2", 400, "invalid_parameter", "target"),
    ("target=1,2,NaN", 400, "invalid_parameter", "target"),
    ("light=0,0,0", 400, "invalid_parameter", "light"),
    ("light=sun", 400, "invalid_parameter", "light"),
    ("background=%23abc", 400, "invalid_parameter", "background"),
    ("background=2,0,0", 400, "invalid_parameter", "background"),
    ("gradient_opacity=-1", 400, "invalid_parameter", "gradient_opacity"),
    ("gradient_opacity=1e-50", 400, "invalid_parameter", "gradient_opacity"),
    ("step=0.0499", 400, "out_of_range", "step"),
    ("zoom=1&zoom=2", 400, "invalid_parameter", "zoom"),
    ("volume=nope", 404, "unknown_volume", "volume"),
    ("transfer_function=%7Bnot-json", 400, "invalid_parameter", "transfer_function"),
    ("quality=best", 400, "invalid_parameter", "quality"),
    ("quality=auto&budget_db=5", 400, "out_of_range", "budget_db"),
    ("quality=auto&budget_db=NaN", 400, "out_of_range", "budget_db"),
    ("budget_db=30", 400, "invalid_parameter", "budget_db"),
    ("quality=auto&step=0.5", 400, "invalid_parameter", "step"),
    ("quality=auto&pipeline=levoy", 400, "invalid_parameter", "pipeline"),
    ("quality=auto&reconstruction=eq6", 400, "invalid_parameter", "reconstruction"),
];

#[tokio::test]
async fn bad_query_parameters() {
    let (_, app) = router();
    for &(q, status, code, field) in BAD_QUERIES {
        let r = get(&app, &format!("/api/render?{q}")).await;
        assert_eq!(r.status.as_u16(), status, "{q}: {}", String::from_utf8_lossy(&r.body));
        let (c, f) = r.error();
        assert_eq!((c.as_str(), f.as_deref()), (code, Some(field)), "{q}");
        assert!(r.json()["error"]["allowed"].as_str().is_some_and(|a| !a.is_empty()), "{q}: says what is allowed");
    }
}

#[tokio::test]
async fn range_errors_state_the_range() {
    let (_, app) = router();
    let j = get(&app, "/api/render?zoom=0").await.json();
    assert_eq!(j["error"]["allowed"], "[0.01, 1000]");
    let j = get(&app, "/api/render?width=1024&height=1024").await.json();
    assert!(j["error"]["allowed"].as_str().unwrap().contains("262144"), "{j}");
    let j = get(&app, "/api/render?pipeline=x").await.json();
    assert_eq!(j["error"]["allowed"], "levoy, fused");
    let j = get(&app, "/api/render?volume=x").await.json();
    assert_eq!(j["error"]["allowed"], "head-phantom", "lists the volume ids");
}

/// `(body, code, field)` of bad JSON bodies (all 400).
const BAD_BODIES: &[(&str, &str, Option<&str>)] = &[
    ("{", "malformed_json", None),
    ("[1, 2]", "malformed_json", None),
    ("", "malformed_json", None),
    (r#"{"zoom": "big"}"#, "invalid_parameter", Some("zoom")),
    (r#"{"zoom": [1]}"#, "invalid_parameter", Some("zoom")),
    (r#"{"width": 1e12}"#, "out_of_range", Some("width")),
    (r#"{"shading": 3}"#, "invalid_parameter", Some("shading")),
    (r#"{"pipeline": {"name": "fused"}}"#, "invalid_parameter", Some("pipeline")),
    (r#"{"colour": []}"#, "unknown_parameter", Some("colour")),
    (r#"{"preset": "ramp", "transfer_function": {"colour": [], "opacity": []}}"#, "invalid_parameter", Some("preset")),
    (r#"{"transfer_function": 5}"#, "invalid_parameter", Some("transfer_function")),
    (
        r#"{"transfer_function": {"colour": [{"x": 0, "rgb": [1, 1, 1]}]}}"#,
        "invalid_parameter",
        Some("transfer_function"),
    ),
    (
        r#"{"transfer_function": {"colour": [], "opacity": [{"x": 0, "alpha": 1}]}}"#,
        "invalid_transfer_function",
        Some("transfer_function.colour"),
    ),
    (
        r#"{"transfer_function": {"colour": [{"x": 0, "rgb": [1, 1, 1]}], "opacity": [{"x": 0.5, "alpha": 0}, {"x": 0.2, "alpha": 1}]}}"#,
        "invalid_transfer_function",
        Some("transfer_function.opacity[1].x"),
    ),
    (
        r#"{"transfer_function": {"colour": [{"x": 0, "rgb": [1, 2, 1]}], "opacity": [{"x": 0, "alpha": 1}]}}"#,
        "invalid_transfer_function",
        Some("transfer_function.colour[0].rgb[1]"),
    ),
    (
        r#"{"transfer_function": {"colour": [{"x": 0, "rgb": [1, 1, 1]}], "opacity": [{"x": 0, "alpha": 1}], "gradient_opacity": 0}}"#,
        "invalid_transfer_function",
        Some("transfer_function.gradient_opacity"),
    ),
];

#[tokio::test]
async fn bad_json_bodies() {
    let (_, app) = router();
    for &(body, code, field) in BAD_BODIES {
        let r = post(&app, "/api/render", "application/json", body).await;
        assert_eq!(r.status, StatusCode::BAD_REQUEST, "{body}: {}", String::from_utf8_lossy(&r.body));
        let (c, f) = r.error();
        assert_eq!((c.as_str(), f.as_deref()), (code, field), "{body}");
    }
}

#[tokio::test]
async fn too_many_transfer_function_points_are_refused() {
    let (_, app) = router();
    let points: Vec<_> = (0..300).map(|i| serde_json::json!({"x": f64::from(i) / 300.0, "alpha": 0.1})).collect();
    let body = serde_json::json!({"transfer_function": {"colour": [{"x": 0, "rgb": [1, 1, 1]}], "opacity": points}});
    let r = post(&app, "/api/render", "application/json", body.to_string()).await;
    assert_eq!(r.error(), ("invalid_transfer_function".into(), Some("transfer_function.opacity".into())));
}

#[tokio::test]
async fn wrong_content_type_is_415_and_big_json_is_413() {
    let (_, app) = router();
    let r = post(&app, "/api/render", "text/plain", "{}").await;
    assert_eq!(r.status, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    assert_eq!(r.error().0, "unsupported_format");
    let big = format!("{{\"pad\": \"{}\"}}", "x".repeat(2 << 20));
    let r = post(&app, "/api/render", "application/json", big).await;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(r.error(), ("too_large".into(), Some("body".into())));
}

#[tokio::test]
async fn unknown_paths_and_methods_are_json() {
    let (_, app) = router();
    let r = get(&app, "/api/nothing").await;
    assert_eq!(r.status, StatusCode::NOT_FOUND);
    assert_eq!(r.error().0, "no_such_endpoint");
    let r = get(&app, "/nothing/here").await;
    assert_eq!(r.status, StatusCode::NOT_FOUND);
    assert_eq!(r.error().0, "not_found");
    let r = send(&app, Request::delete("/api/render").body(Body::empty()).unwrap()).await;
    assert_eq!(r.status, StatusCode::METHOD_NOT_ALLOWED);
    assert_eq!(r.error().0, "method_not_allowed");
    let r = send(&app, Request::put("/api/volumes").body(Body::empty()).unwrap()).await;
    assert_eq!(r.status, StatusCode::METHOD_NOT_ALLOWED);
    let r = get(&app, "/api/volumes/nope").await;
    assert_eq!(r.error(), ("unknown_volume".into(), Some("volume".into())));
    let r = get(&app, "/api/volumes/nope/data").await;
    assert_eq!(r.status, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn hostile_queries_get_their_one_expected_answer() {
    let (_, app) = router();
    // `(query, status)`: each has exactly one right answer (no "4xx or 2xx").
    for (q, status) in [
        ("%ff%fe=1", 400),
        ("width=%00", 400),
        ("width", 400),
        ("=", 400),
        ("&&&", 200),
        ("target=,,", 400),
        ("background=%23zzzzzz", 400),
        ("background=%23%F0%9F%98%80%F0%9F%98%80", 400),
        ("light=1e39,0,0", 400),
        ("zoom=1e-400", 400),
        ("azimuth=1e308", 400),
        ("transfer_function=null", 400),
        ("transfer_function=%5B%5D", 400),
    ] {
        let r = get(&app, &format!("/api/render?{q}&width=8&height=8")).await;
        assert_eq!(r.status.as_u16(), status, "{q}: {}", String::from_utf8_lossy(&r.body));
        if status != 200 {
            r.error();
        }
    }
}

#[tokio::test]
async fn duplicate_json_keys_and_unknown_transfer_function_keys_are_refused_like_duplicate_parameters() {
    let (_, app) = router();
    let tf = |extra: &str| {
        format!(
            r#"{{"width": 8, "height": 8, "transfer_function": {{"colour": [{{"x": 0, "rgb": [1, 1, 1]{extra}}}],
                "opacity": [{{"x": 0, "alpha": 0}}, {{"x": 1, "alpha": 1}}]}}}}"#
        )
    };
    let ok = post(&app, "/api/render", "application/json", tf("")).await;
    assert_eq!(ok.status, StatusCode::OK, "{}", String::from_utf8_lossy(&ok.body));
    for (body, code, says) in [
        (r#"{"width": 8, "width": 16}"#.to_owned(), "malformed_json", "duplicate key `width`"),
        (tf(r#", "x": 0.5"#), "malformed_json", "duplicate key `transfer_function.colour[0].x`"),
        (tf(r#", "rbg": [0, 0, 0]"#), "unknown_parameter", "transfer_function.colour[0].rbg"),
        (
            r#"{"transfer_function": {"colour": [], "opacity": [], "gamma": 2}}"#.to_owned(),
            "unknown_parameter",
            "transfer_function.gamma",
        ),
    ] {
        let r = post(&app, "/api/render", "application/json", body.clone()).await;
        assert_eq!(r.status, StatusCode::BAD_REQUEST, "{body}");
        let (got, _) = r.error();
        assert_eq!(got, code, "{body}");
        let m = r.json()["error"]["message"].as_str().unwrap().to_owned();
        assert!(m.contains(says), "{body}: {m}");
    }
    // The same rule as the query string.
    let r = get(&app, "/api/render?width=8&width=16").await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
}

#[tokio::test]
async fn long_targets_and_large_header_blocks_get_json_414_and_431() {
    let (_, app) = router();
    let long = format!("/api/render?width=8&height=8&preset={}", "a".repeat(9000));
    let r = get(&app, &long).await;
    assert_eq!(r.status, StatusCode::URI_TOO_LONG);
    assert_eq!(r.error(), ("uri_too_long".into(), Some("uri".into())));
    let mut req = Request::get("/healthz");
    for i in 0..20 {
        req = req.header(format!("x-filler-{i}"), "v".repeat(1000));
    }
    let r = send(&app, req.body(Body::empty()).unwrap()).await;
    assert_eq!(r.status, StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE);
    assert_eq!(r.error(), ("headers_too_large".into(), Some("headers".into())));
    let mut req = Request::get("/healthz");
    for i in 0..150 {
        req = req.header(format!("x-n-{i}"), "1");
    }
    let r = send(&app, req.body(Body::empty()).unwrap()).await;
    assert_eq!(r.status, StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE);
}
