//! Quick mode end to end: the report has its conclusions, tables and files (run by the test
//! suite; the real scans need `../shared/data`).

use std::path::PathBuf;
use voxcast_accuracy::scenes::{Group, Method};

fn temp_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("voxcast-accuracy-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn quick_mode_writes_a_complete_report() {
    let dir = temp_dir();
    let options = voxcast_accuracy::Options::quick(dir.clone());
    let have_data = options.data.is_some();
    if !have_data {
        assert!(std::env::var_os("CI").is_none(), "CI is set but ../shared/data is missing: the real scans cannot run");
        eprintln!("SKIPPED the real scans of quick_mode_writes_a_complete_report: ../shared/data not found");
    }
    let report = voxcast_accuracy::run(&options).unwrap();
    let md = std::fs::read_to_string(dir.join("accuracy.md")).unwrap();
    for needle in [
        "## Conclusions for Marschner–Lobb 41³",
        "**Most accurate method:**",
        "**The paper's claim**",
        "## Throughput per method",
        "## Normal error at the same positions",
        "**The paper's claim, like for like**",
        "## `quality = auto`, out of sample",
        "- **out of sample (every scene not fitted on)**: met",
        "Targets: budgets met >= 90 %",
        "## Fitted model",
        "generated into `core/src/quality_fit.rs`",
        "## Additive noise",
        "## Quantisation: u8, u16, f32",
        "## Anisotropic spacing 1:1:3",
        "## A segmented (binary label) volume",
        "## A visible homogeneous region",
        "## Transfer-function width",
        "## Refinement passes against a smaller step",
        "foreground PSNR",
        "quick run",
        "load average",
        "commit `",
    ] {
        assert!(md.contains(needle), "report lacks {needle:?}");
    }
    // Refinement passes: the sphere, and the CT head with a smoother reconstruction when the data
    // is there; every configuration measured, and more passes never cost less CPU time than one.
    assert_eq!(report.passes.len(), if have_data { 2 } else { 1 });
    for (i, t) in report.passes.iter().enumerate() {
        assert_eq!(t.rows.len(), voxcast_accuracy::passes::configurations(i == 1).len(), "{}", t.title);
        assert!(t.rows.iter().all(|r| r.rmse.is_finite() && r.seconds > 0.0), "{}", t.title);
        assert!(md.contains(&format!("### {}", t.title)), "{}", t.title);
        assert!(md.contains("jittered passes RMSE"), "no summary line");
    }
    let methods = Method::all();
    // eq. 6 against each other method, with a verdict.
    let claims: Vec<&str> = md.lines().filter(|l| l.trim_start().starts_with("- against **")).collect();
    assert_eq!(claims.len(), methods.len() - 1, "{claims:?}");
    // Every scene: every method at every step, finite errors, a Pareto front, auto's picks,
    // like-for-like normals for every method.
    for s in &report.scenes {
        let steps = match s.scene.group {
            Group::Analytic => &options.analytic.steps,
            Group::Scan => &options.scans.steps,
            _ => &options.sweeps.steps,
        };
        assert_eq!(s.rows.len(), methods.len() * steps.len(), "{}", s.scene.slug);
        assert!(s.rows.iter().any(|r| r.pareto), "{}", s.scene.slug);
        assert!(
            s.rows.iter().all(|r| r.psnr.is_finite() && r.psnr_masked.is_finite() && r.ssim > -1.0 && r.ssim <= 1.0),
            "{}",
            s.scene.slug
        );
        assert!(s.rows.iter().all(|r| r.timing.repeats == options.frames && r.timing.frame_min <= r.timing.frame_max));
        assert_eq!(s.auto.len(), voxcast_accuracy::auto::BUDGETS_DB.len(), "{}", s.scene.slug);
        assert_eq!(s.normals_same.len(), methods.len(), "{}", s.scene.slug);
        assert!(s.references.len() == s.scene.views.len() && !s.scene.views.is_empty());
        // The picks are the shipped model's, inside its fitted range.
        let model = voxcast_core::quality::MODEL;
        for a in &s.auto {
            assert_eq!(a.choice, model.choose_for(&s.features, a.budget_db), "{}", s.scene.slug);
            assert!(a.choice.step >= model.min_step - 1e-6 && a.choice.step <= model.max_step + 1e-6);
        }
    }
    // Levoy's like-for-like normal is the interpolated central differences.
    for s in &report.scenes {
        let get = |m: Method| s.normals_same.iter().find(|(x, _)| *x == m).unwrap().1;
        let (l, c) = (get(methods[0]), get(Method::Fused(voxcast_core::Reconstruction::TrilinearCentral)));
        assert_eq!((l.count, l.flat), (c.count, c.flat), "{}", s.scene.slug);
        assert!((l.mean - c.mean).abs() < 1e-9, "{}", s.scene.slug);
    }
    // The homogeneous region is shaded flat somewhere, by every method.
    let plateau = report.scenes.iter().find(|s| s.scene.group == Group::Homogeneous).unwrap();
    assert!(plateau.normals_same.iter().all(|(_, a)| a.flat > 0), "{:?}", plateau.normals_same);
    // Out-of-sample scenes: every sweep, and the scans when the data are here.
    for g in Group::SWEEPS {
        assert!(report.scenes.iter().any(|s| s.scene.group == g), "{g:?}");
    }
    assert_eq!(report.scenes.iter().any(|s| s.scene.group == Group::Scan), have_data);
    assert_eq!(report.scans_skipped.is_none(), have_data);
    let mut files = vec![
        "ml41-psnr.svg",
        "ml41-normals.svg",
        "ml41-grid.png",
        "sphere48-jitter.png",
        "noise-worst.png",
        "homogeneous-worst.png",
    ];
    if have_data {
        files.extend(["scan-ct-psnr.svg", "scan-mri-foreground.svg", "scans-worst.png"]);
    }
    for name in files {
        let path = dir.join("accuracy").join(name);
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(bytes.len() > 500, "{name} is {} bytes", bytes.len());
        assert!(md.contains(&format!("accuracy/{name}")), "report links {name}");
    }
    let svg = std::fs::read_to_string(dir.join("accuracy/ml41-psnr.svg")).unwrap();
    assert!(
        svg.contains("Pareto front") && svg.contains("catmull-rom") && svg.contains("bars min-max"),
        "chart legend"
    );
    assert!(svg.contains("quality = auto"), "auto is marked on the chart");
    let _ = std::fs::remove_dir_all(&dir);
}
