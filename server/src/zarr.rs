//! Zarr and OME-Zarr stores: `--volume image.zarr` (or `image.zarr#LEVEL` for one level of a
//! pyramid) reads one through a folder store that never leaves the folder, `--volume
//! http://HOST/image.zarr` over HTTP ([`crate::zarr_http`]), and `voxcast convert IN OUT.zarr`
//! writes any volume as an OME-Zarr pyramid.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use voxcast_core::Volume;
use voxcast_formats::{
    Limits, Loaded, ZarrOptions, ZarrWriteOptions, ZarrWritten, parse_zarr, safe_relative_path, write_ome_zarr,
};

/// The documents that make a folder a Zarr hierarchy's root.
const ROOT_DOCUMENTS: [&str; 4] = ["zarr.json", ".zgroup", ".zattrs", ".zarray"];

/// The Zarr folder `path` names and the level asked for (`DIR#LEVEL`), if it is one.
pub fn zarr_dir(path: &Path) -> Option<(PathBuf, Option<usize>)> {
    let is_root = |p: &Path| p.is_dir() && ROOT_DOCUMENTS.iter().any(|d| p.join(d).is_file());
    if is_root(path) {
        return Some((path.to_path_buf(), None));
    }
    let text = path.to_str()?;
    let (dir, level) = text.rsplit_once('#')?;
    let level = level.parse().ok()?;
    is_root(Path::new(dir)).then(|| (PathBuf::from(dir), Some(level)))
}

/// Reads the image of the store at the `http://` URL `root` (its finest level within `limits`,
/// or `level`), named after the URL's last segment. Call it outside an async context.
pub fn load_url(root: &str, level: Option<usize>, limits: &Limits) -> anyhow::Result<Loaded> {
    let mut store = crate::zarr_http::HttpStore::new(root, usize::try_from(limits.max_bytes).unwrap_or(usize::MAX))?;
    let parsed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        parse_zarr(&mut store, ZarrOptions { level }, limits)
    }));
    let Ok(parsed) = parsed else {
        anyhow::bail!("{root}: the Zarr reader failed on this store (a bug, reported above); refused");
    };
    let mut loaded = parsed.map_err(|e| anyhow::anyhow!("{root}: {e}"))?;
    let last = root.trim_end_matches('/').rsplit('/').next().unwrap_or("zarr");
    name_after(&mut loaded, last);
    loaded.notes.push(format!("read over HTTP from {root} ({} requests)", store.requests));
    Ok(loaded)
}

/// Names `loaded` after its folder (`image.ome.zarr` gives `image`), keeping a title it states
/// as a note.
fn name_after(loaded: &mut Loaded, folder: &str) {
    let stem = folder.strip_suffix(".zarr").unwrap_or(folder);
    let stem = stem.strip_suffix(".ome").unwrap_or(stem);
    if loaded.name.is_empty() {
        stem.clone_into(&mut loaded.name);
    } else if loaded.name != stem {
        let title = std::mem::replace(&mut loaded.name, stem.to_owned());
        loaded.notes.push(format!("title in file: {title}"));
    }
}

/// Reads the image at the root of the folder `dir` (its finest level within `limits`, or
/// `level`), named after the folder.
pub fn load_dir(dir: &Path, level: Option<usize>, limits: &Limits) -> anyhow::Result<Loaded> {
    let root = dir.canonicalize().with_context(|| format!("cannot open {}", dir.display()))?;
    let mut store = |key: &str| -> Result<Option<Vec<u8>>, String> { read_key(&root, key) };
    let parsed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        parse_zarr(&mut store, ZarrOptions { level }, limits)
    }));
    let Ok(parsed) = parsed else {
        anyhow::bail!("{}: the Zarr reader failed on this folder (a bug, reported above); refused", dir.display());
    };
    let mut loaded = parsed.map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    name_after(&mut loaded, root.file_name().and_then(|n| n.to_str()).unwrap_or("zarr"));
    Ok(loaded)
}

/// The bytes of `key` below `root`, `None` when no such file exists; a key that leaves the folder
/// (also through a symlink) is an error.
pub(crate) fn read_key(root: &Path, key: &str) -> Result<Option<Vec<u8>>, String> {
    let rel = safe_relative_path(key)?;
    let joined = root.join(&rel);
    let real = match joined.canonicalize() {
        Ok(r) => r,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("{}: {e}", joined.display())),
    };
    if !real.starts_with(root) {
        return Err(format!("`{key}` resolves outside the store's folder {}", root.display()));
    }
    if real.is_dir() {
        return Ok(None);
    }
    std::fs::read(&real).map(Some).map_err(|e| format!("{}: {e}", real.display()))
}

/// Writes `volume` as an OME-Zarr image into the new folder `out` (which must not exist, or be
/// empty).
pub fn convert(volume: &Volume, name: &str, out: &Path, options: ZarrWriteOptions) -> anyhow::Result<ZarrWritten> {
    if out.exists() {
        let empty = out.is_dir() && std::fs::read_dir(out).map(|mut d| d.next().is_none()).unwrap_or(false);
        anyhow::ensure!(empty, "{} exists and is not an empty folder: choose a new one", out.display());
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut sink = |key: &str, bytes: &[u8]| -> Result<(), voxcast_formats::BoxError> {
        let rel = safe_relative_path(key)?;
        let path = out.join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(&path, bytes)?;
        Ok(())
    };
    write_ome_zarr(volume, name, options, &mut sink).map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))
}
