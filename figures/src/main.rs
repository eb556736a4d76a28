//! `figures`: the studies' figures into the documents.
//!
//! ```text
//! cargo run -p voxcast-figures                     # every committed report -> docs/figures/*.json -> the sections
//! cargo run -p voxcast-figures -- perf accuracy    # those studies' reports only, then every section
//! cargo run -p voxcast-figures -- --check          # exit 1 naming each figures file or section that differs
//! cargo run -p voxcast-figures -- --print STUDY FILE   # the figures of any report of STUDY (JSON), nothing written
//! ```

use std::path::Path;
use std::process::ExitCode;
use voxcast_figures::{Study, check, refresh, repo_root};

const USAGE: &str = "usage: figures [STUDY...] | --check | --print STUDY FILE\n  studies: reproduction accuracy perf reliability scale oracle";

fn study(name: &str) -> Result<Study, String> {
    Study::from_name(name).ok_or_else(|| format!("unknown study {name:?}\n{USAGE}"))
}

fn run(args: &[String]) -> Result<(), String> {
    let root = repo_root();
    match args.first().map(String::as_str) {
        Some("--check") => {
            let problems = check(&root);
            if problems.is_empty() {
                println!("every figures file agrees with its report and every generated section with its figures");
                return Ok(());
            }
            for p in &problems {
                eprintln!("{p}");
            }
            Err(format!("{} difference(s)", problems.len()))
        }
        Some("--print") => {
            let [_, name, file] = args else { return Err(USAGE.to_owned()) };
            let text = std::fs::read_to_string(Path::new(file)).map_err(|e| format!("{file}: {e}"))?;
            let figures = study(name)?.extract(&text).map_err(|e| format!("{file}: {e}"))?;
            print!("{}", figures.to_json());
            Ok(())
        }
        Some("-h" | "--help") => {
            println!("{USAGE}");
            Ok(())
        }
        _ => {
            let studies: Vec<Study> = if args.is_empty() {
                Study::ALL.to_vec()
            } else {
                args.iter().map(|a| study(a)).collect::<Result<_, _>>()?
            };
            let changed = refresh(&root, &studies).map_err(|e| e.to_string())?;
            if changed.is_empty() {
                println!("figures: nothing changed");
            }
            for c in changed {
                println!("figures: wrote {}", c.display());
            }
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("figures: {e}");
            ExitCode::FAILURE
        }
    }
}
