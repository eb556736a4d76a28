//! Memory under attack (issue 27, round three), against a server of its own with small budgets
//! (`FLAGS`): a zip of deflated DICOM files that inflate far past the inflation budget, sixteen
//! concurrent slices of a huge but compressible upload, and slow readers of its download.

use crate::http::{Row, alive, get, nrrd_gzip_u8, post, request, row, rss_mb, rss_peak};
use crate::spawn;
use crate::writer;
use std::io::Write;
use std::path::Path;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

pub const FLAGS: &[&str] =
    &["--max-inflate-mb", "256", "--max-work-mb", "128", "--max-downloads", "8", "--max-volume-mb", "1024"];
/// Rows and columns of a DICOM slice: 16-bit, 183 MiB a file once inflated.
const SIDE: u16 = 9800;
/// The large volume: 4096 x 4096 x 4 u8 (64 MiB); a slice across k is 16 Mi pixels, the
/// default `--max-slice-pixels`, and reserves 32 MiB of the 128 MiB work budget.
const BIG: [usize; 3] = [4096, 4096, 4];

/// One Deflated Explicit VR Little Endian file of a `SIDE` x `SIDE` 16-bit slice of zeros.
fn deflated_slice(z: f64, instance: i64) -> Vec<u8> {
    let mut spec = writer::SliceSpec::ct("1.2.3.27", SIDE, SIDE, z, Vec::new());
    spec.instance = instance;
    writer::deflated_zero_slice(spec)
}

pub fn zip_of(files: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, bytes) in files {
        let _ = z.start_file(name.as_str(), opts);
        let _ = z.write_all(bytes);
    }
    z.finish().map(|c| c.into_inner()).unwrap_or_default()
}

pub async fn memory(bin: &Path, scratch: &Path) -> Vec<Row> {
    let mut rows = Vec::new();
    let server = match spawn::start(bin, &scratch.join("memory-server.log"), "none", FLAGS) {
        Ok(s) => s,
        Err(e) => return vec![row("memory", "start a server with small budgets", "it starts", e, false)],
    };
    let (addr, pid) = (server.addr, server.pid());

    // A zip of twelve deflated DICOM files, 183 MiB each inflated (2.2 GB in all).
    let files: Vec<(String, Vec<u8>)> =
        (0..12).map(|i| (format!("s/IM{i:03}.dcm"), deflated_slice(2.0 * i as f64, i as i64 + 1))).collect();
    let archive = zip_of(&files);
    let before = rss_mb(pid);
    let (stop, peak) = rss_peak(pid);
    let r = post(addr, "/api/volumes?name=bomb.zip", &archive).await;
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let peak = peak.await.unwrap_or(f64::NAN);
    let up = alive(addr).await;
    let msg = r.message();
    rows.push(row(
        "memory",
        format!(
            "{:.1} MB zip of 12 deflated DICOM files inflating to 2.2 GB (`--max-inflate-mb 256`)",
            archive.len() as f64 / 1e6
        ),
        "413 naming the inflation budget and its flag; RSS grows by less than the budget + 64 MB; alive",
        format!("{} {}: {msg}; RSS {before:.0} MB before, peak {peak:.0} MB; alive: {up}", r.status, r.code()),
        r.status == 413
            && msg.contains("inflation budget")
            && msg.contains("--max-inflate-mb")
            && peak - before < 256.0 + 64.0
            && up,
    ));

    // A huge but compressible upload, then sixteen concurrent slices of it.
    let big = nrrd_gzip_u8(BIG, 3, 7);
    let r = post(addr, "/api/volumes?name=huge.nrrd", &big).await;
    let id = r.json()["id"].as_str().unwrap_or("huge").to_owned();
    rows.push(row(
        "memory",
        format!("{} KB gzip NRRD of 4096 x 4096 x 4 u8 (64 MiB)", big.len() >> 10),
        "201 (within `--max-upload-volume-mb`)",
        format!("{} {}", r.status, r.code()),
        r.status == 201 || r.status == 200,
    ));
    let before = rss_mb(pid);
    let (stop, peak) = rss_peak(pid);
    let tasks: Vec<_> = (0..16)
        .map(|i| {
            let path = format!("/api/slice?volume={id}&axis=k&index={}", i % 4);
            tokio::spawn(async move { request(addr, "GET", &path, "", &[]).await.unwrap_or_default() })
        })
        .collect();
    let (mut ok, mut shed, mut shed_without_retry, mut other) = (0, 0, 0, Vec::new());
    for t in tasks {
        let r = t.await.unwrap_or_default();
        match r.status {
            200 => ok += 1,
            503 => {
                shed += 1;
                if r.header("retry-after").is_empty() {
                    shed_without_retry += 1;
                }
            }
            s => other.push(s),
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let peak = peak.await.unwrap_or(f64::NAN);
    let up = alive(addr).await;
    rows.push(row(
        "memory",
        "16 concurrent 4096² slices (32 MiB of output each, 512 MiB in all) against `--max-work-mb 128`",
        "each 200 or 503 with Retry-After (at most 4 at once fit); RSS grows by less than the budget + 64 MB; alive",
        format!(
            "{ok} × 200, {shed} × 503 ({shed_without_retry} without Retry-After), other {other:?}; RSS {before:.0} MB \
             before, peak {peak:.0} MB; alive: {up}"
        ),
        ok >= 1 && ok + shed == 16 && shed_without_retry == 0 && peak - before < 128.0 + 64.0 && up,
    ));

    // Slow readers of the 64 MiB download: each may hold a bounded window, never a copy.
    let before = rss_mb(pid);
    let mut readers = Vec::new();
    for _ in 0..8 {
        if let Ok(mut c) = TcpStream::connect(addr).await {
            let head = format!("GET /api/volumes/{id}/data HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
            let _ = c.write_all(head.as_bytes()).await;
            let mut b = [0u8; 4096];
            let _ = tokio::time::timeout(Duration::from_secs(10), c.read(&mut b)).await;
            readers.push(c);
        }
    }
    tokio::time::sleep(Duration::from_millis(1000)).await;
    let during = rss_mb(pid);
    let ninth = get(addr, &format!("/api/volumes/{id}/data")).await;
    drop(readers);
    let up = alive(addr).await;
    rows.push(row(
        "memory",
        "8 slow readers of the 64 MiB download (4 KB read each), then a 9th (`--max-downloads 8`)",
        "RSS grows by less than one copy (64 MiB) in all; the 9th 503 with Retry-After; alive",
        format!(
            "RSS {before:.0} MB before, {during:.0} MB with the readers; 9th {} (Retry-After `{}`); alive: {up}",
            ninth.status,
            ninth.header("retry-after")
        ),
        during - before < 64.0 && ninth.status == 503 && !ninth.header("retry-after").is_empty() && up,
    ));
    server.stop();
    rows
}
