//! Quick mode end to end: the report has its conclusions, tables and files.

use std::path::PathBuf;

fn temp_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("voxcast-accuracy-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn quick_mode_writes_a_complete_report() {
    let dir = temp_dir();
    let report = voxcast_accuracy::run(&voxcast_accuracy::Options::quick(dir.clone())).unwrap();

    let md = std::fs::read_to_string(dir.join("accuracy.md")).unwrap();
    for needle in [
        "## Conclusions for Marschner–Lobb 41³",
        "**Most accurate method:**",
        "**Fastest within 1 dB of it:**",
        "**The paper's claim**",
        "## Reference convergence",
        "| method | step | ms / frame |",
        "| SSIM |",
        "quick run",
        "## `quality = auto`",
        "| scene | budget (dB) | model | pick |",
        "- **committed model**: met",
        "- **leave-one-out model**: met",
        "## Fitted model",
        "pub const MODEL: Model = Model {",
        "## Jittered ray starts at low sampling rates",
        "## Eq. 1 gradient-scaled opacity",
    ] {
        assert!(md.contains(needle), "report lacks {needle:?}");
    }
    // eq. 6 against each of the other methods, with a verdict.
    let methods = voxcast_accuracy::scenes::Method::ALL.len();
    let claims: Vec<&str> = md.lines().filter(|l| l.trim_start().starts_with("- against **")).collect();
    assert_eq!(claims.len(), methods - 1, "{claims:?}");
    assert!(claims.iter().all(|l| ["holds.", "does not hold.", "holds only in part."].iter().any(|v| l.contains(v))));
    // One table row per scene, method and step; every scene has a Pareto front.
    assert_eq!(report.scenes.len(), 4);
    let rows = md
        .lines()
        .filter(|l| voxcast_accuracy::scenes::Method::ALL.iter().any(|m| l.starts_with(&format!("| {} |", m.name()))))
        .count();
    // The sweep, then the eq. 1 table (one row per method).
    assert_eq!(rows, 4 * methods * 3 + methods);
    // Auto's picks: every budget, committed and leave-one-out, in every scene, measured.
    let budgets = voxcast_accuracy::auto::BUDGETS_DB.len();
    for s in &report.scenes {
        assert_eq!(s.auto.len(), 2 * budgets, "{}", s.scene.slug);
        assert!(s.auto.iter().all(|a| a.psnr.is_finite() && a.ssim > 0.0 && a.ssim <= 1.0), "{}", s.scene.slug);
        assert!(s.rows.iter().all(|r| r.ssim > 0.0 && r.ssim <= 1.0), "{}", s.scene.slug);
    }
    assert_eq!(report.jitter.len(), 4);
    assert!(report.jitter.iter().any(|v| v.jitter) && report.jitter.iter().any(|v| !v.jitter));
    assert_eq!(report.eq1.rows.len(), methods);
    assert!(report.eq1.rows.iter().all(|v| v.eq1));
    for s in &report.scenes {
        assert!(s.rows.iter().any(|r| r.pareto), "{}", s.scene.slug);
        assert!(s.rows.iter().all(|r| r.psnr.is_finite() && r.psnr > 5.0), "{}", s.scene.slug);
        let fused_normals = s.rows.iter().filter(|r| matches!(r.method, voxcast_accuracy::scenes::Method::Fused(_)));
        assert!(fused_normals.clone().all(|r| r.normals.count > 0 && r.normals.mean.is_finite()), "{}", s.scene.slug);
    }
    for name in [
        "ml41-psnr.svg",
        "ml81-psnr.svg",
        "sphere48-psnr.svg",
        "sheet48-psnr.svg",
        "ml41-normals.svg",
        "ml41-grid.png",
        "sphere48-jitter.png",
    ] {
        let path = dir.join("accuracy").join(name);
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(bytes.len() > 1000, "{name} is {} bytes", bytes.len());
        assert!(md.contains(&format!("accuracy/{name}")), "report links {name}");
    }
    let svg = std::fs::read_to_string(dir.join("accuracy/ml41-psnr.svg")).unwrap();
    assert!(svg.contains("Pareto front") && svg.contains("catmull-rom"), "chart legend");
    assert!(svg.contains("quality = auto") && svg.contains("auto 20 dB"), "auto is marked on the chart");
    let _ = std::fs::remove_dir_all(&dir);
}
