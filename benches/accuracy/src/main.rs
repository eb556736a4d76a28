//! `accuracy [--quick] [--out DIR]`: runs the accuracy study and writes `DIR/accuracy.md` and
//! `DIR/accuracy/*.svg|png` (default `DIR` = `docs`).

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut quick = false;
    let mut out = PathBuf::from("docs");
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--quick" => quick = true,
            "--out" => match args.next() {
                Some(dir) => out = dir.into(),
                None => {
                    eprintln!("--out needs a directory");
                    return ExitCode::from(2);
                }
            },
            "-h" | "--help" => {
                println!(
                    "usage: accuracy [--quick] [--out DIR]\n  writes DIR/accuracy.md and DIR/accuracy/ (default DIR: docs)"
                );
                return ExitCode::SUCCESS;
            }
            other => {
                eprintln!("unknown argument {other:?}; usage: accuracy [--quick] [--out DIR]");
                return ExitCode::from(2);
            }
        }
    }
    let mut options = if quick { voxcast_accuracy::Options::quick(out) } else { voxcast_accuracy::Options::full(out) };
    options.progress = true;
    match voxcast_accuracy::run(&options) {
        Ok(report) => {
            let c = &report.conclusions;
            println!("most accurate: {}\nfastest within 1 dB: {}", c.most_accurate, c.fastest_within_1db);
            for line in &c.eq6_claim {
                println!("eq. 6 {line}");
            }
            for f in &report.files {
                println!("wrote {}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("accuracy: {e}");
            ExitCode::FAILURE
        }
    }
}
