//! The attack, fault and load suite (issues 12 and 27) against `voxcast serve`, as Markdown on
//! stdout; `scripts/reliability.sh` starts the server and writes docs/reliability.md. Exits 1
//! when a row fails (rows with a time bound only fail outside `--quick`).
//!
//! `reliability --addr ADDR --pid PID --token TOKEN --bin VOXCAST --scratch DIR [--seconds S]
//! [--overload-seconds S] [--volumes N] [--quick]`: the server the script started at ADDR
//! (`--store none`; PID to read its RSS from `/proc`, TOKEN its admin token), the binary to
//! start the servers the restart, kill and memory scenarios need themselves (on 127.0.0.1, port
//! 0, stores under DIR), S seconds per load level, the overload's seconds, and N volumes for the
//! listing. The HTTP client is a minimal HTTP/1.1 one on tokio's `TcpStream` (`Connection:
//! close`), so the suite needs nothing from a registry.

mod admission;
mod classic;
mod http;
mod identity;
mod memory;
mod operator;
mod spawn;
mod store;
use voxcast_testfiles::dicom as writer;

use http::{Row, rss_mb, timed};
use std::fmt::Write as _;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Debug)]
struct Args {
    addr: SocketAddr,
    pid: u32,
    token: String,
    bin: PathBuf,
    scratch: PathBuf,
    seconds: f64,
    overload_seconds: f64,
    volumes: usize,
    quick: bool,
}

fn args() -> Args {
    let v: Vec<String> = std::env::args().skip(1).collect();
    let get = |name: &str| v.iter().position(|a| a == name).and_then(|i| v.get(i + 1)).cloned();
    let quick = v.iter().any(|a| a == "--quick");
    let addr: SocketAddr = get("--addr").and_then(|a| a.parse().ok()).unwrap_or_else(|| ([127, 0, 0, 1], 8089).into());
    assert!(addr.ip().is_loopback(), "the suite attacks 127.0.0.1 only");
    Args {
        addr,
        pid: get("--pid").and_then(|a| a.parse().ok()).unwrap_or(0),
        token: get("--token").unwrap_or_default(),
        bin: get("--bin").map_or_else(|| PathBuf::from("target/release/voxcast"), PathBuf::from),
        scratch: get("--scratch").map_or_else(std::env::temp_dir, PathBuf::from),
        seconds: get("--seconds").and_then(|a| a.parse().ok()).unwrap_or(if quick { 2.0 } else { 10.0 }),
        overload_seconds: get("--overload-seconds")
            .and_then(|a| a.parse::<f64>().ok())
            .unwrap_or(if quick { 3.0 } else { 30.0 })
            .min(300.0),
        volumes: get("--volumes")
            .and_then(|a| a.parse::<usize>().ok())
            .unwrap_or(if quick { 300 } else { 3000 })
            .min(10_000),
        quick,
    }
}

fn result(r: &Row, quick: bool) -> &'static str {
    match (r.ok, r.timing && quick) {
        (true, false) => "pass",
        (false, false) => "**FAIL**",
        (true, true) => "pass (time bound, reported only in quick mode)",
        (false, true) => "over the bound (reported only in quick mode)",
    }
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let a = args();
    let (addr, pid) = (a.addr, a.pid);
    let started = Instant::now();
    let mut rows = Vec::new();
    let section = |name: &str, new: Vec<Row>, rows: &mut Vec<Row>| {
        eprintln!("reliability: {name}: {} rows, {:.1} s", new.len(), started.elapsed().as_secs_f64());
        rows.extend(new);
    };
    section(
        "rounds one and two",
        classic::attacks(addr, pid, &a.token, if a.quick { 100 } else { 300 }).await,
        &mut rows,
    );
    section("forged identity", identity::forged_identity(addr).await, &mut rows);
    section("predicted refusal", admission::predicted_refusal(addr).await, &mut rows);
    section("operator", operator::operator(addr, if a.quick { 64 } else { 256 }).await, &mut rows);
    section("memory", memory::memory(&a.bin, &a.scratch).await, &mut rows);
    section("store: oblique restart", store::oblique_restart(&a.bin, &a.scratch).await, &mut rows);
    let (rounds, secs) = if a.quick { (1, 1.5) } else { (3, 3.0) };
    section("store: kill -9", store::kill_during_uploads(&a.bin, &a.scratch, rounds, secs).await, &mut rows);
    section("store: evictable", store::full_of_evictable(&a.bin, &a.scratch).await, &mut rows);
    section("store: names", store::path_tricks(&a.bin, &a.scratch).await, &mut rows);

    let fairness = classic::fairness(addr, a.quick).await;
    eprintln!("reliability: fairness, {:.1} s", started.elapsed().as_secs_f64());
    let mut load = String::new();
    let _ = writeln!(
        load,
        "`GET /api/render?width=256&height=256&azimuth=…` (the embedded phantom, fused, default step), {} s per \
         level, each client one request at a time on a new connection, a 503 followed by a 100 ms pause.\n\n\
         | concurrency | renders | renders/s | p50 ms | p99 ms | 503 | other errors | RSS after MB |\n\
         |---|---|---|---|---|---|---|---|",
        a.seconds
    );
    let rss_before = rss_mb(pid);
    let (idle_ms, _) = timed(addr, "/api/render?width=256&height=256&azimuth=1").await;
    for c in [1, 8, 32, 128] {
        let (n, rate, p50, p99, shed, other) = classic::load_level(addr, c, a.seconds).await;
        let _ =
            writeln!(load, "| {c} | {n} | {rate:.1} | {p50:.1} | {p99:.1} | {shed} | {other} | {:.1} |", rss_mb(pid));
    }
    let t0 = Instant::now();
    let mut recovered = f64::NAN;
    while t0.elapsed() < Duration::from_secs(30) {
        let (ms, status) = timed(addr, "/api/render?width=256&height=256&azimuth=2").await;
        if status == 200 && ms <= 2.0 * idle_ms.max(1.0) {
            recovered = t0.elapsed().as_secs_f64() * 1e3;
            break;
        }
    }
    let _ = writeln!(
        load,
        "\nRSS before the load: {rss_before:.1} MB; after: {:.1} MB. Recovery after the 128-client level: the first \
         render within 2x its idle latency ({idle_ms:.1} ms) came {recovered:.0} ms after the flood stopped.",
        rss_mb(pid)
    );
    eprintln!("reliability: load, {:.1} s", started.elapsed().as_secs_f64());
    let (overload, new) = admission::overload(addr, a.overload_seconds, a.quick).await;
    section("overload", new, &mut rows);
    let (listing, new) = admission::listing(addr, a.volumes, a.quick).await;
    section("listing", new, &mut rows);

    let failed: Vec<&Row> = rows.iter().filter(|r| !(r.ok || r.timing && a.quick)).collect();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "## Attacks and faults\n\n{} rows, {} failed{}. Each row checks what it expects and fails otherwise; rows \
         with a time bound (marked *time*) fail only in the full run.\n\n\
         | class | attack | expected | observed | result |\n|---|---|---|---|---|",
        rows.len(),
        failed.len(),
        if a.quick { " (quick mode)" } else { "" }
    );
    for r in &rows {
        let _ = writeln!(
            out,
            "| {}{} | {} | {} | {} | {} |",
            r.class,
            if r.timing { " (*time*)" } else { "" },
            r.attack.replace('|', "\\|"),
            r.expected.replace('|', "\\|"),
            r.observed.replace('|', "\\|").replace('\n', " "),
            result(r, a.quick)
        );
    }
    let _ = writeln!(out, "\n## Fairness\n\n{fairness}");
    let _ = writeln!(out, "## Load\n\n{load}");
    let _ = writeln!(out, "## Mixed overload\n\n{overload}");
    let _ = writeln!(out, "## Listing\n\n{listing}");
    print!("{out}");
    eprintln!(
        "reliability: {} rows, {} failed, {:.1} s{}",
        rows.len(),
        failed.len(),
        started.elapsed().as_secs_f64(),
        failed.iter().map(|r| format!("\n  FAIL {}: {}: {}", r.class, r.attack, r.observed)).collect::<String>()
    );
    if !failed.is_empty() {
        std::process::exit(1);
    }
}
