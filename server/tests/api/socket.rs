//! A real socket on 127.0.0.1: concurrent clients, and graceful shutdown with a request in
//! flight. The client is a minimal HTTP/1.1 one (`Connection: close`) on tokio's TcpStream.

use crate::common::{config, get, state, state_with};
use std::net::SocketAddr;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use voxcast_server::{AppState, Config, app};

/// `(status, headers (lower-case names), body)` of one request.
pub async fn http_get(addr: SocketAddr, path: &str) -> (u16, Vec<(String, String)>, Vec<u8>) {
    let mut s = TcpStream::connect(addr).await.unwrap();
    let req = format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
    s.write_all(req.as_bytes()).await.unwrap();
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).await.unwrap();
    let split = buf.windows(4).position(|w| w == b"\r\n\r\n").expect("a header block");
    let head = String::from_utf8(buf[..split].to_vec()).unwrap();
    let mut lines = head.split("\r\n");
    let status = lines.next().unwrap().split(' ').nth(1).unwrap().parse().unwrap();
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_owned()))
        .collect();
    let body = buf[split + 4..].to_vec();
    if let Some((_, len)) = headers.iter().find(|(k, _)| k == "content-length") {
        assert_eq!(body.len(), len.parse::<usize>().unwrap(), "the whole body arrived");
    }
    (status, headers, body)
}

/// The service on an ephemeral loopback port (served as `voxcast serve` does), shut down when
/// `stop` is sent.
pub struct Served {
    pub addr: SocketAddr,
    pub stop: tokio::sync::oneshot::Sender<()>,
    pub server: tokio::task::JoinHandle<std::io::Result<()>>,
}

pub async fn serve(state: &AppState) -> Served {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let state = state.clone();
    let server = tokio::spawn(voxcast_server::serve::serve(listener, state, async {
        let _ = stopped.await;
    }));
    Served { addr, stop, server }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn eight_concurrent_clients_on_a_real_socket() {
    let s = state();
    let Served { addr, stop, server } = serve(&s).await;
    let views: Vec<String> = (0..8)
        .map(|i| {
            let pipeline = if i % 2 == 0 { "fused" } else { "levoy" };
            format!("/api/render?width=64&height=48&azimuth={}&pipeline={pipeline}", i * 45)
        })
        .collect();
    // What each view must look like, from the same service without a socket.
    let reference = app(s.clone());
    let mut expected = Vec::new();
    for v in &views {
        expected.push(get(&reference, v).await.body);
    }
    let mut clients = Vec::new();
    for c in 0..8 {
        let views = views.clone();
        clients.push(tokio::spawn(async move {
            let mut got = Vec::new();
            for round in 0..4 {
                let i = (c + round) % views.len();
                let (status, headers, body) = http_get(addr, &views[i]).await;
                assert_eq!(status, 200, "client {c}: {}", String::from_utf8_lossy(&body));
                assert!(headers.iter().any(|(k, v)| k == "content-type" && v == "image/png"));
                assert!(headers.iter().any(|(k, _)| k == "x-samples"));
                got.push((i, body));
            }
            got
        }));
    }
    for c in clients {
        for (i, body) in c.await.unwrap() {
            assert!(body == expected[i], "view {i} differs over the socket");
        }
    }
    let (status, _, body) = http_get(addr, "/healthz").await;
    assert_eq!((status, &body[..15]), (200, &b"{\"status\":\"ok\","[..]));
    let (_, _, metrics) = http_get(addr, "/metrics").await;
    let metrics = String::from_utf8(metrics).unwrap();
    assert!(metrics.contains("voxcast_http_requests_total{route=\"/api/render\",method=\"GET\",status=\"200\"} 40"));
    stop.send(()).unwrap();
    server.await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_cancels_a_long_render_and_ends_within_seconds() {
    // A deadline far past the render's predicted time, so the cost model admits it whatever the
    // machine's load made its probe measure.
    let s = state_with(Config { render_timeout: Duration::from_secs(600), ..config() });
    let Served { addr, stop, server } = serve(&s).await;
    // A render of a minute or more: 512², the finest step, 8 passes, no leaping, prefiltered
    // B-spline. The bounds below are for liveness (a shutdown that waited for the render would
    // take that minute), not measurements.
    let slow = tokio::spawn(http_get(
        addr,
        "/api/render?width=512&height=512&step=0.05&passes=8&empty_space=off&reconstruction=bspline-prefiltered",
    ));
    let t0 = std::time::Instant::now();
    while s.limiter.running() == 0 || s.scheduler.active() == 0 {
        assert!(t0.elapsed() < Duration::from_secs(60), "the render never started");
        assert!(!slow.is_finished(), "the render was answered before it ran");
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    stop.send(()).unwrap();
    let (status, _, body) = slow.await.unwrap();
    assert_eq!(status, 503, "the render in flight was cancelled: {}", String::from_utf8_lossy(&body));
    let j: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(j["error"]["code"], "shutting_down", "{j}");
    tokio::time::timeout(Duration::from_secs(30), server).await.expect("the server stopped").unwrap().unwrap();
    assert!(TcpStream::connect(addr).await.is_err(), "no longer listening");
    let m = s.metrics.render_text(&gauges(&s));
    assert!(m.contains("voxcast_renders_cancelled_total{reason=\"shutdown\"} 1"), "{m}");
}

/// The metrics' gauges, for reading the exposition text in tests.
pub fn gauges(s: &AppState) -> voxcast_server::metrics::Gauges {
    voxcast_server::metrics::Gauges {
        renders_running: 0,
        renders_waiting: 0,
        render_slots: 0,
        volumes: 0,
        volume_bytes: 0,
        volume_cache_bytes: 0,
        cache: s.cache.stats(),
        uptime_seconds: 0.0,
    }
}
