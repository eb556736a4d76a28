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

/// The shared data folder for the test `test`, or `None` after announcing a skip.
///
/// When the data are missing: with env `CI` set this **panics** (the test fails: CI must have
/// the data); otherwise it reports the skip where it shows despite libtest capturing the test's
/// output: on the terminal (`/dev/tty`, when there is one) and as a line appended to
/// [`skip_log`], which `scripts/test.sh` prints at the end of its run.
#[must_use]
pub fn data_or_skip(test: &str) -> Option<PathBuf> {
    if let Some(dir) = shared_data() {
        return Some(dir);
    }
    let looked = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    assert!(
        std::env::var_os("CI").is_none(),
        "{test}: ../shared/data is missing (looked in {}) and CI is set: CI must run this test",
        looked.display()
    );
    announce_skip(&format!("SKIPPED {test}: ../shared/data not found (looked in {})", looked.display()));
    None
}

/// Where skipped tests are listed: `$VOXCAST_SKIP_LOG`, else `target/voxcast-skipped-tests.txt`
/// of the workspace.
#[must_use]
pub fn skip_log() -> PathBuf {
    std::env::var_os("VOXCAST_SKIP_LOG").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/voxcast-skipped-tests.txt"),
        PathBuf::from,
    )
}

/// Writes `line` to the terminal past the test harness's capture, and appends it to
/// [`skip_log`].
pub fn announce_skip(line: &str) {
    use std::io::Write;
    if let Ok(mut tty) = std::fs::OpenOptions::new().write(true).open("/dev/tty") {
        let _ = writeln!(tty, "{line}");
    }
    if let Ok(mut log) = std::fs::OpenOptions::new().create(true).append(true).open(skip_log()) {
        let _ = writeln!(log, "{line}");
    }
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
