//! `accuracy [--quick] [--out DIR]`: runs the accuracy study and writes `DIR/accuracy.md` and
//! `DIR/accuracy/*.svg|png` (default `DIR` = `docs`). It scores `quality::MODEL` as shipped.
//!
//! `accuracy --volume FILE [--preset P | --tf BODY.json] [--up AXIS] [--quick] [--out DIR]`: the
//! real-scan study on any file the formats crate reads (the file reduced by 2 against its full
//! resolution): every method's Pareto front and auto's pick, in `DIR/accuracy-volume.md`.
//!
//! `accuracy --oracle FILE|DICOM-DIR [--preset P | --tf BODY.json] [--up AXIS] [--views N]
//! [--size PX] [--budgets 25,30,35] [--frames N] [--json]`: `quality = auto` against the
//! brute-force oracle on one volume ([`voxcast_accuracy::oracle`]), printed as markdown or JSON.
//!
//! `accuracy --refit [--no-score] [--out DIR]`: fits the model on the analytic scenes, writes
//! `core/src/quality_fit.rs` and `docs/accuracy/fit.json`, then runs the study again through
//! cargo (so that it scores the constants just written) unless `--no-score`.

use std::path::PathBuf;
use std::process::ExitCode;
use voxcast_accuracy::oracle;
use voxcast_core::presets::NamedPreset;
use voxcast_core::{OrbitCamera, Preset, TransferFunction, UpAxis};

const USAGE: &str = "usage: accuracy [--quick] [--out DIR]
       accuracy --volume FILE [--preset NAME | --tf BODY.json] [--up AXIS] [--quick] [--out DIR]
       accuracy --oracle FILE|DICOM-DIR [--preset NAME | --tf BODY.json] [--up AXIS] [--views N] [--size PX]
                [--budgets 25,30,35] [--frames N] [--json]
       accuracy --refit [--no-score] [--out DIR]
  writes DIR/accuracy.md and DIR/accuracy/ (default DIR: docs), or DIR/accuracy-volume.md with --volume;
  --oracle prints its tables; --refit writes core/src/quality_fit.rs and docs/accuracy/fit.json";

fn transfer_from_json(path: &str) -> Result<TransferFunction, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
    // A render request body carries it under `transfer_function`; a bare one is accepted too.
    let tf = value.get("transfer_function").cloned().unwrap_or(value);
    let tf: TransferFunction = serde_json::from_value(tf).map_err(|e| format!("{path}: transfer function: {e}"))?;
    tf.validate().map_err(|e| format!("{path}: {e}"))?;
    Ok(tf)
}

/// Everything the command line gives.
#[derive(Default)]
struct Args {
    quick: bool,
    out: Option<PathBuf>,
    volume: Option<PathBuf>,
    oracle: Vec<PathBuf>,
    refit: bool,
    no_score: bool,
    preset: Option<String>,
    tf: Option<(String, TransferFunction)>,
    up: Option<UpAxis>,
    views: Option<usize>,
    size: Option<u32>,
    budgets: Option<Vec<f32>>,
    frames: Option<usize>,
    /// `--probe PIXELS:REFERENCE_STEP:MARGIN_DB[:STEPS_PER_OCTAVE[:Z]]`, repeatable: ways of
    /// probing compared.
    probes: Vec<voxcast_core::quality_probe::ProbeConfig>,
    json: bool,
}

/// `PIXELS:REFERENCE_STEP:MARGIN_DB[:STEPS_PER_OCTAVE[:Z]]` (candidate steps a halving, 1 when
/// left out; standard errors of the probe's MSE added, 0 when left out).
fn probe_config(text: &str) -> Result<voxcast_core::quality_probe::ProbeConfig, String> {
    let parts: Vec<&str> = text.split(':').collect();
    let (px, step, margin, per_octave, z) = match parts[..] {
        [px, step, margin] => (px, step, margin, "1", "0"),
        [px, step, margin, k] => (px, step, margin, k, "0"),
        [px, step, margin, k, z] => (px, step, margin, k, z),
        _ => {
            return Err(format!(
                "--probe {text:?}: PIXELS:REFERENCE_STEP:MARGIN_DB[:STEPS_PER_OCTAVE[:Z]], e.g. 32:0.0625:0.25 or 48:0.125:0.5:2:1"
            ));
        }
    };
    let config = voxcast_core::quality_probe::ProbeConfig {
        pixels: number("--probe pixels", px)?,
        reference_step: number("--probe reference step", step)?,
        margin_db: number("--probe margin", margin)?,
        steps_per_octave: number("--probe steps per octave", per_octave)?,
        confidence_z: number("--probe z", z)?,
    };
    if !(1..=voxcast_core::quality_probe::MOST_STEPS_PER_OCTAVE).contains(&config.steps_per_octave) {
        return Err(format!(
            "--probe {text:?}: steps per octave {} is not in 1..={}",
            config.steps_per_octave,
            voxcast_core::quality_probe::MOST_STEPS_PER_OCTAVE
        ));
    }
    Ok(config)
}

fn number<T: std::str::FromStr>(name: &str, text: &str) -> Result<T, String> {
    text.parse().map_err(|_| format!("{name}: {text:?} is not a valid number"))
}

fn parse(mut args: impl Iterator<Item = String>) -> Result<Option<Args>, String> {
    let mut a = Args::default();
    while let Some(arg) = args.next() {
        let mut value = |name: &str| args.next().ok_or_else(|| format!("{name} needs a value"));
        match arg.as_str() {
            "--quick" => a.quick = true,
            "--json" => a.json = true,
            "--refit" => a.refit = true,
            "--no-score" => a.no_score = true,
            "--out" => a.out = Some(value("--out")?.into()),
            "--volume" => a.volume = Some(value("--volume")?.into()),
            "--oracle" => a.oracle.push(value("--oracle")?.into()),
            "--preset" => a.preset = Some(value("--preset")?),
            "--tf" => {
                let f = value("--tf")?;
                a.tf = Some((f.clone(), transfer_from_json(&f)?));
            }
            "--up" => {
                let v = value("--up")?;
                a.up = Some(UpAxis::from_name(&v).ok_or_else(|| format!("unknown axis {v:?}: x, -x, y, -y, z or -z"))?);
            }
            "--views" => a.views = Some(number("--views", &value("--views")?)?),
            "--size" => a.size = Some(number("--size", &value("--size")?)?),
            "--frames" => a.frames = Some(number("--frames", &value("--frames")?)?),
            "--probe" => a.probes.push(probe_config(&value("--probe")?)?),
            "--budgets" => {
                let list = value("--budgets")?;
                a.budgets = Some(list.split(',').map(|b| number("--budgets", b.trim())).collect::<Result<_, _>>()?);
            }
            "-h" | "--help" => return Ok(None),
            other => return Err(format!("unknown argument {other:?}")),
        }
    }
    let modes = [a.volume.is_some(), !a.oracle.is_empty(), a.refit].iter().filter(|&&m| m).count();
    if modes > 1 {
        return Err("--volume, --oracle and --refit are separate commands".into());
    }
    if a.preset.is_some() && a.tf.is_some() {
        return Err("give --preset or --tf, not both".into());
    }
    if a.volume.is_none() && a.oracle.is_empty() && (a.preset.is_some() || a.tf.is_some() || a.up.is_some()) {
        return Err("--preset, --tf and --up apply only with --volume or --oracle".into());
    }
    let oracle_only = a.views.is_some()
        || a.size.is_some()
        || a.budgets.is_some()
        || a.frames.is_some()
        || !a.probes.is_empty()
        || a.json;
    if a.oracle.is_empty() && oracle_only {
        return Err("--views, --size, --budgets, --frames, --probe and --json apply only with --oracle".into());
    }
    if !a.oracle.is_empty() && (a.quick || a.out.is_some()) {
        return Err("--oracle prints its report: --quick and --out do not apply".into());
    }
    if a.refit && a.quick {
        return Err("--refit fits the full analytic sweep (a quick fit is not one to ship)".into());
    }
    if a.no_score && !a.refit {
        return Err("--no-score applies only with --refit".into());
    }
    Ok(Some(a))
}

fn main() -> ExitCode {
    let args = match parse(std::env::args().skip(1)) {
        Ok(Some(a)) => a,
        Ok(None) => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("accuracy: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let result = if !args.oracle.is_empty() {
        run_oracles(&args)
    } else if args.refit {
        run_refit(&args)
    } else {
        run_study(&args)
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("accuracy: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Every `--oracle` volume's report, then (with more than one) the summary over all of them.
fn run_oracles(args: &Args) -> Result<(), String> {
    let mut reports = Vec::new();
    for path in &args.oracle {
        let report = run_oracle(path, args)?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&report.json()).expect("JSON of plain values"));
        } else {
            println!("{}", report.markdown());
        }
        reports.push(report);
    }
    if reports.len() > 1 && !args.json {
        println!("{}", oracle::summary(&reports));
    }
    Ok(())
}

fn run_oracle(path: &std::path::Path, args: &Args) -> Result<oracle::Oracle, String> {
    let loaded = voxcast_accuracy::load_file(path).map_err(|e| e.to_string())?;
    let volume = loaded.volume;
    // As the service: a named preset placed for the volume, else the volume's default preset.
    let histogram = voxcast_core::histogram::Histogram::of(&volume);
    let defaults = voxcast_core::defaults::VolumeDefaults::decide(&volume, &histogram, loaded.modality);
    let (tf, tf_name) = match (&args.tf, &args.preset) {
        (Some((file, tf)), _) => (tf.clone(), format!("from {file}")),
        (None, name) => {
            let preset = match name {
                Some(n) => NamedPreset::from_name(n).ok_or_else(|| {
                    let all: Vec<&str> = NamedPreset::ALL.iter().map(|p| p.name()).collect();
                    format!("unknown preset {n:?}; one of: {}", all.join(", "))
                })?,
                None => defaults.preset,
            };
            let tf = preset.transfer_function(&histogram, defaults.hounsfield).map_err(|e| e.to_string())?;
            (tf, format!("preset `{}`{}", preset.name(), if name.is_none() { " (the volume's default)" } else { "" }))
        }
    };
    let base = oracle::Config::default();
    let config = oracle::Config {
        size: args.size.unwrap_or(base.size),
        views: args.views.unwrap_or(base.views),
        budgets: args.budgets.clone().unwrap_or(base.budgets),
        frames: args.frames.unwrap_or(base.frames),
        probes: if args.probes.is_empty() { base.probes.clone() } else { args.probes.clone() },
        camera: OrbitCamera { up: args.up.unwrap_or_default(), ..base.camera },
        ..base
    };
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("volume");
    oracle::run(&volume, &tf, name, &tf_name, &config).map_err(|e| e.to_string())
}

fn run_refit(args: &Args) -> Result<(), String> {
    use voxcast_accuracy::shipped;
    let start = std::time::Instant::now();
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("docs"));
    let shipped_before = voxcast_core::quality::MODEL;
    let record = voxcast_accuracy::refit(&voxcast_accuracy::Options::full(out.clone())).map_err(|e| e.to_string())?;
    for f in record.write(&shipped::repo_root()).map_err(|e| e.to_string())? {
        println!("wrote {}", f.display());
    }
    println!("{}", refit_changes(&shipped_before, &record));
    println!("fit: {:.1} s (load average {})", start.elapsed().as_secs_f64(), voxcast_accuracy::report::load());
    if args.no_score {
        return Ok(());
    }
    // The study scores what the core compiles: run it again, rebuilt with the constants just written.
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = std::process::Command::new(cargo)
        .current_dir(shipped::repo_root())
        .args(["run", "--release", "-p", "voxcast-accuracy", "--bin", "accuracy", "--", "--out"])
        .arg(if out.is_absolute() { out.clone() } else { std::env::current_dir().unwrap_or_default().join(&out) })
        .status()
        .map_err(|e| format!("could not run the study again: {e}"))?;
    if status.success() { Ok(()) } else { Err(format!("the study's run after the refit failed ({status})")) }
}

/// Each term of the shipped model beside the refit's (a line each that changed).
fn refit_changes(before: &voxcast_core::quality::Model, after: &voxcast_accuracy::shipped::FitRecord) -> String {
    let m = &after.model;
    let mut lines = vec![format!("ln b {:.4} -> {:.4}, q {:.4} -> {:.4}", before.ln_b, m.ln_b, before.q, m.q)];
    for a in m.methods.iter() {
        let b = before.methods.iter().find(|b| b.reconstruction == a.reconstruction);
        let was =
            |f: fn(&voxcast_core::quality::MethodModel) -> f64| b.map_or("new".into(), |b| format!("{:.5}", f(b)));
        lines.push(format!(
            "{}: shading {} -> {:.5}, position {} -> {:.5}, margin {} -> {:.2} dB, cost {} -> {:.2}",
            a.reconstruction.name(),
            was(|c| c.shading),
            a.shading,
            was(|c| c.position),
            a.position,
            was(|c| c.margin_db),
            a.margin_db,
            was(|c| c.cost),
            a.cost
        ));
    }
    lines.join("\n")
}

fn run_study(args: &Args) -> Result<(), String> {
    let start = std::time::Instant::now();
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("docs"));
    let full = voxcast_accuracy::Options::full(out.clone());
    let quick_options = voxcast_accuracy::Options::quick(out.clone());
    if let Some(path) = &args.volume {
        let sweep = if args.quick { quick_options.scans } else { full.scans };
        let frames = if args.quick { quick_options.frames } else { full.frames };
        let tf = match (&args.tf, &args.preset) {
            (Some((_, tf)), _) => tf.clone(),
            (None, Some(p)) => Preset::from_name(p).map(Preset::transfer_function).ok_or_else(|| {
                format!("unknown preset {p:?}; one of: {}", TransferFunction::PRESETS.map(Preset::name).join(", "))
            })?,
            (None, None) => Preset::CtSkin.transfer_function(),
        };
        let camera = OrbitCamera { up: args.up.unwrap_or_default(), ..voxcast_accuracy::scenes::scan_camera(false) };
        let r = voxcast_accuracy::run_volume(path, tf, camera, &sweep, frames, &out).map_err(|e| e.to_string())?;
        println!("{}", r.text);
        println!("wrote {}", out.join("accuracy-volume.md").display());
        println!("elapsed: {:.1} s", start.elapsed().as_secs_f64());
        return Ok(());
    }
    let mut options = if args.quick { quick_options } else { full };
    options.progress = true;
    let report = voxcast_accuracy::run(&options).map_err(|e| e.to_string())?;
    let c = &report.conclusions;
    println!("most accurate: {}\nfastest within 1 dB: {}", c.most_accurate, c.fastest_within_1db);
    for f in &report.files {
        println!("wrote {}", f.display());
    }
    println!("elapsed: {:.1} s (load average {})", start.elapsed().as_secs_f64(), voxcast_accuracy::report::load());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse;

    fn args(line: &str) -> Result<Option<super::Args>, String> {
        parse(line.split_whitespace().map(str::to_owned))
    }

    #[test]
    fn the_oracles_options_are_read_and_misplaced_ones_refused() {
        let a =
            args("--oracle v.nrrd --views 2 --size 128 --budgets 25,30.5 --frames 4 --json --up -z").unwrap().unwrap();
        assert_eq!(a.oracle, [std::path::PathBuf::from("v.nrrd")]);
        assert_eq!((a.views, a.size, a.frames, a.json), (Some(2), Some(128), Some(4), true));
        assert_eq!(a.budgets, Some(vec![25.0, 30.5]));
        for (line, says) in [
            ("--views 2", "only with --oracle"),
            ("--oracle v --quick", "do not apply"),
            ("--oracle v --volume w", "separate commands"),
            ("--oracle v --budgets 25,x", "not a valid number"),
            ("--refit --quick", "quick fit"),
            ("--no-score", "only with --refit"),
            ("--preset ct-skin", "only with --volume or --oracle"),
        ] {
            let e = args(line).err().unwrap_or_else(|| panic!("{line:?} was accepted"));
            assert!(e.contains(says), "{line:?}: {e}");
        }
        assert!(args("--help").unwrap().is_none());
        assert!(args("--refit --no-score --out x").unwrap().is_some_and(|a| a.refit && a.no_score));
    }
}
