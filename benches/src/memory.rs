//! Memory: bytes of the RGBO volume against none for the fused pipeline, and the peak resident
//! memory of each pipeline's frame, each measured in its own child process (so the peaks are
//! separate) running this same binary with `--rss-child`. The child resets its peak after loading
//! the volume, so the peak it reports is the frame's, not that of decompressing the file.

use crate::config::{Run, Threads};
use crate::workload::{CUBE_DIMS, Workload};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::process::Command;
use voxcast_core::{Pipeline, Prepared, system_clock};

/// What a child process renders.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChildRole {
    /// Loads the volume and prepares the frame, renders nothing: the baseline.
    Baseline,
    Render(#[serde(with = "pipeline_name")] Pipeline),
}

mod pipeline_name {
    use serde::{Deserialize, Deserializer, Serializer};
    use voxcast_core::Pipeline;
    pub fn serialize<S: Serializer>(p: &Pipeline, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(p.name())
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Pipeline, D::Error> {
        let name = String::deserialize(d)?;
        Pipeline::from_name(&name).ok_or_else(|| serde::de::Error::custom(format!("unknown pipeline {name}")))
    }
}

impl ChildRole {
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Render(p) => p.name(),
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        if name == "baseline" { Some(Self::Baseline) } else { Pipeline::from_name(name).map(Self::Render) }
    }
}

/// Which volume a child renders.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChildVolume {
    /// The 128x128x60 head of the workload.
    Head,
    /// The same head at 256^3 (the paper's memory example).
    Cube,
}

impl ChildVolume {
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Head => "head",
            Self::Cube => "cube",
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Head, Self::Cube].into_iter().find(|v| v.name() == name)
    }
}

/// A child's frame: what it rendered and its peak.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChildReport {
    pub role: ChildRole,
    pub volume: ChildVolume,
    pub dims: [usize; 3],
    pub width: u32,
    pub height: u32,
    pub step: f32,
    pub volume_bytes: u64,
    /// The RGBO volume (0 for the fused pipeline and the baseline).
    pub intermediate_bytes: u64,
    pub image_bytes: u64,
    /// T1 of this frame, seconds (Levoy only).
    pub t1_s: f64,
    /// Peak resident set (`VmHWM`, KiB) of loading the volume and preparing the frame.
    pub load_peak_kib: Option<u64>,
    /// Resident set just before the frame (KiB): the peak is reset to this (`clear_refs`).
    pub before_kib: Option<u64>,
    /// Peak resident set during the frame (KiB); `None` where `/proc` is missing.
    pub peak_kib: Option<u64>,
}

impl ChildReport {
    /// What the frame itself added to the resident set at its peak, KiB.
    #[must_use]
    pub fn frame_peak_kib(&self) -> Option<i64> {
        Some(self.peak_kib? as i64 - self.before_kib? as i64)
    }
}

/// A field of `/proc/self/status` in KiB (`VmHWM`, `VmRSS`; Linux).
#[must_use]
pub fn status_kib(field: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.strip_prefix(field).is_some_and(|r| r.starts_with(':')))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// `VmHWM` of this process in KiB (Linux).
#[must_use]
pub fn peak_rss_kib() -> Option<u64> {
    status_kib("VmHWM")
}

/// Resets this process's peak resident set to its current one (Linux 4.0+: `5` into
/// `/proc/self/clear_refs`). Returns whether it worked.
pub fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The child's side: renders one single-threaded frame and reports (the caller prints it).
pub fn run_child(
    workload: &Workload,
    role: ChildRole,
    which: ChildVolume,
    (width, height): (u32, u32),
    step: f32,
) -> anyhow::Result<ChildReport> {
    let cube;
    let volume = match which {
        ChildVolume::Head => &workload.volume,
        ChildVolume::Cube => {
            cube = workload.at_dims(CUBE_DIMS);
            &cube
        }
    };
    let pipeline = match role {
        ChildRole::Render(p) => p,
        ChildRole::Baseline => Pipeline::Fused,
    };
    // The paper's run: its memory argument is about its pipelines.
    let s = Run::Paper.settings(pipeline, Threads::Single, step, width, height);
    let tf = workload.transfer_for(Run::Paper);
    let prepared = Prepared::new(volume, &tf, &workload.camera, &s)?;
    // Separate the frame's peak from the transients of loading (decompression, resampling).
    let load_peak_kib = peak_rss_kib();
    let before_kib = if reset_peak_rss() { status_kib("VmRSS") } else { None };
    let (intermediate_bytes, image_bytes, t1_s) = match role {
        ChildRole::Baseline => (0, 0, 0.0),
        ChildRole::Render(_) => {
            let frame = prepared.render(None, system_clock)?;
            (frame.stats.intermediate_bytes, frame.image.rgba.len() as u64, frame.stats.rgbo_build_seconds)
        }
    };
    Ok(ChildReport {
        role,
        volume: which,
        dims: volume.dims(),
        width,
        height,
        step,
        volume_bytes: volume.byte_size() as u64,
        intermediate_bytes,
        image_bytes,
        t1_s,
        load_peak_kib,
        before_kib,
        peak_kib: before_kib.and(peak_rss_kib()),
    })
}

/// The parent's side: runs `exe` as a child with the given role and reads its report. `common`
/// carries the volume choice and data folder, so the child renders the same head.
pub fn spawn_child(
    exe: &Path,
    common: &[String],
    role: ChildRole,
    which: ChildVolume,
    (width, height): (u32, u32),
    step: f32,
) -> anyhow::Result<ChildReport> {
    let out = Command::new(exe)
        .args(common)
        .args(["--rss-child", role.name(), "--rss-volume", which.name()])
        .args(["--rss-size", &format!("{width}x{height}"), "--rss-step", &step.to_string()])
        .output()?;
    if !out.status.success() {
        anyhow::bail!(
            "child `{} {}` failed ({}): {}",
            role.name(),
            which.name(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let stdout = String::from_utf8(out.stdout)?;
    let line = stdout.lines().last().ok_or_else(|| anyhow::anyhow!("child printed nothing"))?;
    Ok(serde_json::from_str(line)?)
}

/// Memory of both pipelines on one volume: the baseline and each pipeline's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MemoryRow {
    pub baseline: ChildReport,
    pub levoy: ChildReport,
    pub fused: ChildReport,
}

/// Runs the three children for one volume.
pub fn measure_memory(
    exe: &Path,
    common: &[String],
    which: ChildVolume,
    size: (u32, u32),
    step: f32,
) -> anyhow::Result<MemoryRow> {
    let run = |role| spawn_child(exe, common, role, which, size, step);
    Ok(MemoryRow {
        baseline: run(ChildRole::Baseline)?,
        levoy: run(ChildRole::Render(Pipeline::Levoy))?,
        fused: run(ChildRole::Render(Pipeline::Fused))?,
    })
}
