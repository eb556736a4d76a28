//! Volumes shared between the page's wasm instances: one copy of the voxels, whatever the
//! worker count.
//!
//! The viewer's module is built with shared memory (`web/build.sh`): the page's main thread and
//! every render worker instantiate it over one `WebAssembly.Memory`, as threads of one program.
//! The main thread parses a volume, [`publish`]es it and sends the token to the workers, and each
//! worker [`attach`]es to it: every session then holds the same [`Held`] volume, with its lazily
//! built macrocells and B-spline coefficients and what rendering it learns (Levoy's RGBO volumes,
//! `quality = auto`'s scene features and probed choices, the kept macrocell classification), each
//! made once by whichever worker needs it first while the others wait for it, as the server's
//! requests share them. Natively the same table shares a volume between threads (the session's
//! tests do).
//!
//! The table holds weak references: a volume lives while some session holds it, and a token
//! whose volume is gone (a newer volume replaced it before a worker attached) is an error, not a
//! stale volume. A browser's main thread may not block (a wait traps there), so the table's lock
//! is only ever tried, in a spin: each holder keeps it for a lookup or a push.

use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock, TryLockError, Weak};
use voxcast_core::histogram::Histogram;
use voxcast_core::presets::NamedPreset;
use voxcast_core::{KeptClassification, Modality, Volume};
use voxcast_request::{FeatureCache, ProbeCache, RgboCache, RgboPolicy};

/// View buckets whose probed choices the page keeps.
const PROBES_KEPT: usize = 16;

/// What a volume's source says about it, fixed once the volume is shared.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Facts {
    /// The parser's notes (format, orientation, conversions).
    pub notes: Vec<String>,
    /// The modality the file states (a dropped file's, or the server listing's).
    pub stated_modality: Option<Modality>,
    /// The series of the dropped DICOM set this volume is one of, when it holds several.
    pub series: Vec<SeriesChoice>,
    /// A preset the volume's source insists on (the embedded phantom's own).
    pub preset_override: Option<NamedPreset>,
    /// The label names (and colours) of a label list dropped with the volume.
    pub label_names: Vec<voxcast_formats::label_names::LabelName>,
    /// The volumes of the dropped file (a 4-D NIfTI holds several; 1 otherwise) and the one
    /// shown (0-based).
    pub frames: usize,
    pub frame: usize,
}

/// One series of a dropped DICOM set, as the page's series picker lists it.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct SeriesChoice {
    /// Series Instance UID: what [`crate::session::session_from_files`] takes to load it.
    pub uid: String,
    /// Number, description, modality and image count ([`voxcast_formats::DicomSeries::label`]).
    pub label: String,
    pub loaded: bool,
}

/// A volume and what the page's sessions learn rendering it, one for all of them.
#[derive(Debug)]
pub struct Held {
    pub volume: Volume,
    pub facts: Facts,
    /// The value histogram, on first use: the instance that loads a volume makes it before it
    /// publishes the volume, so that no other instance waits for it (a browser's main thread
    /// may not wait).
    pub histogram: OnceLock<Histogram>,
    /// Levoy's RGBO volumes: a frame's bands, whichever worker renders them, share one, and
    /// frames shaded as from one fixed view share one across orbit steps.
    pub rgbo: RgboCache,
    /// The scene features `quality = auto` last measured, by transfer function: measuring is a
    /// pass over the volume, not to be paid per band nor per budget.
    pub features: FeatureCache,
    /// `quality = auto`'s probed choices for the last few view buckets: a frame's bands, its
    /// refinement passes and the frames of one bucket share one probing.
    pub probes: ProbeCache,
    /// The last classification of macrocells: a frame's bands, and frames whose transfer
    /// function leaves every table entry's visibility alone, share it instead of each
    /// classifying (and building the reach map) anew.
    pub classified: KeptClassification,
}

impl Held {
    /// `volume` with nothing learnt yet; the RGBO volumes kept as a viewer keeps them
    /// ([`RgboPolicy::WORKER`]: the newest and one older, coarse and full frames alternating).
    #[must_use]
    pub fn new(volume: Volume, facts: Facts) -> Self {
        Self {
            volume,
            facts,
            histogram: OnceLock::new(),
            rgbo: RgboCache::new(RgboPolicy::WORKER),
            features: FeatureCache::with_capacity(1),
            probes: ProbeCache::with_capacity(PROBES_KEPT),
            classified: KeptClassification::default(),
        }
    }
}

type Table = Vec<(u32, Weak<Held>)>;

/// The published volumes, by token.
static PUBLISHED: Mutex<Table> = Mutex::new(Vec::new());
/// The next token; 0 is never handed out.
static NEXT_TOKEN: AtomicU32 = AtomicU32::new(1);

/// The table, by spinning on `try_lock` (never a blocking wait). A holder that panicked left the
/// table consistent (each change is one push or one retain), so a poisoned lock is taken as is.
fn table() -> MutexGuard<'static, Table> {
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
pub fn publish(held: &Arc<Held>) -> u32 {
    let token = NEXT_TOKEN.fetch_add(1, Ordering::Relaxed);
    let mut table = table();
    table.retain(|(_, weak)| weak.strong_count() > 0);
    table.push((token, Arc::downgrade(held)));
    token
}

/// The volume published as `token`, while some session still holds it.
pub fn attach(token: u32) -> Result<Arc<Held>, String> {
    let table = table();
    let weak = table
        .iter()
        .find(|(t, _)| *t == token)
        .map(|(_, weak)| weak)
        .ok_or_else(|| format!("volume {token}: never published in this page"))?;
    weak.upgrade().ok_or_else(|| format!("volume {token}: no longer held (a newer volume replaced it)"))
}
