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
//! - **Refusals before the body is read** (a bad upload name or layout, the upload limit, a body
//!   past its limit by its `Content-Length`, 414, 431, ...): the answer carries
//!   `Connection: close`, and the connection then closes *lingering*, as nginx's own
//!   `lingering_close`: the write side is shut (the answer is complete), the rest of the body is
//!   read and discarded (at most [`Config::max_body_bytes`] and a little framing, at the upload
//!   pace, at most [`LINGER_TIME`]), and only then is the socket closed. Closing it with unread
//!   bytes would send a reset, which can destroy the answer before the peer reads it: nginx then
//!   answered 502 and took the replica out of its ring (docs/scale.md).
//! - **Shutdown**: when `shutdown` resolves, the listener closes, every render in flight is
//!   cancelled at its next tile ([`crate::fair::Scheduler::shut_down`]), connections finish their
//!   current response and close; after [`Config::shutdown_grace`] the rest are dropped.

use crate::body::Pace;
use crate::{AppState, Config, app};
use axum::Router;
use axum::body::Body;
use axum::http::{HeaderValue, Request, header};
use axum::response::Response;
use hyper::body::{Frame, Incoming};
use hyper_util::rt::{TokioIo, TokioTimer};
use std::convert::Infallible;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Semaphore;
use tokio::task::JoinSet;
use tower::ServiceExt;

/// Longest a connection lingers after a refusal, discarding the rest of a request body (nginx's
/// `lingering_time` default).
pub const LINGER_TIME: Duration = Duration::from_secs(30);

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
        let unread = Arc::new(AtomicBool::new(false));
        let service = Tracked { router: router.clone(), unread: unread.clone() };
        let mut stop = stop_rx.clone();
        let header_timeout = config.header_timeout;
        let (linger_bytes, pace) = (linger_bytes(&config), Pace::of(&config));
        connections.spawn(async move {
            let _place = place;
            let mut builder = hyper::server::conn::http1::Builder::new();
            builder
                .timer(TokioTimer::new())
                .header_read_timeout(header_timeout)
                .max_buf_size(MAX_BUF_BYTES)
                .max_headers(crate::api::MAX_HEADERS * 2);
            let mut conn = builder.serve_connection(TokioIo::new(stream), service);
            let mut stopping = false;
            let done = loop {
                tokio::select! {
                    r = std::future::poll_fn(|cx| conn.poll_without_shutdown(cx)) => break r,
                    _ = stop.changed(), if !stopping => {
                        stopping = true;
                        Pin::new(&mut conn).graceful_shutdown();
                    }
                }
            };
            let stream = conn.into_parts().io.into_inner();
            if done.is_ok() && unread.load(Ordering::Relaxed) {
                linger(stream, linger_bytes, pace).await;
            } else {
                close(stream).await;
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

/// Bytes a lingering close discards at most: a body up to the upload limit and its chunked
/// framing.
fn linger_bytes(config: &Config) -> usize {
    config.max_body_bytes.saturating_add(config.max_body_bytes / 8).saturating_add(64 << 10)
}

/// Shuts the write side (the answer is complete: the peer reads it to its end), then reads and
/// discards what the peer still sends, at most `limit` bytes and [`LINGER_TIME`], stopping when
/// the peer closes or falls below `pace`; then closes.
async fn linger(mut stream: TcpStream, limit: usize, pace: Pace) {
    let _ = stream.shutdown().await;
    let started = Instant::now();
    let mut buf = vec![0u8; 64 << 10];
    let mut read = 0usize;
    while read < limit && started.elapsed() < LINGER_TIME {
        match tokio::time::timeout(pace.grace, stream.read(&mut buf)).await {
            Ok(Ok(n)) if n > 0 => read += n,
            _ => break,
        }
        if pace.too_slow(read, started.elapsed()) {
            break;
        }
    }
}

/// Closes a connection whose requests were read to their end (hyper's own close: shut the write
/// side, then drop).
async fn close(mut stream: TcpStream) {
    let _ = stream.shutdown().await;
}

/// The router as one connection's hyper service, noting whether the latest request's body was
/// left unread: then its answer says `Connection: close` and the connection lingers.
#[derive(Clone)]
struct Tracked {
    router: Router,
    unread: Arc<AtomicBool>,
}

type BoxedResponse = Pin<Box<dyn Future<Output = Result<Response, Infallible>> + Send>>;

impl hyper::service::Service<Request<Incoming>> for Tracked {
    type Response = Response;
    type Error = Infallible;
    type Future = BoxedResponse;

    fn call(&self, req: Request<Incoming>) -> Self::Future {
        let (router, unread) = (self.router.clone(), self.unread.clone());
        Box::pin(async move {
            let (parts, body) = req.into_parts();
            unread.store(!http_body::Body::is_end_stream(&body), Ordering::Relaxed);
            let body = Body::new(Watched { inner: body, unread: unread.clone() });
            let mut response = router.oneshot(Request::from_parts(parts, body)).await?;
            if unread.load(Ordering::Relaxed) {
                response.headers_mut().insert(header::CONNECTION, HeaderValue::from_static("close"));
            }
            Ok(response)
        })
    }
}

/// A request body that clears `unread` once it has been read to its end.
struct Watched {
    inner: Incoming,
    unread: Arc<AtomicBool>,
}

impl http_body::Body for Watched {
    type Data = axum::body::Bytes;
    type Error = hyper::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Self::Data>, Self::Error>>> {
        let polled = Pin::new(&mut self.inner).poll_frame(cx);
        if matches!(polled, Poll::Ready(None)) || self.inner.is_end_stream() {
            self.unread.store(false, Ordering::Relaxed);
        }
        polled
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        self.inner.size_hint()
    }
}
