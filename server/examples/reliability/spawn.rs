//! Servers the suite starts itself (`--bin`), for the scenarios that restart or kill one: each
//! listens on a port the kernel picks on 127.0.0.1 and logs to a file of the scratch folder.

use std::io::{BufRead, BufReader, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

#[derive(Debug)]
pub struct Spawned {
    pub child: Child,
    pub addr: SocketAddr,
}

impl Spawned {
    pub fn pid(&self) -> u32 {
        self.child.id()
    }
    /// SIGTERM (a clean stop), then waits.
    pub fn stop(mut self) {
        let _ = Command::new("kill").arg("-TERM").arg(self.child.id().to_string()).status();
        let _ = self.child.wait();
    }
    /// SIGKILL: no chance to clean up.
    pub fn kill9(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts `bin serve` with `store` (a folder, or `none`) and `flags`; waits until it listens.
pub fn start(bin: &Path, log: &Path, store: &str, flags: &[&str]) -> Result<Spawned, String> {
    let mut child = Command::new(bin)
        .args(["serve", "--addr", "127.0.0.1:0", "--web-dir", "/nonexistent", "--store", store])
        .args(flags)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", bin.display()))?;
    let stderr = child.stderr.take().ok_or("no stderr")?;
    let (tx, rx) = std::sync::mpsc::channel();
    let log_path: PathBuf = log.to_owned();
    std::thread::spawn(move || {
        let mut out = std::fs::OpenOptions::new().create(true).append(true).open(&log_path).ok();
        let mut sent = false;
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(o) = out.as_mut() {
                let _ = writeln!(o, "{line}");
            }
            if !sent && let Some(rest) = line.split("listening on http://").nth(1) {
                let _ = tx.send(rest.split('/').next().unwrap_or("").trim().to_owned());
                sent = true;
            }
        }
    });
    match rx.recv_timeout(Duration::from_secs(60)) {
        Ok(a) => {
            let addr = a.parse().map_err(|_| format!("bad listen address `{a}`"))?;
            Ok(Spawned { child, addr })
        }
        Err(_) => {
            let _ = child.kill();
            let _ = child.wait();
            Err(format!("the server did not start; see {}", log.display()))
        }
    }
}

/// Files of a store folder: `(temporary files, object keys, names -> key)`.
pub fn store_files(dir: &Path) -> (Vec<String>, Vec<String>, Vec<(String, String)>) {
    let list = |sub: &str| -> Vec<String> {
        std::fs::read_dir(dir.join(sub))
            .map(|rd| rd.filter_map(Result::ok).map(|e| e.file_name().to_string_lossy().into_owned()).collect())
            .unwrap_or_default()
    };
    let mut tmp = Vec::new();
    let mut objects = Vec::new();
    for f in list("objects") {
        if f.starts_with(".tmp-") {
            tmp.push(format!("objects/{f}"));
        } else if let Some(k) = f.strip_suffix(".vxcv") {
            objects.push(k.to_owned());
        }
    }
    let mut names = Vec::new();
    for f in list("names") {
        if f.starts_with(".tmp-") {
            tmp.push(format!("names/{f}"));
        } else {
            let key = std::fs::read_to_string(dir.join("names").join(&f)).unwrap_or_default().trim().to_owned();
            names.push((f, key));
        }
    }
    (tmp, objects, names)
}
