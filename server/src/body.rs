//! Reading a request body: a byte limit (413 naming it) and a pace (408 for a body that
//! trickles in), shared by the render API's JSON bodies and volume uploads.

use crate::error::AppError;
use axum::body::Body;
use axum::http::{HeaderMap, header};
use http_body_util::BodyExt;
use std::time::Instant;

/// How fast a request body must arrive: at most `grace` between chunks, and on average at least
/// `min_rate` bytes/s once `grace` has passed.
#[derive(Clone, Copy, Debug)]
pub struct Pace {
    pub grace: std::time::Duration,
    pub min_rate: u64,
}

impl Pace {
    #[must_use]
    pub fn of(config: &crate::Config) -> Self {
        Self { grace: config.body_grace, min_rate: config.min_body_rate }
    }

    /// Whether `bytes` in `elapsed` is too slow.
    #[must_use]
    pub fn too_slow(&self, bytes: usize, elapsed: std::time::Duration) -> bool {
        elapsed > self.grace && (bytes as f64) < self.min_rate as f64 * elapsed.as_secs_f64()
    }

    fn error(&self, bytes: usize, elapsed: std::time::Duration) -> AppError {
        AppError::request_timeout(format!(
            "the body arrived too slowly: {bytes} bytes in {:.1} s; this server needs a chunk at least every \
             {:.1} s and on average {} bytes/s after the first {:.1} s",
            elapsed.as_secs_f64(),
            self.grace.as_secs_f64(),
            self.min_rate,
            self.grace.as_secs_f64()
        ))
    }
}

/// Reads a body of at most `limit` bytes; more gives 413 naming the limit, a body slower than
/// `pace` gives 408.
pub(crate) async fn read_body(body: Body, headers: &HeaderMap, limit: usize, pace: Pace) -> Result<Vec<u8>, AppError> {
    let too_large = |got: String| {
        AppError::too_large(
            "body",
            format!("the body is {got} bytes, more than this server's limit of {limit} bytes"),
            format!("at most {limit} bytes"),
        )
    };
    if let Some(len) = headers.get(header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()?.parse::<u64>().ok()) {
        if len > limit as u64 {
            return Err(too_large(len.to_string()));
        }
    }
    let started = Instant::now();
    let mut body = body;
    let mut buf = Vec::new();
    loop {
        let Ok(next) = tokio::time::timeout(pace.grace, body.frame()).await else {
            return Err(pace.error(buf.len(), started.elapsed()));
        };
        let Some(frame) = next else { break };
        let frame = frame.map_err(|e| AppError::bad_request("body_read", format!("reading the body failed: {e}")))?;
        if let Ok(data) = frame.into_data() {
            if buf.len().saturating_add(data.len()) > limit {
                return Err(too_large(format!("more than {limit}")));
            }
            buf.extend_from_slice(&data);
        }
        if pace.too_slow(buf.len(), started.elapsed()) {
            return Err(pace.error(buf.len(), started.elapsed()));
        }
    }
    Ok(buf)
}
