//! Slow and idle clients on a real socket: the header read timeout (also the idle keep-alive
//! timeout), the connection cap, and the pace uploads must keep.

use crate::common::{config, state_with};
use crate::socket::{Served, http_get, serve};
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use voxcast_server::Config;

/// Waits until the server closes `s` (EOF or reset), at most `limit`; the time it took.
async fn closed_within(s: &mut TcpStream, limit: Duration) -> Option<Duration> {
    let t0 = Instant::now();
    let mut buf = [0u8; 1024];
    loop {
        match tokio::time::timeout(limit.saturating_sub(t0.elapsed()), s.read(&mut buf)).await {
            Err(_) => return None,
            Ok(Ok(0) | Err(_)) => return Some(t0.elapsed()),
            Ok(Ok(_)) => {}
        }
    }
}

fn quick(header_ms: u64) -> Config {
    Config { header_timeout: Duration::from_millis(header_ms), ..config() }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_partial_request_head_is_closed_after_the_header_timeout() {
    let s = state_with(quick(400));
    let Served { addr, stop, server } = serve(&s).await;
    let mut c = TcpStream::connect(addr).await.unwrap();
    c.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: ").await.unwrap();
    let took = closed_within(&mut c, Duration::from_secs(5)).await.expect("the server closed the connection");
    assert!(took >= Duration::from_millis(300), "closed after {took:?}, before the timeout");
    // An idle kept-alive connection is closed after the same timeout.
    let mut k = TcpStream::connect(addr).await.unwrap();
    k.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n").await.unwrap();
    let mut buf = vec![0u8; 4096];
    let n = k.read(&mut buf).await.unwrap();
    assert!(buf[..n].starts_with(b"HTTP/1.1 200"), "{}", String::from_utf8_lossy(&buf[..n]));
    let took = closed_within(&mut k, Duration::from_secs(5)).await.expect("the idle connection was closed");
    assert!(took >= Duration::from_millis(300), "closed after {took:?}");
    stop.send(()).unwrap();
    server.await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn many_slow_connections_do_not_stop_healthz() {
    // 200 partial heads against a cap of 64 open connections and a 500 ms header timeout.
    let s = state_with(Config { max_connections: 64, ..quick(500) });
    let Served { addr, stop, server } = serve(&s).await;
    let mut slow = Vec::new();
    for _ in 0..200 {
        let mut c = TcpStream::connect(addr).await.unwrap();
        let _ = c.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n").await;
        slow.push(c);
    }
    let t0 = Instant::now();
    let (status, _, body) =
        tokio::time::timeout(Duration::from_secs(10), http_get(addr, "/healthz")).await.expect("healthz answered");
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&body));
    // 200 slow ones drain in waves of 64 every 500 ms: about 2 s, well under 10.
    assert!(t0.elapsed() < Duration::from_secs(8), "healthz took {:?}", t0.elapsed());
    drop(slow);
    stop.send(()).unwrap();
    server.await.unwrap().unwrap();
}

/// Starts an upload that declares `len` bytes and sends 100 bytes every 100 ms (1 KB/s); the
/// status line the server answers, if any.
async fn trickle(addr: SocketAddr, len: usize) -> String {
    let mut c = TcpStream::connect(addr).await.unwrap();
    let head = format!(
        "POST /api/volumes?name=t.raw&dims={len},1,1&type=uint8 HTTP/1.1\r\nHost: x\r\nContent-Length: {len}\r\n\r\n"
    );
    c.write_all(head.as_bytes()).await.unwrap();
    let mut sent = 0;
    let mut buf = vec![0u8; 4096];
    while sent < len {
        if c.write_all(&[7u8; 100]).await.is_err() {
            break;
        }
        sent += 100;
        if let Ok(Ok(n)) = tokio::time::timeout(Duration::from_millis(100), c.read(&mut buf)).await {
            return String::from_utf8_lossy(&buf[..n]).lines().next().unwrap_or("").to_owned();
        }
    }
    String::new()
}

async fn upload_once(addr: SocketAddr, seed: u8) -> String {
    let mut c = TcpStream::connect(addr).await.unwrap();
    let body: Vec<u8> = (0..512u32).map(|i| (i as u8).wrapping_mul(seed)).collect();
    let head = format!(
        "POST /api/volumes?name=q.raw&dims=8,8,8&type=uint8 HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    c.write_all(head.as_bytes()).await.unwrap();
    c.write_all(&body).await.unwrap();
    let mut out = Vec::new();
    let _ = c.read_to_end(&mut out).await;
    String::from_utf8_lossy(&out).lines().next().unwrap_or("").to_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_trickling_uploads_do_not_block_a_third_for_long() {
    let cfg = Config {
        max_concurrent_uploads: 2,
        body_grace: Duration::from_millis(500),
        min_body_rate: 16 << 10,
        ..quick(2000)
    };
    let s = state_with(cfg);
    let Served { addr, stop, server } = serve(&s).await;
    let a = tokio::spawn(trickle(addr, 200_000));
    let b = tokio::spawn(trickle(addr, 200_000));
    while s.uploads.running() < 2 {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let t0 = Instant::now();
    let mut attempts = 0;
    let status = loop {
        attempts += 1;
        let status = upload_once(addr, attempts).await;
        if !status.contains(" 503 ") || t0.elapsed() > Duration::from_secs(10) {
            break status;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert!(status.starts_with("HTTP/1.1 201"), "the third upload got `{status}` after {attempts} attempts");
    assert!(t0.elapsed() < Duration::from_secs(5), "it waited {:?}", t0.elapsed());
    for t in [a, b] {
        let line = t.await.unwrap();
        assert!(line.starts_with("HTTP/1.1 408"), "a trickling upload got `{line}`");
    }
    stop.send(()).unwrap();
    server.await.unwrap().unwrap();
}
