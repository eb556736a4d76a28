//! One DICOMweb archive the service was started with (`--dicomweb URL`): its root and the
//! `Authorization` header value it is sent, checked when the service starts.

use axum::http::{HeaderValue, Uri};

/// One archive the service may search and retrieve from.
#[derive(Clone, PartialEq, Eq)]
pub struct DicomWebSource {
    /// The DICOMweb root, e.g. `http://127.0.0.1:8042/dicom-web`, without a trailing slash.
    pub root: String,
    /// The whole `Authorization` header value (e.g. `Basic ...` or `Bearer ...`), kept out of
    /// `Debug` output.
    authorization: Option<HeaderValue>,
}

impl std::fmt::Debug for DicomWebSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DicomWebSource")
            .field("root", &self.root)
            .field("authorization", &self.authorization.as_ref().map(|_| "(from a file)"))
            .finish()
    }
}

impl DicomWebSource {
    /// The archive at `url` (`http://HOST[:PORT][/PATH]`), sending `authorization` (a header
    /// value) with every request when given.
    ///
    /// # Errors
    /// When `url` is not an absolute `http://` URL without query or fragment, or the header
    /// value is not a valid one.
    pub fn new(url: &str, authorization: Option<&str>) -> Result<Self, String> {
        let url = url.trim();
        if url.to_ascii_lowercase().starts_with("https://") {
            return Err(format!(
                "--dicomweb {url}: https is not supported by this build; reach the archive over http (on its \
                 own network, or through a local TLS-terminating proxy)"
            ));
        }
        let uri: Uri =
            url.parse().map_err(|e| format!("--dicomweb {url}: not a URL ({e}); give an absolute http:// URL"))?;
        if uri.scheme_str() != Some("http") || uri.authority().is_none() {
            return Err(format!(
                "--dicomweb {url}: give an absolute http:// URL, e.g. http://127.0.0.1:8042/dicom-web"
            ));
        }
        if uri.query().is_some() || url.contains('#') {
            return Err(format!("--dicomweb {url}: the root takes no query or fragment"));
        }
        let authorization = authorization
            .map(|a| {
                HeaderValue::from_str(a.trim())
                    .map_err(|_| {
                        "the DICOMweb authorization file must hold one header value of visible text".to_owned()
                    })
                    .map(|mut v| {
                        v.set_sensitive(true);
                        v
                    })
            })
            .transpose()?;
        Ok(Self { root: url.trim_end_matches('/').to_owned(), authorization })
    }

    /// Whether requests carry an `Authorization` header.
    #[must_use]
    pub fn authorized(&self) -> bool {
        self.authorization.is_some()
    }

    /// The `Authorization` header value requests carry, if any.
    #[must_use]
    pub fn authorization(&self) -> Option<&HeaderValue> {
        self.authorization.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_source_is_an_absolute_http_root_and_its_secret_stays_out_of_debug() {
        let s = DicomWebSource::new("http://127.0.0.1:8042/dicom-web/", Some("Basic c2VjcmV0\n")).unwrap();
        assert_eq!(s.root, "http://127.0.0.1:8042/dicom-web");
        assert!(s.authorized() && !format!("{s:?}").contains("c2VjcmV0"), "{s:?}");
        for (bad, why) in [
            ("https://pacs/dicom-web", "https is not supported"),
            ("pacs:8042/dicom-web", "absolute http://"),
            ("/dicom-web", "absolute http://"),
            ("http://pacs/dicom-web?x=1", "no query"),
            ("ftp://pacs/", "absolute http://"),
        ] {
            let e = DicomWebSource::new(bad, None).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
        assert!(DicomWebSource::new("http://pacs", Some("a\u{7}b")).unwrap_err().contains("authorization file"));
    }
}
