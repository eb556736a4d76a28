//! The refinement-passes part of the accuracy study alone (docs/accuracy.md, "Refinement passes
//! against a smaller step"): `cargo run --release -p voxcast-accuracy --bin passes [-- --quick]`.
//! Prints the tables with the commit and load to paste into the report.

use std::process::ExitCode;
use std::sync::Arc;
use voxcast_accuracy::scenes::{Scene, scan_camera};
use voxcast_accuracy::{load_volume, measure, passes, report, shared_data};
use voxcast_core::{Preset, Reconstruction};

fn main() -> ExitCode {
    let quick = std::env::args().any(|a| a == "--quick");
    let (size, repeats, reference_step) = if quick { ((48, 48), 1, 0.2) } else { ((128, 128), 3, 0.02) };
    let started = std::time::Instant::now();
    println!("commit {}, load at start {}", report::commit(), report::load());
    let sphere = Scene::sphere();
    let reference = measure::reference(&sphere, 0, size.0, size.1, reference_step);
    match passes::measure(&sphere, &reference, false, size, repeats) {
        Ok(rows) => println!(
            "\n### {} ({}x{}, reference step {reference_step})\n\n{}",
            sphere.title,
            size.0,
            size.1,
            passes::table(&rows)
        ),
        Err(e) => {
            eprintln!("passes: {e}");
            return ExitCode::FAILURE;
        }
    }
    match shared_data() {
        None => eprintln!("passes: SKIPPED the CT head: ../shared/data not found"),
        Some(dir) => {
            let ct = match load_volume(&dir.join("ct-head/CThead.nhdr")) {
                Ok(v) => Arc::new(v),
                Err(e) => {
                    eprintln!("passes: the CT head: {e}");
                    return ExitCode::FAILURE;
                }
            };
            let scene = Scene::scan(
                "CT head (reduced by 2), ct-skin-bone",
                "scan-ct",
                ct,
                Preset::CtSkinBone.transfer_function(),
                scan_camera(true),
                1,
                Reconstruction::CubicBSplinePrefiltered,
            );
            let (w, h) = if quick { (48, 48) } else { (112, 112) };
            let step = if quick { 0.25 } else { 0.05 };
            let reference = measure::reference(&scene, 0, w, h, step);
            match passes::measure(&scene, &reference, true, (w, h), repeats) {
                Ok(rows) => println!(
                    "\n### {} ({w}x{h}, reference: full resolution, bspline-prefiltered, step {step})\n\n{}",
                    scene.title,
                    passes::table(&rows)
                ),
                Err(e) => {
                    eprintln!("passes: {e}");
                    return ExitCode::FAILURE;
                }
            }
        }
    }
    println!("elapsed {:.1} s, load at end {}", started.elapsed().as_secs_f64(), report::load());
    ExitCode::SUCCESS
}
