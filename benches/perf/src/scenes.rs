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

/// A real volume of the scene set.
struct RealVolume {
    key: &'static str,
    folder: &'static str,
    file: &'static str,
    /// Dims of the phantom that stands in when the file is absent.
    stand_in: [usize; 3],
    /// The raw data file beside the header and its numpy dtype, for VTK.
    raw: Option<(&'static str, &'static str)>,
}

const VOLUMES: [RealVolume; 2] = [
    RealVolume {
        key: "ct-head",
        folder: "ct-head",
        file: "CThead.nhdr",
        stand_in: [256, 256, 113],
        raw: Some(("CThead_256x256x113_uint16_be.raw", ">u2")),
    },
    RealVolume {
        key: "mri-head",
        folder: "mri-head-t1",
        file: "chris_t1.nii.gz",
        stand_in: [188, 256, 190],
        raw: None,
    },
];

/// Keys of the scene set's volumes, in report order.
pub const KEYS: [&str; 2] = [VOLUMES[0].key, VOLUMES[1].key];

/// `../shared/data` beside the repository (or `override_dir`), if it holds the manifest.
#[must_use]
pub fn data_dir(override_dir: Option<&Path>) -> Option<PathBuf> {
    let dir = override_dir
        .map_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"), Path::to_path_buf);
    dir.join("MANIFEST.md").is_file().then_some(dir)
}

/// Loads one volume by key from `data` (or its phantom stand-in when `data` is `None`).
///
/// # Errors
/// An unknown key, or the file's I/O or parse error (a present but unreadable file is an error,
/// not a reason to fall back).
pub fn load(key: &str, data: Option<&Path>) -> Result<Source, String> {
    let v = VOLUMES.iter().find(|v| v.key == key).ok_or_else(|| format!("unknown volume {key}"))?;
    let (key, folder, file, dims, raw) = (v.key, v.folder, v.file, v.stand_in, v.raw);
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
