//! One error type for every handler: a status, a stable machine-readable code, and for client
//! errors a precise message naming the field, what was wrong and what is allowed.
//!
//! Body: `{"error": {"status": 400, "code": "out_of_range", "field": "zoom",
//! "message": "zoom = 0 is outside [0.01, 1000]", "allowed": "[0.01, 1000]"}}`; `field` and
//! `allowed` are present only when they apply. 5xx bodies say little; the detail is logged.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// Every error code the service answers, with its status: the API's error kinds (the `Error`
/// schema of `server/openapi.json` lists the same codes, docs/api.md explains them). A route's
/// possible codes are in [`crate::routes::ROUTES`].
pub const CODES: [(&str, StatusCode); 41] = [
    ("unknown_parameter", StatusCode::BAD_REQUEST),
    ("out_of_range", StatusCode::BAD_REQUEST),
    ("invalid_parameter", StatusCode::BAD_REQUEST),
    ("invalid_transfer_function", StatusCode::BAD_REQUEST),
    ("preset_not_applicable", StatusCode::BAD_REQUEST),
    ("malformed_json", StatusCode::BAD_REQUEST),
    ("malformed_query", StatusCode::BAD_REQUEST),
    ("misrouted", StatusCode::BAD_REQUEST),
    ("malformed_file", StatusCode::BAD_REQUEST),
    ("detached_header", StatusCode::BAD_REQUEST),
    ("empty_body", StatusCode::BAD_REQUEST),
    ("body_read", StatusCode::BAD_REQUEST),
    ("unauthorized", StatusCode::UNAUTHORIZED),
    ("deletion_disabled", StatusCode::FORBIDDEN),
    ("embedded_volume", StatusCode::FORBIDDEN),
    ("unknown_volume", StatusCode::NOT_FOUND),
    ("no_such_endpoint", StatusCode::NOT_FOUND),
    ("not_found", StatusCode::NOT_FOUND),
    ("unknown_dicomweb_server", StatusCode::NOT_FOUND),
    ("method_not_allowed", StatusCode::METHOD_NOT_ALLOWED),
    ("body_too_slow", StatusCode::REQUEST_TIMEOUT),
    ("too_large", StatusCode::PAYLOAD_TOO_LARGE),
    ("uri_too_long", StatusCode::URI_TOO_LONG),
    ("unsupported_format", StatusCode::UNSUPPORTED_MEDIA_TYPE),
    ("deadline_unreachable", StatusCode::UNPROCESSABLE_ENTITY),
    ("headers_too_large", StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE),
    ("internal", StatusCode::INTERNAL_SERVER_ERROR),
    ("stored_volume_corrupt", StatusCode::INTERNAL_SERVER_ERROR),
    ("dicomweb_refused", StatusCode::BAD_GATEWAY),
    ("dicomweb_unreachable", StatusCode::BAD_GATEWAY),
    ("multiscale_read_failed", StatusCode::BAD_GATEWAY),
    ("overloaded", StatusCode::SERVICE_UNAVAILABLE),
    ("deadline_exceeded", StatusCode::SERVICE_UNAVAILABLE),
    ("shutting_down", StatusCode::SERVICE_UNAVAILABLE),
    ("memory_busy", StatusCode::SERVICE_UNAVAILABLE),
    ("stored_volume_old_version", StatusCode::SERVICE_UNAVAILABLE),
    ("cancelled", StatusCode::SERVICE_UNAVAILABLE),
    ("dicomweb_timeout", StatusCode::GATEWAY_TIMEOUT),
    ("store_full", StatusCode::INSUFFICIENT_STORAGE),
    ("store_no_space", StatusCode::INSUFFICIENT_STORAGE),
    ("store_read_only", StatusCode::INSUFFICIENT_STORAGE),
];

/// The status of `code`, when it is one of [`CODES`].
#[must_use]
pub fn status_of(code: &str) -> Option<StatusCode> {
    CODES.iter().find(|(c, _)| *c == code).map(|(_, s)| *s)
}

/// An error answered as JSON.
#[derive(Debug, Clone, PartialEq)]
pub struct AppError {
    pub status: StatusCode,
    /// Stable identifier of the error class, e.g. `out_of_range`, `unknown_parameter`.
    pub code: &'static str,
    /// The request field the error is about (query parameter or JSON path).
    pub field: Option<String>,
    pub message: String,
    /// What the field accepts.
    pub allowed: Option<String>,
    /// Seconds for `Retry-After` (503 only).
    pub retry_after: Option<u64>,
}

#[derive(Serialize)]
struct Body<'a> {
    error: Inner<'a>,
}

#[derive(Serialize)]
struct Inner<'a> {
    status: u16,
    code: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    field: Option<&'a str>,
    message: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    allowed: Option<&'a str>,
}

impl AppError {
    fn new(status: StatusCode, code: &'static str, message: impl Into<String>) -> Self {
        Self { status, code, field: None, message: message.into(), allowed: None, retry_after: None }
    }

    /// Any status with a code and message.
    pub fn new_status(status: StatusCode, code: &'static str, message: impl Into<String>) -> Self {
        Self::new(status, code, message)
    }

    /// A request body too slow (408).
    pub fn request_timeout(message: impl Into<String>) -> Self {
        Self { field: Some("body".into()), ..Self::new(StatusCode::REQUEST_TIMEOUT, "body_too_slow", message) }
    }

    pub fn forbidden(code: &'static str, message: impl Into<String>) -> Self {
        Self::new(StatusCode::FORBIDDEN, code, message)
    }

    pub fn unauthorized(message: impl Into<String>) -> Self {
        Self::new(StatusCode::UNAUTHORIZED, "unauthorized", message)
    }

    /// A parameter whose value is out of its range or not one of its names.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>, allowed: impl Into<String>) -> Self {
        Self {
            field: Some(field.into()),
            allowed: Some(allowed.into()),
            ..Self::new(StatusCode::BAD_REQUEST, "invalid_parameter", message)
        }
    }

    /// A number outside `[min, max]` (or not finite): the request crate's error of that name.
    pub fn out_of_range(
        field: &str,
        value: impl std::fmt::Display,
        min: impl std::fmt::Display,
        max: impl std::fmt::Display,
    ) -> Self {
        voxcast_request::RequestError::out_of_range(field, value, min, max).into()
    }

    /// A parameter name the endpoint does not know: the request crate's error of that name.
    pub fn unknown_parameter(field: &str, known: &[&str]) -> Self {
        voxcast_request::RequestError::unknown_parameter(field, known).into()
    }

    pub fn bad_request(code: &'static str, message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, code, message)
    }

    pub fn not_found(code: &'static str, message: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, code, message)
    }

    pub fn unsupported_media(message: impl Into<String>, allowed: impl Into<String>) -> Self {
        Self {
            allowed: Some(allowed.into()),
            ..Self::new(StatusCode::UNSUPPORTED_MEDIA_TYPE, "unsupported_format", message)
        }
    }

    pub fn too_large(field: &str, message: impl Into<String>, allowed: impl Into<String>) -> Self {
        Self {
            field: Some(field.into()),
            allowed: Some(allowed.into()),
            ..Self::new(StatusCode::PAYLOAD_TOO_LARGE, "too_large", message)
        }
    }

    pub fn method_not_allowed() -> Self {
        Self::new(StatusCode::METHOD_NOT_ALLOWED, "method_not_allowed", "this method is not allowed on this path")
    }

    /// Load shedding or a missed deadline: try again after `retry_after` seconds.
    pub fn unavailable(code: &'static str, message: impl Into<String>, retry_after: u64) -> Self {
        Self { retry_after: Some(retry_after), ..Self::new(StatusCode::SERVICE_UNAVAILABLE, code, message) }
    }

    /// A server fault: `detail` is logged, the client sees only that something failed.
    pub fn internal(detail: impl std::fmt::Display) -> Self {
        eprintln!("voxcast: internal error: {detail}");
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", "internal server error")
    }

    /// Sets the field.
    #[must_use]
    pub fn with_field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }
}

impl std::fmt::Display for AppError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}: {}", self.status.as_u16(), self.code, self.message)
    }
}

impl std::error::Error for AppError {}

/// A refused request: a 400 with its code, field, message and what is allowed.
impl From<voxcast_request::RequestError> for AppError {
    fn from(e: voxcast_request::RequestError) -> Self {
        Self {
            status: StatusCode::BAD_REQUEST,
            code: e.code,
            field: e.field,
            message: e.message,
            allowed: e.allowed,
            retry_after: None,
        }
    }
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        let body = Body {
            error: Inner {
                status: self.status.as_u16(),
                code: self.code,
                field: self.field.as_deref(),
                message: &self.message,
                allowed: self.allowed.as_deref(),
            },
        };
        let json = serde_json::to_vec(&body).unwrap_or_else(|_| b"{\"error\":{}}".to_vec());
        let mut response = (self.status, [(header::CONTENT_TYPE, "application/json")], json).into_response();
        if let Some(secs) = self.retry_after {
            response.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from(secs));
        }
        response
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique_and_the_constructors_answer_their_listed_status() {
        let mut names: Vec<&str> = CODES.iter().map(|(c, _)| *c).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), CODES.len(), "a code is listed twice");
        for e in [
            AppError::request_timeout("m"),
            AppError::forbidden("deletion_disabled", "m"),
            AppError::unauthorized("m"),
            AppError::invalid("f", "m", "a"),
            AppError::out_of_range("f", 1, 0, 0),
            AppError::unknown_parameter("f", &[]),
            AppError::bad_request("malformed_json", "m"),
            AppError::not_found("unknown_volume", "m"),
            AppError::unsupported_media("m", "a"),
            AppError::too_large("f", "m", "a"),
            AppError::method_not_allowed(),
            AppError::unavailable("overloaded", "m", 1),
            AppError::internal("a test"),
        ] {
            assert_eq!(status_of(e.code), Some(e.status), "{e}");
        }
        assert_eq!(status_of("no_such_code"), None);
    }
}
