//! `docs/paper-reproduction.md` (`voxcast_benches::report::markdown`): the run's header table
//! and the Summary table's fitted T1, T2, T3, case and crossover of every run, table and thread
//! mode.
//!
//! Keys: `machine`, `cpus`, `time`, `run_s`, `load_start`, `load_end` (1, 5, 15 min),
//! `load_start_1`, `load_end_1`, `reps`, `quick`, `a_path`, `b_path` (the sample paths of runs A
//! and B), `all_threads`; and per group `G.KEY` with G = `a1_02` (run A, 1 thread, Table 1 at
//! SR 0.2), `a1_08`, `b1_02`, `b1_08`, `ball_02`, `ball_08` (run B on all threads) and KEY one of
//! `t1`, `t2`, `t3`, `t2_t3` (point and interval), `t1_point`, `t2_point`, `t3_point`,
//! `rbar_levoy`, `rbar_fused`, `case` ("case 1 (T2 < T3)"), `case_share`, `crossover` ("72k
//! [66k, 79k]" or "none"), `crossing_share`.

use super::date;
use crate::md::{self, after, before, between, number_text, short_commit, words};
use crate::{Error, Figures, Study};

/// The group key of a Summary row's label, e.g. "run A, the paper's setting, Table 1 (SR 0.2),
/// 1 thread" is `a1_02`; with the thread count of "all N threads".
fn group(label: &str) -> Result<(String, Option<String>), Error> {
    let run = label
        .strip_prefix("run ")
        .and_then(|r| r.chars().next())
        .ok_or_else(|| Error::new(format!("no run letter in {label:?}")))?;
    let sr = between(label, "(SR ", ")")?.replace('.', "");
    let (threads, all) = if label.ends_with(", 1 thread") {
        ("1".to_owned(), None)
    } else {
        ("all".to_owned(), Some(number_text(after(label, ", all ")?)?))
    };
    Ok((format!("{}{threads}_{sr}", run.to_ascii_lowercase()), all))
}

pub fn extract(report: &str) -> Result<Figures, Error> {
    let info = md::table_after(report, "| | |")?;
    // The header cells are empty: the value is the second cell of the row.
    let row = |label: &str| -> Result<String, Error> {
        info.row(label)?.get(1).cloned().ok_or_else(|| Error::new(format!("row {label:?} has no value")))
    };
    let commit = row("commit")?;
    let commit = short_commit(between(&commit, "`", "`")?);
    let when = row("date")?;
    let mut f = Figures::new(Study::Reproduction, commit, date(&when)?);
    f.set("time", md::clock(&when));
    f.set("run_s", number_text(after(&when, "took ")?)?);
    let machine = row("machine")?;
    f.set("machine", before(&machine, " ("));
    f.set("cpus", number_text(after(&machine, " (")?)?);
    let load = row("load")?;
    let start = words(after(&load, "min) ")?, 3);
    let end_text = before(&load, " at the end");
    let end = end_text.split_whitespace().rev().take(3).collect::<Vec<_>>().into_iter().rev().collect::<Vec<_>>();
    f.set("load_start_1", words(&start, 1));
    f.set("load_start", start);
    f.set("load_end_1", end.first().copied().unwrap_or(""));
    f.set("load_end", end.join(" "));
    f.set("reps", number_text(before(after(&row("plan")?, "; ")?, " repetition").rsplit(' ').next().unwrap_or(""))?);
    f.set("quick", if md::has_line(report, "> **Quick mode**") { "yes" } else { "no" });
    for (key, label) in [("a_path", "run A"), ("b_path", "run B")] {
        f.set(key, between(&row(label)?, "sample path: **", "**")?);
    }

    let summary = md::table_after(report, "## Summary")?;
    let cols = [
        ("t1", summary.col("T1 (ms)")?),
        ("t2", summary.col("T2 (ns/sample)")?),
        ("t3", summary.col("T3 (ns/sample)")?),
        ("t2_t3", summary.col("T2/T3")?),
    ];
    let (rbar, case, crossover) =
        (summary.col("r̄ Levoy, fused")?, summary.col("case (bootstrap share)")?, summary.col("crossover X·Y/SR")?);
    let mut groups = 0;
    for r in summary.rows.iter().filter(|r| r.first().is_some_and(|c| c.starts_with("run "))) {
        let cell = |i: usize| r.get(i).map(String::as_str).ok_or_else(|| Error::new(format!("short row {r:?}")));
        let (g, all) = group(&r[0])?;
        if let Some(n) = all {
            f.set("all_threads", n);
        }
        for (key, i) in cols {
            f.set(format!("{g}.{key}"), cell(i)?);
            if key != "t2_t3" {
                f.set(format!("{g}.{key}_point"), before(cell(i)?, " ["));
            }
        }
        let (levoy, fused) = cell(rbar)?.split_once(", ").ok_or_else(|| Error::new(format!("r̄ of {g}")))?;
        f.set(format!("{g}.rbar_levoy"), levoy);
        f.set(format!("{g}.rbar_fused"), fused);
        let (text, share) = cell(case)?.rsplit_once(" (").ok_or_else(|| Error::new(format!("case of {g}")))?;
        f.set(format!("{g}.case"), text);
        f.set(format!("{g}.case_share"), share.trim_end_matches(')'));
        let x = cell(crossover)?;
        let point = before(x, "; ");
        f.set(format!("{g}.crossover"), if point.starts_with("none") { "none" } else { point });
        f.set(format!("{g}.crossing_share"), before(after(x, "crossing in ")?, " of"));
        groups += 1;
    }
    if groups == 0 {
        return Err(Error::new("the Summary table has no row of run A or run B"));
    }
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn group_keys() {
        assert_eq!(group("run A, the paper's setting, Table 1 (SR 0.2), 1 thread").unwrap(), ("a1_02".into(), None));
        assert_eq!(
            group("run B, today's default path, Table 2 (SR 0.8), all 2 threads").unwrap(),
            ("ball_08".into(), Some("2".into()))
        );
    }
}
