//! A steady, open-loop load of GET requests for `scripts/cluster-test.sh`, and its summary.
//!
//! `cargo run --release -p voxcast-server --example cluster_load -- run ADDR SECONDS RATE OUT PATH...`
//! sends RATE requests a second for SECONDS to ADDR (cycling through the PATHs), each on its own
//! connection and started on schedule whether or not earlier ones have answered (a steady load
//! does not slow down when the service does), and writes one line per request to OUT:
//! `start_unix_ms latency_ms status replica path` (status 0: no HTTP answer; replica from nginx's
//! `X-Voxcast-Replica`, `-` without it).
//!
//! `... -- summary OUT [FROM_MS TO_MS]` prints `sent succeeded failed p50_ms p99_ms` over all
//! requests, and over those started in `[FROM_MS, TO_MS)` when given.

use std::net::SocketAddr;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

fn now_ms() -> u128 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_millis())
}

/// One GET; the status (0 without an answer) and nginx's replica header.
async fn get(addr: SocketAddr, path: &str) -> (u16, String) {
    let once = async {
        let mut s = TcpStream::connect(addr).await?;
        let head = format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
        s.write_all(head.as_bytes()).await?;
        let mut buf = Vec::new();
        s.read_to_end(&mut buf).await?;
        std::io::Result::Ok(buf)
    };
    let Ok(Ok(buf)) = tokio::time::timeout(Duration::from_secs(60), once).await else {
        return (0, String::new());
    };
    let split = buf.windows(4).position(|w| w == b"\r\n\r\n").unwrap_or(buf.len());
    let head = String::from_utf8_lossy(&buf[..split]);
    let status = head.split(' ').nth(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let replica = head
        .lines()
        .find_map(|l| l.to_ascii_lowercase().strip_prefix("x-voxcast-replica:").map(|v| v.trim().to_owned()))
        .unwrap_or_default();
    (status, replica)
}

async fn run(addr: SocketAddr, seconds: f64, rate: f64, out: &str, paths: Vec<String>) {
    let total = (seconds * rate).round() as usize;
    let period = Duration::from_secs_f64(1.0 / rate);
    let start = Instant::now();
    let mut tasks = Vec::with_capacity(total);
    for i in 0..total {
        tokio::time::sleep_until((start + period * i as u32).into()).await;
        let path = paths[i % paths.len()].clone();
        tasks.push(tokio::spawn(async move {
            let (t0, clock) = (now_ms(), Instant::now());
            let (status, replica) = get(addr, &path).await;
            (t0, clock.elapsed().as_secs_f64() * 1e3, status, replica, path)
        }));
    }
    let mut lines = String::new();
    for t in tasks {
        let (t0, ms, status, replica, path) = t.await.unwrap_or((0, 0.0, 0, String::new(), String::new()));
        let replica = if replica.is_empty() { "-".to_owned() } else { replica.replace(' ', "") };
        lines.push_str(&format!("{t0} {ms:.2} {status} {replica} {path}\n"));
    }
    std::fs::write(out, lines).unwrap_or_else(|e| panic!("cannot write {out}: {e}"));
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn summary(path: &str, window: Option<(u128, u128)>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {path}: {e}"));
    let rows: Vec<(u128, f64, u16)> = text
        .lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            Some((f.next()?.parse().ok()?, f.next()?.parse().ok()?, f.next()?.parse().ok()?))
        })
        .filter(|(t, _, _)| window.is_none_or(|(a, b)| *t >= a && *t < b))
        .collect();
    let ok = rows.iter().filter(|r| (200..300).contains(&r.2)).count();
    let mut lat: Vec<f64> = rows.iter().map(|r| r.1).collect();
    lat.sort_by(f64::total_cmp);
    println!("{} {} {} {:.1} {:.1}", rows.len(), ok, rows.len() - ok, percentile(&lat, 0.5), percentile(&lat, 0.99));
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: cluster_load run ADDR SECONDS RATE OUT PATH... | summary OUT [FROM_MS TO_MS]";
    match args.first().map(String::as_str) {
        Some("run") if args.len() >= 6 => {
            let addr: SocketAddr = args[1].parse().expect("ADDR as host:port");
            let seconds: f64 = args[2].parse().expect("SECONDS");
            let rate: f64 = args[3].parse().expect("RATE");
            let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
            rt.block_on(run(addr, seconds, rate, &args[4], args[5..].to_vec()));
        }
        Some("summary") if args.len() == 2 || args.len() == 4 => {
            let window =
                (args.len() == 4).then(|| (args[2].parse().expect("FROM_MS"), args[3].parse().expect("TO_MS")));
            summary(&args[1], window);
        }
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    }
}
