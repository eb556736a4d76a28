//! Shared helpers of the cross-crate tests: finding and loading the real volumes of
//! `../shared/data` (present in this workplace and its CI, absent from a fresh clone elsewhere).
#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};
use voxcast_formats::{Loaded, detect_and_parse};

/// The real volumes, by folder and file, as listed in `../shared/data/MANIFEST.md`.
pub const REAL_VOLUMES: [(&str, &str); 8] = [
    ("ct-head", "CThead.nhdr"),
    ("mri-head-t1", "chris_t1.nii.gz"),
    ("mri-flair", "FLAIR.nrrd"),
    ("ct-headsq-vtkjs", "index.json"),
    ("ironprot", "ironProt.vtk"),
    ("neghip", "neghip_66x66x66_uint8.raw"),
    ("mri-head-small", "HeadMRVolume.mhd"),
    ("ct-stent", "stent.npz"),
];

/// `../shared/data` beside the repository, if present.
#[must_use]
pub fn shared_data() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    dir.join("MANIFEST.md").is_file().then_some(dir)
}

/// Loads one real volume; data files named by its header are read from its own folder only.
///
/// # Errors
/// The file's I/O or parse error, as text.
pub fn load(path: &Path) -> Result<Loaded, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_owned();
    detect_and_parse(&name, &bytes, |rel: &str| std::fs::read(dir.join(rel)))
        .map_err(|e| format!("{}: {e}", path.display()))
}
