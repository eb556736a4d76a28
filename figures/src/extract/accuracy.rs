//! `docs/accuracy.md` (`voxcast_accuracy::report`): the run line, the two real scans' rows at
//! step 0.5, the like-for-like normals verdict and `quality = auto` out of sample.
//!
//! Keys: `time`, `machine`, `cores`, `load_end`, `run_s`, `frames`, `quick`; per scan S = `ct`
//! (CT head reduced by 2) and `mri` (MRI head T1 reduced by 2), when the scans ran: `S.preset`,
//! `S.views`, `S.pixels`, `S.METHOD.ms` and `S.METHOD.psnr` at step 0.5 for every method,
//! `S.best_psnr` and `S.best` (the sweep's highest whole-frame PSNR and where),
//! `S.central_over_eq6` (frame time), `S.prefiltered_over_eq6`, `S.central_minus_eq6_db`; over
//! the scans `central_over_eq6_min`, `_max`, `prefiltered_over_eq6_min`, `_max` and
//! `central_within_1_2x` ("0 of 2"); `normal_wins`, `normal_scenes`; `auto.met`,
//! `auto.meetable`, `auto.share`, `auto.median`, `auto.worst`, `auto.fused_median`,
//! `auto.fused_worst`, and `auto.target_T`, `auto.target_T_verdict` for T = `met`, `median`,
//! `worst`.

use super::{date, fixed, ratio};
use crate::md::{self, after, before, between, number, number_text, short_commit, words};
use crate::{Error, Figures, Study};

/// The scans: key and heading.
const SCANS: [(&str, &str); 2] = [("ct", "### CT head (reduced by 2), "), ("mri", "### MRI head T1 (reduced by 2), ")];

pub fn extract(report: &str) -> Result<Figures, Error> {
    let run = md::line(report, "- **Run**: ")?;
    let mut f = Figures::new(Study::Accuracy, short_commit(between(run, "commit `", "`")?), date(run)?);
    f.set("time", md::clock(run));
    let (machine, cores) = between(run, "`, ", ", load average")?
        .rsplit_once(", ")
        .ok_or_else(|| Error::new(format!("no \"CPU, N cores\" in {run:?}")))?;
    f.set("machine", machine);
    f.set("cores", number_text(cores)?);
    f.set("load_end", words(after(run, "load average ")?, 3));
    f.set("run_s", number_text(after(before(run, " s wall clock"), "; ")?)?);
    f.set("frames", number_text(after(run, "s wall clock; ")?)?);
    f.set("quick", if report.contains("**This is a quick run") { "yes" } else { "no" });

    let mut central = Vec::new();
    let mut prefiltered = Vec::new();
    for (scan, heading) in SCANS {
        let Some(line) = report.lines().find(|l| l.starts_with(heading)) else { continue };
        f.set(format!("{scan}.preset"), &line[heading.len()..]);
        let desc = report
            .lines()
            .skip_while(|l| *l != line)
            .skip(1)
            .find(|l| !l.trim().is_empty())
            .ok_or_else(|| Error::new(format!("nothing after {line:?}")))?;
        f.set(format!("{scan}.views"), before(desc, " view(s)").rsplit(' ').next().unwrap_or(""));
        f.set(format!("{scan}.pixels"), before(after(desc, "view(s), ")?, "x"));
        let t = md::table_after(report, line)?;
        let (m, s, ms, psnr) = (t.col("method")?, t.col("step")?, t.col("ms / frame")?, t.col("PSNR (dB)")?);
        let mut best: Option<(f64, String)> = None;
        let mut at_half = std::collections::BTreeMap::new();
        for r in &t.rows {
            let (method, step, p) = (&r[m], &r[s], number(&r[psnr])?);
            if best.as_ref().is_none_or(|(b, _)| p > *b) {
                best = Some((p, format!("{method} at step {step}")));
            }
            if step == "0.5" {
                f.set(format!("{scan}.{method}.ms"), &r[ms]);
                f.set(format!("{scan}.{method}.psnr"), &r[psnr]);
                at_half.insert(method.clone(), (number(&r[ms])?, p));
            }
        }
        let (best_psnr, best_at) = best.ok_or_else(|| Error::new(format!("no rows after {line:?}")))?;
        f.set(format!("{scan}.best_psnr"), fixed(best_psnr, 2));
        f.set(format!("{scan}.best"), best_at);
        let get = |method: &str| {
            at_half.get(method).copied().ok_or_else(|| Error::new(format!("no {method} at step 0.5 after {line:?}")))
        };
        let (eq6, c, pre) = (get("eq6")?, get("central")?, get("bspline-prefiltered")?);
        f.set(format!("{scan}.central_over_eq6"), ratio(c.0, eq6.0));
        f.set(format!("{scan}.prefiltered_over_eq6"), fixed(pre.0 / eq6.0, 1));
        f.set(format!("{scan}.central_minus_eq6_db"), format!("{:+.2}", c.1 - eq6.1));
        central.push(c.0 / eq6.0);
        prefiltered.push(pre.0 / eq6.0);
    }
    if !central.is_empty() {
        let lo_hi = |v: &[f64]| v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
        let (lo, hi) = lo_hi(&central);
        f.set("central_over_eq6_min", fixed(lo, 2));
        f.set("central_over_eq6_max", fixed(hi, 2));
        let (lo, hi) = lo_hi(&prefiltered);
        f.set("prefiltered_over_eq6_min", fixed(lo, 1));
        f.set("prefiltered_over_eq6_max", fixed(hi, 1));
        // As the ratios are printed: "1.20" is within 1.2x.
        let within = central.iter().filter(|r| format!("{r:.2}").parse::<f64>().is_ok_and(|r| r <= 1.2)).count();
        f.set("central_within_1_2x", format!("{within} of {}", central.len()));
    }

    let normals = md::paragraph(report, "**The paper's claim, like for like**")?;
    let (wins, scenes) = before(&normals, " scenes at the same positions")
        .rsplit_once(" in ")
        .and_then(|(_, n)| n.split_once(" of "))
        .ok_or_else(|| Error::new(format!("no \"in N of M scenes\" in {normals:?}")))?;
    f.set("normal_wins", wins);
    f.set("normal_scenes", scenes);

    let auto = md::paragraph(report, "- **out of sample (every scene not fitted on)**: met ")?;
    f.set("auto.met", number_text(after(&auto, "**: met ")?)?);
    f.set("auto.meetable", number_text(after(&auto, " of the ")?)?);
    f.set("auto.share", between(&auto, "meets (", ")")?);
    let all = between(&auto, "cheapest meeting configuration: ", ";")?;
    f.set("auto.median", between(all, "median ", ",")?);
    f.set("auto.worst", after(all, "worst ")?);
    let fused = between(&auto, "cheapest meeting fused one: ", ". ")?;
    f.set("auto.fused_median", between(fused, "median ", ",")?);
    f.set("auto.fused_worst", after(fused, "worst ")?);
    for target in after(&auto, "Targets: ")?.trim_end_matches('.').split("; ") {
        let (label, verdict) =
            target.rsplit_once(": ").ok_or_else(|| Error::new(format!("no verdict in target {target:?}")))?;
        let key = match label {
            l if l.starts_with("budgets met") => "met",
            l if l.starts_with("median") => "median",
            l if l.starts_with("worst") => "worst",
            l => return Err(Error::new(format!("unknown target {l:?}"))),
        };
        let bound = label.rsplit_once("= ").map_or(label, |(_, b)| b);
        f.set(format!("auto.target_{key}"), bound);
        f.set(format!("auto.target_{key}_verdict"), verdict.trim_matches('*'));
    }
    Ok(f)
}
