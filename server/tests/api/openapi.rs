//! `server/openapi.json` against the code: every operation is a route of the route table
//! (`voxcast_server::routes::ROUTES`, the list the router is built from) and every route an
//! operation; each operation's query, path and header parameters and JSON body fields are the
//! ones its handler reads; its responses are exactly the statuses the route can answer (its
//! success statuses and the statuses of its error codes, `voxcast_server::error::CODES`), and
//! each error response names the route's codes of its status and no other code.

use crate::common::{get, router};
use axum::http::StatusCode;
use serde_json::{Value, json};
use std::collections::BTreeSet;
use voxcast_server::error::{CODES, status_of};
use voxcast_server::routes::{HINT, LIMITS, ROUTES, Route};

/// The methods an OpenAPI path item may hold.
const METHODS: [&str; 8] = ["get", "put", "post", "delete", "options", "head", "patch", "trace"];

/// The document as served.
pub(crate) fn document() -> Value {
    serde_json::from_str(voxcast_server::OPENAPI_JSON).expect("openapi.json is JSON")
}

/// `v`, or what its `$ref` (a local JSON pointer) points to, followed until there is none.
pub(crate) fn deref<'a>(doc: &'a Value, mut v: &'a Value) -> &'a Value {
    for _ in 0..8 {
        match v.get("$ref").and_then(Value::as_str).and_then(|r| r.strip_prefix('#')) {
            Some(pointer) => v = doc.pointer(pointer).unwrap_or(&Value::Null),
            None => break,
        }
    }
    v
}

/// Every `(METHOD, path)` the document describes.
pub(crate) fn operations(doc: &Value) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for (path, item) in doc["paths"].as_object().into_iter().flatten() {
        for method in METHODS {
            if item.get(method).is_some() {
                out.push((method.to_ascii_uppercase(), path.clone()));
            }
        }
    }
    out
}

/// The operation object of `route`.
pub(crate) fn operation<'a>(doc: &'a Value, method: &str, path: &str) -> &'a Value {
    &doc["paths"][path][method.to_ascii_lowercase()]
}

/// The status keys an operation documents.
pub(crate) fn documented_statuses(op: &Value) -> BTreeSet<String> {
    op["responses"].as_object().into_iter().flatten().map(|(k, _)| k.clone()).collect()
}

/// An operation's parameters (its own and its path item's) found `in` `place`, by name.
fn parameters(doc: &Value, path: &str, op: &Value, place: &str) -> BTreeSet<String> {
    let shared = doc["paths"][path]["parameters"].as_array().into_iter().flatten();
    let own = op["parameters"].as_array().into_iter().flatten();
    shared
        .chain(own)
        .map(|p| deref(doc, p))
        .filter(|p| p["in"] == place)
        .filter_map(|p| p["name"].as_str())
        .map(|n| if place == "header" { n.to_ascii_lowercase() } else { n.to_owned() })
        .collect()
}

/// The names in backticks in `text`.
fn backticked(text: &str) -> impl Iterator<Item = &str> {
    text.split('`').skip(1).step_by(2)
}

fn set<'a>(names: impl IntoIterator<Item = &'a str>) -> BTreeSet<String> {
    names.into_iter().map(str::to_owned).collect()
}

/// `what` of `op`: what the code has and the document lacks, and the reverse.
fn compare(out: &mut Vec<String>, op: &str, what: &str, code: &BTreeSet<String>, doc: &BTreeSet<String>) {
    for missing in code.difference(doc) {
        out.push(format!("{op}: {what} `{missing}` is not documented"));
    }
    for extra in doc.difference(code) {
        out.push(format!("{op}: documents {what} `{extra}`, which the code does not have"));
    }
}

/// Where `doc` disagrees with `routes` (none when it describes them exactly).
pub(crate) fn problems(doc: &Value, routes: &[Route]) -> Vec<String> {
    let mut out = Vec::new();
    let served: BTreeSet<(String, String)> =
        routes.iter().map(|r| (r.method.name().to_owned(), r.path.to_owned())).collect();
    let described: BTreeSet<(String, String)> = operations(doc).into_iter().collect();
    for (method, path) in served.difference(&described) {
        out.push(format!("{method} {path} is served but not documented"));
    }
    for (method, path) in described.difference(&served) {
        out.push(format!("{method} {path} is documented but not served"));
    }
    for r in routes {
        let name = format!("{} {}", r.method.name(), r.path);
        let op = operation(doc, r.method.name(), r.path);
        if !op.is_object() {
            continue;
        }
        compare(
            &mut out,
            &name,
            "query parameter",
            &set(r.query.iter().copied()),
            &parameters(doc, r.path, op, "query"),
        );
        let path_params = set(r.path.split('/').filter_map(|s| s.strip_prefix('{')?.strip_suffix('}')));
        compare(&mut out, &name, "path parameter", &path_params, &parameters(doc, r.path, op, "path"));
        let headers: BTreeSet<String> = r.request_headers().iter().map(|h| h.to_ascii_lowercase()).collect();
        compare(&mut out, &name, "request header", &headers, &parameters(doc, r.path, op, "header"));
        let schema = deref(doc, &op["requestBody"]["content"]["application/json"]["schema"]);
        let fields: BTreeSet<String> =
            schema["properties"].as_object().into_iter().flatten().map(|(k, _)| k.clone()).collect();
        compare(&mut out, &name, "JSON body field", &set(r.body.iter().copied()), &fields);
        let statuses: BTreeSet<String> = r.statuses().iter().map(|s| s.as_u16().to_string()).collect();
        compare(&mut out, &name, "status", &statuses, &documented_statuses(op));
        // Each error response names the route's codes of that status, and no other code.
        let codes = r.codes();
        for code in &codes {
            let Some(status) = status_of(code) else {
                out.push(format!("{name}: `{code}` is no code of CODES"));
                continue;
            };
            let response = deref(doc, &op["responses"][status.as_str()]);
            let text = response["description"].as_str().unwrap_or("");
            if response.is_object() && !backticked(text).any(|t| t == *code) {
                out.push(format!("{name}: the {} response does not name `{code}`", status.as_u16()));
            }
        }
        for (status, response) in op["responses"].as_object().into_iter().flatten() {
            let text = deref(doc, response)["description"].as_str().unwrap_or("");
            for word in backticked(text).filter(|w| status_of(w).is_some()) {
                if !codes.contains(&word) || status_of(word).map(|s| s.as_str().to_owned()) != Some(status.clone()) {
                    out.push(format!(
                        "{name}: the {status} response names `{word}`, which this route does not answer with {status}"
                    ));
                }
            }
        }
    }
    // The error schema's codes are the code's.
    let error = deref(doc, &doc["components"]["schemas"]["Error"]);
    let listed: BTreeSet<String> = error["properties"]["error"]["properties"]["code"]["enum"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .map(str::to_owned)
        .collect();
    compare(&mut out, "the Error schema", "code", &set(CODES.iter().map(|(c, _)| *c)), &listed);
    out
}

#[tokio::test]
async fn the_served_document_is_openapi_json() {
    let (_, app) = router();
    let r = get(&app, "/api/openapi.json").await;
    assert_eq!(r.status, StatusCode::OK);
    assert_eq!(r.header("content-type"), "application/json");
    assert_eq!(r.json(), document());
    assert!(document()["openapi"].as_str().unwrap().starts_with("3.1"));
}

#[test]
fn openapi_json_describes_the_route_table_exactly() {
    let problems = problems(&document(), &ROUTES);
    assert!(problems.is_empty(), "server/openapi.json disagrees with the route table:\n{}", problems.join("\n"));
}

#[test]
fn every_reconstruction_and_preset_is_a_documented_choice_with_its_default() {
    let doc = document();
    let param = |name: &str| {
        operation(&doc, "GET", "/api/render")["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .unwrap_or_else(|| panic!("{name} is not documented"))
            .clone()
    };
    let names = |p: &Value| -> Vec<String> {
        p["schema"]["enum"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_owned()).collect()
    };
    let recon = param("reconstruction");
    assert_eq!(names(&recon), voxcast_core::Reconstruction::ALL.map(|r| r.name()));
    assert_eq!(
        recon["schema"]["default"].as_str(),
        Some(voxcast_core::RenderSettings::default().reconstruction.name())
    );
    assert_eq!(names(&param("preset")), voxcast_core::presets::NamedPreset::ALL.map(|p| p.name()));
    // The POST body takes the same choices.
    let body = deref(&doc, &doc["components"]["schemas"]["RenderRequest"]);
    assert_eq!(body["properties"]["reconstruction"]["enum"], recon["schema"]["enum"]);
}

/// A document that describes `routes` exactly, built from them: the checks' fixed point.
fn synthetic(routes: &[Route]) -> Value {
    let mut paths = serde_json::Map::new();
    for r in routes {
        let mut params: Vec<Value> = Vec::new();
        for q in r.query {
            params.push(json!({"name": q, "in": "query"}));
        }
        for p in r.path.split('/').filter_map(|s| s.strip_prefix('{')?.strip_suffix('}')) {
            params.push(json!({"name": p, "in": "path", "required": true}));
        }
        for h in r.request_headers() {
            params.push(json!({"name": h, "in": "header"}));
        }
        let mut responses = serde_json::Map::new();
        for s in r.statuses() {
            let codes: Vec<String> =
                r.codes().into_iter().filter(|c| status_of(c) == Some(s)).map(|c| format!("`{c}`")).collect();
            responses.insert(s.as_str().to_owned(), json!({"description": codes.join(", ")}));
        }
        let mut op = json!({"parameters": params, "responses": responses});
        if !r.body.is_empty() {
            let props: serde_json::Map<String, Value> = r.body.iter().map(|f| ((*f).to_owned(), json!({}))).collect();
            op["requestBody"] = json!({"content": {"application/json": {"schema": {"properties": props}}}});
        }
        let item = paths.entry(r.path.to_owned()).or_insert_with(|| json!({}));
        item[r.method.name().to_ascii_lowercase()] = op;
    }
    let codes: Vec<&str> = CODES.iter().map(|(c, _)| *c).collect();
    json!({
        "paths": paths,
        "components": {"schemas": {"Error": {"properties": {"error": {"properties": {"code": {"enum": codes}}}}}}}
    })
}

/// The checks on a synthetic document: silent on one that describes the routes, and each one
/// speaks up when the document drifts in its way.
#[test]
fn the_checks_find_every_kind_of_drift() {
    let good = synthetic(&ROUTES);
    assert_eq!(problems(&good, &ROUTES), Vec::<String>::new());
    type Drift = (&'static str, fn(&mut Value), &'static str);
    let drifts: [Drift; 12] = [
        (
            "a served method missing",
            |d| drop(d["paths"]["/api/volumes/{id}"].as_object_mut().unwrap().remove("delete")),
            "DELETE /api/volumes/{id} is served but not documented",
        ),
        (
            "a method not served",
            |d| d["paths"]["/api/render"]["put"] = json!({}),
            "PUT /api/render is documented but not served",
        ),
        (
            "a path not served",
            |d| d["paths"]["/api/old"] = json!({"get": {}}),
            "GET /api/old is documented but not served",
        ),
        (
            "a status missing",
            |d| drop(d["paths"]["/api/volumes"]["post"]["responses"].as_object_mut().unwrap().remove("200")),
            "POST /api/volumes: status `200` is not documented",
        ),
        (
            "a status never answered",
            |d| d["paths"]["/healthz"]["get"]["responses"]["503"] = json!({"description": ""}),
            "GET /healthz: documents status `503`",
        ),
        (
            "a query parameter missing",
            |d| drop(d["paths"]["/api/slice"]["get"]["parameters"].as_array_mut().unwrap().remove(0)),
            "GET /api/slice: query parameter `volume` is not documented",
        ),
        (
            "a query parameter not taken",
            |d| {
                d["paths"]["/api/volumes"]["get"]["parameters"]
                    .as_array_mut()
                    .unwrap()
                    .push(json!({"name": "page", "in": "query"}))
            },
            "GET /api/volumes: documents query parameter `page`",
        ),
        (
            "a header not read",
            |d| d["paths"]["/healthz"]["get"]["parameters"] = json!([{"name": "If-None-Match", "in": "header"}]),
            "GET /healthz: documents request header `if-none-match`",
        ),
        (
            "a body field missing",
            |d| {
                drop(d["paths"]["/api/render"]["post"]["requestBody"]["content"]["application/json"]["schema"]["properties"].as_object_mut().unwrap().remove("passes"))
            },
            "POST /api/render: JSON body field `passes` is not documented",
        ),
        (
            "a code not named",
            |d| {
                d["paths"]["/api/volumes/{id}"]["delete"]["responses"]["403"]["description"] =
                    json!("`deletion_disabled`")
            },
            "DELETE /api/volumes/{id}: the 403 response does not name `embedded_volume`",
        ),
        (
            "a code not answered",
            |d| {
                d["paths"]["/api/volumes/{id}"]["get"]["responses"]["400"]["description"] =
                    json!("`misrouted`, `malformed_json`")
            },
            "GET /api/volumes/{id}: the 400 response names `malformed_json`",
        ),
        (
            "an error code not listed",
            |d| {
                drop(
                    d["components"]["schemas"]["Error"]["properties"]["error"]["properties"]["code"]["enum"]
                        .as_array_mut()
                        .unwrap()
                        .pop(),
                )
            },
            "the Error schema: code `store_read_only` is not documented",
        ),
    ];
    for (what, drift, expected) in drifts {
        let mut doc = good.clone();
        drift(&mut doc);
        let found = problems(&doc, &ROUTES);
        assert!(found.iter().any(|p| p.starts_with(expected)), "{what}: expected `{expected}...` in {found:#?}");
    }
    // The groups every route shares are part of what is checked.
    let slice = ROUTES.iter().find(|r| r.path == "/api/slice").unwrap();
    assert!(slice.codes().starts_with(LIMITS) && slice.codes().contains(&HINT[0]));
}

/// The router serves no method the document omits: every other method on a documented path
/// answers 405 `method_not_allowed`, except `HEAD`, answered wherever `GET` is; a path under
/// `/api/` the document does not list answers 404 `no_such_endpoint`.
#[tokio::test]
async fn no_method_or_api_path_the_document_omits_is_served() {
    let (_, app) = router();
    let doc = document();
    let documented = operations(&doc);
    for path in documented.iter().map(|(_, p)| p.clone()).collect::<BTreeSet<_>>() {
        let uri = path.replace("{id}", "head-phantom");
        for method in ["GET", "HEAD", "POST", "PUT", "DELETE", "PATCH", "OPTIONS"] {
            let listed =
                documented.iter().any(|(m, p)| *p == path && (m == method || (method == "HEAD" && m == "GET")));
            let req = axum::http::Request::builder().method(method).uri(&uri).body(axum::body::Body::empty()).unwrap();
            let r = crate::common::send(&app, req).await;
            if listed {
                assert_ne!(r.status, StatusCode::METHOD_NOT_ALLOWED, "{method} {path} is documented");
                if method == "HEAD" {
                    // GET's answer without its body (a path naming no DICOMweb archive: 404).
                    let get = crate::common::get(&app, &uri).await;
                    assert!(
                        r.status == get.status && r.body.is_empty(),
                        "HEAD {path}: {} (GET: {})",
                        r.status,
                        get.status
                    );
                }
            } else {
                assert_eq!(r.status, StatusCode::METHOD_NOT_ALLOWED, "{method} {path} is not documented");
                // HEAD's answer has no body to name the code (a path with POST only).
                if method != "HEAD" {
                    assert_eq!(r.error().0, "method_not_allowed", "{method} {path}");
                }
            }
        }
    }
    for path in ["/api/volume", "/api/render/x", "/api/volumes/head-phantom/data/x"] {
        let r = get(&app, path).await;
        assert_eq!((r.status, r.error().0.as_str()), (StatusCode::NOT_FOUND, "no_such_endpoint"), "{path}");
    }
}

/// The route table's parameters are the ones the handlers take: a request giving one of a
/// route's query parameters (or JSON body fields) a bad value is never refused as an unknown
/// parameter, and a name not in the list is, on every route that takes parameters.
#[tokio::test]
async fn the_handlers_take_exactly_the_parameters_of_the_route_table() {
    let (_, app) = router();
    let refused_as_unknown = |r: &crate::common::Reply, name: &str| {
        let j: Option<Value> = serde_json::from_slice(&r.body).ok();
        j.is_some_and(|j| j["error"]["code"] == "unknown_parameter" && j["error"]["field"] == name)
    };
    for r in &ROUTES {
        let path = r.path.replace("{id}", "head-phantom");
        let small = if r.path == "/api/render" { "width=8&height=8&" } else { "" };
        let send = |query: String| {
            let req = axum::http::Request::builder().method(r.method.name()).uri(format!("{path}?{query}"));
            crate::common::send(&app, req.body(axum::body::Body::empty()).unwrap())
        };
        for name in r.query {
            let prefix = if ["width", "height"].contains(name) { "" } else { small };
            let reply = send(format!("{prefix}{name}=x%01")).await;
            assert!(!refused_as_unknown(&reply, name), "{} {path}: `{name}` is refused as unknown", r.method.name());
        }
        if !r.query.is_empty() {
            let reply = send(format!("{small}not_a_parameter=1")).await;
            assert!(refused_as_unknown(&reply, "not_a_parameter"), "{} {path} takes any name", r.method.name());
        }
        for name in r.body {
            let body = if ["width", "height"].contains(name) {
                format!(r#"{{"{name}": "x"}}"#)
            } else {
                format!(r#"{{"width": 8, "height": 8, "{name}": "x\u0001"}}"#)
            };
            let reply = crate::common::post(&app, r.path, "application/json", body).await;
            assert!(!refused_as_unknown(&reply, name), "{} {path}: body field `{name}` is refused", r.method.name());
        }
        if !r.body.is_empty() {
            let reply = crate::common::post(&app, r.path, "application/json", r#"{"not_a_parameter": 1}"#).await;
            assert!(refused_as_unknown(&reply, "not_a_parameter"), "{} {path} takes any field", r.method.name());
        }
    }
}
