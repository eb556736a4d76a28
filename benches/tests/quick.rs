//! Runs `reproduce --quick` into a temporary folder and checks what it wrote: the report's
//! structure (both runs, departures, both tables side by side with the paper, intervals and the
//! case with its bootstrap share, the model comparison, the mechanism, Figure 16's numbers,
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
    // In CI the MRI head of ../shared/data must be there: `--volume mri` fails without it.
    // Elsewhere `auto` falls back to the phantom and says so.
    let volume = if std::env::var_os("CI").is_some() { "mri" } else { "auto" };
    let out = Command::new(env!("CARGO_BIN_EXE_reproduce"))
        .args(["--quick", "--no-progress", "--volume", volume, "--out"])
        .arg(&dir.0)
        .output()
        .expect("run reproduce");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "reproduce --quick failed:\n{stderr}");
    eprintln!("reproduce --quick took {:.1} s", started.elapsed().as_secs_f64());
    assert!(stderr.starts_with("volume: "), "the first line must say which volume was used:\n{stderr}");
    if stderr.lines().next().is_some_and(|l| l.contains("phantom")) {
        eprintln!("SKIP (partly): the MRI head of ../shared/data is absent; the quick run used the phantom");
    }
    assert!(!dir.0.join(".paper-reproduction.md.tmp-1").exists(), "stale temporary left behind");

    let md = std::fs::read_to_string(dir.0.join("paper-reproduction.md")).unwrap();
    for heading in [
        "# Reproduction of Zuffo & Lopes",
        "## Summary",
        "## Departures from the paper",
        "## Table 1 (SR = 0.2) side by side with the paper",
        "## Table 2 (SR = 0.8) side by side with the paper",
        "## The SR effect",
        "## The model tested and extended",
        "## The mechanism",
        "## Memory",
        "## Figures",
        "## Counters",
        "| machine |",
        "| commit |",
        "| load |",
        "| volume |",
        "sample path: **scalar loop**",
        "Quick mode",
    ] {
        assert!(md.contains(heading), "report lacks `{heading}`");
    }
    assert!(md.contains("head phantom") || md.contains("MRI head"), "the report must name the volume");
    // Run B's lanes are those of the SIMD path detected at run time (8 on AVX2), not a fixed four.
    let path = voxcast_core::SimdPath::detect();
    let lanes = format!("sample path: **{}, {} lanes**", path.name(), path.lanes());
    assert!(md.contains(&lanes), "the report must name run B's path as `{lanes}`");
    // Every departure the issue lists has a row.
    let departures = table_after(&md, "## Departures from the paper");
    for what in [
        "data",
        "transfer function",
        "eq. 1",
        "early ray termination",
        "empty-space skipping",
        "threads",
        "storage",
        "lerp counts",
    ] {
        assert!(departures.iter().any(|r| r.starts_with(&format!("| {what}"))), "no departure row for {what}");
    }
    // Every group: T1, T2, T3 with intervals and a case with its bootstrap share.
    let summary = table_after(&md, "## Summary");
    let ours: Vec<&&str> = summary.iter().filter(|r| r.starts_with("| run ")).collect();
    assert_eq!(ours.len(), 2 * 3, "two tables x (run A 1 thread, run B 1 and all threads)");
    for r in &ours {
        assert!(r.matches('[').count() >= 4, "intervals for T1, T2, T3, T2/T3: {r}");
        assert!(r.contains("case ") && r.contains(" %)"), "case with its share: {r}");
    }
    assert!(md.contains("bootstrap draws") || md.contains("not settled"), "the verdict with its share");

    // Both tables side by side: one row per size, the paper's numbers next to ours.
    for (heading, first_paper_levoy) in [("## Table 1 (SR = 0.2)", "22"), ("## Table 2 (SR = 0.8)", "23")] {
        let rows = table_after(&md, heading);
        assert_eq!(rows.len(), QUICK_ROWS, "{heading}: {rows:?}");
        let cells: Vec<&str> = rows[0].split('|').map(str::trim).collect();
        assert_eq!(cells[2], first_paper_levoy, "{heading}: the paper's T_Levoy at size 0");
        assert!(rows[1].matches('[').count() == 3, "{heading}: an L/N interval per group: {}", rows[1]);
    }
    // The model comparison: three models per pipeline, one kept, for each run and thread mode.
    for heading in ["### run A, the paper's setting, 1 thread", "### run B, today's default path, 1 thread"] {
        let rows = table_after(&md, heading);
        assert_eq!(rows.len(), 6, "{heading}: 3 models x 2 pipelines");
        assert_eq!(rows.iter().filter(|r| r.contains("**kept**")).count(), 2, "{heading}: one kept per pipeline");
    }
    assert!(md.contains("SR sweep at"), "the held-out SR sweep");
    // The mechanism: operations per sample for both runs, SRs and pipelines; kernel costs.
    let mech = table_after(&md, "## The mechanism");
    assert_eq!(mech.len(), 2 * 2 * 2, "runs x SRs x pipelines");
    assert!(md.contains("Levoy colour (21 lerps)"), "kernel costs");
    assert!(md.contains("PSNR fused vs Levoy"), "Figure 16's numbers");
    assert_eq!(table_after(&md, "## Memory").len(), 2, "the head and the 256^3 volume");
    assert!(md.contains("67,108,864 B"), "the 256^3 RGBO volume is 64 MiB at 4 bytes a voxel");
    assert!(md.contains("counter checks hold"), "counter checks failed:\n{md}");

    for (file, figure) in [("paper-fig14.svg", "Figure 14"), ("paper-fig15.svg", "Figure 15")] {
        let svg = std::fs::read_to_string(dir.0.join(file)).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{file} is not a whole SVG");
        assert!(svg.contains(figure) && svg.contains("Levoy") && svg.contains("fused"), "{file}: caption, legend");
        assert!(
            svg.contains("its own s") && svg.contains("no unit"),
            "{file}: the paper on its own axis, the ratio panel"
        );
    }
    let png = std::fs::read(dir.0.join("paper-fig16.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG", "Figure 16 is a PNG");

    // The CSV: every frame, and the counters the model uses add up.
    let csv = std::fs::read_to_string(dir.0.join("paper-reproduction.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<HashMap<&str, &str>> = lines.map(|l| header.iter().copied().zip(l.split(',')).collect()).collect();
    assert_eq!(rows.len(), 2 * QUICK_ROWS * 3 * 2, "tables x sizes x (run A 1 thread, run B 1 and all) x pipelines");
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
                // Shading on: every composited sample was shaded (eq. 1 may drop a sample after its
                // gradient, before shading).
                assert_eq!(int(r, "samples_shaded"), composited, "{r:?}");
            }
            other => panic!("unknown pipeline {other}"),
        }
        if r["run"] == "paper" {
            assert_eq!(int(r, "samples_leapt"), 0, "run A has no empty-space skipping: {r:?}");
        }
        assert_eq!(r["rep_times_s"].split(';').count(), int(r, "reps") as usize, "every repetition kept: {r:?}");
        if samples > 0 {
            let predicted: f64 = r["predicted_s"].parse().unwrap();
            assert!(predicted > 0.0 && r["relative_error"].parse::<f64>().unwrap().is_finite(), "{r:?}");
        }
        let counters: Vec<u64> = ["samples", "samples_skipped", "samples_composited", "samples_shaded", "rays"]
            .iter()
            .map(|k| int(r, k))
            .collect();
        by_key.entry((r["run"], r["table"], r["row"], r["pipeline"])).or_insert_with(Vec::new).push(counters);
    }
    for (key, v) in &by_key {
        assert_eq!(v.len(), if key.0 == "today" { 2 } else { 1 }, "{key:?}: thread modes");
        assert_eq!(v[0], v[v.len() - 1], "{key:?}: counters differ between 1 and all threads");
    }
}
