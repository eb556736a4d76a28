//! `accuracy [--quick] [--out DIR]`: runs the accuracy study and writes `DIR/accuracy.md` and
//! `DIR/accuracy/*.svg|png` (default `DIR` = `docs`).
//!
//! `accuracy --volume FILE [--preset P | --tf BODY.json] [--up AXIS] [--quick] [--out DIR]`: the
//! real-scan study on any file the formats crate reads (the file reduced by 2 against its full
//! resolution): every method's Pareto front and auto's pick, in `DIR/accuracy-volume.md`.

use std::path::PathBuf;
use std::process::ExitCode;
use voxcast_core::{OrbitCamera, Preset, TransferFunction, UpAxis};

const USAGE: &str = "usage: accuracy [--quick] [--out DIR]\n       accuracy --volume FILE [--preset NAME | --tf BODY.json] [--up AXIS] [--quick] [--out DIR]\n  writes DIR/accuracy.md and DIR/accuracy/ (default DIR: docs), or DIR/accuracy-volume.md with --volume";

fn transfer_from_json(path: &str) -> Result<TransferFunction, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
    // A render request body carries it under `transfer_function`; a bare one is accepted too.
    let tf = value.get("transfer_function").cloned().unwrap_or(value);
    let tf: TransferFunction = serde_json::from_value(tf).map_err(|e| format!("{path}: transfer function: {e}"))?;
    tf.validate().map_err(|e| format!("{path}: {e}"))?;
    Ok(tf)
}

fn main() -> ExitCode {
    let start = std::time::Instant::now();
    let (mut quick, mut out, mut volume, mut tf, mut up) = (false, PathBuf::from("docs"), None, None, None);
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = |name: &str| args.next().ok_or_else(|| format!("{name} needs a value"));
        let result: Result<(), String> = match arg.as_str() {
            "--quick" => {
                quick = true;
                Ok(())
            }
            "--out" => value("--out").map(|d| out = d.into()),
            "--volume" => value("--volume").map(|f| volume = Some(PathBuf::from(f))),
            "--preset" => value("--preset").and_then(|p| {
                Preset::from_name(&p).map(|p| tf = Some(p.transfer_function())).ok_or_else(|| {
                    format!("unknown preset {p:?}; one of: {}", TransferFunction::PRESETS.map(Preset::name).join(", "))
                })
            }),
            "--tf" => value("--tf").and_then(|f| transfer_from_json(&f).map(|t| tf = Some(t))),
            "--up" => value("--up").and_then(|a| {
                UpAxis::from_name(&a)
                    .map(|a| up = Some(a))
                    .ok_or_else(|| format!("unknown axis {a:?}: x, -x, y, -y, z or -z"))
            }),
            "-h" | "--help" => {
                println!("{USAGE}");
                return ExitCode::SUCCESS;
            }
            other => Err(format!("unknown argument {other:?}")),
        };
        if let Err(e) = result {
            eprintln!("accuracy: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    }
    let full = voxcast_accuracy::Options::full(out.clone());
    let quick_options = voxcast_accuracy::Options::quick(out.clone());
    if let Some(path) = volume {
        let sweep = if quick { quick_options.scans } else { full.scans };
        let frames = if quick { quick_options.frames } else { full.frames };
        let tf = tf.unwrap_or_else(|| Preset::CtSkin.transfer_function());
        let camera = OrbitCamera { up: up.unwrap_or_default(), ..voxcast_accuracy::scenes::scan_camera(false) };
        return match voxcast_accuracy::run_volume(&path, tf, camera, &sweep, frames, &out) {
            Ok(r) => {
                println!("{}", r.text);
                println!("wrote {}", out.join("accuracy-volume.md").display());
                println!("elapsed: {:.1} s", start.elapsed().as_secs_f64());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("accuracy: {e}");
                ExitCode::FAILURE
            }
        };
    }
    if tf.is_some() || up.is_some() {
        eprintln!("accuracy: --preset, --tf and --up apply only with --volume\n{USAGE}");
        return ExitCode::from(2);
    }
    let mut options = if quick { quick_options } else { full };
    options.progress = true;
    match voxcast_accuracy::run(&options) {
        Ok(report) => {
            let c = &report.conclusions;
            println!("most accurate: {}\nfastest within 1 dB: {}", c.most_accurate, c.fastest_within_1db);
            for f in &report.files {
                println!("wrote {}", f.display());
            }
            println!(
                "elapsed: {:.1} s (load average {})",
                start.elapsed().as_secs_f64(),
                voxcast_accuracy::report::load()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("accuracy: {e}");
            ExitCode::FAILURE
        }
    }
}
