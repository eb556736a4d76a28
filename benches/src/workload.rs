//! The scene every measurement renders: a 128x128x60 head, its transfer function and a view like
//! the paper's Figure 16. The MRI head of `../shared/data` (its MANIFEST marks it for the
//! reproduction) when it can be read, else the embedded phantom; [`Workload::description`] says
//! which and why.

use crate::config::Run;
use crate::resample::resample_trilinear;
use std::path::{Path, PathBuf};
use voxcast_core::{ColourPoint, OpacityPoint, OrbitCamera, Preset, TransferFunction, Volume, procedural};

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
    /// What the transfer function is, for the report.
    pub transfer_name: String,
    /// The transfer function without eq. 1 (today's run); [`Workload::transfer_for`] adds it.
    pub transfer: TransferFunction,
    /// Eq. 1's reference gradient magnitude (normalised value per reference step) for the paper's
    /// run: the median central-difference gradient over the voxels the transfer function makes
    /// visible, so that about half of them keep their full opacity.
    pub gradient_reference: f32,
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
                let (transfer, transfer_name) = mri_transfer(&volume);
                let gradient_reference = median_visible_gradient(&volume, &transfer);
                Ok(Self {
                    source: Source::Mri {
                        path: data_dir.join(MRI_HEAD),
                        original_dims: original.dims(),
                        original_spacing: [s.x, s.y, s.z],
                    },
                    volume,
                    transfer_name,
                    transfer,
                    gradient_reference,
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
        let volume = procedural::head_phantom(PAPER_DIMS);
        let transfer = Preset::HeadPhantom.transfer_function();
        let gradient_reference = median_visible_gradient(&volume, &transfer);
        Self {
            source: Source::Phantom { why },
            volume,
            transfer_name: format!("preset `{}`", Preset::HeadPhantom.name()),
            transfer,
            gradient_reference,
            camera: OrbitCamera::default(),
            original: None,
        }
    }

    /// The transfer function of `run` (eq. 1 on for the paper's run).
    #[must_use]
    pub fn transfer_for(&self, run: Run) -> TransferFunction {
        run.transfer(&self.transfer, self.gradient_reference)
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
                 {x}x{y}x{z} by `voxcast_benches::resample_trilinear` (voxels {:.2} x {:.2} x {:.2} mm); transfer \
                 function {}",
                path.display(),
                self.volume.spacing().x,
                self.volume.spacing().y,
                self.volume.spacing().z,
                self.transfer_name
            ),
            Source::Phantom { why } => format!(
                "the embedded Shepp-Logan head phantom, {x}x{y}x{z} voxels (`procedural::head_phantom`), NOT the \
                 MRI head ({why}); transfer function {}",
                self.transfer_name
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

/// Otsu's threshold of `volume`'s histogram (256 bins over its value range), normalised to
/// `[0, 1]`: the split that best separates two classes, here air and tissue.
#[must_use]
pub fn otsu_threshold(volume: &Volume) -> f32 {
    let (lo, hi) = volume.value_range();
    let width = (hi - lo).max(f32::MIN_POSITIVE);
    let mut hist = [0u64; 256];
    let data = volume.data();
    for i in 0..data.len() {
        let b = (((data.get(i) - lo) / width) * 255.0).round().clamp(0.0, 255.0) as usize;
        hist[b] += 1;
    }
    let total: u64 = hist.iter().sum();
    let sum_all: f64 = hist.iter().enumerate().map(|(i, &c)| i as f64 * c as f64).sum();
    // Equal variances over a run of empty bins: take the middle of the run of best splits.
    let (mut w0, mut sum0, mut best, mut best_lo, mut best_hi) = (0u64, 0.0, -1.0, 0usize, 0usize);
    for (t, &c) in hist.iter().enumerate() {
        w0 += c;
        sum0 += t as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0 || w1 == 0 {
            continue;
        }
        let (m0, m1) = (sum0 / w0 as f64, (sum_all - sum0) / w1 as f64);
        let between = w0 as f64 * w1 as f64 * (m0 - m1).powi(2);
        if between > best * (1.0 + 1e-12) {
            best = between;
            (best_lo, best_hi) = (t, t);
        } else if between >= best * (1.0 - 1e-12) {
            best_hi = t;
        }
    }
    // Bin t splits values <= t from those above: the threshold is its upper edge.
    (best_lo + best_hi + 1) as f32 / 2.0 / 255.0
}

/// A transfer function for a T1 MRI head, from the data: Otsu's threshold `t` between air and
/// tissue; opacity 0 below `0.8 t` (air and its noise), rising to 0.5 per voxel at `1.4 t` (the
/// scalp seen as a surface, like the paper's Figure 16) and staying there; skin-coloured at the
/// threshold, paler towards bright tissue (fat, white matter). Not a CT preset: CT numbers put
/// skin and bone at fixed places that T1 intensities do not have. Returns it and a description.
#[must_use]
pub fn mri_transfer(volume: &Volume) -> (TransferFunction, String) {
    let t = otsu_threshold(volume);
    let c = |x: f32, r, g, b| ColourPoint { x: x.clamp(0.0, 1.0), rgb: [r, g, b] };
    let o = |x: f32, alpha| OpacityPoint { x: x.clamp(0.0, 1.0), alpha };
    let tf = TransferFunction {
        colour: vec![
            c(0.0, 0.0, 0.0, 0.0),
            c(t, 0.85, 0.6, 0.5),
            c((2.5 * t).min(1.0), 1.0, 0.9, 0.82),
            c(1.0, 1.0, 0.95, 0.9),
        ],
        opacity: vec![o(0.0, 0.0), o(0.8 * t, 0.0), o(1.4 * t, 0.5), o(1.0, 0.5)],
        gradient_opacity: None,
    };
    let name = format!(
        "`mri_transfer` (made here for T1 MRI, no core preset fits it): Otsu's threshold t = {t:.3} of the value \
         range; opacity 0 up to 0.8 t, rising to 0.5 per voxel at 1.4 t and constant above (the scalp as a surface); \
         skin colour at t, paler towards bright tissue"
    );
    (tf, name)
}

/// The median, over voxels whose classified opacity is above 0, of the central-difference
/// gradient magnitude in normalised value units per voxel (eq. 1's reference; see
/// [`Workload::gradient_reference`]). Interior voxels only.
#[must_use]
pub fn median_visible_gradient(volume: &Volume, tf: &TransferFunction) -> f32 {
    let (lo, hi) = volume.value_range();
    let width = (hi - lo).max(f32::MIN_POSITIVE);
    let [nx, ny, nz] = volume.dims();
    let norm = |v: f32| (v - lo) / width;
    let mut g = Vec::new();
    for k in 1..nz.saturating_sub(1) {
        for j in 1..ny.saturating_sub(1) {
            for i in 1..nx.saturating_sub(1) {
                if tf.opacity_at(norm(volume.voxel(i, j, k))) <= 0.0 {
                    continue;
                }
                let d = |a: f32, b: f32| 0.5 * (norm(a) - norm(b));
                let gx = d(volume.voxel(i + 1, j, k), volume.voxel(i - 1, j, k));
                let gy = d(volume.voxel(i, j + 1, k), volume.voxel(i, j - 1, k));
                let gz = d(volume.voxel(i, j, k + 1), volume.voxel(i, j, k - 1));
                g.push((gx * gx + gy * gy + gz * gz).sqrt());
            }
        }
    }
    if g.is_empty() {
        return 1.0;
    }
    g.sort_by(f32::total_cmp);
    g[g.len() / 2].max(1e-4)
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::VoxelData;

    #[test]
    fn otsu_splits_two_populations_between_them() {
        // Half the voxels at 20, half at 200 of 0..255: the split lies between.
        let data: Vec<u8> = (0..4096).map(|i| if i % 2 == 0 { 20 } else { 200 }).collect();
        let mut d = data;
        d[0] = 0;
        d[1] = 255;
        let v = Volume::new([16, 16, 16], [1.0; 3], VoxelData::U8(d)).unwrap();
        let t = otsu_threshold(&v);
        assert!(t > 20.0 / 255.0 && t < 200.0 / 255.0, "{t}");
        let (tf, _) = mri_transfer(&v);
        tf.validate().unwrap();
        assert_eq!(tf.opacity_at(20.0 / 255.0), 0.0, "air is transparent");
        assert!(tf.opacity_at(200.0 / 255.0) > 0.4, "tissue is visible");
    }

    #[test]
    fn the_gradient_reference_of_a_linear_ramp_is_its_slope() {
        // Values rise by 1 per voxel along x from 0 to 31: normalised slope 1/31 per voxel.
        let d: Vec<f32> = (0..32 * 8 * 8).map(|i| (i % 32) as f32).collect();
        let v = Volume::new([32, 8, 8], [1.0; 3], VoxelData::F32(d)).unwrap();
        let g = median_visible_gradient(&v, &Preset::Ramp.transfer_function());
        assert!((g - 1.0 / 31.0).abs() < 1e-5, "{g}");
    }
}
