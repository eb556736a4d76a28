//! Runs `reproduce --quick` into a temporary folder and checks what it wrote: the report's
//! structure (both tables side by side with the paper, the case stated, the model row by row,
//! memory), the charts, and that the counters the model is fitted to add up in the CSV.

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::Command;

/// Sizes of the quick plan (`Plan::quick`), per table.
const QUICK_ROWS: usize = 6;

struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The data rows of the Markdown table that follows the line starting with `heading`.
fn table_after<'a>(md: &'a str, heading: &str) -> Vec<&'a str> {
    let start = md.find(heading).unwrap_or_else(|| panic!("no `{heading}` in the report"));
    md[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2) // header and separator
        .collect()
}

#[test]
fn quick_mode_writes_a_complete_report_whose_counters_add_up() {
    let dir = TempDir(std::env::temp_dir().join(format!("voxcast-quick-{}", std::process::id())));
    let _ = std::fs::remove_dir_all(&dir.0);
    // A stale temporary of an "interrupted" earlier run must be cleaned up, not published.
    std::fs::create_dir_all(&dir.0).unwrap();
    std::fs::write(dir.0.join(".paper-reproduction.md.tmp-1"), "partial").unwrap();

    let started = std::time::Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_reproduce"))
        .args(["--quick", "--no-progress", "--out"])
        .arg(&dir.0)
        .output()
        .expect("run reproduce");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "reproduce --quick failed:\n{stderr}");
    eprintln!("reproduce --quick took {:.1} s", started.elapsed().as_secs_f64());
    assert!(stderr.starts_with("volume: "), "the first line must say which volume was used:\n{stderr}");
    assert!(!dir.0.join(".paper-reproduction.md.tmp-1").exists(), "stale temporary left behind");

    let md = std::fs::read_to_string(dir.0.join("paper-reproduction.md")).unwrap();
    for heading in [
        "# Reproduction of Zuffo & Lopes",
        "## Summary",
        "## Table 1 (SR = 0.2) side by side with the paper",
        "## Table 2 (SR = 0.8) side by side with the paper",
        "## The model, row by row",
        "## Two terms for the fused pipeline?",
        "## Memory",
        "## Figures",
        "## Counters",
        "| machine |",
        "| commit |",
        "| volume |",
        "Quick mode",
    ] {
        assert!(md.contains(heading), "report lacks `{heading}`");
    }
    assert!(md.contains("head phantom") || md.contains("MRI head"), "the report must name the volume");
    assert!(
        md.contains("**On this machine it is case") || md.contains("**The case depends"),
        "the report must state the case"
    );

    // Both tables side by side: one row per size, the paper's numbers next to ours.
    for (heading, first_paper_levoy) in [("## Table 1 (SR = 0.2)", "22"), ("## Table 2 (SR = 0.8)", "23")] {
        let rows = table_after(&md, heading);
        assert_eq!(rows.len(), QUICK_ROWS, "{heading}: {rows:?}");
        let cells: Vec<&str> = rows[0].split('|').map(str::trim).collect();
        assert_eq!(cells[4], first_paper_levoy, "{heading}: the paper's T_Levoy at size 0");
    }
    // Predicted vs measured with the relative error for every row of every table and thread mode.
    let model_tables = md.matches("### Table ").count();
    assert_eq!(model_tables, 4, "two tables x two thread modes");
    for heading in ["### Table 1 (SR = 0.2), 1 thread", "### Table 2 (SR = 0.8), all"] {
        let rows = table_after(&md, heading);
        assert_eq!(rows.len(), QUICK_ROWS, "{heading}");
        assert!(rows.iter().skip(1).all(|r| r.matches('%').count() == 2), "{heading}: errors for both pipelines");
    }
    assert_eq!(table_after(&md, "## Memory").len(), 2, "the head and the 256^3 volume");
    assert!(md.contains("67,108,864 B"), "the 256^3 RGBO volume is 64 MiB at 4 bytes a voxel");
    assert!(md.contains("counter checks hold"), "counter checks failed:\n{md}");

    for (file, figure) in [("paper-fig14.svg", "Figure 14"), ("paper-fig15.svg", "Figure 15")] {
        let svg = std::fs::read_to_string(dir.0.join(file)).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{file} is not a whole SVG");
        assert!(svg.contains(figure) && svg.contains("Levoy") && svg.contains("fused"), "{file}: caption, legend");
    }

    // The CSV: every frame, and the counters the model uses add up.
    let csv = std::fs::read_to_string(dir.0.join("paper-reproduction.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<HashMap<&str, &str>> = lines.map(|l| header.iter().copied().zip(l.split(',')).collect()).collect();
    assert_eq!(rows.len(), 2 * QUICK_ROWS * 2 * 2, "tables x sizes x threads x pipelines");
    let int = |r: &HashMap<&str, &str>, k: &str| -> u64 { r[k].parse().unwrap_or_else(|_| panic!("{k} = {}", r[k])) };
    let mut by_key = HashMap::new();
    for r in &rows {
        let (samples, skipped, composited) =
            (int(r, "samples"), int(r, "samples_skipped"), int(r, "samples_composited"));
        assert_eq!(samples, skipped + composited, "samples = skipped + composited: {r:?}");
        assert!(int(r, "samples_shaded") <= composited, "{r:?}");
        assert!(int(r, "rays") <= int(r, "pixels"), "{r:?}");
        let pixels = int(r, "width") * int(r, "height");
        assert_eq!(int(r, "pixels"), if pixels == 0 { 0 } else { pixels }, "{r:?}");
        match r["pipeline"] {
            "levoy" => {
                assert_eq!(int(r, "voxels_classified"), 128 * 128 * 60, "{r:?}");
                assert_eq!(int(r, "intermediate_bytes"), 128 * 128 * 60 * 4, "{r:?}");
            }
            "fused" => {
                assert_eq!(int(r, "intermediate_bytes"), 0, "{r:?}");
                // Shading on, no gradient opacity: every composited sample was shaded.
                assert_eq!(int(r, "samples_shaded"), composited, "{r:?}");
            }
            other => panic!("unknown pipeline {other}"),
        }
        if samples > 0 {
            let predicted: f64 = r["predicted_s"].parse().unwrap();
            assert!(predicted > 0.0 && r["relative_error"].parse::<f64>().unwrap().is_finite(), "{r:?}");
        }
        let counters: Vec<u64> = ["samples", "samples_skipped", "samples_composited", "samples_shaded", "rays"]
            .iter()
            .map(|k| int(r, k))
            .collect();
        by_key.entry((r["table"], r["row"], r["pipeline"])).or_insert_with(Vec::new).push(counters);
    }
    for (key, v) in &by_key {
        assert_eq!(v.len(), 2, "{key:?}: 1 and all threads");
        assert_eq!(v[0], v[1], "{key:?}: counters differ between 1 and all threads");
    }
}
