//! What the report says about where and when it ran: date, machine, commit, load, memory.

use std::path::Path;
use std::process::Command;

/// Today's date (UTC) as `YYYY-MM-DD`.
#[must_use]
pub fn today() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    format!("{y:04}-{m:02}-{d:02}")
}

/// Days since 1970-01-01 to a proleptic Gregorian date (Howard Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// The CPU model and the number of logical processors, from `/proc/cpuinfo`.
#[must_use]
pub fn cpu() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = info
        .lines()
        .find_map(|l| l.strip_prefix("model name").and_then(|r| r.split(':').nth(1)))
        .map_or_else(|| "unknown CPU".to_owned(), |m| m.trim().to_owned());
    let processors = info.lines().filter(|l| l.starts_with("processor")).count();
    let flags = info.lines().find_map(|l| l.strip_prefix("flags").and_then(|r| r.split(':').nth(1))).unwrap_or("");
    let simd: Vec<&str> = ["sse4_2", "avx", "avx2", "fma", "avx512f"]
        .into_iter()
        .filter(|f| flags.split_whitespace().any(|x| x == *f))
        .collect();
    format!(
        "{model}, {processors} logical processors (rayon: {} threads), SIMD: {}",
        rayon::current_num_threads(),
        simd.join(" ")
    )
}

/// `/proc/loadavg`'s first three fields.
#[must_use]
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unavailable".to_owned())
}

/// `git rev-parse HEAD` of the repository holding `dir`, with "(uncommitted changes)" when the
/// work tree differs from it.
#[must_use]
pub fn commit(dir: &Path) -> String {
    let run = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .current_dir(dir)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
    };
    match run(&["rev-parse", "HEAD"]) {
        Some(head) => {
            let dirty = run(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
            if dirty { format!("{head} (uncommitted changes)") } else { head }
        }
        None => "unknown (not a git checkout)".to_owned(),
    }
}

/// `rustc -V`, as the toolchain that built this binary is most likely the one on PATH.
#[must_use]
pub fn rustc() -> String {
    Command::new("rustc")
        .arg("-V")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown rustc".to_owned())
}

/// A `/proc/self/status` field in kB (`VmHWM`: peak resident set; `VmRSS`: current).
#[must_use]
pub fn status_kb(field: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix(field)?.strip_prefix(':')?.trim().strip_suffix("kB")?.trim().parse().ok())
}

/// CPU seconds this process's threads have run so far (the sum over `/proc/self/task/*/schedstat`,
/// nanosecond resolution), or `None` where that is unavailable. Unlike wall time, this does not
/// grow while other processes hold the cores.
#[must_use]
pub fn cpu_seconds() -> Option<f64> {
    // A thread that exits between the listing and the read is skipped.
    let run_ns = |task: std::fs::DirEntry| -> Option<u64> {
        std::fs::read_to_string(task.path().join("schedstat")).ok()?.split_whitespace().next()?.parse().ok()
    };
    let tasks = std::fs::read_dir("/proc/self/task").ok()?;
    let ns: u64 = tasks.filter_map(|t| t.ok().and_then(run_ns)).sum();
    (ns > 0).then_some(ns as f64 * 1e-9)
}

#[cfg(test)]
mod tests {
    #[test]
    fn civil_dates() {
        assert_eq!(super::civil_from_days(0), (1970, 1, 1));
        assert_eq!(super::civil_from_days(19_723), (2024, 1, 1));
        assert_eq!(super::civil_from_days(19_782), (2024, 2, 29));
    }

    #[test]
    fn cpu_time_grows_with_work() {
        let Some(before) = super::cpu_seconds() else { return };
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = std::hint::black_box(x.wrapping_mul(31).wrapping_add(i));
        }
        assert!(super::cpu_seconds().unwrap() > before, "{x}");
    }
}
