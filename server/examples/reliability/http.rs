//! The suite's HTTP/1.1 client (one connection a request, `Connection: close`), the report's
//! rows, and the small helpers every attack uses.

use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

#[derive(Debug, Default, Clone)]
pub struct Reply {
    pub status: u16,
    pub head: String,
    pub body: Vec<u8>,
}

impl Reply {
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body).unwrap_or_default()
    }
    pub fn code(&self) -> String {
        self.json()["error"]["code"].as_str().unwrap_or("-").to_owned()
    }
    pub fn message(&self) -> String {
        self.json()["error"]["message"].as_str().unwrap_or("").to_owned()
    }
    pub fn is_json(&self) -> bool {
        self.head.to_ascii_lowercase().contains("content-type: application/json")
    }
    /// The value of header `name` (case-insensitive), or "".
    pub fn header(&self, name: &str) -> String {
        let name = name.to_ascii_lowercase();
        self.head
            .lines()
            .find_map(|l| {
                let (k, v) = l.split_once(':')?;
                (k.trim().to_ascii_lowercase() == name).then(|| v.trim().to_owned())
            })
            .unwrap_or_default()
    }
}

pub async fn request(addr: SocketAddr, method: &str, path: &str, headers: &str, body: &[u8]) -> std::io::Result<Reply> {
    let mut s = TcpStream::connect(addr).await?;
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: {}\r\n{headers}\r\n",
        body.len()
    );
    s.write_all(head.as_bytes()).await?;
    s.write_all(body).await?;
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).await?;
    let split = buf.windows(4).position(|w| w == b"\r\n\r\n").unwrap_or(buf.len());
    let head = String::from_utf8_lossy(&buf[..split]).into_owned();
    let status = head.split(' ').nth(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let body = buf.get(split + 4..).unwrap_or_default().to_vec();
    Ok(Reply { status, head, body })
}

pub async fn get(addr: SocketAddr, path: &str) -> Reply {
    request(addr, "GET", path, "", &[]).await.unwrap_or_default()
}

pub async fn post(addr: SocketAddr, path: &str, body: &[u8]) -> Reply {
    request(addr, "POST", path, "", body).await.unwrap_or_default()
}

pub fn rss_mb(pid: u32) -> f64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let kb: f64 = text
        .lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        .unwrap_or(f64::NAN);
    kb / 1024.0
}

/// Samples the RSS of `pid` every 20 ms until `stop` is set; answers the peak (MB).
pub fn rss_peak(pid: u32) -> (std::sync::Arc<std::sync::atomic::AtomicBool>, tokio::task::JoinHandle<f64>) {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    let task = tokio::spawn(async move {
        let mut peak = rss_mb(pid);
        while !flag.load(std::sync::atomic::Ordering::Relaxed) {
            peak = peak.max(rss_mb(pid));
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        peak.max(rss_mb(pid))
    });
    (stop, task)
}

pub async fn alive(addr: SocketAddr) -> bool {
    matches!(tokio::time::timeout(Duration::from_secs(10), get(addr, "/healthz")).await, Ok(r) if r.status == 200)
}

/// One attack's row. `timing` rows state a time bound: in quick mode they are reported, not
/// failed on.
#[derive(Debug)]
pub struct Row {
    pub class: &'static str,
    pub attack: String,
    pub expected: String,
    pub observed: String,
    pub ok: bool,
    pub timing: bool,
}

pub fn row(class: &'static str, attack: impl Into<String>, expected: &str, observed: String, ok: bool) -> Row {
    Row { class, attack: attack.into(), expected: expected.to_owned(), observed, ok, timing: false }
}

pub fn timing_row(class: &'static str, attack: impl Into<String>, expected: &str, observed: String, ok: bool) -> Row {
    Row { timing: true, ..row(class, attack, expected, observed, ok) }
}

pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

pub fn median_spread(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    (percentile(&v, 0.5), v.first().copied().unwrap_or(f64::NAN), v.last().copied().unwrap_or(f64::NAN))
}

pub async fn timed(addr: SocketAddr, path: &str) -> (f64, u16) {
    let t0 = Instant::now();
    let r = get(addr, path).await;
    (t0.elapsed().as_secs_f64() * 1e3, r.status)
}

/// A raw-encoded u8 NRRD, every seed different content.
pub fn nrrd_u8(dims: [usize; 3], seed: u32) -> Vec<u8> {
    nrrd_u8_with(dims, seed, "")
}

/// The same with extra header lines (`space directions`, `space origin`, ...).
pub fn nrrd_u8_with(dims: [usize; 3], seed: u32, extra: &str) -> Vec<u8> {
    let n = dims.iter().product::<usize>();
    let mut b = format!(
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: {} {} {}\n{extra}encoding: raw\n\n",
        dims[0], dims[1], dims[2]
    )
    .into_bytes();
    let start = b.len();
    b.extend((0..n as u32).map(|i| i.wrapping_mul(2_654_435_761) as u8));
    // The seed in the first voxels, so every seed is different content.
    let k = n.min(4);
    b[start..start + k].copy_from_slice(&seed.to_le_bytes()[..k]);
    b
}

/// A gzip-encoded u8 NRRD of `dims`, constant `fill` but the seed in its first four voxels:
/// a huge volume in a small upload.
pub fn nrrd_gzip_u8(dims: [usize; 3], seed: u32, fill: u8) -> Vec<u8> {
    use std::io::Write;
    let n = dims.iter().product::<usize>();
    let mut b =
        format!("NRRD0004\ntype: uint8\ndimension: 3\nsizes: {} {} {}\nencoding: gzip\n\n", dims[0], dims[1], dims[2])
            .into_bytes();
    let mut z = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    let _ = z.write_all(&seed.to_le_bytes());
    let chunk = vec![fill; 1 << 20];
    let mut left = n - 4;
    while left > 0 {
        let k = left.min(chunk.len());
        let _ = z.write_all(&chunk[..k]);
        left -= k;
    }
    b.extend(z.finish().unwrap_or_default());
    b
}
