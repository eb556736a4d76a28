//! The written report: `accuracy.md` with its conclusions, tables, charts and picture grid.

use crate::auto::{self, BUDGETS_DB};
use crate::picture::{HEAT_FULL_SCALE, Tile};
use crate::scenes::Group;
use crate::scenes::Method;
use crate::{Conclusions, Error, Report, Row, SceneResult, chart};
use std::fmt::Write as _;
use std::path::PathBuf;

/// The row of `method` with the highest PSNR (over steps).
fn best_of(rows: &[Row], method: Method) -> &Row {
    rows.iter().filter(|r| r.method == method).max_by(|a, b| a.psnr.total_cmp(&b.psnr)).expect("every method ran")
}

fn ms(seconds: f64) -> f64 {
    seconds * 1e3
}

/// The three answers issue 6 asks for, from the Marschner–Lobb 41³ results.
#[must_use]
pub fn conclusions(ml: &SceneResult) -> Conclusions {
    let rows = &ml.rows;
    let mut bests: Vec<&Row> = Method::all().into_iter().map(|m| best_of(rows, m)).collect();
    bests.sort_by(|a, b| b.psnr.total_cmp(&a.psnr));
    let (top, next) = (bests[0], bests[1]);
    let most_accurate = format!(
        "**{}** ({}): {:.2} dB PSNR (RMSE {:.2}/255) at step {}, with a mean normal error of {:.2}° there; \
         the next best, {}, reaches {:.2} dB (step {}).",
        top.method.name(),
        top.method.description(),
        top.psnr,
        top.rmse * 255.0,
        top.step,
        top.normals.mean,
        next.method.name(),
        next.psnr,
        next.step,
    );
    let fastest = rows
        .iter()
        .filter(|r| r.psnr >= top.psnr - 1.0)
        .min_by(|a, b| a.timing.frame_seconds.total_cmp(&b.timing.frame_seconds))
        .expect("the most accurate row qualifies");
    let fastest_within_1db = format!(
        "**{} at step {}**: {:.2} dB ({:+.2} dB) in {:.1} ms per frame, {:.1}x as fast as {} at step {} ({:.1} ms).",
        fastest.method.name(),
        fastest.step,
        fastest.psnr,
        fastest.psnr - top.psnr,
        ms(fastest.timing.frame_seconds),
        top.timing.frame_seconds / fastest.timing.frame_seconds,
        top.method.name(),
        top.step,
        ms(top.timing.frame_seconds),
    );
    let eq6_rows: Vec<&Row> = rows.iter().filter(|r| r.method == Method::EQ6).collect();
    let n = eq6_rows.len();
    let eq6_claim = Method::all()
        .into_iter()
        .filter(|&m| m != Method::EQ6)
        .map(|m| {
            let pairs: Vec<(&Row, &Row)> = eq6_rows
                .iter()
                .map(|e| (*e, rows.iter().find(|r| r.method == m && r.step == e.step).expect("same steps")))
                .collect();
            let psnr_wins = pairs.iter().filter(|(e, o)| e.psnr > o.psnr).count();
            let normal_wins = pairs.iter().filter(|(e, o)| e.normals.mean < o.normals.mean).count();
            let d: Vec<f64> = pairs.iter().map(|(e, o)| e.psnr - o.psnr).collect();
            let (d_lo, d_hi) = d.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
            let verdict = if psnr_wins == n && normal_wins == n {
                "holds"
            } else if psnr_wins == 0 && normal_wins == 0 {
                "does not hold"
            } else {
                "holds only in part"
            };
            let (e_mean, o_mean) = (
                pairs.iter().map(|(e, _)| e.normals.mean).sum::<f64>() / n as f64,
                pairs.iter().map(|(_, o)| o.normals.mean).sum::<f64>() / n as f64,
            );
            format!(
                "against **{}**: {verdict}. PSNR of eq6 minus {}: {:+.2} to {:+.2} dB over the steps (eq6 higher at \
                 {psnr_wins} of {n}); mean normal error, averaged over the steps, {:.2}° for eq6 against {:.2}° \
                 (eq6 lower at {normal_wins} of {n}).",
                m.name(),
                m.name(),
                d_lo,
                d_hi,
                e_mean,
                o_mean,
            )
        })
        .collect();
    Conclusions { most_accurate, fastest_within_1db, eq6_claim }
}

fn table(out: &mut String, rows: &[Row]) {
    out.push_str(
        "| method | step | ms / frame | min–max | of which T1 | Msamples/s | RMSE (/255) | PSNR (dB) | foreground PSNR | SSIM | foreground SSIM | normal error mean \
         (°) | p95 (°) | max (°) | normals | flat | Pareto |\n|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|:-:|\n",
    );
    for r in rows {
        let n = &r.normals;
        // No shaded sample, no angle (not a zero one).
        let angles = if n.count > 0 {
            format!("{:.2} | {:.2} | {:.1}", n.mean, n.p95, n.max)
        } else {
            "– | – | –".to_owned()
        };
        let _ = writeln!(
            out,
            "| {} | {} | {:.1} | {:.1}–{:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2} | {:.4} | {:.4} | {angles} | {} | {} | {} |",
            r.method.name(),
            r.step,
            ms(r.timing.frame_seconds),
            ms(r.timing.frame_min),
            ms(r.timing.frame_max),
            ms(r.timing.build_seconds),
            r.timing.samples_per_second / 1e6,
            r.rmse * 255.0,
            r.psnr,
            r.psnr_masked,
            r.ssim,
            r.ssim_masked,
            n.count,
            n.flat,
            if r.pareto { "★" } else { "" },
        );
    }
}

/// The table of an unseen scene: no own-sample normals, the spread and both errors.
fn sweep_table(out: &mut String, s: &SceneResult) {
    out.push_str(
        "| method | step | ms / frame | min–max | Msamples/s | PSNR (dB) | foreground PSNR | SSIM | foreground SSIM | Pareto |\n\
         |---|--:|--:|--:|--:|--:|--:|--:|--:|:-:|\n",
    );
    for r in &s.rows {
        let _ = writeln!(
            out,
            "| {} | {} | {:.1} | {:.1}–{:.1} | {:.1} | {:.2} | {:.2} | {:.4} | {:.4} | {} |",
            r.method.name(),
            r.step,
            ms(r.timing.frame_seconds),
            ms(r.timing.frame_min),
            ms(r.timing.frame_max),
            r.timing.samples_per_second / 1e6,
            r.psnr,
            r.psnr_masked,
            r.ssim,
            r.ssim_masked,
            if r.pareto { "★" } else { "" },
        );
    }
}

/// The CPU model and its core count.
#[must_use]
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, std::num::NonZero::get);
    format!("{cpu}, {cores} cores")
}

/// The load average now (`/proc/loadavg`).
#[must_use]
pub fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

/// The commit the study ran at (`git rev-parse --short=12 HEAD`), or `unknown`.
#[must_use]
pub fn commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .unwrap_or_else(|| "unknown".into())
}

/// Writes `accuracy.md`, the charts and the pictures; returns the paths written.
///
/// # Errors
/// If a file cannot be written.
pub fn write(report: &Report) -> Result<Vec<PathBuf>, Error> {
    let o = &report.options;
    let dir = o.out.join("accuracy");
    std::fs::create_dir_all(&dir)?;
    let mut files = Vec::new();
    for s in &report.scenes {
        let path = dir.join(format!("{}-psnr.svg", s.scene.slug));
        let mut marks: Vec<chart::Mark> = Vec::new();
        for a in &s.auto {
            let label = format!("auto {} dB", a.budget_db);
            match marks.iter_mut().find(|m| m.frame_seconds == a.frame_seconds && m.value == a.psnr) {
                Some(m) => m.label.push_str(&format!(", {}", a.budget_db)),
                None => marks.push(chart::Mark { frame_seconds: a.frame_seconds, value: a.psnr, label }),
            }
        }
        chart::error_vs_time(
            &path,
            &format!("{}: image error against time", s.scene.title),
            &s.rows,
            chart::PSNR,
            &marks,
        )
        .map_err(Error::Chart)?;
        files.push(path);
        if s.scene.group != Group::Analytic {
            let path = dir.join(format!("{}-foreground.svg", s.scene.slug));
            chart::error_vs_time(
                &path,
                &format!("{}: foreground error against time", s.scene.title),
                &s.rows,
                chart::PSNR_MASKED,
                &[],
            )
            .map_err(Error::Chart)?;
            files.push(path);
        }
    }
    let ml = &report.scenes[0];
    let normals_chart = dir.join(format!("{}-normals.svg", ml.scene.slug));
    chart::error_vs_time(
        &normals_chart,
        &format!("{}: normal error against time", ml.scene.title),
        &ml.rows,
        chart::NORMAL_MEAN,
        &[],
    )
    .map_err(Error::Chart)?;
    files.push(normals_chart);

    // The picture grid of Marschner–Lobb 41³.
    let at_grid: Vec<&Row> = ml.rows.iter().filter(|r| r.step == o.grid_step && r.worst.is_some()).collect();
    let mut top = vec![Tile { label: "reference".into(), picture: &ml.references[0] }];
    let mut heat = vec![Tile {
        label: format!("ref vs step x2 {:.1}db", crate::measure::psnr(ml.convergence_rmse)),
        picture: &ml.coarse,
    }];
    for r in &at_grid {
        let (_, p, _) = r.worst.as_ref().expect("kept at the grid step");
        top.push(Tile { label: r.method.name().into(), picture: p });
        heat.push(Tile { label: format!("error {:.2} db", r.psnr), picture: p });
    }
    let grid_path = dir.join(format!("{}-grid.png", ml.scene.slug));
    crate::picture::grid(&grid_path, &top, &heat, &ml.references[0])?;
    files.push(grid_path);

    // The worst case per method of each group: the scene and view with the lowest PSNR at the
    // grid step.
    let mut groups = vec![Group::Scan];
    groups.extend(Group::SWEEPS);
    for g in groups {
        let members: Vec<&SceneResult> = report.scenes.iter().filter(|s| s.scene.group == g).collect();
        if members.is_empty() {
            continue;
        }
        let (mut top, mut heat, mut refs) = (Vec::new(), Vec::new(), Vec::new());
        for method in Method::all() {
            let worst = members
                .iter()
                .filter_map(|s| {
                    s.rows
                        .iter()
                        .find(|r| r.method == method && r.step == o.grid_step)
                        .and_then(|r| r.worst.as_ref().map(|(v, p, psnr)| (*s, *v, p, *psnr)))
                })
                .min_by(|a, b| a.3.total_cmp(&b.3));
            if let Some((s, v, p, psnr)) = worst {
                top.push(Tile { label: format!("{} {} v{v}", method.name(), short(&s.scene.slug)), picture: p });
                heat.push(Tile { label: format!("error {psnr:.1} db"), picture: p });
                refs.push(&s.references[v]);
            }
        }
        // The worst scene's reference first.
        if let (Some(first), Some(s)) = (refs.first().copied(), members.first()) {
            let _ = s;
            top.insert(0, Tile { label: "reference".into(), picture: first });
            heat.insert(0, Tile { label: "(of col. 2)".into(), picture: first });
            refs.insert(0, first);
        }
        if top.len() > 1 {
            let path = dir.join(format!("{}-worst.png", g.slug()));
            crate::picture::grid_per_column(&path, &top, &heat, &refs)?;
            files.push(path);
        }
    }

    // The jitter pair.
    let sphere = report.scenes.iter().find(|s| s.scene.slug == "sphere48").expect("the sphere scene");
    let top: Vec<Tile<'_>> = report
        .jitter
        .iter()
        .map(|v| Tile {
            label: format!("step {} {}", v.step, if v.jitter { "jitter" } else { "no jitter" }),
            picture: &v.picture,
        })
        .collect();
    let heat: Vec<Tile<'_>> =
        report.jitter.iter().map(|v| Tile { label: format!("error {:.2} db", v.psnr), picture: &v.picture }).collect();
    let jitter_path = dir.join(format!("{}-jitter.png", sphere.scene.slug));
    crate::picture::grid(&jitter_path, &top, &heat, &sphere.references[0])?;
    files.push(jitter_path);

    let md_path = o.out.join("accuracy.md");
    std::fs::write(&md_path, markdown(report))?;
    // The figures README and the docs quote: read from the report (a quick run checks they can
    // be), and written with the sections that quote them when this is the committed report.
    let quoted = voxcast_figures::publish(voxcast_figures::Study::Accuracy, &md_path)
        .map_err(|e| Error::Input(format!("{}: {e}", md_path.display())))?;
    files.insert(0, md_path);
    files.extend(quoted);
    Ok(files)
}

/// A slug cut for a tile label.
fn short(slug: &str) -> String {
    slug.chars().take(10).collect()
}

fn method_at(method: Method, step: f32) -> String {
    format!("{} at {}", method.name(), step)
}

fn median_max(v: &mut [f64]) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v.get(v.len() / 2).copied().unwrap_or(f64::NAN), v.last().copied().unwrap_or(f64::NAN))
}

/// Every scene at the grid step.
fn summary(m: &mut String, report: &Report) {
    let step = report.options.grid_step;
    let methods = Method::all();
    let _ = writeln!(m, "\n## All scenes at step {step}\n");
    let _ = write!(
        m,
        "Whole-frame PSNR (dB) / foreground PSNR (dB) / SSIM at step {step}, over the scene's views; best whole-frame PSNR in bold.\n\n| scene |"
    );
    for method in &methods {
        let _ = write!(m, " {} |", method.name());
    }
    let _ = writeln!(m, "\n|---|{}", "--:|".repeat(methods.len()));
    for s in &report.scenes {
        let at = |method: Method| s.rows.iter().find(|r| r.method == method && r.step == step);
        let best = methods.iter().filter_map(|&me| at(me)).map(|r| r.psnr).fold(f64::NEG_INFINITY, f64::max);
        let _ = write!(m, "| {} |", s.scene.title);
        for &method in &methods {
            match at(method) {
                Some(r) => {
                    let psnr = if r.psnr == best { format!("**{:.2}**", r.psnr) } else { format!("{:.2}", r.psnr) };
                    let _ = write!(m, " {psnr} / {:.2} / {:.3} |", r.psnr_masked, r.ssim);
                }
                None => m.push_str(" |"),
            }
        }
        m.push('\n');
    }
}

/// Per-method throughput: the parity of the fast path.
fn throughput(m: &mut String, report: &Report) {
    let _ = writeln!(m, "\n## Throughput per method\n");
    let _ = writeln!(
        m,
        "Samples taken per second of ray casting (one thread), median and range over every row of every scene, and \
         the fraction of samples leapt by empty-space skipping. Each method runs its own default path \
         (`RenderSettings::default()`, `simd: true`): where a method has no lane (SIMD) path it runs the scalar loop, \
         and where it does not leap it leaps nothing; both show here.\n"
    );
    let _ = writeln!(m, "| method | median Msamples/s | min | max | samples leapt | rows |\n|---|--:|--:|--:|--:|--:|");
    for method in Method::all() {
        let mut v: Vec<f64> = report
            .scenes
            .iter()
            .flat_map(|s| s.rows.iter().filter(move |r| r.method == method).map(|r| r.timing.samples_per_second / 1e6))
            .collect();
        if v.is_empty() {
            continue;
        }
        let (taken, leapt) = report
            .scenes
            .iter()
            .flat_map(|s| s.rows.iter().filter(move |r| r.method == method))
            .fold((0u64, 0u64), |(a, b), r| (a + r.timing.samples, b + r.timing.samples_leapt));
        v.sort_by(f64::total_cmp);
        let _ = writeln!(
            m,
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} % | {} |",
            method.name(),
            v[v.len() / 2],
            v[0],
            v[v.len() - 1],
            100.0 * leapt as f64 / (taken + leapt).max(1) as f64,
            v.len()
        );
    }
}

/// Normal error of every method at the same positions, and the verdict on the paper's claim.
fn normals_section(m: &mut String, report: &Report) {
    let step = report.options.grid_step;
    let methods = Method::all();
    let _ = writeln!(m, "\n## Normal error at the same positions\n");
    let _ = writeln!(
        m,
        "Mean angle (°) between each method's gradient and the truth's, and `flat` (positions the method shades \
         flat: its gradient at or below the zero bound, or the true gradient vanishes), at the same positions for \
         every method: the samples the truth makes visible along the first view's rays at step {step}, up to the \
         truth's early termination. Levoy's normal is what its pipeline shows between voxels, its central-difference \
         voxel gradients interpolated trilinearly, which is also the interpolated-central-differences method's \
         gradient: the two columns agree by construction, and Levoy's pipeline differs from it only in what it \
         interpolates (shaded colours, not normals). The truth is the closed form, or for scans the full resolution \
         reconstructed with `{}`.\n",
        report.scan_reference.name()
    );
    let _ = write!(m, "| scene | positions |");
    for method in &methods {
        let _ = write!(m, " {} |", method.name());
    }
    let _ = writeln!(m, "\n|---|--:|{}", "--:|".repeat(methods.len()));
    let (mut eq6_wins, mut total) = (0, 0);
    for s in &report.scenes {
        let n = s.normals_same.first().map_or(0, |(_, a)| a.count + a.flat);
        let _ = write!(m, "| {} | {n} |", s.scene.title);
        for (_, a) in &s.normals_same {
            if a.count > 0 {
                let _ = write!(m, " {:.2} (flat {}) |", a.mean, a.flat);
            } else {
                let _ = write!(m, " – (flat {}) |", a.flat);
            }
        }
        m.push('\n');
        let get = |me: Method| s.normals_same.iter().find(|(x, _)| *x == me).map(|(_, a)| a.mean);
        if let (Some(e), Some(l)) = (get(Method::EQ6), get(Method::Levoy(voxcast_core::RgboPrecision::U8))) {
            if s.normals_same.iter().all(|(_, a)| a.count > 0) {
                total += 1;
                eq6_wins += usize::from(e < l);
            }
        }
    }
    let _ = writeln!(
        m,
        "\n**The paper's claim, like for like**: eq. 6's normal is closer to the truth than Levoy's (interpolated \
         central differences) in {eq6_wins} of {total} scenes at the same positions. {}",
        if eq6_wins * 2 > total {
            "The claim holds on most scenes by normal error."
        } else if eq6_wins == 0 {
            "The claim does not hold by normal error on any scene here."
        } else {
            "The claim holds only on a minority of the scenes by normal error: it depends on the data (eq. 6's \
             one-voxel difference keeps more of a near-Nyquist signal; the smoother central differences win on \
             well-sampled, noisy or quantised data)."
        }
    );
}

/// Which method to pick on each real scan, by budget: the cheapest measured configuration
/// meeting it, and auto's pick.
fn recommendations(m: &mut String, report: &Report) {
    let scans: Vec<&SceneResult> = report.scenes.iter().filter(|s| s.scene.group == Group::Scan).collect();
    let _ = writeln!(m, "\n## Which method for a real scan\n");
    if scans.is_empty() {
        let _ = writeln!(m, "No real scan in this run: {}.", report.scans_skipped.as_deref().unwrap_or("skipped"));
        return;
    }
    let _ = writeln!(
        m,
        "The cheapest configuration of the sweep that meets each whole-frame PSNR budget on each scan (against its own \
         full resolution), its foreground PSNR, and what auto picks.\n"
    );
    let _ = writeln!(
        m,
        "| scan | budget (dB) | cheapest meeting | ms | foreground PSNR | cheapest fused | ms | auto's pick | ms | measured PSNR |\n|---|--:|---|--:|--:|---|--:|---|--:|--:|"
    );
    for s in &scans {
        for a in &s.auto {
            let row_of = |c: Option<(Method, f32, f64)>| {
                c.and_then(|(me, st, _)| s.rows.iter().find(|r| r.method == me && r.step == st))
            };
            let cell = |r: Option<&Row>| match r {
                Some(r) => format!("{} | {:.1}", method_at(r.method, r.step), ms(r.timing.frame_seconds)),
                None => "none in the sweep | –".into(),
            };
            let cheapest = row_of(a.cheapest);
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {} | {} | {:.1} | {:.2} |",
                s.scene.title,
                a.budget_db,
                cell(cheapest),
                cheapest.map_or("–".into(), |r| format!("{:.2}", r.psnr_masked)),
                cell(row_of(a.cheapest_fused)),
                method_at(Method::Fused(a.choice.reconstruction), a.choice.step),
                ms(a.frame_seconds),
                a.psnr
            );
        }
    }
}

fn auto_section(m: &mut String, report: &Report) {
    let _ = writeln!(m, "\n## `quality = auto`, out of sample\n");
    let _ = writeln!(
        m,
        "**What ships, and what was tried.** The service and the viewer choose by *probing*, not by this model \
         (`voxcast_core::quality_probe`): small probe frames of the very view, at the candidates in the model's cost \
         order and at the converged render, and the cheapest candidate whose measured PSNR meets the budget plus a \
         margin. Tried, in order: the model alone (this section: fitted on the analytic scenes, it misses most \
         budgets above 25 dB on real scans, see the oracle study); probing at several probe sizes, reference steps \
         and margins, each scored against a brute-force oracle on every real volume of the shared data \
         ([accuracy/oracle.md](accuracy/oracle.md), `scripts/oracle.sh --doc`), the way shipped picked from them by a \
         stated rule and scored leave-one-volume-out (each volume with the way the rule picks from the others). The \
         model below now only orders the probes' candidates and prices renders at admission.\n"
    );
    let _ = writeln!(
        m,
        "`voxcast_core::quality::choose` reads the scene's features in one bounded pass, predicts every fused \
         method's whole-frame RMSE at every step and returns the cheapest method and step predicted to meet the \
         budget; when none is, the cheapest predicted within {} dB of the best prediction, never a step outside the \
         fitted range (the server says `X-Auto-Meets-Budget: false` and `X-Auto-Shortfall-Db`). The picks below are \
         the shipped model's, `quality::MODEL` as committed (section *Fitted model*), **fitted on the analytic scenes \
         only**; every other scene is out of sample. Budgets {:?} dB (whole-frame PSNR, the unit of `budget_db`). *Cheapest meeting*: the fastest measured \
         configuration of the sweep whose PSNR meets the budget; the ratio is auto's frame time over it.\n",
        voxcast_core::quality::KNEE_DB,
        BUDGETS_DB
    );
    let _ = writeln!(
        m,
        "| scene | slope | curvature | roughness | turning | occupied | visible voxels | feature pass (ms) |\n|---|--:|--:|--:|--:|--:|--:|--:|"
    );
    for s in &report.scenes {
        let f = &s.features;
        let _ = writeln!(
            m,
            "| {} | {:.4} | {:.5} | {:.3} | {:.4} | {:.2} | {} | {:.1} |",
            s.scene.title,
            f.slope,
            f.curvature,
            f.roughness,
            f.turning,
            f.occupied,
            f.visible,
            ms(s.feature_seconds)
        );
    }
    let max_feature = report.scenes.iter().map(|s| s.feature_seconds).fold(0.0, f64::max);
    let _ = writeln!(
        m,
        "\nThe feature pass visits at most {} voxels (a regular sub-lattice of larger volumes); its longest here took \
         {:.1} ms of one thread.\n",
        voxcast_core::quality::FEATURE_VOXELS,
        ms(max_feature)
    );
    let _ = writeln!(
        m,
        "| scene | budget (dB) | pick | predicted PSNR | measured PSNR | foreground PSNR | met | ms / frame | cheapest meeting | its ms | ratio | cheapest fused | its ms | ratio |\n\
         |---|--:|---|--:|--:|--:|:-:|--:|---|--:|--:|---|--:|--:|"
    );
    for s in &report.scenes {
        for a in &s.auto {
            let cell = |best: Option<(Method, f32, f64)>, ratio: Option<f64>| match (best, ratio) {
                (Some((method, step, t)), Some(r)) => format!("{} | {:.1} | {r:.2}", method_at(method, step), ms(t)),
                _ => "none in the sweep | – | –".to_owned(),
            };
            let _ = writeln!(
                m,
                "| {} | {} | {}{} | {:.2} | {:.2} | {:.2} | {} | {:.1} | {} | {} |",
                s.scene.title,
                a.budget_db,
                method_at(Method::Fused(a.choice.reconstruction), a.choice.step),
                if a.choice.meets_budget {
                    String::new()
                } else {
                    format!(" (knee, short {:.1} dB)", a.choice.shortfall_db)
                },
                a.choice.predicted_psnr,
                a.psnr,
                a.psnr_masked,
                if a.met() { "yes" } else { "**no**" },
                ms(a.frame_seconds),
                cell(a.cheapest, a.time_ratio()),
                cell(a.cheapest_fused, a.time_ratio_fused()),
            );
        }
    }
    let _ = writeln!(m, "\n### Per scene\n");
    let _ = writeln!(
        m,
        "| scene | out of sample | budgets met / meetable | median ratio | worst ratio |\n|---|:-:|--:|--:|--:|"
    );
    for s in &report.scenes {
        let (met, meetable, mut r, _) = auto::tally(std::iter::once(s));
        let (med, max) = median_max(&mut r);
        let _ = writeln!(
            m,
            "| {} | {} | {met} / {meetable} | {med:.2} | {max:.2} |",
            s.scene.title,
            if auto::unseen(s) { "yes" } else { "no (fitted)" }
        );
    }
    for (name, pick) in
        [("out of sample (every scene not fitted on)", true), ("in sample (the analytic scenes)", false)]
    {
        let (met, meetable, mut r, mut rf) = auto::tally(report.scenes.iter().filter(|s| auto::unseen(s) == pick));
        let (med, max) = median_max(&mut r);
        let (med_f, max_f) = median_max(&mut rf);
        let pct = if meetable > 0 { 100.0 * met as f64 / meetable as f64 } else { f64::NAN };
        let _ = writeln!(
            m,
            "\n- **{name}**: met {met} of the {meetable} budgets that some configuration of the sweep meets ({pct:.0} %); \
             frame time over the cheapest meeting configuration: median {med:.2}x, worst {max:.2}x; over the cheapest \
             meeting fused one: median {med_f:.2}x, worst {max_f:.2}x."
        );
        if pick {
            let ok = |b: bool| if b { "met" } else { "**not met**" };
            let _ = writeln!(
                m,
                "  Targets: budgets met >= 90 %: {}; median ratio <= 1.3x: {}; worst <= 3x: {}.",
                ok(pct >= 90.0),
                ok(med <= 1.3),
                ok(max <= 3.0)
            );
        }
    }
}

/// The shipped model against the fit of this run's analytic rows.
fn model_section(m: &mut String, report: &Report) {
    use voxcast_core::quality::MODEL;
    let _ = writeln!(m, "\n## Fitted model\n");
    let _ = writeln!(
        m,
        "Fitted by `benches/accuracy/src/fit.rs` on the fused rows of the analytic scenes only (method in its docs). \
         Committed: `MODEL`, generated into `core/src/quality_fit.rs` with the record of its fit in \
         `docs/accuracy/fit.json` (what the service and the viewer use, and what the picks above used); *this run*: \
         the same fit of this run's analytic rows, not used. `cargo run --release -p voxcast-accuracy -- --refit` \
         ships a refit (the error terms depend only on RMSE, which is deterministic; the costs come from timings and \
         move with the machine and its load).\n"
    );
    let _ = writeln!(
        m,
        "| term | committed | this run |\n|---|--:|--:|\n| step: ln b | {:.4} | {:.4} |\n| step: q | {:.4} | {:.4} |\n| steps fitted | {}–{} | {}–{} |",
        MODEL.ln_b,
        report.fitted.ln_b,
        MODEL.q,
        report.fitted.q,
        MODEL.min_step,
        MODEL.max_step,
        report.fitted.min_step,
        report.fitted.max_step
    );
    for f in report.fitted.methods.iter() {
        let n = f.reconstruction.name();
        let c = MODEL.methods.iter().find(|c| c.reconstruction == f.reconstruction);
        let cv = |g: fn(&voxcast_core::quality::MethodModel) -> String| c.map_or("–".into(), g);
        let _ = writeln!(
            m,
            "| {n}: floor shading | {} | {:.5} |\n| {n}: floor position | {} | {:.5} |\n| {n}: margin (dB) | {} | {:.2} |\n| {n}: cost per sample | {} | {:.2} |\n| {n}: leaps | {} | {} |",
            cv(|c| format!("{:.5}", c.shading)),
            f.shading,
            cv(|c| format!("{:.5}", c.position)),
            f.position,
            cv(|c| format!("{:.2}", c.margin_db)),
            f.margin_db,
            cv(|c| format!("{:.2}", c.cost)),
            f.cost,
            cv(|c| c.leaps.to_string()),
            f.leaps
        );
    }
}

/// Refinement passes (`passes=N`: jittered passes averaged) against single frames at smaller
/// steps, error against CPU time.
fn passes_section(m: &mut String, report: &Report) {
    let _ = writeln!(m, "\n## Refinement passes against a smaller step\n");
    let _ = writeln!(
        m,
        "The viewer's idle refinement and the service's `passes=N` average N passes whose ray starts are shifted by a \
         fixed low-discrepancy sequence of step fractions (`voxcast_core::passes`; so rows with jitter off and 16 \
         passes are jittered too). Time is the thread CPU time of all passes (median of {} repeats), one thread.\n",
        report.options.frames.min(3)
    );
    for t in &report.passes {
        let _ =
            writeln!(m, "### {}\n\n{}\n{}", t.title, crate::passes::table(&t.rows), crate::passes::summary(&t.rows));
    }
}

/// Jitter at low rates, and eq. 1 on and off.
fn variants_section(m: &mut String, report: &Report) {
    let _ = writeln!(m, "\n## Jittered ray starts at low sampling rates\n");
    let _ = writeln!(
        m,
        "Eq. 6 on the sphere at steps {:?}, rays starting on the sampling lattice and jittered by a fixed per-pixel \
         fraction of a step (`jitter`).\n",
        crate::variants::JITTER_STEPS
    );
    let _ = writeln!(m, "| step | jitter | ms / frame | RMSE (/255) | PSNR (dB) | SSIM |\n|--:|:-:|--:|--:|--:|--:|");
    for v in &report.jitter {
        let _ = writeln!(
            m,
            "| {} | {} | {:.1} | {:.2} | {:.2} | {:.4} |",
            v.step,
            if v.jitter { "on" } else { "off" },
            ms(v.frame_seconds),
            v.rmse * 255.0,
            v.psnr,
            v.ssim
        );
    }
    let _ = writeln!(m, "\n![jitter pairs](accuracy/sphere48-jitter.png)");
    passes_section(m, report);
    let e = &report.eq1;
    let ml = &report.scenes[0];
    let _ = writeln!(m, "\n## Eq. 1 gradient-scaled opacity\n");
    let _ = writeln!(
        m,
        "{} with eq. 1 on (`gradient_opacity = {}`), against its own reference (convergence {:.1} dB), every method at \
         step {}, next to the same without eq. 1.\n",
        e.scene.title,
        crate::variants::EQ1_REFERENCE,
        crate::measure::psnr(e.convergence_rmse),
        report.options.grid_step
    );
    let _ = writeln!(
        m,
        "| method | PSNR off (dB) | PSNR on (dB) | SSIM off | SSIM on | ms off | ms on |\n|---|--:|--:|--:|--:|--:|--:|"
    );
    for v in &e.rows {
        if let Some(off) = ml.rows.iter().find(|r| r.method == v.method && r.step == v.step) {
            let _ = writeln!(
                m,
                "| {} | {:.2} | {:.2} | {:.4} | {:.4} | {:.1} | {:.1} |",
                v.method.name(),
                off.psnr,
                v.psnr,
                off.ssim,
                v.ssim,
                ms(off.timing.frame_seconds),
                ms(v.frame_seconds)
            );
        }
    }
}

fn markdown(report: &Report) -> String {
    let o = &report.options;
    let c = &report.conclusions;
    let ml = &report.scenes[0];
    let mut m = String::new();
    let _ = writeln!(m, "# Accuracy against speed: every method against ground truth\n");
    let _ = writeln!(
        m,
        "Generated by `cargo run --release -p voxcast-accuracy -- {}--out docs` (`benches/accuracy/`; issues 6 and 11). \
         Do not edit by hand: rerun it.{}\n",
        if o.quick { "--quick " } else { "" },
        if o.quick {
            " **This is a quick run (tiny images, two steps, coarse references): its numbers are only a smoke test.**"
        } else {
            ""
        },
    );
    let _ = writeln!(
        m,
        "- **Run**: {} UTC, commit `{}`, {}, load average {} at the end; {:.0} s wall clock; {} frames timed per \
         point (median, min–max shown), CPU time of the rendering thread{}.",
        voxcast_figures::utc_now(),
        commit(),
        machine(),
        load(),
        report.elapsed_seconds,
        o.frames,
        if crate::measure::HAS_THREAD_CPU_CLOCK {
            " (`CLOCK_THREAD_CPUTIME_ID`)"
        } else {
            " (wall clock: no thread clock here)"
        }
    );
    let _ = writeln!(
        m,
        "- **Methods**: {} (every reconstruction of `Reconstruction::ALL`, and Levoy's pipeline with 8-bit and f32 RGBO).",
        Method::all().iter().map(|me| format!("`{}`", me.name())).collect::<Vec<_>>().join(", ")
    );
    if let Some(why) = &report.scans_skipped {
        let _ = writeln!(m, "- **Real scans skipped**: {why}.");
    }
    let _ = writeln!(m, "\n## Conclusions for {}\n", ml.scene.title);
    let _ = writeln!(m, "- **Most accurate method:** {}", c.most_accurate);
    let _ = writeln!(m, "- **Fastest within 1 dB of it:** {}", c.fastest_within_1db);
    let _ = writeln!(
        m,
        "- **The paper's claim** that the eq. 6 gradient is \"more accurate\" (section 3.1), here by image PSNR and \
         the normal error at each method's own shaded samples (the like-for-like normals are in their own section):"
    );
    for line in &c.eq6_claim {
        let _ = writeln!(m, "  - {line}");
    }
    recommendations(&mut m, report);
    summary(&mut m, report);
    throughput(&mut m, report);
    normals_section(&mut m, report);
    auto_section(&mut m, report);

    // Real scans and sweeps.
    let mut groups = vec![Group::Scan];
    groups.extend(Group::SWEEPS);
    for g in groups {
        let members: Vec<&SceneResult> = report.scenes.iter().filter(|s| s.scene.group == g).collect();
        if members.is_empty() {
            continue;
        }
        let _ = writeln!(m, "\n## {}\n", g.title());
        let _ = writeln!(m, "{}\n", group_text(g, report));
        if dir_has(report, &format!("{}-worst.png", g.slug())) {
            let _ = writeln!(
                m,
                "![worst case per method](accuracy/{}-worst.png)\n\nThe worst case per method at step {}: the scene and \
                 view (`v0`…) with the lowest PSNR; the first column is that of the second column's reference. Bottom: \
                 per-pixel error against each one's own reference (black 0, pale yellow {HEAT_FULL_SCALE} or more).\n",
                g.slug(),
                o.grid_step
            );
        }
        for s in members {
            let _ = writeln!(
                m,
                "### {}\n\n{} voxels {:?}, spacing {:?}, {} view(s), {}x{} pixels, reference step {} (convergence {:.1} dB).\n",
                s.scene.title,
                crate::volumes::type_name(s.scene.volume.voxel_type()),
                s.scene.volume.dims(),
                s.scene.volume.spacing().to_array(),
                s.scene.views.len(),
                s.size.0,
                s.size.1,
                s.reference_step,
                crate::measure::psnr(s.convergence_rmse)
            );
            let _ = writeln!(
                m,
                "![{t}](accuracy/{slug}-psnr.svg)\n\n![{t} foreground](accuracy/{slug}-foreground.svg)\n",
                t = s.scene.title,
                slug = s.scene.slug
            );
            sweep_table(&mut m, s);
        }
    }

    variants_section(&mut m, report);

    let _ = writeln!(m, "\n## How it is measured\n");
    let _ = writeln!(
        m,
        "- **Reference renderer** (`benches/accuracy/src/measure.rs`): shares only the camera's rays (`RaySetup`) with \
         the core. Classification (the transfer function evaluated continuously, no lookup table), opacity correction \
         `1 - (1 - alpha)^(step)`, Blinn–Phong with the flat-colour blend (two-sided headlight, the core's default \
         material; unlike the core it keeps highlights under 1/1024), front-to-back compositing and the background are \
         written again in the study's code. A test renders a scene with both and bounds their difference \
         (`benches/accuracy/tests/reference.rs`)."
    );
    let _ = writeln!(
        m,
        "- **Analytic truth**: the closed form (`Field::value`, `Field::gradient`, and a clamped ramp for the label \
         and plateau scenes), under the core's border convention (`f(clamp(p))` in the outer half voxel)."
    );
    let _ = writeln!(
        m,
        "- **Real scans**: the methods render the scan reduced by 2 (`volumes::reduce_by_2`: a [1 2 1]/4 binomial per \
         axis, then the mean of two linear taps over each output voxel's footprint, `ceil(n/2)` voxels over the same \
         box: on even axes exactly [1 3 3 1]/8, response 0.35 at the new Nyquist frequency where a 2x2x2 box alone \
         passes 0.71; the voxel type is kept). The reference is the full-resolution scan reconstructed with `{}` (the \
         method with the best PSNR at the finest step over the analytic scenes of this run) at step {} voxels of the \
         reduced scan, same views and transfer function (in data units). **What this measures**: how close each method \
         on a half-resolution scan comes to the best this renderer can make of the full-resolution one — \
         reconstruction of detail lost below the new Nyquist frequency, staircasing, normals and sampling. **What it \
         cannot**: any error the full-resolution scan itself carries (it is not the anatomy), and it favours methods \
         that resemble the reference's own filter; a method scoring above another by less than the reference's own \
         error (its convergence, and the gap between methods on the analytic scenes) is not shown better.",
        report.scan_reference.name(),
        o.scans.reference_step
    );
    let _ = writeln!(
        m,
        "- **Image error**: whole-frame RMSE over all pixels and R, G, B (8-bit output against the f32 reference), PSNR \
         = 20 log10(1 / RMSE), pooled over the views; **foreground** PSNR and SSIM over the pixels either image covers \
         (the reference's opacity at least half an 8-bit level, or a method's pixel not the black background). SSIM: \
         Wang et al. 2004 (11x11 Gaussian, sigma 1.5), per R, G, B, as scikit-image computes it."
    );
    let _ = writeln!(
        m,
        "- **Time**: `Prepared::render` with `parallel: false`, the first view, {} frames per point: median and \
         min–max (error bars on every chart); a Levoy frame includes its RGBO build (T1).",
        o.frames
    );
    let _ = writeln!(
        m,
        "- **Pareto front** (★, black line): configurations no other is both faster and more accurate than.\n"
    );

    let _ = writeln!(m, "## Analytic scenes\n");
    for s in report.scenes.iter().filter(|s| s.scene.group == Group::Analytic) {
        let _ = writeln!(m, "\n### {}\n", s.scene.title);
        let _ = writeln!(m, "![{} PSNR against time](accuracy/{}-psnr.svg)\n", s.scene.title, s.scene.slug);
        if std::ptr::eq(s, ml) {
            let _ =
                writeln!(m, "![{} normal error against time](accuracy/{}-normals.svg)\n", s.scene.title, s.scene.slug);
        }
        let _ = writeln!(
            m,
            "Reference step {}, convergence against twice it {:.1} dB. Normal columns: at the samples each method itself \
             shades (Levoy's at its voxels), as in earlier runs.\n",
            s.reference_step,
            crate::measure::psnr(s.convergence_rmse)
        );
        table(&mut m, &s.rows);
        if std::ptr::eq(s, ml) {
            let _ = writeln!(
                m,
                "\n![picture grid](accuracy/{}-grid.png)\n\nTop: the reference, then each method at step {}. Bottom: \
                 per-pixel error (black 0, pale yellow {HEAT_FULL_SCALE} or more).",
                s.scene.slug, o.grid_step
            );
        }
    }
    model_section(&mut m, report);
    let _ = writeln!(m, "\n## Options of this run\n\n```text\n{:#?}\n```", o);
    m
}

fn dir_has(report: &Report, name: &str) -> bool {
    report.files.iter().any(|f| f.ends_with(name)) || report.options.out.join("accuracy").join(name).is_file()
}

fn group_text(g: Group, report: &Report) -> String {
    match g {
        Group::Scan => format!(
            "Each scan reduced by 2 against its full resolution (reconstructed with `{}`); see *How it is measured* for \
             what this reference can and cannot say.",
            report.scan_reference.name()
        ),
        Group::Noise => format!(
            "Gaussian noise of standard deviation {:?} of the value range added to Marschner–Lobb 41³ and to the CT \
             head reduced by 2; the truth is the noise-free field or the noise-free full-resolution scan.",
            crate::volumes::NOISE_LEVELS
        ),
        Group::Quantisation => "The sphere's distance field stored as u8, u16 and f32 (its range mapped onto the type's), \
             the same narrow shell: terracing where a shell spans few levels."
            .into(),
        Group::Anisotropy => "The sphere sampled with z spacing exactly 3x x and y (49x49x17), the paper's MRI head being \
             anisotropic; steps are in voxels of the smallest spacing."
            .into(),
        Group::Segmented => "A binary label map (u8, 0 and 255) of a ball; the truth is the ball with a one-voxel ramp \
             across its exact surface, the opacity peak at the ramp's middle: Catmull–Rom's overshoot and eq. 6's \
             staircase against the smoother filters."
            .into(),
        Group::Homogeneous => "A plateau of constant value inside radius 0.45 falling to 0 at 0.75, translucent, so \
             rays cross its zero-gradient interior: the flat-shading rule is exercised (the `flat` counts of the normal \
             section are non-zero)."
            .into(),
        Group::TfWidth => "Marschner–Lobb 61³ under the narrow iso shell and under a wide opacity ramp.".into(),
        Group::Analytic => String::new(),
    }
}

/// The `--volume` report.
#[must_use]
pub fn volume_markdown(s: &SceneResult, path: &std::path::Path, reference: voxcast_core::Reconstruction) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# Accuracy against speed on {}\n", path.display());
    let _ = writeln!(
        m,
        "The file reduced by 2 ({:?} voxels) against its full resolution ({}), reconstructed with `{}` (the method the \
         committed model predicts most accurate on it), {} view(s), {}x{} pixels, reference step {} (convergence {:.1} \
         dB). Load average {}.\n",
        s.scene.volume.dims(),
        match &s.scene.truth {
            crate::scenes::Truth::Scan { volume, .. } => format!("{:?}", volume.dims()),
            crate::scenes::Truth::Analytic(_) => "analytic".into(),
        },
        reference.name(),
        s.scene.views.len(),
        s.size.0,
        s.size.1,
        s.reference_step,
        crate::measure::psnr(s.convergence_rmse),
        load()
    );
    let front: Vec<String> = s
        .rows
        .iter()
        .filter(|r| r.pareto)
        .map(|r| format!("{} ({:.1} ms, {:.2} dB)", method_at(r.method, r.step), ms(r.timing.frame_seconds), r.psnr))
        .collect();
    let _ = writeln!(m, "**Pareto front**: {}.\n", front.join(", "));
    let _ = writeln!(m, "## Auto's picks (committed model)\n");
    let _ = writeln!(
        m,
        "| budget (dB) | pick | predicted | measured PSNR | met | ms | cheapest meeting | its ms |\n|--:|---|--:|--:|:-:|--:|---|--:|"
    );
    for a in &s.auto {
        let _ = writeln!(
            m,
            "| {} | {}{} | {:.2} | {:.2} | {} | {:.1} | {} | {} |",
            a.budget_db,
            method_at(Method::Fused(a.choice.reconstruction), a.choice.step),
            if a.choice.meets_budget {
                String::new()
            } else {
                format!(" (knee, short {:.1} dB)", a.choice.shortfall_db)
            },
            a.choice.predicted_psnr,
            a.psnr,
            if a.met() { "yes" } else { "no" },
            ms(a.frame_seconds),
            a.cheapest.map_or("none".into(), |(me, st, _)| method_at(me, st)),
            a.cheapest.map_or("–".into(), |(_, _, t)| format!("{:.1}", ms(t))),
        );
    }
    let _ = writeln!(m, "\n## Every configuration\n\n![chart](accuracy-volume-psnr.svg)\n");
    sweep_table(&mut m, s);
    m
}
