//! The routing hint `X-Voxcast-Volume`: the volume a load balancer routed a request on.
//!
//! nginx in front of a cluster (`scripts/cluster-lib.sh`, docs/scale.md) hashes each request on
//! the volume it names, so that a volume's voxels and caches stay on one replica: the id in
//! `/api/volumes/{id}[/data]`, else `?volume=`, else the client's `X-Voxcast-Volume` (the viewer
//! sets it on `POST /api/render`, whose volume is in a JSON body nginx does not read). nginx then
//! overwrites the header with the volume it routed on, [`NONE`] for none. A client's header is
//! only a hint for that routing: it never makes a replica load another volume than a plain
//! request for it would. A request that carries the header with a volume and names a volume must
//! name exactly the volume of the header; otherwise it is refused with 400 `misrouted` before
//! anything is read from the store. Without the header (one server, no balancer), or with
//! [`NONE`] (the balancer routed on no volume, e.g. a `POST /api/render` whose client set no
//! hint), nothing is checked: such a request lands on whichever replica the balancer picked, as
//! any plain request without a routing key does, and is served like on a single server.

use crate::error::AppError;
use axum::RequestPartsExt;
use axum::extract::{Query, RawPathParams, Request};
use axum::http::HeaderMap;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

/// The header's name.
pub const HEADER: &str = "x-voxcast-volume";

/// The header's value when the balancer routed on no volume (not a possible volume id).
pub const NONE: &str = "-";

/// Refuses a request naming volume `named` (`None`: the default volume) that was routed on
/// another volume: every `X-Voxcast-Volume` value must be `named` when it is given.
pub fn check(headers: &HeaderMap, named: Option<&str>) -> Result<(), AppError> {
    let Some(named) = named else { return Ok(()) };
    for hint in headers.get_all(HEADER) {
        let hint = String::from_utf8_lossy(hint.as_bytes());
        if hint != NONE && hint != named {
            let routed = format!("volume `{hint}`");
            return Err(AppError {
                field: Some("X-Voxcast-Volume".into()),
                allowed: Some(format!("X-Voxcast-Volume: {named}, or no X-Voxcast-Volume header")),
                ..AppError::bad_request(
                    "misrouted",
                    format!(
                        "this request names volume `{named}` but was routed on {routed} (X-Voxcast-Volume, which a \
                     load balancer routes on and sets): a replica serves a volume only to requests routed on it; \
                     name the volume in the path or `?volume=`, and a POST /api/render also in \
                     `X-Voxcast-Volume: {named}`"
                    ),
                )
            });
        }
    }
    Ok(())
}

/// Middleware on the API's routes: [`check`] for the volume the URI names, the path's `{id}`
/// (`/api/volumes/{id}[/data]`), else the first `?volume=`. `POST /api/render` names its volume
/// in the body, checked by its handler.
pub async fn check_uri(req: Request, next: Next) -> Response {
    if req.headers().contains_key(HEADER) {
        let (mut parts, body) = req.into_parts();
        let path_id = parts
            .extract::<RawPathParams>()
            .await
            .ok()
            .and_then(|p| p.iter().find(|(k, _)| *k == "id").map(|(_, v)| v.to_owned()));
        let named = path_id.or_else(|| {
            let Query(pairs) = Query::<Vec<(String, String)>>::try_from_uri(&parts.uri).ok()?;
            pairs.into_iter().find(|(k, _)| k == "volume").map(|(_, v)| v)
        });
        if let Err(e) = check(&parts.headers, named.as_deref()) {
            return e.into_response();
        }
        return next.run(Request::from_parts(parts, body)).await;
    }
    next.run(req).await
}
