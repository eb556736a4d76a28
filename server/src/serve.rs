//! Serving [`crate::app`] on a TCP listener with hyper's HTTP/1.1 connection settings:
//!
//! - **Header read timeout** ([`Config::header_timeout`], hyper's `header_read_timeout`): a
//!   connection that has not sent a whole request head within it is closed. hyper starts that
//!   timer whenever it waits for a request head, so it is also the **idle keep-alive timeout**:
//!   a kept-alive connection that sends no next request is closed after it.
//! - **Open connections are capped** ([`Config::max_connections`], below the descriptor limit):
//!   at the cap the listener stops accepting (new connections wait in the kernel's backlog) until
//!   one closes, so the process never runs out of descriptors and the timeouts free places.
//! - Body read timeouts and a minimum upload rate are enforced where bodies are read
//!   ([`crate::body::read_body`]).
//! - **Shutdown**: when `shutdown` resolves, the listener closes, every render in flight is
//!   cancelled at its next tile ([`crate::fair::Scheduler::shut_down`]), connections finish their
//!   current response and close; after [`Config::shutdown_grace`] the rest are dropped.

use crate::{AppState, Config, app};
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tokio::task::JoinSet;

/// Largest request head hyper buffers; the service's own, lower limits on the URI and the
/// headers ([`crate::api::MAX_URI_BYTES`], [`crate::api::MAX_HEADER_BYTES`]) answer JSON 414
/// and 431 below it.
const MAX_BUF_BYTES: usize = 256 << 10;

/// The soft limit on open file descriptors (Linux `/proc/self/limits`), if known.
#[must_use]
pub fn descriptor_limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = text.lines().find(|l| l.starts_with("Max open files"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

/// The default connection cap: 4096, or half the descriptor limit when that is lower (the
/// other half is left for volume files, the listener, the runtime).
#[must_use]
pub fn default_max_connections() -> usize {
    let cap = descriptor_limit().map_or(1024, |n| n / 2);
    usize::try_from(cap).unwrap_or(4096).clamp(16, 4096)
}

/// Serves `state` on `listener` until `shutdown` resolves, then stops within
/// [`Config::shutdown_grace`] (see the module docs).
pub async fn serve(listener: TcpListener, state: AppState, shutdown: impl Future<Output = ()>) -> std::io::Result<()> {
    let config: Config = state.config.clone();
    let router = app(state.clone());
    let places = Arc::new(Semaphore::new(config.max_connections.max(1)));
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let mut connections = JoinSet::new();
    tokio::pin!(shutdown);
    loop {
        while connections.try_join_next().is_some() {}
        let place = tokio::select! {
            p = places.clone().acquire_owned() => p.map_err(std::io::Error::other)?,
            () = &mut shutdown => break,
        };
        let stream = tokio::select! {
            r = listener.accept() => match r {
                Ok((stream, _)) => stream,
                Err(e) => {
                    // EMFILE and friends: back off instead of spinning; the cap should prevent it.
                    eprintln!("voxcast: accept failed: {e}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let _ = stream.set_nodelay(true);
        let service = TowerToHyperService::new(router.clone());
        let mut stop = stop_rx.clone();
        let header_timeout = config.header_timeout;
        connections.spawn(async move {
            let _place = place;
            let mut builder = hyper::server::conn::http1::Builder::new();
            builder
                .timer(TokioTimer::new())
                .header_read_timeout(header_timeout)
                .max_buf_size(MAX_BUF_BYTES)
                .max_headers(crate::api::MAX_HEADERS * 2);
            let conn = builder.serve_connection(TokioIo::new(stream), service);
            tokio::pin!(conn);
            tokio::select! {
                _ = conn.as_mut() => {}
                _ = stop.changed() => {
                    conn.as_mut().graceful_shutdown();
                    let _ = conn.await;
                }
            }
        });
    }
    drop(listener);
    state.scheduler.shut_down();
    let _ = stop_tx.send(true);
    let drained =
        tokio::time::timeout(config.shutdown_grace, async { while connections.join_next().await.is_some() {} }).await;
    if drained.is_err() {
        eprintln!(
            "voxcast: {} connections still open after {} ms, closing them",
            connections.len(),
            config.shutdown_grace.as_millis()
        );
        connections.abort_all();
    }
    Ok(())
}
