//! Peak memory per pipeline: each scene renders in a fresh child process of this binary, which
//! reads its peak resident set (`VmHWM`) from `/proc/self/status` at the end.

use crate::machine::status_kb;
use crate::measure::orbit;
use crate::scenes;
use std::path::Path;
use std::process::Command;
use voxcast_core::{Pipeline, Preset, Reconstruction, RenderSettings, RgboPrecision, render};

/// What a child measured.
#[derive(Clone, Copy, Debug, Default)]
pub struct Peak {
    pub hwm_kb: u64,
    pub volume_bytes: u64,
    pub intermediate_bytes: u64,
    /// The volume's own caches after the renders (macrocell ranges; the prefiltered B-spline's
    /// coefficients, 4 bytes a voxel, when it rendered).
    pub cached_bytes: u64,
}

/// What a child renders: `none` (load only, the baseline), `fused`, `levoy-u8`, `levoy-f32`, and
/// `fused-bspline-prefiltered` (whose coefficient volume is kept with the volume).
pub const MODES: [&str; 5] = ["none", "fused", "levoy-u8", "levoy-f32", "fused-bspline-prefiltered"];

/// The child's side (`perf --mem-child KEY MODE SIZE STEP FRAMES`): load, render, report, exit.
///
/// # Errors
/// Bad arguments or an unloadable volume.
pub fn child(args: &[String], data: Option<&Path>) -> Result<(), String> {
    let [key, mode, size, step, frames] = args else {
        return Err("--mem-child KEY MODE SIZE STEP FRAMES".to_owned());
    };
    let size: u32 = size.parse().map_err(|e| format!("size: {e}"))?;
    let step: f32 = step.parse().map_err(|e| format!("step: {e}"))?;
    let frames: usize = frames.parse().map_err(|e| format!("frames: {e}"))?;
    let source = scenes::load(key, data)?;
    let tf = Preset::CtSkin.transfer_function();
    let settings = |pipeline, rgbo_precision| RenderSettings {
        width: size,
        height: size,
        step,
        pipeline,
        rgbo_precision,
        ..RenderSettings::default()
    };
    let s = match mode.as_str() {
        "none" => None,
        "fused" => Some(settings(Pipeline::Fused, RgboPrecision::U8)),
        "levoy-u8" => Some(settings(Pipeline::Levoy, RgboPrecision::U8)),
        "levoy-f32" => Some(settings(Pipeline::Levoy, RgboPrecision::F32)),
        "fused-bspline-prefiltered" => Some(RenderSettings {
            reconstruction: Reconstruction::CubicBSplinePrefiltered,
            ..settings(Pipeline::Fused, RgboPrecision::U8)
        }),
        other => return Err(format!("unknown mode {other}")),
    };
    let mut intermediate = 0;
    if let Some(s) = s {
        for cam in orbit(frames) {
            let frame = render(&source.volume, &tf, &cam, &s).map_err(|e| e.to_string())?;
            intermediate = frame.stats.intermediate_bytes;
        }
    }
    let hwm = status_kb("VmHWM").ok_or("no VmHWM in /proc/self/status")?;
    println!(
        "{}",
        serde_json::json!({
            "hwm_kb": hwm,
            "volume_bytes": source.volume.byte_size(),
            "intermediate_bytes": intermediate,
            "cached_bytes": source.volume.cached_bytes(),
        })
    );
    Ok(())
}

/// Runs one child and parses its report.
///
/// # Errors
/// The child failed or printed something else.
pub fn measure(
    key: &str,
    mode: &str,
    size: u32,
    step: f32,
    frames: usize,
    data: Option<&Path>,
) -> Result<Peak, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut cmd = Command::new(exe);
    cmd.args(["--mem-child", key, mode, &size.to_string(), &step.to_string(), &frames.to_string()]);
    match data {
        Some(d) => cmd.arg("--data").arg(d),
        None => cmd.arg("--no-data"),
    };
    let out = cmd.output().map_err(|e| e.to_string())?;
    if !out.status.success() {
        return Err(format!("child {key} {mode}: {}", String::from_utf8_lossy(&out.stderr).trim()));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = text
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .ok_or_else(|| format!("child {key} {mode} printed no report: {text}"))?;
    let field = |f: &str| v[f].as_u64().ok_or_else(|| format!("child report lacks {f}"));
    Ok(Peak {
        hwm_kb: field("hwm_kb")?,
        volume_bytes: field("volume_bytes")?,
        intermediate_bytes: field("intermediate_bytes")?,
        cached_bytes: field("cached_bytes")?,
    })
}
