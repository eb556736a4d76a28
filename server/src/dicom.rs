//! DICOM series into the service: a folder on the command line (`--volume DIR`, or
//! `--volume DIR#SERIES_UID` to pick a series) and a zip of files as an upload.
//!
//! A folder is read recursively (to a depth of [`MAX_DEPTH`], like 3D Slicer's "import folder"),
//! in name order, without following symbolic links and skipping hidden entries (`.git`,
//! `.DS_Store`); at most [`voxcast_formats::MAX_ZIP_ENTRIES`] files and, in total, twice the
//! volume budget, checked from each file's size before it is read. Files that are not DICOM are
//! skipped with a note (see `voxcast_formats::parse_dicom_series`).

use std::path::{Path, PathBuf};

use voxcast_formats::{FormatError, Limits, Loaded, MAX_ZIP_ENTRIES, parse_dicom_series_with, unzip_files};

/// Deepest folder level read below a `--volume DIR`.
pub const MAX_DEPTH: usize = 8;

/// `Some((folder, series UID))` when `path` names a folder, or `FOLDER#UID` of one.
#[must_use]
pub fn dicom_dir(path: &Path) -> Option<(PathBuf, Option<String>)> {
    if path.is_dir() {
        return Some((path.to_path_buf(), None));
    }
    if path.exists() {
        return None;
    }
    let text = path.to_str()?;
    let (dir, uid) = text.rsplit_once('#')?;
    Path::new(dir).is_dir().then(|| (PathBuf::from(dir), Some(uid.to_owned())))
}

/// Loads the series `uid` (or the default one) of the DICOM files under `dir`, named after the
/// folder.
pub fn load_dir(dir: &Path, uid: Option<&str>, limits: Limits) -> anyhow::Result<Loaded> {
    let mut files = Vec::new();
    let mut total = 0u64;
    read_tree(dir, dir, 0, limits.max_bytes.saturating_mul(2), &mut total, &mut files)?;
    if files.is_empty() {
        anyhow::bail!("{}: the folder holds no files", dir.display());
    }
    let parsed =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| parse_dicom_series_with(&files, uid, &limits)));
    let Ok(parsed) = parsed else {
        anyhow::bail!("{}: the DICOM reader failed on this folder (a bug, reported above); refused", dir.display());
    };
    let mut loaded = parsed.map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    crate::volumes::check_renderable(&loaded.volume).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    name_after(&mut loaded, dir.file_name().and_then(|n| n.to_str()).unwrap_or("dicom"));
    Ok(loaded)
}

/// The volume is named after its folder (or upload); the Series Description becomes a note.
pub(crate) fn name_after(loaded: &mut Loaded, name: &str) {
    if !loaded.name.is_empty() {
        loaded.notes.push(format!("Series Description: {}", loaded.name));
    }
    name.clone_into(&mut loaded.name);
}

fn read_tree(
    root: &Path,
    dir: &Path,
    depth: usize,
    budget: u64,
    total: &mut u64,
    out: &mut Vec<(String, Vec<u8>)>,
) -> anyhow::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| anyhow::anyhow!("cannot list {}: {e}", dir.display()))?
        .filter_map(Result::ok)
        .collect();
    entries.sort_by_key(std::fs::DirEntry::file_name);
    for e in entries {
        if e.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        let path = e.path();
        let meta = std::fs::symlink_metadata(&path).map_err(|err| anyhow::anyhow!("{}: {err}", path.display()))?;
        if meta.file_type().is_symlink() {
            continue;
        }
        if meta.is_dir() {
            if depth < MAX_DEPTH {
                read_tree(root, &path, depth + 1, budget, total, out)?;
            }
            continue;
        }
        if !meta.is_file() {
            continue;
        }
        if out.len() >= MAX_ZIP_ENTRIES {
            anyhow::bail!("{}: more than {MAX_ZIP_ENTRIES} files", root.display());
        }
        *total = total.saturating_add(meta.len());
        if *total > budget {
            anyhow::bail!(
                "{}: the files add up to more than {budget} bytes, twice the volume budget (--max-volume-mb)",
                root.display()
            );
        }
        let bytes = std::fs::read(&path).map_err(|err| anyhow::anyhow!("cannot read {}: {err}", path.display()))?;
        let rel = path.strip_prefix(root).unwrap_or(&path).to_string_lossy().into_owned();
        out.push((rel, bytes));
    }
    Ok(())
}

/// Whether an upload named `name` is a zip of DICOM files (a zip not named `.npz` that holds no
/// Zarr store).
#[must_use]
pub fn is_dicom_zip(bytes: &[u8], name: &str) -> bool {
    (bytes.starts_with(b"PK\x03\x04") || bytes.starts_with(b"PK\x05\x06"))
        && !name.to_ascii_lowercase().ends_with(".npz")
        && voxcast_formats::detect_format(name, bytes) != Some(voxcast_formats::Format::Zarr)
}

/// The series `uid` (or the default one) of the DICOM files in the zip `bytes`.
pub fn parse_zip(bytes: &[u8], uid: Option<&str>, limits: &Limits) -> Result<Loaded, FormatError> {
    let files = unzip_files(bytes, limits)?;
    parse_dicom_series_with(&files, uid, limits)
}
