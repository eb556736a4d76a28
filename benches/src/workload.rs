//! The scene every measurement renders: a 128x128x60 head, its transfer function and a view like
//! the paper's Figure 16. The MRI head of `../shared/data` (its MANIFEST marks it for the
//! reproduction) when it can be read, else the embedded phantom; [`Workload::description`] says
//! which and why.

use crate::resample::resample_trilinear;
use std::path::{Path, PathBuf};
use voxcast_core::{OrbitCamera, Preset, TransferFunction, Volume, procedural};

/// The paper's volume dims: a 128x128x60 MRI head.
pub const PAPER_DIMS: [usize; 3] = [128, 128, 60];
/// The dims of the paper's memory example (section 6: 64 MB of RGBO for 256^3).
pub const CUBE_DIMS: [usize; 3] = [256, 256, 256];
/// The MRI head inside the data folder.
pub const MRI_HEAD: &str = "mri-head-t1/chris_t1.nii.gz";

/// Which volume to render.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VolumeChoice {
    /// The MRI head when it can be read, else the phantom.
    Auto,
    /// The MRI head or an error.
    Mri,
    /// The embedded Shepp–Logan phantom.
    Phantom,
}

impl VolumeChoice {
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "auto" => Some(Self::Auto),
            "mri" => Some(Self::Mri),
            "phantom" => Some(Self::Phantom),
            _ => None,
        }
    }
}

/// Where the head came from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// The MRI head, resampled from its own dims to [`PAPER_DIMS`].
    Mri { path: PathBuf, original_dims: [usize; 3], original_spacing: [f32; 3] },
    /// The embedded phantom; `why` says why the MRI head was not used.
    Phantom { why: String },
}

/// Volume, transfer function and camera of the reproduction.
#[derive(Clone, Debug)]
pub struct Workload {
    pub source: Source,
    /// The head at [`PAPER_DIMS`].
    pub volume: Volume,
    pub preset: Preset,
    pub transfer: TransferFunction,
    pub camera: OrbitCamera,
    /// The original MRI volume (for a 256^3 resampling), if that is the source.
    original: Option<Volume>,
}

impl Workload {
    /// Selects the head as `choice` asks, reading the MRI head from `data_dir`.
    pub fn select(choice: VolumeChoice, data_dir: &Path) -> anyhow::Result<Self> {
        let mri = match choice {
            VolumeChoice::Phantom => Err("--volume phantom was given".to_owned()),
            VolumeChoice::Auto | VolumeChoice::Mri => load_mri(&data_dir.join(MRI_HEAD)),
        };
        match (mri, choice) {
            (Ok(original), _) => {
                let volume = resample_trilinear(&original, PAPER_DIMS);
                let s = original.spacing();
                Ok(Self {
                    source: Source::Mri {
                        path: data_dir.join(MRI_HEAD),
                        original_dims: original.dims(),
                        original_spacing: [s.x, s.y, s.z],
                    },
                    volume,
                    preset: Preset::CtSkin,
                    transfer: Preset::CtSkin.transfer_function(),
                    camera: OrbitCamera::default(),
                    original: Some(original),
                })
            }
            (Err(why), VolumeChoice::Mri) => anyhow::bail!("--volume mri: {why}"),
            (Err(why), _) => Ok(Self::phantom(why)),
        }
    }

    /// The embedded phantom at the paper's dims.
    #[must_use]
    pub fn phantom(why: String) -> Self {
        Self {
            source: Source::Phantom { why },
            volume: procedural::head_phantom(PAPER_DIMS),
            preset: Preset::HeadPhantom,
            transfer: Preset::HeadPhantom.transfer_function(),
            camera: OrbitCamera::default(),
            original: None,
        }
    }

    /// The same head at other dims: the phantom evaluated there, or the MRI head resampled.
    #[must_use]
    pub fn at_dims(&self, dims: [usize; 3]) -> Volume {
        match &self.original {
            Some(original) => resample_trilinear(original, dims),
            None => procedural::head_phantom(dims),
        }
    }

    /// One line naming the volume, for the terminal and the report.
    #[must_use]
    pub fn description(&self) -> String {
        let [x, y, z] = self.volume.dims();
        match &self.source {
            Source::Mri { path, original_dims: [a, b, c], original_spacing: [sa, sb, sc] } => format!(
                "the MRI head `{}` ({a}x{b}x{c} voxels, spacing {sa} x {sb} x {sc}), resampled trilinearly to \
                 {x}x{y}x{z} by `voxcast_benches::resample_trilinear`; transfer function preset `{}`",
                path.display(),
                self.preset.name()
            ),
            Source::Phantom { why } => format!(
                "the embedded Shepp-Logan head phantom, {x}x{y}x{z} voxels (`procedural::head_phantom`), NOT the \
                 MRI head ({why}); transfer function preset `{}`",
                self.preset.name()
            ),
        }
    }

    /// A short name: `mri-head` or `phantom`.
    #[must_use]
    pub fn short_name(&self) -> &'static str {
        match self.source {
            Source::Mri { .. } => "mri-head",
            Source::Phantom { .. } => "phantom",
        }
    }
}

/// Reads the MRI head with `voxcast-formats`, or says why it cannot.
fn load_mri(path: &Path) -> Result<Volume, String> {
    if !path.exists() {
        return Err(format!("{} is absent", path.display()));
    }
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    voxcast_formats::parse_nifti(&bytes).map(|loaded| loaded.volume).map_err(|e| format!("{}: {e}", path.display()))
}

/// The data folder: `$VOXCAST_DATA`, else `../shared/data` next to the workspace.
#[must_use]
pub fn default_data_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("VOXCAST_DATA") {
        return PathBuf::from(dir);
    }
    // This crate sits at `<workspace>/benches`.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    dir.canonicalize().unwrap_or(dir)
}
