//! The route table: every method and path the service answers, what each one reads (query
//! parameters, JSON body fields, request headers) and every status it can answer: its success
//! statuses and the error codes its handler can give (each code's status is in
//! [`crate::error::CODES`]). The router ([`crate::app`]) is built from this list, and the API's
//! tests check `server/openapi.json` against it and every test request's answer against it.

use crate::error::status_of;
use axum::http::StatusCode;
use axum::routing::MethodFilter;

/// A method a route answers (`GET` routes answer `HEAD` too).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    Get,
    Post,
    Delete,
}

impl Method {
    /// `GET`, `POST` or `DELETE`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Get => "GET",
            Self::Post => "POST",
            Self::Delete => "DELETE",
        }
    }

    /// axum's filter for this method.
    #[must_use]
    pub const fn filter(self) -> MethodFilter {
        match self {
            Self::Get => MethodFilter::GET,
            Self::Post => MethodFilter::POST,
            Self::Delete => MethodFilter::DELETE,
        }
    }
}

/// The handler of a route (`crate::api` maps each to its function).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Handler {
    ListVolumes,
    Upload,
    Volume,
    DeleteVolume,
    VolumeData,
    RenderGet,
    RenderPost,
    Presets,
    Slice,
    OpenApi,
    Healthz,
    Metrics,
    DicomWebServers,
    DicomWebStudies,
    DicomWebSeries,
    DicomWebRetrieve,
    /// The placeholder page; with a built viewer (`--web-dir`) its files answer `/` instead.
    Index,
}

/// One method on one path.
#[derive(Clone, Copy, Debug)]
pub struct Route {
    pub method: Method,
    /// The path pattern, `{name}` for a path parameter.
    pub path: &'static str,
    pub handler: Handler,
    /// Query parameters the handler accepts (others are refused, `unknown_parameter`).
    pub query: &'static [&'static str],
    /// Fields of the JSON request body.
    pub body: &'static [&'static str],
    /// Request headers the handler reads, besides `Content-Type` (the body's media type) and
    /// `Authorization` (a security scheme of the OpenAPI document).
    pub headers: &'static [&'static str],
    /// Whether the path or query names a volume that a routing hint must match
    /// ([`crate::route::check_uri`]; `X-Voxcast-Volume` and `misrouted` are added for it).
    pub hint_in_uri: bool,
    /// Statuses of the answers that are no error.
    pub success: &'static [StatusCode],
    /// The error codes the handler can give, in groups by where they arise ([`LIMITS`] and, with
    /// [`Route::hint_in_uri`], [`HINT`] come on top).
    pub errors: &'static [&'static [&'static str]],
}

impl Route {
    /// Every error code of this route: [`LIMITS`], [`HINT`] when the URI names a volume, then
    /// the handler's, each once.
    #[must_use]
    pub fn codes(&self) -> Vec<&'static str> {
        let hint: &[&str] = if self.hint_in_uri { HINT } else { &[] };
        let mut codes: Vec<&'static str> = Vec::new();
        for code in LIMITS.iter().chain(hint).chain(self.errors.iter().flat_map(|g| g.iter())) {
            if !codes.contains(code) {
                codes.push(code);
            }
        }
        codes
    }

    /// Every status this route can answer, ascending: its success statuses and its codes'.
    #[must_use]
    pub fn statuses(&self) -> Vec<StatusCode> {
        let mut all: Vec<StatusCode> =
            self.success.iter().copied().chain(self.codes().into_iter().filter_map(status_of)).collect();
        all.sort_unstable();
        all.dedup();
        all
    }

    /// The request headers this route reads, `X-Voxcast-Volume` included when its URI names a
    /// volume.
    #[must_use]
    pub fn request_headers(&self) -> Vec<&'static str> {
        let mut all = self.headers.to_vec();
        if self.hint_in_uri && !all.contains(&HINT_HEADER) {
            all.push(HINT_HEADER);
        }
        all
    }

    /// Whether `path` (a request's, without the query) matches this route's pattern.
    #[must_use]
    pub fn matches(&self, path: &str) -> bool {
        let (mut pattern, mut given) = (self.path.split('/'), path.split('/'));
        loop {
            match (pattern.next(), given.next()) {
                (None, None) => return true,
                (Some(p), Some(g)) if p.starts_with('{') && p.ends_with('}') && !g.is_empty() => {}
                (Some(p), Some(g)) if p == g => {}
                _ => return false,
            }
        }
    }
}

/// [`crate::route::HEADER`] as the documents spell it.
pub const HINT_HEADER: &str = "X-Voxcast-Volume";

/// Query parameters of `GET /api/volumes`.
pub const LIST_PARAMETERS: [&str; 2] = ["limit", "after"];
/// Query parameters of `GET /api/presets`.
pub const PRESET_PARAMETERS: [&str; 1] = ["volume"];

/// Every request, ahead of routing: the request target and the headers past this server's
/// limits (`crate::api`'s `request_limits`).
pub const LIMITS: &[&str] = &["uri_too_long", "headers_too_large"];
/// A routing hint naming another volume than the request ([`crate::route`]).
pub const HINT: &[&str] = &["misrouted"];
/// A volume named by id ([`crate::resolve::resolve`]): unknown; or read from the store, where it
/// may not fit the memory budget (`too_large`) or fit only once work in flight ends
/// (`memory_busy`), fail verification, be of store version 2 on a read-only store, or meet an
/// I/O error (`internal`).
const RESOLVE: &[&str] =
    &["unknown_volume", "too_large", "memory_busy", "stored_volume_corrupt", "stored_volume_old_version", "internal"];
/// A request body read within its byte limit and pace (`crate::body::read_body`).
const BODY: &[&str] = &["too_large", "body_too_slow", "body_read"];
/// Render parameters ([`voxcast_request`]), the preset placed for the volume included.
const RENDER_PARAMS: &[&str] =
    &["unknown_parameter", "out_of_range", "invalid_parameter", "invalid_transfer_function", "preset_not_applicable"];
/// A render's admission and run: memory budgets (`too_large`), the cost model
/// (`deadline_unreachable`, `overloaded`), the slots and the work budget (`overloaded`), the
/// deadline, a shutdown, a failure of the renderer (`internal`), a multiscale volume's store that
/// cannot give the box a view needs (`multiscale_read_failed`). A render stopped because its
/// client went away ends in `cancelled`, which reaches no client: no route lists it.
const RENDER: &[&str] = &[
    "too_large",
    "deadline_unreachable",
    "overloaded",
    "deadline_exceeded",
    "shutting_down",
    "internal",
    "multiscale_read_failed",
];

/// A request to a DICOMweb archive ([`crate::dicomweb`]): it failed to answer in time, could not
/// be reached, refused or answered what is not DICOMweb, said the study or series is not there
/// (`not_found`), or answered past the byte limit (`too_large`).
const DICOMWEB: &[&str] = &["dicomweb_timeout", "dicomweb_unreachable", "dicomweb_refused", "not_found", "too_large"];

const OK: &[StatusCode] = &[StatusCode::OK];
const OK_OR_CACHED: &[StatusCode] = &[StatusCode::OK, StatusCode::NOT_MODIFIED];
const IF_NONE_MATCH: &[&str] = &["If-None-Match"];

/// Every route of the service.
pub const ROUTES: [Route; 17] = [
    Route {
        method: Method::Get,
        path: "/api/volumes",
        handler: Handler::ListVolumes,
        query: &LIST_PARAMETERS,
        body: &[],
        headers: &[],
        hint_in_uri: false,
        success: OK,
        errors: &[&["malformed_query", "unknown_parameter", "invalid_parameter"]],
    },
    Route {
        method: Method::Post,
        path: "/api/volumes",
        handler: Handler::Upload,
        query: &crate::load::UPLOAD_PARAMETERS,
        body: &[],
        headers: &["X-File-Name"],
        hint_in_uri: false,
        success: &[StatusCode::OK, StatusCode::CREATED],
        errors: &[
            &["malformed_query", "unknown_parameter", "invalid_parameter", "unsupported_format"],
            // The declared or parsed size against the upload limit and the volume budget, and
            // the slots of uploads and parses.
            &["too_large", "memory_busy", "overloaded"],
            BODY,
            &["empty_body", "malformed_file", "detached_header"],
            // Storing it ([`crate::store`]).
            &["store_full", "store_no_space", "store_read_only", "internal"],
        ],
    },
    Route {
        method: Method::Get,
        path: "/api/volumes/{id}",
        handler: Handler::Volume,
        query: &[],
        body: &[],
        headers: &[],
        hint_in_uri: true,
        success: OK,
        errors: &[RESOLVE],
    },
    Route {
        method: Method::Delete,
        path: "/api/volumes/{id}",
        handler: Handler::DeleteVolume,
        query: &[],
        body: &[],
        headers: &[],
        hint_in_uri: true,
        success: &[StatusCode::NO_CONTENT],
        errors: &[
            &["deletion_disabled", "unauthorized", "unknown_volume", "embedded_volume"],
            &["store_read_only", "internal"],
        ],
    },
    Route {
        method: Method::Get,
        path: "/api/volumes/{id}/data",
        handler: Handler::VolumeData,
        query: &[],
        body: &[],
        headers: IF_NONE_MATCH,
        hint_in_uri: true,
        success: OK_OR_CACHED,
        // Past the download slots: `overloaded`.
        errors: &[RESOLVE, &["overloaded"]],
    },
    Route {
        method: Method::Get,
        path: "/api/render",
        handler: Handler::RenderGet,
        query: &voxcast_request::PARAMETERS,
        body: &[],
        headers: IF_NONE_MATCH,
        hint_in_uri: true,
        success: OK_OR_CACHED,
        errors: &[&["malformed_query"], RENDER_PARAMS, RESOLVE, RENDER],
    },
    Route {
        method: Method::Post,
        path: "/api/render",
        handler: Handler::RenderPost,
        query: &[],
        body: &voxcast_request::PARAMETERS,
        // The body names the volume: its handler checks the routing hint.
        headers: &["If-None-Match", HINT_HEADER],
        hint_in_uri: false,
        success: OK_OR_CACHED,
        errors: &[&["unsupported_format", "malformed_json"], BODY, RENDER_PARAMS, HINT, RESOLVE, RENDER],
    },
    Route {
        method: Method::Get,
        path: "/api/presets",
        handler: Handler::Presets,
        query: &PRESET_PARAMETERS,
        body: &[],
        headers: &[],
        hint_in_uri: true,
        success: OK,
        errors: &[&["malformed_query", "unknown_parameter", "invalid_parameter"], RESOLVE],
    },
    Route {
        method: Method::Get,
        path: "/api/slice",
        handler: Handler::Slice,
        query: &crate::slice::SLICE_PARAMETERS,
        body: &[],
        headers: IF_NONE_MATCH,
        hint_in_uri: true,
        success: OK_OR_CACHED,
        errors: &[
            &["malformed_query", "unknown_parameter", "invalid_parameter", "out_of_range"],
            RESOLVE,
            // The slice past `--max-slice-pixels` or the whole work budget; the cheap lane's
            // slots or the work budget full.
            &["too_large", "overloaded"],
        ],
    },
    Route {
        method: Method::Get,
        path: "/api/openapi.json",
        handler: Handler::OpenApi,
        query: &[],
        body: &[],
        headers: &[],
        hint_in_uri: false,
        success: OK,
        errors: &[],
    },
    Route {
        method: Method::Get,
        path: "/healthz",
        handler: Handler::Healthz,
        query: &[],
        body: &[],
        headers: &[],
        hint_in_uri: false,
        success: OK,
        errors: &[],
    },
    Route {
        method: Method::Get,
        path: "/metrics",
        handler: Handler::Metrics,
        query: &[],
        body: &[],
        headers: &[],
        hint_in_uri: false,
        success: OK,
        errors: &[],
    },
    Route {
        method: Method::Get,
        path: "/api/dicomweb",
        handler: Handler::DicomWebServers,
        query: &[],
        body: &[],
        headers: &[],
        hint_in_uri: false,
        success: OK,
        errors: &[],
    },
    Route {
        method: Method::Get,
        path: "/api/dicomweb/{server}/studies",
        handler: Handler::DicomWebStudies,
        query: &crate::dicomweb::SEARCH_PARAMETERS,
        body: &[],
        headers: &[],
        hint_in_uri: false,
        success: OK,
        errors: &[&["malformed_query", "unknown_parameter", "invalid_parameter", "unknown_dicomweb_server"], DICOMWEB],
    },
    Route {
        method: Method::Get,
        path: "/api/dicomweb/{server}/studies/{study}/series",
        handler: Handler::DicomWebSeries,
        query: &[],
        body: &[],
        headers: &[],
        hint_in_uri: false,
        success: OK,
        errors: &[&["invalid_parameter", "unknown_dicomweb_server"], DICOMWEB],
    },
    Route {
        method: Method::Post,
        path: "/api/dicomweb/{server}/studies/{study}/series/{series}",
        handler: Handler::DicomWebRetrieve,
        query: &[],
        body: &[],
        headers: &[],
        hint_in_uri: false,
        success: &[StatusCode::OK, StatusCode::CREATED],
        errors: &[
            &["invalid_parameter", "unknown_dicomweb_server"],
            DICOMWEB,
            // Read and kept as an upload is: its slots, limits, reader and store.
            &["overloaded", "too_large", "memory_busy", "malformed_file"],
            &["store_full", "store_no_space", "store_read_only", "internal"],
        ],
    },
    Route {
        method: Method::Get,
        path: "/",
        handler: Handler::Index,
        query: &[],
        body: &[],
        headers: &[],
        hint_in_uri: false,
        success: OK,
        errors: &[],
    },
];

/// The route answering `method` on `path` (a request's path, without the query): `HEAD` is
/// answered by the `GET` route.
#[must_use]
pub fn find(method: &str, path: &str) -> Option<&'static Route> {
    let method = if method == "HEAD" { "GET" } else { method };
    ROUTES.iter().find(|r| r.method.name() == method && r.matches(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_match_their_paths_only() {
        let volume = find("GET", "/api/volumes/head-phantom").map(|r| r.handler);
        assert_eq!(volume, Some(Handler::Volume));
        assert_eq!(find("HEAD", "/api/volumes/x/data").map(|r| r.handler), Some(Handler::VolumeData));
        assert_eq!(find("DELETE", "/api/volumes/x").map(|r| r.handler), Some(Handler::DeleteVolume));
        for (method, path) in
            [("GET", "/api/volumes/"), ("GET", "/api/volumes/x/y"), ("PUT", "/api/volumes"), ("GET", "/api")]
        {
            assert!(find(method, path).is_none(), "{method} {path}");
        }
    }

    #[test]
    fn every_code_has_a_status_and_routes_naming_a_volume_take_the_hint() {
        for r in &ROUTES {
            for code in r.codes() {
                assert!(status_of(code).is_some(), "{} {}: `{code}` is not in CODES", r.method.name(), r.path);
            }
            assert!(r.codes().starts_with(LIMITS));
            if r.hint_in_uri {
                assert!(r.codes().contains(&"misrouted") && r.request_headers().contains(&"X-Voxcast-Volume"));
            }
        }
        assert!(HINT_HEADER.eq_ignore_ascii_case(crate::route::HEADER));
        let slice = find("GET", "/api/slice").map(Route::statuses);
        let want = [200, 304, 400, 404, 413, 414, 431, 500, 503].map(|s| StatusCode::from_u16(s).ok());
        assert_eq!(slice.map(|s| s.into_iter().map(Some).collect::<Vec<_>>()), Some(want.to_vec()));
    }
}
