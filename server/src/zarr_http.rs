//! A Zarr store over HTTP: `--volume http://HOST/image.ome.zarr[#LEVEL]` reads the store's keys
//! with one GET each below that root (an object store's bucket, a static file server). A key the
//! server does not hold (404, or 403 as object stores answer for missing keys) is a key the store
//! does not hold; any other status, a body past the volume budget or a request past the timeout
//! is an error naming the key. Plain http only (this build has no TLS).

use std::time::Duration;

use axum::body::Bytes;
use http_body_util::{BodyExt, Empty};
use hyper::{Request, StatusCode, header};
use hyper_util::client::legacy::Client;
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;
use voxcast_formats::{BoxError, ZarrStore};

/// How long one key's request may take.
pub const KEY_TIMEOUT: Duration = Duration::from_secs(60);

/// The store at an `http://` root.
pub struct HttpStore {
    root: String,
    runtime: tokio::runtime::Runtime,
    client: Client<HttpConnector, Empty<Bytes>>,
    max_bytes: usize,
    /// Requests made so far.
    pub requests: usize,
}

impl std::fmt::Debug for HttpStore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HttpStore").field("root", &self.root).field("requests", &self.requests).finish()
    }
}

/// The store root and level a `--volume` argument names, if it is a URL.
pub fn zarr_url(arg: &str) -> Option<(String, Option<usize>)> {
    if !(arg.starts_with("http://") || arg.starts_with("https://")) {
        return None;
    }
    match arg.rsplit_once('#') {
        Some((root, level)) => Some((root.trim_end_matches('/').to_owned(), level.parse().ok())),
        None => Some((arg.trim_end_matches('/').to_owned(), None)),
    }
}

impl HttpStore {
    /// A store at `root` whose keys are at most `max_bytes` each. Call it outside an async
    /// context: it runs its requests on a runtime of its own.
    pub fn new(root: &str, max_bytes: usize) -> anyhow::Result<Self> {
        if root.starts_with("https://") {
            anyhow::bail!(
                "{root}: https is not supported by this build (no TLS); serve the store over http, or copy it here"
            );
        }
        anyhow::ensure!(root.starts_with("http://"), "{root}: not an http:// URL");
        root.parse::<hyper::Uri>().map_err(|e| anyhow::anyhow!("{root}: not a URL: {e}"))?;
        let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
        let client = Client::builder(TokioExecutor::new()).build_http::<Empty<Bytes>>();
        Ok(Self { root: root.trim_end_matches('/').to_owned(), runtime, client, max_bytes, requests: 0 })
    }
}

impl ZarrStore for HttpStore {
    fn get(&mut self, key: &str) -> Result<Option<Vec<u8>>, BoxError> {
        self.requests = self.requests.saturating_add(1);
        let url = format!("{}/{key}", self.root);
        let request = Request::get(url.as_str()).header(header::ACCEPT, "*/*").body(Empty::<Bytes>::new())?;
        let client = self.client.clone();
        let max = self.max_bytes;
        let exchange = async move {
            let response = client.request(request).await.map_err(|e| format!("{url}: {}", chain(&e)))?;
            match response.status() {
                StatusCode::OK => {}
                StatusCode::NOT_FOUND | StatusCode::FORBIDDEN => return Ok(None),
                s => return Err(format!("{url}: the server answered {s}")),
            }
            let mut body = response.into_body();
            let mut bytes = Vec::new();
            while let Some(frame) = body.frame().await {
                let frame = frame.map_err(|e| format!("{url}: {}", chain(&e)))?;
                if let Ok(data) = frame.into_data() {
                    if bytes.len().saturating_add(data.len()) > max {
                        return Err(format!("{url}: more than the volume budget of {max} bytes"));
                    }
                    bytes.extend_from_slice(&data);
                }
            }
            Ok(Some(bytes))
        };
        let result = self.runtime.block_on(async { tokio::time::timeout(KEY_TIMEOUT, exchange).await });
        match result {
            Ok(r) => r.map_err(Into::into),
            Err(_) => Err(format!("{}/{key}: no answer within {} s", self.root, KEY_TIMEOUT.as_secs()).into()),
        }
    }
}

/// An error and its causes, as one line.
fn chain(e: &dyn std::error::Error) -> String {
    let mut why = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        why = format!("{why}: {c}");
        cause = c.source();
    }
    why
}
