//! Mixed overload against a running `voxcast serve`, and the paged listing with thousands of
//! volumes, as Markdown on stdout. Only 127.0.0.1; bounded in requests and time.
//!
//! `cargo run --release -p voxcast-server --example overload -- ADDR [SECONDS] [VOLUMES]`: the
//! server at ADDR (`voxcast serve --store none`), SECONDS of mixed load (default 60, at most
//! 300), then VOLUMES tiny uploads (default 3000, at most 10000) and the listing's pages timed.
//!
//! The load: four classes of clients, each one request at a time on a new connection (a 503 is
//! followed by a 100 ms pause): cheap 64² renders, 1024² B-spline renders, slices, and 1 MiB
//! downloads. Latencies are of the requests answered 200; 503s are counted apart.

use std::fmt::Write as _;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

async fn request(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> std::io::Result<(u16, usize)> {
    let mut s = TcpStream::connect(addr).await?;
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    s.write_all(head.as_bytes()).await?;
    s.write_all(body).await?;
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).await?;
    let text = String::from_utf8_lossy(&buf[..buf.len().min(64)]).into_owned();
    Ok((text.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0), buf.len()))
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn nrrd_u8(dims: [usize; 3], seed: u32) -> Vec<u8> {
    let mut bytes = format!(
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: {} {} {}\nspacings: 1 1 1\nencoding: raw\n\n",
        dims[0], dims[1], dims[2]
    )
    .into_bytes();
    let n: usize = dims.iter().product();
    bytes
        .extend((0..n as u32).map(|i| (i.wrapping_mul(2_654_435_761).wrapping_add(seed.wrapping_mul(97)) >> 24) as u8));
    bytes
}

struct Class {
    name: &'static str,
    clients: usize,
    path: fn(usize) -> String,
}

async fn run_class(
    addr: SocketAddr,
    clients: usize,
    path: fn(usize) -> String,
    stop: Instant,
) -> (Vec<f64>, usize, usize) {
    let mut tasks = Vec::new();
    for c in 0..clients {
        tasks.push(tokio::spawn(async move {
            let (mut lat, mut shed, mut other, mut i) = (Vec::new(), 0, 0, 0);
            while Instant::now() < stop {
                let t0 = Instant::now();
                let status = request(addr, "GET", &path(c * 1000 + i), b"").await.map_or(0, |r| r.0);
                match status {
                    200 => lat.push(t0.elapsed().as_secs_f64() * 1e3),
                    503 => {
                        shed += 1;
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                    _ => other += 1,
                }
                i += 1;
            }
            (lat, shed, other)
        }));
    }
    let (mut lat, mut shed, mut other) = (Vec::new(), 0, 0);
    for t in tasks {
        if let Ok((l, s, o)) = t.await {
            lat.extend(l);
            shed += s;
            other += o;
        }
    }
    lat.sort_by(f64::total_cmp);
    (lat, shed, other)
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let args: Vec<String> = std::env::args().collect();
    let addr: SocketAddr =
        args.get(1).and_then(|a| a.parse().ok()).unwrap_or_else(|| "127.0.0.1:8089".parse().unwrap());
    assert!(addr.ip().is_loopback(), "only 127.0.0.1");
    let seconds: f64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(60.0_f64).min(300.0);
    let volumes: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(3000).min(10_000);
    let (status, _) = request(addr, "POST", "/api/volumes?name=dl.nrrd", &nrrd_u8([128, 128, 64], 1)).await.unwrap();
    assert!(status == 201 || status == 200, "upload of the download volume: {status}");
    let mut out = String::new();

    // Idle latency of each class, one request at a time.
    let classes = [
        Class {
            name: "cheap 64² render",
            clients: 24,
            path: |i| format!("/api/render?width=64&height=64&azimuth={}", i % 360),
        },
        Class {
            name: "1024² B-spline render",
            clients: 16,
            path: |i| format!("/api/render?width=1024&height=1024&reconstruction=bspline&azimuth={}", i % 360),
        },
        Class { name: "slice", clients: 8, path: |i| format!("/api/slice?axis=k&index={}", i % 60) },
        Class { name: "1 MiB download", clients: 8, path: |_| "/api/volumes/dl/data".to_owned() },
    ];
    let _ = writeln!(out, "## Idle\n\n| class | ms (median of 5) |\n|---|---|");
    for c in &classes {
        let mut v = Vec::new();
        for i in 0..5 {
            let t0 = Instant::now();
            let _ = request(addr, "GET", &(c.path)(i), b"").await;
            v.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        v.sort_by(f64::total_cmp);
        let _ = writeln!(out, "| {} | {:.1} |", c.name, v[2]);
    }

    let stop = Instant::now() + Duration::from_secs_f64(seconds);
    let runs = classes.iter().map(|c| run_class(addr, c.clients, c.path, stop));
    let results = futures_join(runs.collect()).await;
    let _ = writeln!(
        out,
        "\n## Mixed overload, {seconds} s\n\n| class | clients | served | /s | p50 ms | p99 ms | max ms | 503 | other |\n\
         |---|---|---|---|---|---|---|---|---|"
    );
    for (c, (lat, shed, other)) in classes.iter().zip(results) {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {shed} | {other} |",
            c.name,
            c.clients,
            lat.len(),
            lat.len() as f64 / seconds,
            percentile(&lat, 0.5),
            percentile(&lat, 0.99),
            lat.last().copied().unwrap_or(f64::NAN)
        );
    }

    // The listing with many volumes.
    let t0 = Instant::now();
    for i in 0..volumes {
        let _ =
            request(addr, "POST", &format!("/api/volumes?name=tiny{i}.nrrd"), &nrrd_u8([2, 2, 2], 10 + i as u32)).await;
    }
    let upload_s = t0.elapsed().as_secs_f64();
    let (mut pages, mut page_ms, mut after) = (0, Vec::new(), String::new());
    loop {
        let path = if after.is_empty() {
            "/api/volumes?limit=100".to_owned()
        } else {
            format!("/api/volumes?limit=100&after={after}")
        };
        let t0 = Instant::now();
        let mut s = TcpStream::connect(addr).await.unwrap();
        s.write_all(format!("GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").as_bytes()).await.unwrap();
        let mut buf = Vec::new();
        s.read_to_end(&mut buf).await.unwrap();
        page_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        pages += 1;
        let split = buf.windows(4).position(|w| w == b"\r\n\r\n").unwrap_or(0) + 4;
        let j: serde_json::Value = serde_json::from_slice(&buf[split..]).unwrap_or_default();
        match j["next"].as_str() {
            Some(n) if pages < 200 => after = n.to_owned(),
            _ => break,
        }
    }
    page_ms.sort_by(f64::total_cmp);
    let t0 = Instant::now();
    let (_, bytes) = request(addr, "GET", "/api/volumes", b"").await.unwrap();
    let full_ms = t0.elapsed().as_secs_f64() * 1e3;
    let _ = writeln!(
        out,
        "\n## Listing, {} volumes (uploaded in {upload_s:.1} s)\n\n| request | ms |\n|---|---|\n\
         | `?limit=100` page, median of {pages} | {:.2} |\n| page, max | {:.2} |\n| full list ({bytes} bytes) | {full_ms:.1} |",
        volumes + 2,
        percentile(&page_ms, 0.5),
        page_ms.last().copied().unwrap_or(f64::NAN)
    );
    print!("{out}");
}

/// Awaits every future (tokio has no join_all without the futures crate).
async fn futures_join<F: std::future::Future + Send + 'static>(fs: Vec<F>) -> Vec<F::Output>
where
    F::Output: Send + 'static,
{
    let handles: Vec<_> = fs.into_iter().map(tokio::spawn).collect();
    let mut out = Vec::new();
    for h in handles {
        out.push(h.await.expect("a class's task"));
    }
    out
}
