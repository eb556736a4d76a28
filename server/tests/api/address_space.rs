//! The service under an address-space limit (`ulimit -v`), attacked the ways issue 27 found at
//! 7560a40 exhausted memory: a zip of deflated DICOM files, concurrent huge slices, and slow
//! downloads of a large volume. The budgets are set so that each attack, unbounded, would need
//! more than the limit; the service must answer every request and stay up.

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

// The DICOM writer, loaded once for the test binary by `dicom.rs`.
use crate::dicom::writer;

/// The address-space limit, KiB.
const LIMIT_KIB: u64 = 2 << 20;
/// The large volume: 16384 x 16384 x 2 u8 (512 MiB); a slice across k is 256 MiB.
const BIG: [usize; 3] = [16384, 16384, 2];
/// Rows and columns of a DICOM slice: 16-bit, 183 MiB a file once inflated.
const SIDE: u16 = 9800;
/// Files in the zip: 12 x 183 MiB inflated, more than the limit.
const FILES: usize = 12;
/// The series that must load: `SERIES_FILES` unsigned 16-bit slices of `SERIES_SIDE`², 128 MiB a
/// file inflated, 1 GiB in all. Held inflated together beside the volume they make (2 GiB),
/// they would pass the limit; one file at a time beside the volume they fit.
const SERIES_SIDE: u16 = 8192;
const SERIES_FILES: usize = 8;

struct Server {
    child: Child,
    addr: String,
    dir: std::path::PathBuf,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Starts the service under the limit with `flags`; with `big`, it also serves the large volume.
fn start(tag: &str, flags: &str, big: bool) -> Server {
    let dir = std::env::temp_dir().join(format!("voxcast-ulimit-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let raw = dir.join(format!("big_{}x{}x{}_uint8.raw", BIG[0], BIG[1], BIG[2]));
    let volume = if big {
        std::fs::write(&raw, vec![9u8; BIG.iter().product()]).unwrap();
        "--volume \"$1\""
    } else {
        ""
    };
    let script = format!(
        "ulimit -v {LIMIT_KIB}; exec \"$0\" serve --addr 127.0.0.1:0 --web-dir /nonexistent --store none {flags} {volume}"
    );
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_voxcast"))
        .arg(&raw)
        // glibc reserves 64 MiB of address space per malloc arena; two keep the limit for data.
        .env("MALLOC_ARENA_MAX", "2")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    let mut addr = None;
    while stderr.read_line(&mut line).unwrap() > 0 {
        if let Some(rest) = line.split("listening on http://").nth(1) {
            addr = Some(rest.split('/').next().unwrap().trim().to_owned());
            break;
        }
        line.clear();
    }
    // Keep draining the log so the server never blocks on it.
    std::thread::spawn(move || std::io::copy(&mut stderr, &mut std::io::sink()));
    let _ = std::fs::remove_file(&raw);
    Server { child, addr: addr.expect("the server started under the limit and said where it listens"), dir }
}

fn request(addr: &str, method: &str, path: &str, body: &[u8]) -> (u16, String) {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    write!(s, "{method} {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Length: {}\r\n\r\n", body.len())
        .unwrap();
    s.write_all(body).unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).unwrap();
    let text = String::from_utf8_lossy(&out[..out.len().min(4096)]).into_owned();
    let status = text.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (status, text)
}

/// One deflated DICOM file of a `side` x `side` 16-bit CT slice at `z`, all zero pixels.
fn deflated_slice(side: u16, z: f64, instance: i64) -> Vec<u8> {
    deflated(writer::SliceSpec::ct("1.2.3.27", side, side, z, Vec::new()), instance)
}

/// The same, unsigned and without a rescale: its voxels are stored as u16, 2 bytes each.
fn deflated_u16_slice(side: u16, z: f64, instance: i64) -> Vec<u8> {
    let mut spec = writer::SliceSpec::ct("1.2.3.28", side, side, z, Vec::new());
    spec.signed = false;
    spec.bits_stored = 16;
    spec.slope = None;
    spec.intercept = None;
    deflated(spec, instance)
}

/// `spec` (all zero pixels) as a deflated DICOM file.
fn deflated(mut spec: writer::SliceSpec, instance: i64) -> Vec<u8> {
    spec.instance = instance;
    writer::deflated_zero_slice(spec)
}

fn zip_of(files: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, bytes) in files {
        z.start_file(name.as_str(), opts).unwrap();
        z.write_all(bytes).unwrap();
    }
    z.finish().unwrap().into_inner()
}

#[test]
fn the_service_answers_and_stays_up_under_an_address_space_limit() {
    if !cfg!(target_os = "linux") {
        return;
    }
    let server = start(
        "attacks",
        "--max-volume-mb 1024 --max-upload-volume-mb 256 --max-inflate-mb 400 --max-body-mb 64 --max-work-mb 256 \
         --max-downloads 8",
        true,
    );
    let addr = server.addr.clone();
    let alive = || request(&addr, "GET", "/healthz", b"").0 == 200;
    assert!(alive());

    // 1. A zip of deflated DICOM files whose inflated total exceeds the address space.
    let files: Vec<(String, Vec<u8>)> =
        (0..FILES).map(|i| (format!("s/IM{i:03}.dcm"), deflated_slice(SIDE, 2.0 * i as f64, i as i64 + 1))).collect();
    let archive = zip_of(&files);
    assert!(archive.len() < 32 << 20, "a small upload: {} bytes", archive.len());
    let (status, text) = request(&addr, "POST", "/api/volumes?name=bomb.zip", &archive);
    assert_eq!(status, 413, "{text}");
    assert!(text.contains("inflation budget") && text.contains("--max-inflate-mb"), "{text}");
    assert!(alive(), "up after the DICOM bomb");

    // 2. Sixteen concurrent slices of 256 MiB each.
    let slices: Vec<_> = (0..16)
        .map(|i| {
            let addr = addr.clone();
            std::thread::spawn(move || {
                request(&addr, "GET", &format!("/api/slice?volume=big-16384x16384x2-uint8&axis=k&index={}", i % 2), b"")
            })
        })
        .collect();
    for t in slices {
        let (status, text) = t.join().unwrap();
        assert_eq!(status, 413, "{text}");
        assert!(text.contains("--max-slice-pixels"), "{text}");
    }
    assert!(alive(), "up after the slices");

    // 3. Slow downloads of the 512 MiB volume: each holds a bounded window, not a copy.
    let mut readers = Vec::new();
    for _ in 0..8 {
        let mut s = std::net::TcpStream::connect(&addr).unwrap();
        write!(s, "GET /api/volumes/big-16384x16384x2-uint8/data HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
        let mut first = [0u8; 4096];
        s.read_exact(&mut first).unwrap();
        assert!(first.starts_with(b"HTTP/1.1 200"));
        readers.push(s);
    }
    let (status, text) = request(&addr, "GET", "/api/volumes/big-16384x16384x2-uint8/data", b"");
    assert_eq!(status, 503, "past --max-downloads: {}", &text[..text.len().min(300)]);
    assert!(alive(), "up while the downloads stall");
    drop(readers);
    let (status, _) = request(&addr, "GET", "/api/render?width=64&height=64", b"");
    assert_eq!(status, 200, "renders still answer");
}

#[test]
fn a_deflated_series_is_inflated_one_file_at_a_time_into_its_volume() {
    if !cfg!(target_os = "linux") {
        return;
    }
    let server = start(
        "series",
        "--max-volume-mb 1100 --max-upload-volume-mb 1100 --max-inflate-mb 1100 --max-body-mb 64",
        false,
    );
    let addr = server.addr.clone();
    let files: Vec<(String, Vec<u8>)> = (0..SERIES_FILES)
        .map(|i| (format!("s/IM{i:03}.dcm"), deflated_u16_slice(SERIES_SIDE, 2.0 * i as f64, i as i64 + 1)))
        .collect();
    let archive = zip_of(&files);
    assert!(archive.len() < 32 << 20, "a small upload: {} bytes", archive.len());
    let (status, text) = request(&addr, "POST", "/api/volumes?name=series.zip", &archive);
    assert!(status == 200 || status == 201, "the 1 GiB series loads under the 2 GiB limit: {text}");
    assert!(
        text.contains(&format!("{SERIES_SIDE}x{SERIES_SIDE}x{SERIES_FILES}"))
            || text.contains(&format!("[{SERIES_SIDE},{SERIES_SIDE},{SERIES_FILES}]")),
        "{text}"
    );
    assert!(text.contains("uint16") || text.contains("u16"), "stored as 16-bit voxels: {text}");
    assert_eq!(request(&addr, "GET", "/healthz", b"").0, 200);
}
