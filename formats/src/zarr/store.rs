//! Where a Zarr hierarchy's keys are read from: a [`ZarrStore`] (the caller's folder or
//! HTTP server), or a zip of one ([`ZipStore`]).

use std::collections::HashMap;
use std::io::Cursor;

use crate::compress;
use crate::error::widen;
use crate::{BoxError, Format, FormatError, Limits};

const F: Format = Format::Zarr;

/// The keys of a Zarr hierarchy: `zarr.json`, `0/.zarray`, `0/c/0/1/2`, ... (`/`-separated,
/// relative to its root, checked by [`crate::safe_relative_path`] before they are asked for).
///
/// Implemented for every `FnMut(&str) -> Result<Option<Vec<u8>>, E>` (for example a folder:
/// `None` when the file does not exist).
pub trait ZarrStore {
    /// The bytes under `key`, `None` when nothing is stored there (a chunk never written holds
    /// the fill value).
    fn get(&mut self, key: &str) -> Result<Option<Vec<u8>>, BoxError>;
}

impl<G, E> ZarrStore for G
where
    G: FnMut(&str) -> Result<Option<Vec<u8>>, E>,
    E: Into<BoxError>,
{
    fn get(&mut self, key: &str) -> Result<Option<Vec<u8>>, BoxError> {
        self(key).map_err(Into::into)
    }
}

/// Decoded chunks kept across reads of one image (a brick cache): `get` gives what `put` was
/// given under the same key, or nothing; the implementor decides how much it keeps.
pub trait ZarrChunkCache {
    fn get(&mut self, key: &str) -> Option<std::sync::Arc<Vec<u8>>>;
    fn put(&mut self, key: &str, bytes: std::sync::Arc<Vec<u8>>);
}

/// `store.get(key)` after the path check, its errors as [`FormatError`].
pub(crate) fn get(store: &mut dyn ZarrStore, key: &str) -> Result<Option<Vec<u8>>, FormatError> {
    let safe = crate::safe_relative_path(key).map_err(|reason| FormatError::UnsafePath {
        format: F,
        name: key.to_owned(),
        reason,
    })?;
    store.get(&safe).map_err(|source| match source.downcast::<FormatError>() {
        // A store of this crate (a zip) fails with the parse's own errors (budgets, corrupt data).
        Ok(e) => *e,
        Err(source) => FormatError::Resolve { format: F, name: safe, source },
    })
}

/// A zipped Zarr hierarchy (its root at the top of the archive, or in its one top folder such as
/// `image.zarr/`). Entries inflate within the parse's [`Limits`].
#[allow(missing_debug_implementations)] // the archive reader has no Debug
pub struct ZipStore<'a> {
    archive: zip::ZipArchive<Cursor<&'a [u8]>>,
    /// Key to entry index.
    entries: HashMap<String, usize>,
    limits: Limits,
    zip_len: usize,
}

/// The metadata documents that mark a Zarr root.
const ROOT_DOCUMENTS: [&str; 4] = ["zarr.json", ".zgroup", ".zattrs", ".zarray"];

impl<'a> ZipStore<'a> {
    /// Opens the archive `bytes`; refused when it holds no Zarr metadata at its root or in its
    /// one top folder.
    pub fn new(bytes: &'a [u8], limits: &Limits) -> Result<Self, FormatError> {
        let zip_err =
            |e: zip::result::ZipError| FormatError::Decompress { format: F, codec: "zip", detail: e.to_string() };
        let mut archive = zip::ZipArchive::new(Cursor::new(bytes)).map_err(zip_err)?;
        let root = zip_root(archive.file_names()).ok_or_else(|| {
            FormatError::inconsistent(F, "the zip holds no Zarr metadata (zarr.json, .zgroup, .zattrs or .zarray) at its top or in its one top folder")
        })?;
        let mut entries = HashMap::new();
        for i in 0..archive.len() {
            let entry = archive.by_index_raw(i).map_err(zip_err)?;
            if entry.is_dir() {
                continue;
            }
            if let Some(key) = entry.name().strip_prefix(root.as_str()) {
                entries.insert(key.to_owned(), i);
            }
        }
        Ok(Self { archive, entries, limits: limits.clone(), zip_len: bytes.len() })
    }
}

/// The prefix of a zip's Zarr root (`""` or `"name/"`), if its entries hold one.
fn zip_root<'n>(names: impl Iterator<Item = &'n str>) -> Option<String> {
    let names: Vec<&str> = names.collect();
    if names.iter().any(|n| ROOT_DOCUMENTS.contains(n)) {
        return Some(String::new());
    }
    let tops: std::collections::BTreeSet<&str> =
        names.iter().filter_map(|n| n.split_once('/').map(|(t, _)| t)).collect();
    let mut tops = tops.into_iter();
    let (Some(top), None) = (tops.next(), tops.next()) else {
        return None;
    };
    let prefix = format!("{top}/");
    names.iter().any(|n| n.strip_prefix(prefix.as_str()).is_some_and(|r| ROOT_DOCUMENTS.contains(&r))).then_some(prefix)
}

/// Whether a zip's entry names (as [`zip::ZipArchive::file_names`] gives them) hold a Zarr root.
pub(crate) fn is_zarr_zip(bytes: &[u8]) -> bool {
    zip::ZipArchive::new(Cursor::new(bytes)).is_ok_and(|a| zip_root(a.file_names()).is_some())
}

impl ZarrStore for ZipStore<'_> {
    fn get(&mut self, key: &str) -> Result<Option<Vec<u8>>, BoxError> {
        let Some(&i) = self.entries.get(key) else {
            return Ok(None);
        };
        let entry = self.archive.by_index(i)?;
        let size = usize::try_from(entry.size()).unwrap_or(usize::MAX);
        let cap = usize::try_from(self.limits.max_bytes).unwrap_or(usize::MAX);
        if size > cap {
            return Err(
                format!("the zip entry `{key}` inflates to {size} bytes, over the volume budget of {cap}").into()
            );
        }
        let compressed = usize::try_from(entry.compressed_size()).unwrap_or(usize::MAX).min(self.zip_len);
        let mut z = compress::wrap(F, "zip", compressed, entry, &self.limits.inflation);
        let v = z.read_exact_vec(size, "a zip entry")?;
        z.finish()?;
        debug_assert!(widen(v.len()) <= self.limits.max_bytes);
        Ok(Some(v))
    }
}
