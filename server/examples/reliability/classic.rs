//! The attacks of the first two rounds (issue 12 and its follow-up): hostile files, slow
//! clients, starvation, memory, lost capacity, silent wrongness, inconsistent rules; then the
//! fairness check and the load table.

use crate::http::{Reply, Row, alive, get, median_spread, nrrd_u8, percentile, post, request, row, rss_mb, timed};
use std::fmt::Write as _;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

pub async fn attacks(addr: SocketAddr, pid: u32, token: &str, uploads: u32) -> Vec<Row> {
    let mut rows = Vec::new();
    // Crash: a gzip NRRD declaring 2^31 float voxels (8 GiB) with a small stream.
    let mut z = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut z, &vec![0u8; 8 << 20]).unwrap_or_default();
    let mut bomb =
        b"NRRD0004\ntype: float\ndimension: 3\nsizes: 2048 1024 1024\nendian: little\nencoding: gzip\n\n".to_vec();
    bomb.extend(z.finish().unwrap_or_default());
    let r = post(addr, "/api/volumes?name=bomb.nrrd", &bomb).await;
    let up = alive(addr).await;
    rows.push(row(
        "crash",
        format!("{} KB gzip NRRD declaring 2^31 float32 voxels", bomb.len() >> 10),
        "413 naming the budget, before inflating; server alive",
        format!("{} {}; alive: {up}", r.status, r.code()),
        r.status == 413 && up,
    ));
    // Panics.
    let nrrd_overflow =
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: s%d.raw 0 -9223372036854775808 -1\n\n";
    let r = post(addr, "/api/volumes?name=x.nhdr", nrrd_overflow).await;
    rows.push(row(
        "panic",
        "NRRD `data file: s%d.raw 0 -9223372036854775808 -1`",
        "4xx",
        format!("{} {}", r.status, r.code()),
        (400..500).contains(&r.status),
    ));
    let mut npy = b"\x93NUMPY\x01\x00".to_vec();
    let header = "{'descr': '\u{e9}4', 'fortran_order': False, 'shape': (2, 2, 2), }";
    let mut h = header.as_bytes().to_vec();
    while !(10 + h.len() + 1).is_multiple_of(64) {
        h.push(b' ');
    }
    h.push(b'\n');
    npy.extend_from_slice(&(h.len() as u16).to_le_bytes());
    npy.extend_from_slice(&h);
    npy.extend_from_slice(&[0u8; 32]);
    let r = post(addr, "/api/volumes?name=x.npy", &npy).await;
    rows.push(row(
        "panic",
        "`.npy` with descr `'\u{e9}4'`",
        "4xx",
        format!("{} {}", r.status, r.code()),
        (400..500).contains(&r.status),
    ));
    // Unreachable: partial request heads.
    let mut slow = Vec::new();
    for _ in 0..2000 {
        if let Ok(mut c) = TcpStream::connect(addr).await {
            let _ = c.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n").await;
            slow.push(c);
        }
    }
    let (ms, status) = timed(addr, "/healthz").await;
    rows.push(row(
        "unreachable",
        format!("{} connections sending a partial request head", slow.len()),
        "/healthz answers",
        format!("/healthz {status} in {ms:.0} ms"),
        status == 200,
    ));
    let t0 = Instant::now();
    let mut closed = 0;
    for c in &mut slow {
        let mut b = [0u8; 16];
        if let Ok(Ok(0) | Err(_)) = tokio::time::timeout(Duration::from_secs(15), c.read(&mut b)).await {
            closed += 1;
        }
    }
    rows.push(row(
        "unreachable",
        "the same connections, waiting",
        "closed by the header timeout",
        format!("{closed} of {} closed after {:.1} s", slow.len(), t0.elapsed().as_secs_f64()),
        closed == slow.len(),
    ));
    drop(slow);
    // Trickling uploads.
    let trickle = |n: u32| async move {
        let Ok(mut c) = TcpStream::connect(addr).await else { return String::new() };
        let head = format!(
            "POST /api/volumes?name=t{n}.raw&dims=100000,1,1&type=uint8 HTTP/1.1\r\nHost: x\r\nContent-Length: 100000\r\n\r\n"
        );
        let _ = c.write_all(head.as_bytes()).await;
        let mut buf = vec![0u8; 4096];
        for _ in 0..300 {
            if c.write_all(&[1u8; 100]).await.is_err() {
                break;
            }
            if let Ok(Ok(n)) = tokio::time::timeout(Duration::from_millis(100), c.read(&mut buf)).await {
                return String::from_utf8_lossy(&buf[..n]).lines().next().unwrap_or("").to_owned();
            }
        }
        String::new()
    };
    let (a, b) = (tokio::spawn(trickle(1)), tokio::spawn(trickle(2)));
    tokio::time::sleep(Duration::from_millis(300)).await;
    let t0 = Instant::now();
    let mut third = Reply::default();
    while t0.elapsed() < Duration::from_secs(30) {
        third = post(addr, "/api/volumes?name=third.nrrd", &nrrd_u8([8, 8, 8], 77)).await;
        if third.status != 503 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let (la, lb) = (a.await.unwrap_or_default(), b.await.unwrap_or_default());
    rows.push(row(
        "unreachable",
        "two uploads trickling at 1 KB/s, then a third",
        "third accepted within seconds; tricklers 408",
        format!("third {} after {:.1} s; tricklers: `{la}`, `{lb}`", third.status, t0.elapsed().as_secs_f64()),
        (third.status == 201 || third.status == 200) && la.contains("408") && lb.contains("408"),
    ));
    // Memory: slow readers of a volume download.
    let before = rss_mb(pid);
    let mut readers = Vec::new();
    for _ in 0..5 {
        if let Ok(mut c) = TcpStream::connect(addr).await {
            let _ = c
                .write_all(b"GET /api/volumes/head-phantom/data HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
                .await;
            let mut b = [0u8; 1024];
            let _ = c.read(&mut b).await;
            readers.push(c);
        }
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let during = rss_mb(pid);
    drop(readers);
    rows.push(row(
        "memory",
        "5 slow readers of `/api/volumes/head-phantom/data` (1 MB)",
        "RSS grows by at most a few chunks per reader",
        format!("RSS {before:.1} MB before, {during:.1} MB with the readers"),
        during - before < 16.0,
    ));
    let r = post(addr, "/api/volumes?name=big.raw&dims=1024,1024,1024&type=uint8", &vec![0u8; 1 << 20]).await;
    rows.push(row(
        "memory",
        "1 MB raw upload declaring 1024^3 u8",
        "413 before reading",
        format!("{} {}", r.status, r.code()),
        r.status == 413,
    ));
    // Lost capacity.
    let file = nrrd_u8([16, 16, 8], 5);
    let (r1, r2) =
        (post(addr, "/api/volumes?name=dup.nrrd", &file).await, post(addr, "/api/volumes?name=dup.nrrd", &file).await);
    rows.push(row(
        "lost capacity",
        "the same upload twice",
        "201 then 200, same id",
        format!("{} then {}", r1.status, r2.status),
        r1.status == 201 && r2.status == 200,
    ));
    let del = request(addr, "DELETE", "/api/volumes/dup", &format!("Authorization: Bearer {token}\r\n"), &[])
        .await
        .unwrap_or_default();
    let del_phantom =
        request(addr, "DELETE", "/api/volumes/head-phantom", &format!("Authorization: Bearer {token}\r\n"), &[])
            .await
            .unwrap_or_default();
    let del_anon = request(addr, "DELETE", "/api/volumes/third", "", &[]).await.unwrap_or_default();
    rows.push(row(
        "lost capacity",
        "DELETE an upload (token), the phantom (token), an upload (no token)",
        "204, 403, 401",
        format!("{}, {}, {}", del.status, del_phantom.status, del_anon.status),
        del.status == 204 && del_phantom.status == 403 && del_anon.status == 401,
    ));
    let mut created = 0;
    for i in 0..uploads {
        if post(addr, &format!("/api/volumes?name=s{i}.nrrd"), &nrrd_u8([16, 16, 16], i)).await.status == 201 {
            created += 1;
        }
    }
    rows.push(row(
        "lost capacity",
        format!("{uploads} uploads of 4 KB"),
        "all 201",
        format!("{created} of {uploads} created"),
        created == uploads,
    ));
    // Silent wrongness.
    let r = post(addr, "/api/volumes?name=s.raw&dims=4,4,4&type=uint8&spacing=1e-40,1e-40,1e-40", &[9u8; 64]).await;
    rows.push(row(
        "silent wrongness",
        "raw spacing 1e-40",
        "400 naming spacing",
        format!("{} {}: {}", r.status, r.code(), r.message()),
        r.status == 400,
    ));
    let nan = b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nspace: left-posterior-superior\nspace directions: (NaN,0,0) (0,1,0) (0,0,1)\nencoding: raw\n\n\x01\x02\x03\x04\x05\x06\x07\x08";
    let r = post(addr, "/api/volumes?name=nan.nrrd", nan).await;
    rows.push(row(
        "silent wrongness",
        "NRRD `space directions` with NaN",
        "4xx",
        format!("{} {}: {}", r.status, r.code(), r.message()),
        (400..500).contains(&r.status),
    ));
    // Inconsistent rules and messages.
    let r = post(addr, "/api/render", br#"{"width": 8, "width": 16}"#).await;
    rows.push(row(
        "rules",
        "JSON body with a duplicate key",
        "400 like a duplicate query parameter",
        format!("{} {}", r.status, r.code()),
        r.status == 400,
    ));
    let r = post(addr, "/api/render", br#"{"transfer_function": {"colour": [], "opacity": [], "gamma": 1}}"#).await;
    rows.push(row(
        "rules",
        "unknown key inside transfer_function",
        "400 unknown_parameter",
        format!("{} {}", r.status, r.code()),
        r.status == 400 && r.code() == "unknown_parameter",
    ));
    let r = get(addr, &format!("/api/render?preset={}", "a".repeat(20_000))).await;
    rows.push(row(
        "rules",
        "20 KB request target",
        "JSON 414",
        format!("{} {} json={}", r.status, r.code(), r.is_json()),
        r.status == 414 && r.is_json(),
    ));
    let big = (0..40).map(|i| format!("X-F{i}: {}\r\n", "v".repeat(1000))).collect::<String>();
    let r = request(addr, "GET", "/healthz", &big, &[]).await.unwrap_or_default();
    rows.push(row(
        "rules",
        "40 KB of headers",
        "JSON 431",
        format!("{} {} json={}", r.status, r.code(), r.is_json()),
        r.status == 431 && r.is_json(),
    ));
    let r = post(addr, "/api/volumes?name=x.raw", &[1u8; 64]).await;
    rows.push(row(
        "messages",
        "raw file without layout",
        "names dims=&type=",
        format!("{}: {}", r.status, r.message()),
        r.message().contains("dims"),
    ));
    let r =
        post(addr, "/api/volumes?name=x.raw&dims=2,2,2&type=uint8&header_bytes=18446744073709551615", &[1u8; 64]).await;
    rows.push(row(
        "messages",
        "header_bytes=2^64-1",
        "names header_bytes",
        format!("{}: {}", r.status, r.message()),
        r.message().contains("header"),
    ));
    rows
}

/// Cheap renders idle and during an expensive one. Quick mode closes the expensive render's
/// connection once measured (the server cancels it) instead of waiting for its deadline.
pub async fn fairness(addr: SocketAddr, quick: bool) -> String {
    let cheap = "/api/render?width=256&height=256";
    let mut idle = Vec::new();
    for i in 0..7 {
        idle.push(timed(addr, &format!("{cheap}&azimuth={i}")).await.0);
    }
    let expensive =
        "/api/render?width=1024&height=1024&step=0.05&empty_space=off&reconstruction=catmull-rom&azimuth=33";
    let long = tokio::spawn(async move { timed(addr, expensive).await });
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut busy = Vec::new();
    for i in 0..7 {
        busy.push(timed(addr, &format!("{cheap}&azimuth={}", 20 + i)).await.0);
        tokio::time::sleep(Duration::from_millis(300)).await;
    }
    let still = !long.is_finished();
    if quick && still {
        long.abort();
    }
    let (long_ms, long_status) = long.await.unwrap_or((f64::NAN, 0));
    let (im, ilo, ihi) = median_spread(idle);
    let (bm, blo, bhi) = median_spread(busy);
    let mut out = String::new();
    let _ = writeln!(out, "| 256² render | median ms | min | max |\n|---|---|---|---|");
    let _ = writeln!(out, "| idle (7 renders) | {im:.1} | {ilo:.1} | {ihi:.1} |");
    let _ = writeln!(out, "| during the expensive render (7) | {bm:.1} | {blo:.1} | {bhi:.1} |");
    let took = if long_status == 0 {
        "was cancelled by closing its connection once measured (quick mode)".to_owned()
    } else {
        format!("took {:.1} s (status {long_status})", long_ms / 1e3)
    };
    let _ = writeln!(
        out,
        "\nRatio of medians busy/idle: **{:.2}** (goal: at most 2). The expensive render (1024², Catmull–Rom, step \
         0.05, no leaping) {took}; it was still running after the last cheap render: {still}.",
        bm / im,
    );
    out
}

pub async fn load_level(addr: SocketAddr, concurrency: usize, seconds: f64) -> (usize, f64, f64, f64, usize, usize) {
    let stop = Instant::now() + Duration::from_secs_f64(seconds);
    let mut tasks = Vec::new();
    for c in 0..concurrency {
        tasks.push(tokio::spawn(async move {
            let mut lat = Vec::new();
            let (mut shed, mut other) = (0, 0);
            let mut i = 0;
            while Instant::now() < stop {
                let path = format!("/api/render?width=256&height=256&azimuth={}", (c * 37 + i * 11) % 360);
                let (ms, status) = timed(addr, &path).await;
                match status {
                    200 => lat.push(ms),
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
    let t0 = Instant::now();
    let (mut lat, mut shed, mut other) = (Vec::new(), 0, 0);
    for t in tasks {
        if let Ok((l, s, o)) = t.await {
            lat.extend(l);
            shed += s;
            other += o;
        }
    }
    let wall = t0.elapsed().as_secs_f64().max(seconds);
    lat.sort_by(f64::total_cmp);
    (lat.len(), lat.len() as f64 / wall, percentile(&lat, 0.5), percentile(&lat, 0.99), shed, other)
}
