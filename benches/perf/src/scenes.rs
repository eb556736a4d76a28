//! The volumes of the standard scene set: the CT head and the MRI head of `../shared/data`, or
//! procedural stand-ins of the same dims when that folder is absent (said in the report).

use std::path::{Path, PathBuf};
use voxcast_core::{Volume, procedural};
use voxcast_formats::detect_and_parse;

/// A volume of the scene set.
#[derive(Debug)]
pub struct Source {
    /// Short key: `ct-head` or `mri-head`.
    pub key: &'static str,
    /// What the report calls it.
    pub label: String,
    pub volume: Volume,
    /// Where it came from: a file, or why a phantom stands in.
    pub origin: String,
    /// The raw file VTK can read directly, with its numpy dtype, when there is one.
    pub raw: Option<(PathBuf, &'static str)>,
    pub real: bool,
}

/// The real volumes of the scene set: key, folder and file, dims of the stand-in phantom, and the
/// raw data file next to the header (for VTK).
const VOLUMES: [(&str, &str, &str, [usize; 3], Option<(&str, &str)>); 2] = [
    ("ct-head", "ct-head", "CThead.nhdr", [256, 256, 113], Some(("CThead_256x256x113_uint16_be.raw", ">u2"))),
    ("mri-head", "mri-head-t1", "chris_t1.nii.gz", [188, 256, 190], None),
];

/// Keys of the scene set's volumes, in report order.
pub const KEYS: [&str; 2] = [VOLUMES[0].0, VOLUMES[1].0];

/// `../shared/data` beside the repository (or `override_dir`), if it holds the manifest.
#[must_use]
pub fn data_dir(override_dir: Option<&Path>) -> Option<PathBuf> {
    let dir = override_dir.map_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"), Path::to_path_buf);
    dir.join("MANIFEST.md").is_file().then_some(dir)
}

/// Loads one volume by key from `data` (or its phantom stand-in when `data` is `None`).
///
/// # Errors
/// An unknown key, or the file's I/O or parse error (a present but unreadable file is an error,
/// not a reason to fall back).
pub fn load(key: &str, data: Option<&Path>) -> Result<Source, String> {
    let &(key, folder, file, dims, raw) =
        VOLUMES.iter().find(|v| v.0 == key).ok_or_else(|| format!("unknown volume {key}"))?;
    let Some(data) = data else {
        let volume = procedural::head_phantom(dims);
        return Ok(Source {
            key,
            label: format!("phantom {}x{}x{} (stand-in for {key})", dims[0], dims[1], dims[2]),
            volume,
            origin: "procedural::head_phantom: ../shared/data was not found, so this is NOT the real scan".to_owned(),
            raw: None,
            real: false,
        });
    };
    let path = data.join(folder).join(file);
    let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let loaded = detect_and_parse(file, &bytes, |rel: &str| std::fs::read(dir.join(rel)))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let volume = loaded.volume;
    let [x, y, z] = volume.dims();
    let s = volume.spacing();
    Ok(Source {
        key,
        label: format!("{key} {x}x{y}x{z}"),
        origin: format!(
            "{folder}/{file}: {x}x{y}x{z} {:?}, spacing {} {} {}, values {:?}",
            volume.voxel_type(),
            s.x,
            s.y,
            s.z,
            volume.value_range()
        ),
        volume,
        raw: raw.map(|(name, dtype)| (data.join(folder).join(name), dtype)),
        real: true,
    })
}
