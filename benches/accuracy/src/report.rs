//! The written report: `accuracy.md` with its conclusions, tables, charts and picture grid.

use crate::auto::{BUDGETS_DB, Fit};
use crate::measure::Picture;
use crate::picture::{HEAT_FULL_SCALE, Tile};
use crate::scenes::Method;
use crate::{Conclusions, EARLY_TERMINATION, Error, Report, Row, SceneResult, chart};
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
    let mut bests: Vec<&Row> = Method::ALL.iter().map(|&m| best_of(rows, m)).collect();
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
    let eq6_claim = Method::ALL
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
        "| method | step | ms / frame | of which T1 | Msamples/s | RMSE (/255) | PSNR (dB) | SSIM | normal error mean \
         (°) | p95 (°) | max (°) | normals | flat | Pareto |\n|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|:-:|\n",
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
            "| {} | {} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.4} | {angles} | {} | {} | {} |",
            r.method.name(),
            r.step,
            ms(r.timing.frame_seconds),
            ms(r.timing.build_seconds),
            r.timing.samples_per_second / 1e6,
            r.rmse * 255.0,
            r.psnr,
            r.ssim,
            n.count,
            n.flat,
            if r.pareto { "★" } else { "" },
        );
    }
}

/// Writes `accuracy.md`, the charts and the picture grid; returns the paths written.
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
        // Budgets that picked the same configuration share one mark.
        let mut marks: Vec<(voxcast_core::quality::AutoChoice, chart::Mark, Vec<String>)> = Vec::new();
        for a in s.auto.iter().filter(|a| a.fit == Fit::Committed) {
            let same = |c: &voxcast_core::quality::AutoChoice| {
                (c.reconstruction, c.step) == (a.choice.reconstruction, a.choice.step)
            };
            match marks.iter_mut().find(|(c, _, _)| same(c)) {
                Some((_, _, budgets)) => budgets.push(a.budget_db.to_string()),
                None => marks.push((
                    a.choice,
                    chart::Mark { frame_seconds: a.frame_seconds, value: a.psnr, label: String::new() },
                    vec![a.budget_db.to_string()],
                )),
            }
        }
        let marks: Vec<chart::Mark> = marks
            .into_iter()
            .map(|(_, mark, budgets)| chart::Mark { label: format!("auto {} dB", budgets.join(", ")), ..mark })
            .collect();
        chart::error_vs_time(
            &path,
            &format!("{}: image error against time", s.scene.title),
            &s.rows,
            chart::PSNR,
            &marks,
        )
        .map_err(Error::Chart)?;
        files.push(path);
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

    // The picture grid: the reference and every method at the grid step, heat maps below.
    let at_grid: Vec<(&Row, Picture)> =
        ml.rows.iter().filter(|r| r.step == o.grid_step).map(|r| (r, Picture::from_image(&r.timing.image))).collect();
    let mut top = vec![Tile { label: "reference".into(), picture: &ml.reference }];
    let mut heat = vec![Tile {
        label: format!("ref vs step x2 {:.1}db", crate::measure::psnr(ml.convergence_rmse)),
        picture: &ml.coarse,
    }];
    for (r, p) in &at_grid {
        top.push(Tile { label: r.method.name().into(), picture: p });
        heat.push(Tile { label: format!("error {:.2} db", r.psnr), picture: p });
    }
    let grid_path = dir.join(format!("{}-grid.png", ml.scene.slug));
    crate::picture::grid(&grid_path, &top, &heat, &ml.reference)?;
    files.push(grid_path);

    // The jitter pair: each low step without and with jitter, heat maps below.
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
    crate::picture::grid(&jitter_path, &top, &heat, &sphere.reference)?;
    files.push(jitter_path);

    let md_path = o.out.join("accuracy.md");
    std::fs::write(&md_path, markdown(report))?;
    files.insert(0, md_path);
    Ok(files)
}

/// Every scene at the grid step: PSNR and mean normal error per method, and what eq. 6 against
/// interpolated central differences shows across grid resolutions.
fn summary(m: &mut String, report: &Report) {
    let step = report.options.grid_step;
    let _ = writeln!(m, "\n## All scenes at step {step}\n");
    let _ = write!(m, "PSNR (dB) / SSIM / mean normal error (°) at step {step}; best PSNR in bold.\n\n| scene |");
    for method in Method::ALL {
        let _ = write!(m, " {} |", method.name());
    }
    let _ = writeln!(m, "\n|---|{}", "--:|".repeat(Method::ALL.len()));
    fn at(s: &SceneResult, method: Method, step: f32) -> Option<&Row> {
        s.rows.iter().find(|r| r.method == method && r.step == step)
    }
    for s in &report.scenes {
        let best =
            Method::ALL.iter().filter_map(|&me| at(s, me, step)).map(|r| r.psnr).fold(f64::NEG_INFINITY, f64::max);
        let _ = write!(m, "| {} |", s.scene.title);
        for method in Method::ALL {
            match at(s, method, step) {
                Some(r) => {
                    let psnr = if r.psnr == best { format!("**{:.2}**", r.psnr) } else { format!("{:.2}", r.psnr) };
                    let angle = if r.normals.count > 0 { format!("{:.2}", r.normals.mean) } else { "–".into() };
                    let _ = write!(m, " {psnr} / {:.3} / {angle} |", r.ssim);
                }
                None => {
                    let _ = write!(m, " |");
                }
            }
        }
        m.push('\n');
    }
    // eq. 6 against central differences, coarse and fine Marschner–Lobb.
    let normal = |slug: &str, method: Method| {
        report.scenes.iter().find(|s| s.scene.slug == slug).and_then(|s| at(s, method, step)).map(|r| r.normals.mean)
    };
    let central = Method::Fused(voxcast_core::Reconstruction::TrilinearCentral);
    if let (Some(e41), Some(c41), Some(e81), Some(c81)) =
        (normal("ml41", Method::EQ6), normal("ml41", central), normal("ml81", Method::EQ6), normal("ml81", central))
    {
        if e41 < c41 && e81 > c81 {
            let _ = writeln!(
                m,
                "\nEq. 6 beats interpolated central differences at 41³ ({e41:.1}° against {c41:.1}°) and loses at 81³ \
                 ({e81:.1}° against {c81:.1}°). The likely reason: at 41³ the Marschner–Lobb rings are close to the grid's Nyquist \
                 limit, where a central difference over two voxels (then trilinearly blurred) keeps far less of \
                 the radial derivative than eq. 6's one-voxel difference; at 81³ the signal is well sampled and \
                 the second-order, continuous central differences win over eq. 6's first-order gradient, which \
                 jumps at every cell face."
            );
        }
    }
}

fn method_at(method: Method, step: f32) -> String {
    format!("{} at {}", method.name(), step)
}

/// Where `quality = auto` lands, per scene and budget, for the committed and the leave-one-out
/// model.
fn auto_section(m: &mut String, report: &Report) {
    let _ = writeln!(m, "\n## `quality = auto`\n");
    let _ = writeln!(
        m,
        "`voxcast_core::quality::choose(volume, transfer_function, budget_db)` (the server's `quality=auto&budget_db=`, \
         the viewer's *auto* control) reads the features of the scene tabled below in one pass over the voxels, predicts every \
         fused method's RMSE at every step with the fitted model below, and returns the cheapest method and \
         step predicted to meet the PSNR budget (module docs of `core/src/quality.rs`). Each scene's PSNR chart \
         marks the committed model's picks for budgets {:?} dB with black crosses. *Cheapest meeting* is the \
         fastest configuration of the sweep whose measured PSNR meets the budget (on the Pareto front by \
         construction); the ratio is auto's frame time over its. *Leave one out* refits the model on the other \
         scenes first: the committed model was fitted on these very scenes, so only that row is out of sample.\n",
        BUDGETS_DB
    );
    let _ = writeln!(
        m,
        "| scene | slope | curvature | roughness | turning | occupied | visible voxels |\n|---|--:|--:|--:|--:|--:|--:|"
    );
    for s in &report.scenes {
        let f = &s.features;
        let _ = writeln!(
            m,
            "| {} | {:.4} | {:.5} | {:.3} | {:.4} | {:.2} | {} |",
            s.scene.title, f.slope, f.curvature, f.roughness, f.turning, f.occupied, f.visible
        );
    }
    let _ = writeln!(
        m,
        "\n| scene | budget (dB) | model | pick | predicted PSNR | measured PSNR | SSIM | met | ms / frame | cheapest \
         meeting | its ms | time ratio | cheapest fused meeting | its ms | time ratio |\n\
         |---|--:|---|---|--:|--:|--:|:-:|--:|---|--:|--:|---|--:|--:|"
    );
    let mut tally = [(0, 0, Vec::new(), Vec::new()), (0, 0, Vec::new(), Vec::new())];
    for s in &report.scenes {
        for a in &s.auto {
            let cell = |best: Option<(Method, f32, f64)>, ratio: Option<f64>| match (best, ratio) {
                (Some((method, step, t)), Some(r)) => format!("{} | {:.1} | {r:.2}", method_at(method, step), ms(t)),
                _ => "none in the sweep | – | –".to_owned(),
            };
            let cheapest = cell(a.cheapest, a.time_ratio());
            let cheapest_fused = cell(a.cheapest_fused, a.time_ratio_fused());
            let t = &mut tally[usize::from(a.fit == Fit::LeaveOneOut)];
            if a.cheapest.is_some() {
                t.1 += 1;
                t.0 += usize::from(a.met());
                if let Some(r) = a.time_ratio() {
                    t.2.push(r);
                }
                if let Some(r) = a.time_ratio_fused() {
                    t.3.push(r);
                }
            }
            let _ = writeln!(
                m,
                "| {} | {} | {} | {} | {:.2} | {:.2} | {:.4} | {} | {:.1} | {cheapest} | {cheapest_fused} |",
                s.scene.title,
                a.budget_db,
                if a.fit == Fit::Committed { "committed" } else { "leave one out" },
                method_at(Method::Fused(a.choice.reconstruction), a.choice.step),
                a.choice.predicted_psnr,
                a.psnr,
                a.ssim,
                if a.met() { "yes" } else { "**no**" },
                ms(a.frame_seconds),
            );
        }
    }
    for (t, name) in tally.iter_mut().zip(["committed model", "leave-one-out model"]) {
        let stats = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            (v.get(v.len() / 2).copied().unwrap_or(f64::NAN), v.last().copied().unwrap_or(f64::NAN))
        };
        let ((median, max), (median_fused, max_fused)) = (stats(&mut t.2), stats(&mut t.3));
        let _ = writeln!(
            m,
            "\n- **{name}**: met {} of the {} budgets that some configuration of the sweep meets; frame time over the \
             cheapest meeting configuration: median {median:.2}x, worst {max:.2}x; over the cheapest meeting fused \
             one: median {median_fused:.2}x, worst {max_fused:.2}x.",
            t.0, t.1
        );
    }
}

/// The committed model against this run's refit, and the refit as Rust.
fn model_section(m: &mut String, report: &Report) {
    use voxcast_core::quality::MODEL;
    let _ = writeln!(m, "\n## Fitted model\n");
    let _ = writeln!(
        m,
        "Fitted by `benches/accuracy/src/fit.rs` on the fused rows of all scenes (method in its docs). Committed: \
         `MODEL` in `core/src/quality.rs`, used by every auto pick above; refit: this run. To refit, copy the \
         Rust below over `MODEL` and rerun the study (the error terms depend only on RMSE, which is deterministic; \
         the costs come from timings and move with the machine's noise).\n"
    );
    let _ = writeln!(
        m,
        "| term | committed | this run |\n|---|--:|--:|\n| step: ln b | {:.4} | {:.4} |\n| step: q | {:.4} | {:.4} |",
        MODEL.ln_b, report.fitted.ln_b, MODEL.q, report.fitted.q
    );
    for (c, f) in MODEL.methods.iter().zip(&report.fitted.methods) {
        let n = c.reconstruction.name();
        let _ = writeln!(
            m,
            "| {n}: floor shading | {:.5} | {:.5} |\n| {n}: floor position | {:.5} | {:.5} |\n| {n}: margin (dB) | \
             {:.2} | {:.2} |\n| {n}: cost per sample | {:.2} | {:.2} |",
            c.shading, f.shading, c.position, f.position, c.margin_db, f.margin_db, c.cost, f.cost
        );
    }
    let _ = writeln!(m, "\n```rust\n{}```", crate::fit::as_rust(&report.fitted));
}

/// Jitter at low rates, and eq. 1 on and off.
fn variants_section(m: &mut String, report: &Report) {
    let _ = writeln!(m, "\n## Jittered ray starts at low sampling rates\n");
    let _ = writeln!(
        m,
        "Eq. 6 on the sphere at steps {:?}, rays starting on the sampling lattice and jittered by a fixed per-pixel \
         fraction of a step (`jitter`). Without jitter the shell shows wood-grain rings (every ray samples the same \
         depths); with it the rings become fine noise. The table says how RMSE and SSIM weigh that trade.\n",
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
    for pair in report.jitter.chunks(2) {
        if let [off, on] = pair {
            let _ = writeln!(
                m,
                "\nAt step {}, jitter changes PSNR by {:+.2} dB and SSIM by {:+.4}.",
                off.step,
                on.psnr - off.psnr,
                on.ssim - off.ssim
            );
        }
    }
    let _ = writeln!(
        m,
        "\n![jitter pairs](accuracy/sphere48-jitter.png)\n\nTop: each step without and with jitter. Bottom: per-pixel \
         error against the reference (scale as in the grid above)."
    );
    let e = &report.eq1;
    let ml = &report.scenes[0];
    let _ = writeln!(m, "\n## Eq. 1 gradient-scaled opacity\n");
    let _ = writeln!(
        m,
        "{} with Levoy's eq. 1 on (`gradient_opacity = {}`: opacity times `min(1, |grad| / {})`, the gradient in \
         normalised value units per voxel), against its own analytic reference (eq. 1 with the closed-form \
         gradient; convergence {:.1} dB), every method at step {}, next to the same without eq. 1 from the sweep. \
         Eq. 1 makes opacity depend on the gradient estimate too, so a method's gradient error now moves \
         classification as well as shading.\n",
        e.scene.title,
        crate::variants::EQ1_REFERENCE,
        crate::variants::EQ1_REFERENCE,
        crate::measure::psnr(e.convergence_rmse),
        report.options.grid_step
    );
    let best = |psnr: &dyn Fn(&crate::variants::Variant) -> Option<f64>| {
        e.rows
            .iter()
            .filter_map(|v| psnr(v).map(|p| (v.method.name(), p)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map_or_else(|| "–".to_owned(), |(n, p)| format!("{n} ({p:.2} dB)"))
    };
    let off_psnr = |v: &crate::variants::Variant| {
        ml.rows.iter().find(|r| r.method == v.method && r.step == v.step).map(|r| r.psnr)
    };
    let _ = writeln!(m, "Most accurate without eq. 1: {}; with it: {}.\n", best(&off_psnr), best(&|v| Some(v.psnr)));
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
    let _ = writeln!(m, "# Accuracy against speed: gradient estimators against analytic truth\n");
    let _ = writeln!(
        m,
        "Generated by `cargo run --release -p voxcast-accuracy -- {}--out docs` (`benches/accuracy/`; issue 6, \
         \"Ground truth and metrics\"). Do not edit by hand: rerun it.{}\n",
        if o.quick { "--quick " } else { "" },
        if o.quick {
            " **This is a quick run (small images, few steps, a coarse reference): its numbers are only a smoke test.**"
        } else {
            ""
        },
    );
    let _ = writeln!(m, "## Conclusions for {}\n", ml.scene.title);
    let _ = writeln!(m, "- **Most accurate method:** {}", c.most_accurate);
    let _ = writeln!(m, "- **Fastest within 1 dB of it:** {}", c.fastest_within_1db);
    let _ = writeln!(
        m,
        "- **The paper's claim** that the eq. 6 gradient is \"more accurate\" (section 3.1; the conclusion expects \
         \"better shading quality\"). The paper compares with Levoy's pipeline; here eq. 6 against each other \
         method, at every step, by image PSNR and mean normal error:"
    );
    for line in &c.eq6_claim {
        let _ = writeln!(m, "  - {line}");
    }

    summary(&mut m, report);
    auto_section(&mut m, report);
    variants_section(&mut m, report);

    let _ = writeln!(m, "\n## How it is measured\n");
    let _ = writeln!(
        m,
        "- **Scenes**: analytic fields from `voxcast_core::procedural`, sampled on the voxel grid over `[-1, 1]³` \
         (f32 voxels), with a narrow transfer-function peak (an iso shell), shading on (Blinn–Phong headlight, \
         the core's defaults), {}x{} pixels, perspective orbit camera.",
        o.width, o.height
    );
    for s in &report.scenes {
        let _ = writeln!(
            m,
            "  - {} (`{}`): `{:?}`, dims {:?}.",
            s.scene.title,
            s.scene.slug,
            s.scene.field,
            s.scene.volume.dims()
        );
    }
    let _ = writeln!(m, "- **Methods**:");
    for method in Method::ALL {
        let _ = writeln!(m, "  - `{}`: {}.", method.name(), method.description());
    }
    let _ = writeln!(
        m,
        "- **Steps** {:?} voxels, opacity corrected per step by the core; early termination at {EARLY_TERMINATION} \
         everywhere, empty-space skipping on (exact).",
        o.steps
    );
    let _ = writeln!(
        m,
        "- **Reference**: the same camera, rays (`RaySetup`), shader and compositing as the core, but the value and \
         normal come from the closed form (`Field::value`, `Field::gradient`) and the transfer function is evaluated \
         continuously (no 1024-entry table), at step {} voxels. The core's border convention is kept: in the \
         outer half voxel the field is `f(clamp(p))`. Convergence: the reference at twice the step differs from it \
         by the RMSE in the table below.",
        o.reference_step
    );
    let _ = writeln!(
        m,
        "- **Image error**: RMSE over all pixels and R, G, B (8-bit output against the f32 reference, in /255), \
         PSNR = 20 log10(1 / RMSE); SSIM (Wang et al. 2004: 11x11 Gaussian window, sigma 1.5, C1 = 0.01², \
         C2 = 0.03², channels in [0, 1]) per R, G, B and averaged, over the pixels whose window is inside the \
         image, as scikit-image computes it (`benches/accuracy/src/ssim.rs`, checked against scikit-image 0.26 \
         in its tests)."
    );
    let _ = writeln!(
        m,
        "- **Normal error**: the angle between the method's gradient and the analytic one, at the samples it \
         shades: the fused methods' visible samples of every ray (the renderer's own positions, classification \
         and early termination, recomputed with the core's samplers), unweighted; Levoy's at the voxels it \
         shades (eq. 3 at the voxel, so the same at every step). `flat`: shaded samples the shader lights flat \
         (gradient at or below its zero bound) or whose true gradient vanishes; they have no angle."
    );
    let _ = writeln!(
        m,
        "- **Time**: the core's `Prepared::render` with `parallel: false`, median of {} frame(s), measured in {}; \
         a Levoy frame includes building its RGBO volume (T1, shown separately), as it must whenever the step or \
         transfer function changes. Samples/s counts samples taken over ray-casting time.",
        o.frames,
        if crate::measure::HAS_THREAD_CPU_CLOCK {
            "CPU time of the rendering thread (`CLOCK_THREAD_CPUTIME_ID`), so that other work on the machine \
             does not count (cache sharing still does: expect some noise)"
        } else {
            "wall-clock time (no per-thread CPU clock here): other work on the machine adds noise"
        }
    );
    let _ = writeln!(
        m,
        "- **Pareto front** (★, black line): configurations no other is both faster and more accurate than (frame time, RMSE).\n"
    );

    let _ = writeln!(m, "## Reference convergence\n");
    let _ = writeln!(m, "| scene | reference step | RMSE against step x2 (/255) | PSNR (dB) |\n|---|--:|--:|--:|");
    for s in &report.scenes {
        let _ = writeln!(
            m,
            "| {} | {} | {:.3} | {:.1} |",
            s.scene.title,
            o.reference_step,
            s.convergence_rmse * 255.0,
            crate::measure::psnr(s.convergence_rmse)
        );
    }

    for s in &report.scenes {
        let _ = writeln!(m, "\n## {}\n", s.scene.title);
        let _ = writeln!(m, "![{} PSNR against time](accuracy/{}-psnr.svg)\n", s.scene.title, s.scene.slug);
        if std::ptr::eq(s, ml) {
            let _ =
                writeln!(m, "![{} normal error against time](accuracy/{}-normals.svg)\n", s.scene.title, s.scene.slug);
        }
        let top =
            Method::ALL.iter().map(|&me| best_of(&s.rows, me)).max_by(|a, b| a.psnr.total_cmp(&b.psnr)).expect("rows");
        let front: Vec<String> =
            s.rows.iter().filter(|r| r.pareto).map(|r| format!("{} at {}", r.method.name(), r.step)).collect();
        let _ = writeln!(
            m,
            "Most accurate: {} at step {} ({:.2} dB). Pareto front: {}.\n",
            top.method.name(),
            top.step,
            top.psnr,
            front.join(", ")
        );
        for method in Method::ALL {
            let mine = s.rows.iter().filter(|r| r.method == method);
            if mine.clone().all(|r| r.normals.count == 0 && r.normals.flat == 0) {
                let _ = writeln!(
                    m,
                    "`{}` shades nothing here: no voxel value lies inside the transfer function's peak, and a \
                     classify-first pipeline only sees voxel values (a thin feature between voxels vanishes).\n",
                    method.name()
                );
            }
        }
        if s.rows.iter().all(|r| r.normals.count == 0 || r.normals.max < 0.01) {
            let _ = writeln!(
                m,
                "Every method gets the normals' direction exactly here (the field varies along one axis only, so \
                 each estimate is parallel to it): the error is all in value, position and thickness.\n"
            );
        }
        table(&mut m, &s.rows);
        if std::ptr::eq(s, ml) {
            let _ = writeln!(
                m,
                "\n![{t} picture grid](accuracy/{}-grid.png)\n\nTop: the reference, then each method at step {} \
                 (columns in the order of the methods above). Bottom: per-pixel RMS error against the reference \
                 (black 0, pale yellow {HEAT_FULL_SCALE} or more); under the reference, the reference at twice \
                 its step against it (convergence).",
                s.scene.slug,
                o.grid_step,
                t = s.scene.title,
            );
        }
    }

    model_section(&mut m, report);

    let _ = writeln!(m, "\n## Not covered here\n");
    let _ = writeln!(
        m,
        "- A real CT volume: it has no analytic truth, and a reference rendered by one of the methods would favour \
         that method; auto is measured on the analytic scenes only.\n- The linear ramp of issue 6: every method is \
         exact on a linear field away from the borders (asserted in `core/tests/shared/reconstruction.rs`), and the \
         border bound is a test (`core/tests/shared/borders.rs`, stated in `ARCHITECTURE.md`), so it has nothing to \
         chart.\n- The B-spline prefilter and u8/u16 voxels: all runs use f32 voxels.\n- The stability cases of \
         issue 6 are tests in `core/tests/shared/`, not part of this report."
    );
    m
}
