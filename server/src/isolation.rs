//! Cross-origin isolation of the web viewer's pages: `Cross-Origin-Opener-Policy: same-origin`
//! and `Cross-Origin-Embedder-Policy: require-corp` on every response, so the page may share a
//! `SharedArrayBuffer` with its render workers (a flag that stops a superseded frame's band in
//! the middle; see docs/decisions.md, "The viewer never waits on a frame it no longer wants").
//! Everything the viewer loads is same-origin, which those policies allow as it is.

use axum::extract::Request;
use axum::http::{HeaderName, HeaderValue};
use axum::middleware::Next;
use axum::response::Response;

pub const OPENER_POLICY: (&str, &str) = ("cross-origin-opener-policy", "same-origin");
pub const EMBEDDER_POLICY: (&str, &str) = ("cross-origin-embedder-policy", "require-corp");

/// Adds the two headers to a response that does not set them itself.
pub async fn isolate(req: Request, next: Next) -> Response {
    let mut res = next.run(req).await;
    for (name, value) in [OPENER_POLICY, EMBEDDER_POLICY] {
        res.headers_mut().entry(HeaderName::from_static(name)).or_insert(HeaderValue::from_static(value));
    }
    res
}
