//! `docs/perf/report.md` (`voxcast-perf`): its header, the goals table of issues 7 and 13 and,
//! when the run had it, the ceiling section.
//!
//! Keys: `machine`, `cpus`, `simd_path`, `commit_note` ("" or " with uncommitted changes"),
//! `load_start`, `load_end`, `load_start_1`, `load_end_1`, `run_s`, `quick`; the goals: `scene`,
//! `threads`, `fps` ("34.4 fps"), `frame_ms`, `fps_verdict`, `vtk_P` ("2.99x" or "not measured")
//! and `vtk_P_verdict` for P = `ct_skin`, `ct_bone`, `ct_skin_bone`, `samples_1t` ("29.4 M/s"),
//! `samples_verdict`, `fps_1024`, `fps_1024_verdict`, `wasm` ("0.456"), `wasm_verdict`,
//! `cpu_ms_1t` (the goal frame's CPU time on one thread); the ceilings: `transparent_ns`,
//! `shaded_ns` ("21.5 ns"), `per_ray_share` ("64.9%"), `shaded_ceiling` ("46.4 M/s"), each
//! "not measured" when the run had no ceiling section.

use super::date;
use crate::md::{self, after, before, between, number_text, short_commit, words};
use crate::{Error, Figures, Study};

const NOT_MEASURED: &str = "not measured";

use md::line as header_line;

/// The goal row's measurement, or "not measured".
fn measured(cell: &str, value: impl Fn(&str) -> Result<String, Error>) -> Result<String, Error> {
    if cell.starts_with("not measured") { Ok(NOT_MEASURED.to_owned()) } else { value(cell) }
}

fn verdict(row: &[String]) -> String {
    let v = row.get(3).map_or("", |v| v.trim_matches('*'));
    if v.is_empty() { NOT_MEASURED.to_owned() } else { v.to_owned() }
}

pub fn extract(report: &str) -> Result<Figures, Error> {
    let title = header_line(report, "# Performance report ")?;
    let commit = header_line(report, "- commit: ")?;
    let mut f = Figures::new(Study::Perf, short_commit(commit.trim_matches('`')), date(title)?);
    f.set("quick", if title.contains("(--quick)") { "yes" } else { "no" });
    f.set("commit_note", if commit.contains("uncommitted") { " with uncommitted changes" } else { "" });
    let machine = header_line(report, "- machine: ")?;
    f.set("machine", before(machine, ","));
    f.set("cpus", number_text(after(machine, ", ")?)?);
    f.set("simd_path", between(header_line(report, "- SIMD path taken (run-time detection): ")?, "**", "**")?);
    let load = header_line(report, "- load average (1, 5, 15 min) at start: ")?;
    let (start, end) = (words(load, 3), words(after(load, "at end: ")?, 3));
    f.set("load_start_1", words(&start, 1));
    f.set("load_end_1", words(&end, 1));
    f.set("load_start", start);
    f.set("load_end", end);
    f.set("run_s", number_text(header_line(report, "- wall time of the run: ")?)?);

    let goals_at = "## Goals of issues 7 and 13";
    let scene = md::paragraph(report, "Scene: ")?;
    f.set("scene", before(after(&scene, "Scene: ")?, ". Fused"));
    let goals = md::table_after(report, goals_at)?;
    let fps = goals.row("frames per second")?;
    f.set("threads", number_text(after(&fps[0], "second, ")?)?);
    f.set("fps", before(&fps[1], " ("));
    f.set("frame_ms", number_text(between(&fps[1], "(", " ms")?)?);
    f.set("fps_verdict", verdict(fps));
    for (key, preset) in [("ct_skin", "ct-skin"), ("ct_bone", "ct-bone"), ("ct_skin_bone", "ct-skin-bone")] {
        // One row per preset ("..., ct-skin (same run, alternating)", or "..., ct-skin" when it
        // failed), or one row for all when VTK was skipped.
        let label = format!("VTK's median frame over ours, {preset}");
        let row = goals
            .rows
            .iter()
            .find(|r| r[0] == label || r[0].starts_with(&format!("{label} (")))
            .map(Vec::as_slice)
            .map_or_else(|| goals.row("VTK's median frame over ours |").or_else(|_| goals.row("VTK's")), Ok)?;
        f.set(format!("vtk_{key}"), measured(&row[1], |c| Ok(before(c, ":").to_owned()))?);
        f.set(format!("vtk_{key}_verdict"), verdict(row));
    }
    let kernel = goals.row("shaded fused kernel")?;
    f.set("samples_1t", before(&kernel[1], " on 1 thread"));
    f.set("samples_verdict", verdict(kernel));
    let big = goals.row("1024x1024")?;
    f.set("fps_1024", measured(&big[1], |c| Ok(before(c, " (").to_owned()))?);
    f.set("fps_1024_verdict", verdict(big));
    let wasm = goals.row("wasm in headless Chromium")?;
    f.set("wasm", measured(&wasm[1], |c| Ok(before(c, ":").to_owned()))?);
    f.set("wasm_verdict", verdict(wasm));
    let cpu = md::paragraph(report, "Frames per second and samples per second are wall-clock figures")?;
    f.set("cpu_ms_1t", number_text(before(&cpu, " ms on 1 thread").rsplit(' ').next().unwrap_or(""))?);

    let ceiling_at = "## Where the goal frame's time goes, and the ceilings";
    if md::has_line(report, ceiling_at) {
        let t = md::table_after(report, ceiling_at)?;
        let per_sample = "CPU ns / sample taken";
        f.set("transparent_ns", format!("{} ns", t.cell("transparent samples", per_sample)?));
        f.set("shaded_ns", format!("{} ns", t.cell("shaded samples", per_sample)?));
        let text = md::paragraph(report, "The goal frame costs ")?;
        f.set("per_ray_share", between(&text, "ms (", " of the frame) is per-ray work")?);
        let ceilings = md::paragraph(report, "- shaded samples per second per core: at most ")?;
        f.set("shaded_ceiling", between(&ceilings, "at most ", " (")?);
    } else {
        for key in ["transparent_ns", "shaded_ns", "per_ray_share", "shaded_ceiling"] {
            f.set(key, NOT_MEASURED);
        }
    }
    Ok(f)
}
