//! `perf`: issue 7's benchmark. Renders the standard scene set (the CT head and the MRI head of
//! `../shared/data`, or phantom stand-ins when it is absent) with both pipelines, measures the
//! optimisations one at a time, scaling with volume size, image size and threads, peak memory per
//! pipeline, and VTK's fixed-point ray caster side by side, and writes a Markdown report, dated
//! inside, at a stable name (`docs/perf/report.md`; earlier reports are in `docs/perf/archive/`).
//!
//! ```text
//! cargo run --release -p voxcast-perf                  # the full run (about half an hour on 2 cores)
//! cargo run --release -p voxcast-perf -- --quick       # every section, small, no VTK (< 1 min)
//! cargo run --release -p voxcast-perf -- vtk           # only the VTK comparison
//! cargo run --release -p voxcast-perf -- --only scenes,threads --out /tmp/perf
//! ```

mod machine;
mod measure;
mod memory;
mod report;
mod scenes;
mod suite;
mod vtk;

use std::fmt::Write as _;
use std::path::PathBuf;
use suite::Config;

/// The report's file name in the output folder.
const REPORT_NAME: &str = "report.md";

const USAGE: &str = "usage: perf [vtk] [--quick] [--out DIR] [--data DIR | --no-data] [--frames N] [--no-vtk | --vtk] \
                     [--only SECTION,...] [--chromium BENCH.json]\n  sections: scenes simd-paths simd optimisations classify \
                     volume-size image-size threads memory vtk";

struct Args {
    cfg: Config,
    mem_child: Option<Vec<String>>,
}

fn parse(mut argv: impl Iterator<Item = String>) -> Result<Args, String> {
    let argv: Vec<String> = argv.by_ref().collect();
    let quick = argv.iter().any(|a| a == "--quick");
    let mut cfg = if quick { Config::quick() } else { Config::full() };
    let mut data_override: Option<PathBuf> = None;
    let mut no_data = false;
    let mut mem_child = None;
    let mut it = argv.into_iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().ok_or_else(|| format!("{name} needs a value\n{USAGE}"));
        match a.as_str() {
            "--quick" => {}
            "vtk" => cfg.only = vec!["vtk".to_owned()],
            "--out" => cfg.out = PathBuf::from(value("--out")?),
            "--data" => data_override = Some(PathBuf::from(value("--data")?)),
            "--no-data" => no_data = true,
            "--frames" => {
                let n: usize = value("--frames")?.parse().map_err(|e| format!("--frames: {e}"))?;
                if n == 0 {
                    return Err("--frames must be at least 1".to_owned());
                }
                (cfg.frames, cfg.vtk_frames) = (n, n);
            }
            "--no-vtk" => cfg.vtk = false,
            "--vtk" => cfg.vtk = true,
            "--only" => {
                cfg.only = value("--only")?.split(',').map(str::to_owned).collect();
                if let Some(bad) = cfg.only.iter().find(|s| !suite::SECTIONS.contains(&s.as_str())) {
                    return Err(format!("unknown section {bad}\n{USAGE}"));
                }
            }
            "--chromium" => cfg.chromium = Some(PathBuf::from(value("--chromium")?)),
            "--mem-child" => mem_child = Some(it.by_ref().take(5).collect()),
            "-h" | "--help" => return Err(USAGE.to_owned()),
            other => return Err(format!("unknown argument {other}\n{USAGE}")),
        }
    }
    if cfg.only.iter().any(|s| s == "vtk") {
        cfg.vtk = true;
    }
    cfg.data = if no_data { None } else { scenes::data_dir(data_override.as_deref()) };
    if let (Some(d), None) = (&data_override, &cfg.data) {
        return Err(format!("--data {}: no MANIFEST.md there", d.display()));
    }
    Ok(Args { cfg, mem_child })
}

fn main() {
    let args = match parse(std::env::args().skip(1)) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    if let Some(child) = args.mem_child {
        if let Err(e) = memory::child(&child, args.cfg.data.as_deref()) {
            eprintln!("{e}");
            std::process::exit(1);
        }
        return;
    }
    match run(&args.cfg) {
        Ok(path) => println!("{}", path.display()),
        Err(e) => {
            eprintln!("perf: {e}");
            std::process::exit(1);
        }
    }
}

/// Runs the configured sections and writes the report; returns its path.
fn run(cfg: &Config) -> Result<PathBuf, String> {
    let run_started = std::time::Instant::now();
    let load_start = machine::load_average();
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sources: Vec<scenes::Source> =
        scenes::KEYS.iter().map(|k| scenes::load(k, cfg.data.as_deref())).collect::<Result<_, _>>()?;
    let ct = &sources[0];

    let mut body = String::new();
    let mut section = |title: &str, text: String| {
        let _ = write!(body, "\n## {title}\n\n{text}\n");
    };
    // Load averages around each measurement, appended to its section.
    let loads = |start: &str, started: std::time::Instant| {
        format!(
            "\n_Load average at the start of this section: {start}; at its end: {}; {:.0} s._\n",
            machine::load_average(),
            started.elapsed().as_secs_f64()
        )
    };
    let measured = |f: &mut dyn FnMut() -> String| {
        let (start, started) = (machine::load_average(), std::time::Instant::now());
        let text = f();
        text + &loads(&start, started)
    };
    let (scenes_load, started) = (machine::load_average(), std::time::Instant::now());
    let results = if cfg.wants("scenes") { suite::scenes(cfg, &sources) } else { Vec::new() };
    let scenes_load = loads(&scenes_load, started);
    let (vtk_load, started) = (machine::load_average(), std::time::Instant::now());
    // The goal's three transfer functions, each side by side with VTK in its own alternating run.
    let vtk: Option<Vec<Result<vtk::Comparison, String>>> = (cfg.vtk && cfg.wants("vtk")).then(|| {
        suite::VTK_PRESETS
            .iter()
            .map(|&preset| {
                eprintln!("vtk: side by side, {}", preset.name());
                std::fs::create_dir_all(&cfg.out).map_err(|e| e.to_string()).and_then(|()| {
                    vtk::compare(
                        ct,
                        preset,
                        if cfg.quick { 128 } else { 512 },
                        0.5,
                        cfg.vtk_frames,
                        cfg.vtk_rounds,
                        &cfg.out,
                    )
                })
            })
            .collect()
    });
    let vtk_load = loads(&vtk_load, started);
    if cfg.wants("scenes") {
        section("Goals of issues 7 and 13", suite::goals(&results, vtk.as_deref(), cfg.chromium.as_deref()));
        let n = cfg.frames;
        section(
            "Standard scene set",
            format!(
                "Shading on (headlight, Blinn–Phong 0.25/0.7/0.3/24), early termination 0.99, skip threshold 0, \
                 empty-space skipping on, RGBO u8; median over an orbit of {n} views (azimuth 30 + 360 i / {n}, \
                 elevation 20) after one warm-up frame. *Frame*: wall time of `Prepared::new` + `render`; the \
                 classification of macrocells (made in the warm-up frame) is kept for the run's frames, as the \
                 viewer's session and the server's volumes keep it while the transfer function's visible \
                 entries stay the same. \
                 *Levoy, cached RGBO*: the frame with its RGBO volume already built (T1 excluded); \
                 *T1 every view*: plus T1, as a headlight needs (the Blinn half vector follows the viewer, so \
                 even a world-fixed light makes the RGBO volume view-dependent). *Msamples/s/core*: samples / \
                 ray-casting seconds / threads. *Composited*: share of samples that were visible; *leapt*: \
                 share of sample positions skipped by empty-space leaping.\n\n{}{scenes_load}",
                suite::scenes_table(&results)
            ),
        );
    }
    if cfg.wants("simd-paths") {
        section("SIMD paths chosen at run time", measured(&mut || suite::simd_paths(cfg, &sources)));
    }
    if cfg.wants("ceiling") {
        section("Where the goal frame's time goes, and the ceilings", measured(&mut || suite::ceiling(cfg, &sources)));
    }
    if cfg.wants("simd") {
        section("SIMD lanes against the scalar loop", measured(&mut || suite::simd(cfg, &sources)));
    }
    if cfg.wants("optimisations") {
        section(
            "Optimisations, one at a time",
            format!(
                "Against the defaults (empty-space skipping (ESS) on, early ray termination (ERT) at 0.99, skip \
                 threshold 0), all cores, median of {} views. *Saves*: CPU time (all threads) the optimisation \
                 saves relative to the frame without it; CPU time rather than wall time, which on this shared \
                 machine varies with the load more than these savings do. Levoy frames are cached-RGBO frames (T1 is in its own column). The image \
                 difference is of the first view against the defaults' (mean / max of 255 per channel).\n\n{}",
                cfg.short_frames,
                measured(&mut || suite::optimisations(cfg, &sources))
            ),
        );
    }
    if cfg.wants("classify") {
        section(
            "Empty-space classification cost",
            format!(
                "Macrocells of 8^3 cells. The min-max pass runs once per volume (cached in the `Volume`); a \
                 transfer-function change costs a LUT bake and a classification (fused pipeline; Levoy's takes \
                 its maxima from the RGBO volume during T1). Median of 9.\n\n{}",
                measured(&mut || suite::classify_cost(&sources, 0.5))
            ),
        );
    }
    if cfg.wants("volume-size") {
        section("Scaling with volume size", measured(&mut || suite::volume_size(cfg)));
    }
    if cfg.wants("image-size") {
        section("Scaling with image size", measured(&mut || suite::image_size(cfg, ct)));
    }
    if cfg.wants("threads") {
        section("Scaling with threads", measured(&mut || suite::threads(cfg, ct)));
    }
    if cfg.wants("memory") {
        section("Peak memory", measured(&mut || suite::memory(cfg, &sources)));
    }
    if cfg.wants("vtk") {
        let text = match &vtk {
            Some(all) => {
                let parts: Vec<String> = all
                    .iter()
                    .zip(suite::VTK_PRESETS)
                    .map(|(c, preset)| match c {
                        Ok(c) => format!("### {}\n\n{}", preset.name(), c.markdown),
                        Err(e) => format!("### {}\n\nVTK could not be run: {e}\n", preset.name()),
                    })
                    .collect();
                parts.join("\n") + &vtk_load
            }
            None => "Skipped (`--quick` skips VTK unless `--vtk` is given; `--no-vtk`).\n".to_owned(),
        };
        section("Side by side with VTK", text);
    }

    let date = machine::today();
    let mut doc = format!(
        "# Performance report {date}{}\n\n\
         - command: `perf {}`\n- machine: {}\n- SIMD path taken (run-time detection): **{}** (this CPU runs: {})\n\
         - commit: `{}`\n- toolchain: {}, profile: {}\n\
         - load average (1, 5, 15 min) at start: {load_start}; at end: {}\n- wall time of the run: {:.0} s\n",
        if cfg.quick { " (--quick)" } else { "" },
        std::env::args().skip(1).collect::<Vec<_>>().join(" "),
        machine::cpu(),
        voxcast_core::SimdPath::detect(),
        voxcast_core::SimdPath::available().iter().map(|p| p.name()).collect::<Vec<_>>().join(", "),
        machine::commit(&repo),
        machine::rustc(),
        if cfg!(debug_assertions) { "debug assertions ON (numbers are not representative)" } else { "release" },
        machine::load_average(),
        run_started.elapsed().as_secs_f64(),
    );
    for s in &sources {
        let _ = writeln!(doc, "- volume: {} — {}", s.label, s.origin);
    }
    if sources.iter().any(|s| !s.real) {
        doc.push_str(
            "\n**../shared/data was not found: every \"CT head\" and \"MRI head\" figure below is of a procedural \
             phantom stand-in, not the real scans.**\n",
        );
    }
    doc.push_str(
        "\nThe machine is shared (other builds run beside this one): every time is a median, and the load averages \
         above say how busy it was. Counters (samples, leaps) are exact and do not depend on load.\n",
    );
    doc.push_str(&body);

    std::fs::create_dir_all(&cfg.out).map_err(|e| format!("{}: {e}", cfg.out.display()))?;
    let out = cfg.out.canonicalize().unwrap_or_else(|_| cfg.out.clone());
    // The current report has a stable name that README and the docs link to; earlier ones live in
    // `archive/` (move the previous `report.md` there, dated, before committing a new run).
    let path = out.join(REPORT_NAME);
    std::fs::write(&path, doc).map_err(|e| format!("{}: {e}", path.display()))?;
    // The figures README and the docs quote: read from the report (a quick run checks they can
    // be), and written with the sections that quote them when this is the committed report.
    for f in
        voxcast_figures::publish(voxcast_figures::Study::Perf, &path).map_err(|e| format!("{}: {e}", path.display()))?
    {
        eprintln!("figures: wrote {}", f.display());
    }
    Ok(path)
}
