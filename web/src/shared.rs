//! Volumes shared between the page's wasm instances: one copy of the voxels, whatever the
//! worker count.
//!
//! The viewer's module is built with shared memory (`web/build.sh`): the page's main thread and
//! every render worker instantiate it over one `WebAssembly.Memory`, as threads of one program.
//! The main thread parses a volume, [`publish`]es it and sends the token to the workers, and each
//! worker [`attach`]es to it: every session then holds the same [`Volume`], with its lazily built
//! macrocells and B-spline coefficients, built once by whichever worker needs them first.
//! Natively the same table shares a volume between threads (the tests do).
//!
//! The table holds weak references: a volume lives while some session holds it, and a token
//! whose volume is gone (a newer volume replaced it before a worker attached) is an error, not a
//! stale volume. A browser's main thread may not block (a wait traps there), so the table's lock
//! is only ever tried, in a spin: each holder keeps it for a lookup or a push.

use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, TryLockError, Weak};
use voxcast_core::Volume;

/// The published volumes, by token.
static PUBLISHED: Mutex<Vec<(u32, Weak<Volume>)>> = Mutex::new(Vec::new());
/// The next token; 0 is never handed out.
static NEXT_TOKEN: AtomicU32 = AtomicU32::new(1);

/// The table, by spinning on `try_lock` (never a blocking wait). A holder that panicked left the
/// table consistent (each change is one push or one retain), so a poisoned lock is taken as is.
fn table() -> MutexGuard<'static, Vec<(u32, Weak<Volume>)>> {
    loop {
        match PUBLISHED.try_lock() {
            Ok(guard) => return guard,
            Err(TryLockError::Poisoned(poisoned)) => return poisoned.into_inner(),
            Err(TryLockError::WouldBlock) => std::hint::spin_loop(),
        }
    }
}

/// Publishes `volume` for other instances: the token [`attach`] takes. Entries whose volume no
/// session holds any more are dropped here.
pub fn publish(volume: &Arc<Volume>) -> u32 {
    let token = NEXT_TOKEN.fetch_add(1, Ordering::Relaxed);
    let mut table = table();
    table.retain(|(_, weak)| weak.strong_count() > 0);
    table.push((token, Arc::downgrade(volume)));
    token
}

/// The volume published as `token`, while some session still holds it.
pub fn attach(token: u32) -> Result<Arc<Volume>, String> {
    let table = table();
    let weak = table
        .iter()
        .find(|(t, _)| *t == token)
        .map(|(_, weak)| weak)
        .ok_or_else(|| format!("volume {token}: never published in this page"))?;
    weak.upgrade().ok_or_else(|| format!("volume {token}: no longer held (a newer volume replaced it)"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ViewFrame;
    use crate::session::Session;
    use voxcast_core::procedural::head_phantom;
    use voxcast_core::{Preset, system_clock};

    fn frame(reconstruction: &str) -> ViewFrame {
        let tf = serde_json::to_string(&Preset::HeadPhantom.transfer_function()).unwrap();
        let json = format!(
            r#"{{"request": {{"width": 24, "height": 16, "reconstruction": "{reconstruction}", "transfer_function": {tf}}}}}"#
        );
        ViewFrame::from_json(&json).unwrap()
    }

    #[test]
    fn sessions_on_other_threads_hold_the_published_volume_itself_and_render_its_rows() {
        let mut page = Session::new(head_phantom([20, 18, 10]), "phantom", vec![]);
        let token = publish(page.shared_volume());
        let f = frame("bspline-prefiltered");
        let (whole, _) = page.render_rows(&f, 0, 16, system_clock).unwrap();
        // A fresh volume, its prefiltered coefficients not built yet: the workers build them once.
        let mut fresh = Session::new(head_phantom([20, 18, 10]), "fresh", vec![]);
        let fresh_token = publish(fresh.shared_volume());
        let bands: Vec<(Vec<u8>, bool)> = std::thread::scope(|s| {
            let workers: Vec<_> = [(0, 8), (8, 16)]
                .into_iter()
                .map(|(y0, y1)| {
                    let f = f.clone();
                    s.spawn(move || {
                        let mut worker = Session::over(attach(fresh_token).unwrap(), "worker", vec![]);
                        let same = Arc::ptr_eq(worker.shared_volume(), &attach(fresh_token).unwrap());
                        (worker.render_rows(&f, y0, y1, system_clock).unwrap().0, same)
                    })
                })
                .collect();
            workers.into_iter().map(|w| w.join().unwrap()).collect()
        });
        assert!(bands.iter().all(|(_, same)| *same), "one volume, not copies");
        assert!(fresh.volume().bspline_built(), "the workers' coefficients are the publisher's");
        let stitched: Vec<u8> = bands.into_iter().flat_map(|(rows, _)| rows).collect();
        assert!(stitched == whole, "the attached sessions' bands are the publisher's frame, byte for byte");
        assert!(Arc::ptr_eq(&attach(token).unwrap(), page.shared_volume()));
        // The publisher's own render after the workers: the same frame again.
        assert!(fresh.render_rows(&f, 0, 16, system_clock).unwrap().0 == whole);
    }

    #[test]
    fn a_token_names_its_volume_while_some_session_holds_it_and_no_other() {
        let first = Session::new(head_phantom([8, 8, 4]), "a", vec![]);
        let second = Session::new(head_phantom([10, 8, 4]), "b", vec![]);
        let (a, b) = (publish(first.shared_volume()), publish(second.shared_volume()));
        assert_ne!(a, b);
        assert_eq!(attach(b).unwrap().dims(), [10, 8, 4]);
        let worker = Session::over(attach(a).unwrap(), "worker", vec![]);
        drop(first);
        assert_eq!(attach(a).unwrap().dims(), [8, 8, 4], "a worker still holds it");
        drop(worker);
        let gone = attach(a).unwrap_err();
        assert!(gone.contains("no longer held"), "{gone}");
        let never = attach(u32::MAX).unwrap_err();
        assert!(never.contains("never published"), "{never}");
        assert_eq!(attach(b).unwrap().dims(), [10, 8, 4]);
    }
}
