//! `perf --quick` end to end: it runs every section into a temporary folder and writes a report
//! of the expected structure.

use std::path::PathBuf;
use std::process::Command;

/// A fresh folder under the system's temporary directory, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("voxcast-perf-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The Markdown tables under each `## ` heading: (heading, rows of cells, header included).
fn tables(doc: &str) -> Vec<(String, Vec<Vec<String>>)> {
    let mut out: Vec<(String, Vec<Vec<String>>)> = Vec::new();
    let mut heading = String::new();
    let mut current: Vec<Vec<String>> = Vec::new();
    let mut flush = |heading: &str, current: &mut Vec<Vec<String>>| {
        if !current.is_empty() {
            out.push((heading.to_owned(), std::mem::take(current)));
        }
    };
    for line in doc.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            flush(&heading, &mut current);
            heading = h.to_owned();
        } else if line.starts_with('|') {
            let cells = line.trim_matches('|').split(" | ").map(|c| c.trim().to_owned()).collect();
            current.push(cells);
        } else {
            flush(&heading, &mut current);
        }
    }
    flush(&heading, &mut current);
    out
}

#[test]
fn quick_run_writes_a_report_with_every_section_and_table() {
    let dir = TempDir::new("quick");
    let out = Command::new(env!("CARGO_BIN_EXE_perf")).args(["--quick", "--out"]).arg(&dir.0).output().unwrap();
    assert!(out.status.success(), "perf --quick failed: {}", String::from_utf8_lossy(&out.stderr));
    let path = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    assert_eq!(path.parent(), Some(dir.0.as_path()));
    // The current report has a stable name; its date is in its header.
    assert_eq!(path.file_name().and_then(|n| n.to_str()), Some("report.md"));
    let doc = std::fs::read_to_string(&path).unwrap();

    assert!(doc.starts_with("# Performance report "), "{doc}");
    for field in ["- machine: ", "- commit: ", "- load average (1, 5, 15 min) at start: ", "; at end: ", "- volume: "] {
        assert!(doc.contains(field), "header lacks {field:?}");
    }
    let headings: Vec<&str> = doc.lines().filter_map(|l| l.strip_prefix("## ")).collect();
    assert_eq!(
        headings,
        [
            "Goals of issues 7 and 13",
            "Standard scene set",
            "SIMD paths chosen at run time",
            "Where the goal frame's time goes, and the ceilings",
            "SIMD lanes against the scalar loop",
            "Optimisations, one at a time",
            "Empty-space classification cost",
            "Scaling with volume size",
            "Scaling with image size",
            "Scaling with threads",
            "Peak memory",
            "Side by side with VTK",
        ]
    );

    let tables = tables(&doc);
    for (heading, rows) in &tables {
        assert!(rows.len() >= 3, "{heading}: a header, a separator and at least one row");
        assert!(rows[1].iter().all(|c| c == "---"), "{heading}: separator row");
        for r in rows {
            assert_eq!(r.len(), rows[0].len(), "{heading}: ragged row {r:?}");
        }
    }
    let table = |heading: &str| {
        &tables.iter().find(|(h, _)| h == heading).unwrap_or_else(|| panic!("no table under {heading}")).1
    };

    // Scene set: 2 volumes x 1 size x 1 step x 2 transfer functions, three pipeline rows each.
    let scenes = table("Standard scene set");
    assert_eq!(scenes.len() - 2, 2 * 2 * 3);
    let pipelines: Vec<&str> = scenes[2..5].iter().map(|r| r[4].as_str()).collect();
    assert_eq!(pipelines, ["fused", "Levoy, cached RGBO", "Levoy, T1 every view"]);
    for r in &scenes[2..] {
        let fps: f64 = r[6].parse().unwrap_or_else(|_| panic!("fps {:?}", r[6]));
        assert!(fps > 0.0);
    }
    // Ceilings: the goal frame and three uniform variants. Rays only leaps every sample; the
    // dense variants leap none, and the faint one shades every sample it takes.
    let ceiling = table("Where the goal frame's time goes, and the ceilings");
    assert_eq!(ceiling.len() - 2, 4);
    assert_eq!((ceiling[3][3].as_str(), ceiling[3][4].as_str()), ("0", "0"), "rays only: {:?}", ceiling[3]);
    assert_eq!((ceiling[4][4].as_str(), ceiling[4][5].as_str()), ("0", "0"), "transparent: {:?}", ceiling[4]);
    assert_eq!(ceiling[5][3], ceiling[5][4], "every sample of the faint variant is shaded");
    assert_eq!(ceiling[5][5], "0");
    // CPU time has a coarse clock: the quick run's tiny rays-only frames may read 0.
    for r in &ceiling[2..] {
        let ns: f64 = r[6].parse().unwrap_or_else(|_| panic!("ns per ray {:?}", r[6]));
        assert!(ns >= 0.0, "{r:?}");
    }
    assert!(ceiling[2][6].parse::<f64>().unwrap() > 0.0, "the goal frame takes time: {:?}", ceiling[2]);

    // Goals: fps, VTK, samples per core, 1024x1024, Chromium (the last two say why they were
    // not measured in a quick run, which has no VTK, no 1024 and no browser figures).
    let goals = table("Goals of issues 7 and 13");
    assert_eq!(goals.len() - 2, 5);
    assert!(goals[5][1].starts_with("not measured"), "{:?}", goals[5]);
    assert!(goals[6][1].starts_with("not measured"), "{:?}", goals[6]);
    assert!(goals[2][1].contains("fps"));
    assert!(goals[4][1].contains("M/s"));

    // The SIMD lanes against the scalar loop: both transfer functions and pipelines, the same
    // image and counters, and the lerp counts of the paper's comparison.
    let lanes = table("SIMD lanes against the scalar loop");
    assert_eq!(lanes.len() - 2, 2 * 2);
    for r in &lanes[2..] {
        assert_eq!(r[8], "identical", "{r:?}");
        let per_visible = if r[1] == "fused" { "12 (paper: 15)" } else { "28 (paper: 28)" };
        assert_eq!(r[10], per_visible, "{r:?}");
        let all: f64 = r[9].parse().unwrap();
        assert!((7.0..=28.0).contains(&all), "{r:?}");
    }

    // Optimisations: each scene with both pipelines.
    assert_eq!(table("Optimisations, one at a time").len() - 2, 2 * 2 * 2);
    // Empty-space skipping never changes a pixel.
    for r in &table("Optimisations, one at a time")[2..] {
        assert!(r[12].starts_with("0.00/0,"), "leaping changed the image: {r:?}");
    }
    assert_eq!(table("Empty-space classification cost").len() - 2, 2 * 2);
    assert_eq!(table("Scaling with volume size").len() - 2, 2);
    assert_eq!(table("Scaling with image size").len() - 2, 2);
    let threads = table("Scaling with threads");
    assert_eq!(threads[0][1], "parallel: false");
    assert!(threads[0].iter().any(|c| c == "pool of 1"));
    let memory = table("Peak memory");
    // none, fused, levoy-u8, levoy-f32, fused-bspline-prefiltered per scene.
    assert_eq!(memory.len() - 2, 2 * 5);
    for r in &memory[2..] {
        assert!(!r[2].starts_with("failed"), "memory child failed: {r:?}");
        let mb: f64 = r[2].parse().unwrap();
        assert!(mb > 1.0, "{r:?}");
    }
    // The fused pipeline keeps no intermediate volume; Levoy's f32 RGBO is 4x its u8 one.
    let rgbo = |mode: &str| -> f64 { memory.iter().find(|r| r[1] == mode).unwrap()[5].parse().unwrap() };
    assert_eq!(rgbo("fused"), 0.0);
    assert!((rgbo("levoy-f32") / rgbo("levoy-u8") - 4.0).abs() < 0.05);
    // The prefiltered B-spline keeps its coefficients (4 bytes a voxel) with the volume.
    let caches = |mode: &str| -> f64 { memory.iter().find(|r| r[1] == mode).unwrap()[6].parse().unwrap() };
    assert!(caches("fused-bspline-prefiltered") > caches("fused"), "{memory:?}");
    assert!(doc.contains("Skipped (`--quick` skips VTK"));
}
