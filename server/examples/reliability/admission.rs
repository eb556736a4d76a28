//! Admission and load (issue 27, round three): a render predicted past its deadline is refused
//! before any work; cheap requests under a tenfold mixed overload; the paged listing of
//! thousands of volumes.

use crate::http::{Reply, Row, alive, get, nrrd_u8, percentile, post, request, row, timing_row};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

pub async fn predicted_refusal(addr: SocketAddr) -> Vec<Row> {
    let path = "/api/render?width=2048&height=2048&step=0.05&reconstruction=catmull-rom&empty_space=off&passes=8";
    let t0 = Instant::now();
    let r = get(addr, path).await;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let msg = r.message();
    // "the cost model predicts this render takes 1234.5 s (...), past this server's deadline of 30000 ms"
    let predicted: f64 =
        msg.split("takes ").nth(1).and_then(|t| t.split(' ').next()).and_then(|t| t.parse().ok()).unwrap_or(f64::NAN);
    let deadline: f64 = msg
        .split("deadline of ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or(f64::NAN);
    let cheap = get(addr, "/api/render?width=64&height=64").await;
    let metrics = String::from_utf8_lossy(&get(addr, "/metrics").await.body).into_owned();
    let counted = metrics
        .lines()
        .find(|l| l.starts_with("voxcast_renders_rejected_total") && l.contains("reason=\"predicted\""))
        .and_then(|l| l.split_whitespace().last()?.parse::<f64>().ok())
        .unwrap_or(0.0);
    vec![row(
        "admission",
        "GET render 2048², Catmull–Rom, step 0.05, no leaping, 8 passes",
        "422 deadline_unreachable naming a predicted time past the deadline, before any work; counted; a cheap render \
         then 200",
        format!(
            "{} {} in {ms:.0} ms: \"{msg}\"; `reason=\"predicted\"` count {counted}; cheap render {}",
            r.status,
            r.code(),
            cheap.status
        ),
        r.status == 422
            && r.code() == "deadline_unreachable"
            && predicted * 1e3 > deadline
            && counted >= 1.0
            && cheap.status == 200,
    )]
}

#[derive(Debug)]
struct Class {
    name: &'static str,
    cheap: bool,
    share: f64,
    path: fn(usize) -> String,
}

#[derive(Debug, Default)]
struct Outcome {
    lat: Vec<f64>,
    /// Answers by status and error code (`503 overloaded`).
    statuses: BTreeMap<String, usize>,
    without_retry: usize,
    /// Requests still unanswered `grace` after the end (their connections are closed).
    cut: usize,
}

async fn run_class(
    addr: SocketAddr,
    clients: usize,
    path: fn(usize) -> String,
    stop: Instant,
    grace: Duration,
) -> Outcome {
    let mut tasks = Vec::new();
    for c in 0..clients {
        tasks.push(tokio::spawn(async move {
            let mut o = Outcome::default();
            let mut i = 0;
            while Instant::now() < stop {
                let t0 = Instant::now();
                let p = path(c * 1000 + i);
                let answer = request(addr, "GET", &p, "", &[]);
                let Ok(r) = tokio::time::timeout_at((stop + grace).into(), answer).await else {
                    o.cut += 1;
                    break;
                };
                let r: Reply = r.unwrap_or_default();
                // An admitted render stopped late behind slower renders is told apart from a
                // refusal at admission (both are 503 overloaded) by its message.
                let late =
                    r.json()["error"]["message"].as_str().is_some_and(|m| m.contains("took longer than predicted"));
                let key = match r.status {
                    200 => "200".to_owned(),
                    _ if late => format!("{} {} (stopped late)", r.status, r.code()),
                    _ => format!("{} {}", r.status, r.code()),
                };
                *o.statuses.entry(key).or_default() += 1;
                match r.status {
                    200 => o.lat.push(t0.elapsed().as_secs_f64() * 1e3),
                    503 => {
                        if r.header("retry-after").is_empty() {
                            o.without_retry += 1;
                        }
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                    _ => {}
                }
                i += 1;
            }
            o
        }));
    }
    let mut all = Outcome::default();
    for t in tasks {
        if let Ok(o) = t.await {
            all.lat.extend(o.lat);
            for (s, n) in o.statuses {
                *all.statuses.entry(s).or_default() += n;
            }
            all.without_retry += o.without_retry;
            all.cut += o.cut;
        }
    }
    all.lat.sort_by(f64::total_cmp);
    all
}

/// Four classes of clients, ten for each render slot of the server (`--max-renders`, four a
/// core), each one request at a time on a new connection (a 503 is followed by 100 ms).
pub async fn overload(addr: SocketAddr, seconds: f64, quick: bool) -> (String, Vec<Row>) {
    let up = post(addr, "/api/volumes?name=overload-dl.nrrd", &nrrd_u8([128, 128, 64], 91)).await;
    let _ = DL_ID.set(up.json()["id"].as_str().unwrap_or("overload-dl").to_owned());
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let clients = 10 * 4 * cores;
    let classes = [
        Class {
            name: "cheap 64² render",
            cheap: true,
            share: 0.4,
            path: |i| format!("/api/render?width=64&height=64&azimuth={}", i % 360),
        },
        Class { name: "slice", cheap: true, share: 0.15, path: |i| format!("/api/slice?axis=k&index={}", i % 60) },
        Class {
            name: "1024² B-spline render",
            cheap: false,
            share: 0.3,
            path: |i| format!("/api/render?width=1024&height=1024&reconstruction=bspline&azimuth={}", i % 360),
        },
        Class { name: "1 MiB download", cheap: false, share: 0.15, path: download_path },
    ];
    let mut out = String::new();
    let _ = writeln!(out, "| class | idle ms (median of 5; 1 for the others in quick mode) |\n|---|---|");
    for c in &classes {
        let mut v = Vec::new();
        for i in 0..if quick && !c.cheap { 1 } else { 5 } {
            let t0 = Instant::now();
            let _ = get(addr, &(c.path)(i)).await;
            v.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        v.sort_by(f64::total_cmp);
        let _ = writeln!(out, "| {} | {:.1} |", c.name, v[v.len() / 2]);
    }
    let stop = Instant::now() + Duration::from_secs_f64(seconds);
    // The full run waits out every request (the render deadline is 30 s); quick mode closes
    // what is still unanswered 2 s after the end.
    let grace = Duration::from_secs(if quick { 2 } else { 40 });
    let mut handles = Vec::new();
    for c in &classes {
        let n = ((clients as f64 * c.share).round() as usize).max(1);
        handles.push((n, tokio::spawn(run_class(addr, n, c.path, stop, grace))));
    }
    let mut results = Vec::new();
    for (n, h) in handles {
        results.push((n, h.await.unwrap_or_default()));
    }
    let _ = writeln!(
        out,
        "\n{clients} clients ({} cores x 4 render slots x 10), {seconds} s:\n\n\
         | class | clients | served | /s | p50 ms | p99 ms | max ms | answers by status | unanswered at the end |\n\
         |---|---|---|---|---|---|---|---|---|",
        cores
    );
    let mut rows = Vec::new();
    let (mut worst_cheap_p99, mut bad_status, mut without_retry) = (0.0f64, Vec::new(), 0);
    let mut cheap_served = 0;
    for (c, (n, o)) in classes.iter().zip(&results) {
        let p99 = percentile(&o.lat, 0.99);
        let by_status = o.statuses.iter().map(|(s, k)| format!("{s}: {k}")).collect::<Vec<_>>().join(", ");
        let _ = writeln!(
            out,
            "| {} | {n} | {} | {:.1} | {:.1} | {p99:.1} | {:.1} | {by_status} | {} |",
            c.name,
            o.lat.len(),
            o.lat.len() as f64 / seconds,
            percentile(&o.lat, 0.5),
            o.lat.last().copied().unwrap_or(f64::NAN),
            o.cut
        );
        if c.cheap {
            worst_cheap_p99 = worst_cheap_p99.max(if p99.is_nan() { f64::INFINITY } else { p99 });
            cheap_served += o.lat.len();
        }
        bad_status.extend(
            o.statuses.keys().filter(|s| *s != "200" && !s.starts_with("503")).map(|s| format!("{}: {s}", c.name)),
        );
        without_retry += o.without_retry;
    }
    let up = alive(addr).await;
    let label = if quick { format!("{seconds} s (quick)") } else { format!("{seconds} s") };
    rows.push(timing_row(
        "load",
        format!("{clients} clients of mixed work for {label}: cheap 64² renders and slices' p99"),
        "p99 under 2 s for both cheap classes",
        format!("worst cheap p99 {worst_cheap_p99:.0} ms over {cheap_served} answered"),
        worst_cheap_p99 < 2000.0 && cheap_served > 0,
    ));
    rows.push(row(
        "load",
        "the same overload: answers that are not 200",
        "only 503 with Retry-After; alive after",
        format!(
            "other statuses: {}; 503 without Retry-After: {without_retry}; alive: {up}",
            if bad_status.is_empty() { "none".to_owned() } else { bad_status.join(", ") }
        ),
        bad_status.is_empty() && without_retry == 0 && up,
    ));
    (out, rows)
}

/// The id of the download class's volume (a class's path is a plain `fn`).
static DL_ID: std::sync::OnceLock<String> = std::sync::OnceLock::new();

fn download_path(_: usize) -> String {
    format!("/api/volumes/{}/data", DL_ID.get().map_or("head-phantom", String::as_str))
}

/// `volumes` tiny uploads (4 clients), then every page of `limit=100` timed.
pub async fn listing(addr: SocketAddr, volumes: usize, quick: bool) -> (String, Vec<Row>) {
    let t0 = Instant::now();
    let mut tasks = Vec::new();
    for c in 0..4 {
        tasks.push(tokio::spawn(async move {
            let mut created = 0;
            for i in (c..volumes).step_by(4) {
                let body = nrrd_u8([2, 2, 2], 70_000 + i as u32);
                // `--max-uploads` parses two at once: a 503 is retried after a pause.
                for _ in 0..50 {
                    let r = post(addr, &format!("/api/volumes?name=list{i}.nrrd"), &body).await;
                    if r.status == 201 || r.status == 200 {
                        created += 1;
                    }
                    if r.status != 503 {
                        break;
                    }
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
            }
            created
        }));
    }
    let mut created = 0;
    for t in tasks {
        created += t.await.unwrap_or(0);
    }
    let upload_s = t0.elapsed().as_secs_f64();
    let (mut page_ms, mut after, mut seen, mut ordered) = (Vec::new(), String::new(), Vec::new(), true);
    loop {
        let path = if after.is_empty() {
            "/api/volumes?limit=100".to_owned()
        } else {
            format!("/api/volumes?limit=100&after={after}")
        };
        let t0 = Instant::now();
        let r = get(addr, &path).await;
        page_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        let j = r.json();
        let ids: Vec<String> =
            j["volumes"].as_array().into_iter().flatten().filter_map(|v| v["id"].as_str().map(str::to_owned)).collect();
        ordered &= ids.windows(2).all(|w| w[0] < w[1]) && ids.first().is_none_or(|f| after.is_empty() || *f > after);
        seen.extend(ids);
        match j["next"].as_str() {
            Some(n) if page_ms.len() < 1000 => after = n.to_owned(),
            _ => break,
        }
    }
    let t0 = Instant::now();
    let full = get(addr, "/api/volumes").await;
    let full_ms = t0.elapsed().as_secs_f64() * 1e3;
    let all: BTreeSet<String> = full.json()["volumes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|v| v["id"].as_str().map(str::to_owned))
        .collect();
    let unique: BTreeSet<&String> = seen.iter().collect();
    let pages = page_ms.len();
    let mut sorted = page_ms.clone();
    sorted.sort_by(f64::total_cmp);
    let (p50, p95, max) =
        (percentile(&sorted, 0.5), percentile(&sorted, 0.95), sorted.last().copied().unwrap_or(f64::NAN));
    let out = format!(
        "| request | ms |\n|---|---|\n| `?limit=100` page, median of {pages} | {p50:.2} |\n| page, 95th percentile | {p95:.2} |\n\
         | page, max | {max:.2} |\n| full list ({} volumes, {} bytes) | {full_ms:.1} |\n\n\
         {created} tiny uploads (4 clients) took {upload_s:.1} s.\n",
        all.len(),
        full.body.len()
    );
    let label = if quick { " (quick)" } else { "" };
    let rows = vec![
        row(
            "listing",
            format!("{created} more tiny uploads, then every page of `?limit=100&after=`{label}"),
            "every volume of the full list exactly once, in id order",
            format!(
                "{} listed on {pages} pages ({} distinct), full list {}; in order: {ordered}",
                seen.len(),
                unique.len(),
                all.len()
            ),
            created == volumes
                && seen.len() == all.len()
                && unique.len() == seen.len()
                && ordered
                && all.len() >= volumes,
        ),
        timing_row(
            "listing",
            format!("time per page, {} volumes{label}", all.len()),
            "95th percentile under 20 ms a page",
            format!("median {p50:.2} ms, 95th percentile {p95:.2} ms, max {max:.2} ms"),
            p95 < 20.0,
        ),
    ];
    (out, rows)
}
