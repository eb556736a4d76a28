//! Attacks an operator would try next: huge and deeply nested JSON bodies, a body shorter than
//! its Content-Length, and a burst of tiny concurrent uploads.

use crate::http::{Row, alive, nrrd_u8, post, request, row};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::time::Duration;
use tokio::io::AsyncWriteExt;
use tokio::net::TcpStream;

pub async fn operator(addr: SocketAddr, burst: usize) -> Vec<Row> {
    let mut rows = Vec::new();
    // 8 MiB of JSON: a transfer function with a million points.
    let mut big = String::from(r#"{"transfer_function": {"colour": [], "opacity": ["#);
    while big.len() < 8 << 20 {
        big.push_str(r#"{"x": 0.5, "alpha": 0.5},"#);
    }
    big.push_str(r#"{"x": 1, "alpha": 1}]}}"#);
    let r = post(addr, "/api/render", big.as_bytes()).await;
    let up = alive(addr).await;
    rows.push(row(
        "operator",
        "POST /api/render with an 8 MiB JSON body",
        "413 (the render body limit is 1 MiB); alive",
        format!("{} {}; alive: {up}", r.status, r.code()),
        r.status == 413 && up,
    ));
    // 100 000 nested arrays: a parser that recurses would overflow its stack.
    let nested = format!("{{\"width\": {}{}}}", "[".repeat(100_000), "]".repeat(100_000));
    let r = post(addr, "/api/render", nested.as_bytes()).await;
    let up = alive(addr).await;
    rows.push(row(
        "operator",
        "POST /api/render with 100 000 nested arrays",
        "400; alive",
        format!("{} {}; alive: {up}", r.status, r.code()),
        r.status == 400 && up,
    ));
    // A body that stops short of its Content-Length, the connection then closed.
    let mut lied = 0;
    for i in 0..20 {
        if let Ok(mut c) = TcpStream::connect(addr).await {
            let head = format!(
                "POST /api/volumes?name=short{i}.raw&dims=64,64,64&type=uint8 HTTP/1.1\r\nHost: x\r\nContent-Length: 262144\r\n\r\n"
            );
            let _ = c.write_all(head.as_bytes()).await;
            let _ = c.write_all(&[1u8; 1000]).await;
            lied += 1;
        }
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let listing = crate::http::get(addr, "/api/volumes").await.json();
    let kept = listing["volumes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|v| v["name"].as_str().is_some_and(|n| n.starts_with("short")))
        .count();
    let up = alive(addr).await;
    rows.push(row(
        "operator",
        format!("{lied} uploads whose bodies stop at 1000 of 262144 bytes, connections closed"),
        "nothing kept; alive",
        format!("{kept} kept; alive: {up}"),
        kept == 0 && up,
    ));
    // A burst of tiny uploads, all at once.
    let tasks: Vec<_> = (0..burst)
        .map(|i| {
            tokio::spawn(async move {
                let body = nrrd_u8([4, 4, 4], 90_000 + i as u32);
                let r = request(addr, "POST", &format!("/api/volumes?name=burst{i}.nrrd"), "", &body)
                    .await
                    .unwrap_or_default();
                (r.status, !r.header("retry-after").is_empty())
            })
        })
        .collect();
    let mut by_status: BTreeMap<u16, usize> = BTreeMap::new();
    let mut shed_without_retry = 0;
    for t in tasks {
        let (s, retry) = t.await.unwrap_or((0, false));
        *by_status.entry(s).or_default() += 1;
        if s == 503 && !retry {
            shed_without_retry += 1;
        }
    }
    let up = alive(addr).await;
    rows.push(row(
        "operator",
        format!("{burst} tiny uploads at once (`--max-uploads` 2)"),
        "each 201, or 503 with Retry-After; alive",
        format!(
            "{}; 503 without Retry-After: {shed_without_retry}; alive: {up}",
            by_status.iter().map(|(s, n)| format!("{n} × {s}")).collect::<Vec<_>>().join(", ")
        ),
        by_status.keys().all(|s| *s == 201 || *s == 503)
            && by_status.get(&201).is_some_and(|n| *n > 0)
            && shed_without_retry == 0
            && up,
    ));
    rows
}
