//! Trust under faults (issue 27): the routing hint `X-Voxcast-Volume` never makes a replica load
//! another volume than the request names, and a refusal given before the body is read reaches a
//! client that is still sending it, whole (the lingering close of `voxcast_server::serve`).

use crate::common::{Reply, config, router, send, state_with};
use crate::socket::{Served, serve};
use axum::body::Body;
use axum::http::{Request, StatusCode};
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use voxcast_server::Config;

async fn hinted(app: &axum::Router, method: &str, uri: &str, hint: Option<&str>, json: Option<&str>) -> Reply {
    let mut req = Request::builder().method(method).uri(uri);
    if let Some(h) = hint {
        req = req.header("x-voxcast-volume", h);
    }
    let body = match json {
        Some(j) => {
            req = req.header("content-type", "application/json");
            Body::from(j.to_owned())
        }
        None => Body::empty(),
    };
    send(app, req.body(body).unwrap()).await
}

#[tokio::test]
async fn a_request_naming_another_volume_than_its_routing_hint_is_refused() {
    let (_, app) = router();
    let render = "/api/render?volume=head-phantom&width=16&height=16";
    let post = Some(r#"{"volume":"head-phantom","width":16,"height":16}"#);
    // (method, uri, X-Voxcast-Volume, JSON body, expected status)
    type Case<'a> = (&'a str, &'a str, Option<&'a str>, Option<&'a str>, StatusCode);
    let cases: [Case; 12] = [
        ("GET", render, None, None, StatusCode::OK),
        ("GET", render, Some("head-phantom"), None, StatusCode::OK),
        ("GET", render, Some("other"), None, StatusCode::BAD_REQUEST),
        // Routed on no volume: served as a request without a balancer is.
        ("GET", render, Some("-"), None, StatusCode::OK),
        ("GET", "/api/volumes/head-phantom", Some("other"), None, StatusCode::BAD_REQUEST),
        ("GET", "/api/volumes/head-phantom/data", Some("other"), None, StatusCode::BAD_REQUEST),
        ("GET", "/api/slice?volume=head-phantom", Some("other"), None, StatusCode::BAD_REQUEST),
        ("POST", "/api/render", None, post, StatusCode::OK),
        ("POST", "/api/render", Some("head-phantom"), post, StatusCode::OK),
        ("POST", "/api/render", Some("other"), post, StatusCode::BAD_REQUEST),
        // A POST whose client set no hint: nginx routed it on no volume, any replica serves it.
        ("POST", "/api/render", Some("-"), post, StatusCode::OK),
        // Naming no volume (the default one): any hint.
        ("GET", "/api/render?width=16&height=16", Some("-"), None, StatusCode::OK),
    ];
    for (method, uri, hint, json, want) in cases {
        let r = hinted(&app, method, uri, hint, json).await;
        assert_eq!(r.status, want, "{method} {uri} with hint {hint:?}: {}", String::from_utf8_lossy(&r.body));
        if want == StatusCode::BAD_REQUEST {
            assert_eq!(r.error(), ("misrouted".into(), Some("X-Voxcast-Volume".into())), "{method} {uri}");
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_refusal_before_the_body_is_read_arrives_whole_while_the_client_still_sends() {
    // A bad name is refused before the body is read. The body is larger than the socket buffers
    // hold, so the client's write finishes only if the server reads the rest; closing with it
    // unread would reset the connection (the write fails) and could destroy the answer.
    let s = state_with(Config { max_body_bytes: 64 << 20, ..config() });
    let Served { addr, stop, server } = serve(&s).await;
    let len = 16 << 20;
    for _ in 0..2 {
        let mut c = TcpStream::connect(addr).await.unwrap();
        let head = format!(
            "POST /api/volumes?name=bad%01.raw&dims={len},1,1&type=uint8 HTTP/1.1\r\nHost: x\r\nContent-Length: {len}\r\n\r\n"
        );
        c.write_all(head.as_bytes()).await.unwrap();
        let body = vec![0u8; len];
        let wrote = tokio::time::timeout(Duration::from_secs(60), c.write_all(&body)).await;
        wrote.expect("the body was read within 60 s").expect("the server read the body instead of resetting");
        let mut out = Vec::new();
        c.read_to_end(&mut out).await.expect("the answer, then a clean close");
        let text = String::from_utf8_lossy(&out).to_ascii_lowercase();
        assert!(text.starts_with("http/1.1 400"), "{text}");
        assert!(text.contains("\r\nconnection: close\r\n"), "{text}");
        assert!(text.contains(r#""field":"name""#), "{text}");
    }
    stop.send(()).unwrap();
    server.await.unwrap().unwrap();
}
