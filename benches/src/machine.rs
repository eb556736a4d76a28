//! Where and from what a run was measured: CPU, threads, compiler, commit, date.

use std::process::Command;

/// The machine and build of a run, for the report.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Machine {
    /// `model name` of `/proc/cpuinfo`, or "unknown".
    pub cpu: String,
    /// Logical CPUs the OS reports.
    pub logical_cpus: usize,
    /// Threads of rayon's pool ("all threads").
    pub rayon_threads: usize,
    /// `rustc -V`, or "unknown".
    pub rustc: String,
    /// Kernel release.
    pub os: String,
    /// `git rev-parse HEAD` of the working directory, with `-dirty` when it has changes outside
    /// `docs/` (the outputs of this run), or "unknown".
    pub commit: String,
    /// UTC start of the run, `YYYY-MM-DD HH:MM`.
    pub date_utc: String,
    /// `/proc/loadavg`'s 1, 5 and 15 minute averages when the run started.
    pub load_start: Option<String>,
}

/// The 1, 5 and 15 minute load averages, e.g. `"0.52 0.61 0.70"` (Linux).
#[must_use]
pub fn load_average() -> Option<String> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    Some(s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
}

fn command(program: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(program).args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

impl Machine {
    #[must_use]
    pub fn detect() -> Self {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let cpu = cpuinfo
            .lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map_or_else(|| "unknown".to_owned(), |(_, v)| v.trim().to_owned());
        let commit = command("git", &["rev-parse", "HEAD"]).map_or_else(
            || "unknown".to_owned(),
            |head| {
                let dirty = command("git", &["status", "--porcelain", "--untracked-files=no", "--", ".", ":!docs"])
                    .is_some_and(|s| !s.is_empty());
                if dirty { format!("{head}-dirty") } else { head }
            },
        );
        Self {
            cpu,
            logical_cpus: std::thread::available_parallelism().map_or(1, usize::from),
            rayon_threads: rayon::current_num_threads(),
            rustc: command("rustc", &["-V"]).unwrap_or_else(|| "unknown".to_owned()),
            os: std::fs::read_to_string("/proc/sys/kernel/osrelease")
                .map_or_else(|_| std::env::consts::OS.to_owned(), |r| format!("Linux {}", r.trim())),
            commit,
            date_utc: utc_now(),
            load_start: load_average(),
        }
    }
}

/// The current UTC time as `YYYY-MM-DD HH:MM` (the figures' own clock, so reports and figures
/// files write dates alike).
#[must_use]
pub fn utc_now() -> String {
    voxcast_figures::utc_now()
}
