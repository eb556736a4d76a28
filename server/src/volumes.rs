//! The volume registry (ids, names, content hashes, a memory budget) and the stream of
//! `GET /api/volumes/{id}/data`, in the compact binary form `voxcast_formats::vxcv`.

use crate::entry::{Source, VolumeEntry};
use crate::error::AppError;
use std::sync::{Arc, RwLock};
use voxcast_core::{Preset, Volume};
use voxcast_formats::vxcv;

#[derive(Debug, Default)]
struct Inner {
    entries: Vec<Arc<VolumeEntry>>,
    bytes: usize,
    /// Ids of the entries that are also in the store (so may be dropped and reloaded).
    stored: std::collections::HashSet<String>,
    /// Entries dropped from the registry (evicted, deleted) while a download or render still
    /// held them, with their charged bytes: memory they pin until the last holder ends, counted
    /// against the budget so that eviction does not make room that is not there.
    pinned: Vec<(std::sync::Weak<VolumeEntry>, usize)>,
}

impl Inner {
    /// Bytes of the dropped entries still held elsewhere (forgetting those no longer held).
    fn pinned_bytes(&mut self) -> usize {
        self.pinned.retain(|(w, _)| w.strong_count() > 0);
        self.pinned.iter().map(|(_, b)| b).sum()
    }

    /// Whether eviction frees entry `e`: stored (it reloads from the store) and held by nobody
    /// else (a download or render in flight would keep its memory).
    fn evictable(&self, e: &Arc<VolumeEntry>) -> bool {
        self.stored.contains(&e.id) && Arc::strong_count(e) == 1
    }

    /// `(fixed, busy)`: bytes eviction never frees (embedded and memory-only volumes), and bytes
    /// freed only when the downloads and renders in flight that hold them end (dropped entries
    /// still held, and stored entries held).
    fn unevictable(&mut self) -> (usize, usize) {
        let pinned = self.pinned_bytes();
        let (mut fixed, mut busy) = (0usize, pinned);
        for e in &self.entries {
            if !self.stored.contains(&e.id) {
                fixed = fixed.saturating_add(charged_bytes(&e.volume));
            } else if !self.evictable(e) {
                busy = busy.saturating_add(charged_bytes(&e.volume));
            }
        }
        (fixed, busy)
    }

    /// Takes entry `i` out, giving back its bytes; while others hold it, its bytes stay pinned.
    fn take(&mut self, i: usize) -> Arc<VolumeEntry> {
        let e = self.entries.remove(i);
        let size = charged_bytes(&e.volume);
        self.bytes = self.bytes.saturating_sub(size);
        if Arc::strong_count(&e) > 1 {
            self.pinned.push((Arc::downgrade(&e), size));
        }
        e
    }
}

/// Bytes a volume is charged in the registry besides its voxels (id, name, notes, macrocells'
/// share): so the byte budget also bounds how many tiny volumes can be held.
pub const ENTRY_OVERHEAD_BYTES: usize = 4 << 10;

/// What [`Registry::insert`] did.
#[derive(Debug)]
pub enum Inserted {
    /// A new volume under a fresh id.
    New(Arc<VolumeEntry>),
    /// The same content (type, dims, spacing, every voxel) was already held: that volume.
    Existing(Arc<VolumeEntry>),
}

impl Inserted {
    #[must_use]
    pub fn entry(&self) -> &Arc<VolumeEntry> {
        match self {
            Self::New(e) | Self::Existing(e) => e,
        }
    }
}

/// Loaded volumes by id, bounded by total bytes (voxels plus [`ENTRY_OVERHEAD_BYTES`] each).
/// Volumes are immutable once inserted; an insert either adds one whole volume or changes
/// nothing, and content already held is not stored twice.
#[derive(Debug)]
pub struct Registry {
    inner: RwLock<Inner>,
    max_bytes: usize,
    /// The shared volume store every non-embedded volume is written to ([`crate::store`]).
    store: Option<crate::store::Store>,
    /// Held while a volume is read from the store, so concurrent requests for an unloaded
    /// volume read it once (the others then find it in memory) and at most one volume's
    /// voxels are being read at a time.
    loading: std::sync::Mutex<()>,
    /// When each stored volume was last asked for (a tick), to evict the least recently used
    /// one from memory when another must be read from the store.
    used: std::sync::Mutex<(u64, std::collections::HashMap<String, u64>)>,
}

/// Bytes a volume is charged.
#[must_use]
pub fn charged_bytes(volume: &Volume) -> usize {
    volume.byte_size().saturating_add(ENTRY_OVERHEAD_BYTES)
}

impl Registry {
    #[must_use]
    pub fn new(max_bytes: usize) -> Self {
        Self {
            inner: RwLock::default(),
            max_bytes,
            store: None,
            loading: std::sync::Mutex::new(()),
            used: std::sync::Mutex::default(),
        }
    }

    /// A registry backed by `store` (see [`crate::store`]): inserts are written through it, ids
    /// come from it, and volumes other processes stored are found in it.
    #[must_use]
    pub fn with_store(max_bytes: usize, store: Option<crate::store::Store>) -> Self {
        Self {
            inner: RwLock::default(),
            max_bytes,
            store,
            loading: std::sync::Mutex::new(()),
            used: std::sync::Mutex::default(),
        }
    }

    /// The volume store, if any.
    #[must_use]
    pub fn store(&self) -> Option<&crate::store::Store> {
        self.store.as_ref()
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, Inner> {
        self.inner.read().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn write(&self) -> std::sync::RwLockWriteGuard<'_, Inner> {
        self.inner.write().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// All volumes, in insertion order.
    #[must_use]
    pub fn list(&self) -> Vec<Arc<VolumeEntry>> {
        self.read().entries.clone()
    }

    #[must_use]
    pub fn get(&self, id: &str) -> Option<Arc<VolumeEntry>> {
        self.read().entries.iter().find(|e| e.id == id).cloned()
    }

    /// The first volume, used when a request names none.
    #[must_use]
    pub fn default_volume(&self) -> Option<Arc<VolumeEntry>> {
        self.read().entries.first().cloned()
    }

    /// The volume `id`, or the default when `None`; a 404 naming the known ids otherwise.
    pub fn resolve(&self, id: Option<&str>) -> Result<Arc<VolumeEntry>, AppError> {
        let found = match id {
            Some(id) => self.get(id),
            None => self.default_volume(),
        };
        found.ok_or_else(|| {
            let ids: Vec<String> = self.list().iter().map(|e| e.id.clone()).collect();
            AppError {
                field: Some("volume".into()),
                allowed: Some(ids.join(", ")),
                ..AppError::not_found("unknown_volume", format!("no volume with id `{}`", id.unwrap_or("")))
            }
        })
    }

    /// Total bytes charged (voxels plus the per-volume overhead), volumes that downloads or
    /// renders in flight still hold after they were evicted or deleted included.
    #[must_use]
    pub fn bytes(&self) -> usize {
        let mut inner = self.write();
        inner.bytes.saturating_add(inner.pinned_bytes())
    }

    /// Bytes an upload may ever take: the budget less what eviction never frees (embedded and
    /// memory-only volumes). What downloads and renders in flight hold is checked at insertion
    /// ([`Registry::check_room`]: a 503, as it passes).
    #[must_use]
    pub fn room_with_eviction(&self) -> usize {
        let (fixed, _) = self.write().unevictable();
        self.max_bytes.saturating_sub(fixed)
    }

    /// Bytes of the volumes' own caches built so far (macrocell ranges, B-spline coefficients),
    /// which count against the same budget as the voxels.
    #[must_use]
    pub fn cached_bytes(&self) -> usize {
        self.read().entries.iter().map(|e| e.volume.cached_bytes()).sum()
    }

    /// Checks that `entry`'s B-spline coefficients (4 bytes a voxel, built on its first
    /// `bspline-prefiltered` render and kept) fit the volume budget beside everything held; once
    /// built they cost nothing more. A 413 naming `reconstruction` otherwise. (Renders run one
    /// per slot, so at most that many builds can pass this check at once.)
    pub fn admit_bspline(&self, entry: &VolumeEntry) -> Result<(), AppError> {
        if entry.volume.bspline_built() {
            return Ok(());
        }
        let need = voxcast_core::prefilter::BSplineCoefficients::bytes_for(entry.volume.dims());
        let held = self.bytes().saturating_add(self.cached_bytes());
        if held.saturating_add(need) > self.max_bytes {
            return Err(AppError::too_large(
                "reconstruction",
                format!(
                    "bspline-prefiltered needs {need} bytes of coefficients for volume `{}`; this server holds {held} of at most {} bytes of volumes and their caches",
                    entry.id, self.max_bytes
                ),
                "another reconstruction, or a larger volume budget (--max-volume-mb)",
            ));
        }
        Ok(())
    }

    /// Byte budget.
    #[must_use]
    pub fn max_bytes(&self) -> usize {
        self.max_bytes
    }

    /// Whether `size` more bytes fit the budget once the stored volumes are evicted (an insert
    /// evicts them as needed, least recently used first). A 413 when they never can; a 503 with
    /// `Retry-After` when they can once the downloads and renders in flight that pin evicted or
    /// deleted volumes end.
    pub fn check_room(&self, size: usize) -> Result<(), AppError> {
        let (fixed, busy) = self.write().unevictable();
        if fixed.saturating_add(size) > self.max_bytes {
            return Err(AppError::too_large(
                "body",
                format!(
                    "the volume needs {size} bytes; this server holds {fixed} bytes of volumes it cannot evict, of at \
                     most {} bytes of volumes (--max-volume-mb)",
                    self.max_bytes
                ),
                format!("at most {} bytes more", self.max_bytes.saturating_sub(fixed)),
            ));
        }
        if fixed.saturating_add(busy).saturating_add(size) > self.max_bytes {
            return Err(AppError::unavailable(
                "memory_busy",
                format!(
                    "the volume needs {size} bytes; {busy} bytes of the {} byte volume budget are held by downloads \
                     and renders in flight; try again when they end",
                    self.max_bytes
                ),
                1,
            ));
        }
        Ok(())
    }

    /// Adds `entry` under a fresh id derived from its name (`CThead` gives `cthead`, then
    /// `cthead-2`...), or returns the volume already holding the same content. Fails, changing
    /// nothing, when the budget would be exceeded.
    pub fn insert(&self, entry: VolumeEntry) -> Result<Inserted, AppError> {
        let Some(store) = self.store.as_ref().filter(|_| entry.source != Source::Embedded) else {
            return self.insert_as(entry, None);
        };
        let same = self.read().entries.iter().find(|e| e.hash == entry.hash && e.volume == entry.volume).cloned();
        // Held here but deleted from the store by another replica: stored again, not taken for it.
        if let Some(same) = same.filter(|e| self.get_current(&e.id).is_some()) {
            return Ok(Inserted::Existing(same));
        }
        self.check_room(charged_bytes(&entry.volume))?;
        // Memory is a cache of the store: make room by dropping stored volumes, not by refusing.
        self.evict_for(charged_bytes(&entry.volume), "");
        // Written (once per content) before it is served; the id is the store's, shared by every
        // process using it. Ids held here but not stored (embedded volumes) are not handed out.
        let taken = |id: &str| {
            let inner = self.read();
            inner.entries.iter().any(|e| e.id == id) && !inner.stored.contains(id)
        };
        let put = store.put(&entry, &slug(&entry.name), taken).map_err(crate::store::app_error)?;
        match self.insert_as(entry, Some(put.id))? {
            Inserted::New(e) if !put.new => Ok(Inserted::Existing(e)),
            other => Ok(other),
        }
    }

    /// Inserts under `stored_id` (a store-backed volume) or a fresh id.
    fn insert_as(&self, mut entry: VolumeEntry, stored_id: Option<String>) -> Result<Inserted, AppError> {
        let mut inner = self.write();
        if let Some(same) = inner.entries.iter().find(|e| e.hash == entry.hash && e.volume == entry.volume) {
            return Ok(Inserted::Existing(same.clone()));
        }
        if let Some(same) = stored_id.as_ref().and_then(|id| inner.entries.iter().find(|e| &e.id == id)) {
            return Ok(Inserted::Existing(same.clone()));
        }
        let size = charged_bytes(&entry.volume);
        let held = inner.bytes.saturating_add(inner.pinned_bytes());
        if held.saturating_add(size) > self.max_bytes {
            return Err(AppError::too_large(
                "body",
                format!(
                    "the volume needs {size} bytes; this server holds {held} of at most {} bytes of volumes",
                    self.max_bytes
                ),
                format!("at most {} bytes more", self.max_bytes.saturating_sub(held)),
            ));
        }
        let id = match stored_id {
            Some(id) => {
                inner.stored.insert(id.clone());
                id
            }
            None => {
                let base = slug(&entry.name);
                let mut id = base.clone();
                let mut n = 2;
                while inner.entries.iter().any(|e| e.id == id) {
                    id = format!("{base}-{n}");
                    n += 1;
                }
                id
            }
        };
        entry.id = id;
        let entry = Arc::new(entry);
        inner.bytes += size;
        inner.entries.push(entry.clone());
        Ok(Inserted::New(entry))
    }

    /// Removes the volume `id`, freeing its bytes (renders and downloads in flight keep their
    /// own reference until they end). Embedded volumes are not removed.
    /// With a store, removes it from the store too (every process sharing it stops serving it:
    /// [`Registry::sweep`]); `None` when it was only in the store.
    pub fn remove(&self, id: &str) -> Result<Option<Arc<VolumeEntry>>, AppError> {
        if let Some(store) = &self.store {
            let embedded = self.get(id).is_some_and(|e| e.source == Source::Embedded);
            if !embedded && store.remove(id).map_err(crate::store::app_error)? {
                let mut inner = self.write();
                inner.stored.remove(id);
                if let Some(i) = inner.entries.iter().position(|e| e.id == id) {
                    return Ok(Some(inner.take(i)));
                }
                return Ok(None);
            }
        }
        let mut inner = self.write();
        let Some(i) = inner.entries.iter().position(|e| e.id == id) else {
            let ids: Vec<String> = inner.entries.iter().map(|e| e.id.clone()).collect();
            return Err(AppError {
                field: Some("id".into()),
                allowed: Some(ids.join(", ")),
                ..AppError::not_found("unknown_volume", format!("no volume with id `{id}`"))
            });
        };
        if inner.entries[i].source == Source::Embedded {
            return Err(AppError::forbidden(
                "embedded_volume",
                format!("`{id}` is built into the server and cannot be deleted"),
            )
            .with_field("id"));
        }
        Ok(Some(inner.take(i)))
    }
}

/// One volume of a page of `GET /api/volumes`.
#[derive(Debug)]
pub enum Listed {
    /// Held in memory here.
    Held(Arc<VolumeEntry>),
    /// Only in the store (another replica's, or evicted here): its id and stored metadata.
    Stored(String, Box<crate::store::StoredMeta>),
}

/// The listing, paged: every volume (in memory and in the store) in order of id, so a page's
/// cursor, the last id it holds, stays valid while volumes are added, evicted or reloaded.
impl Registry {
    /// At most `limit` volumes with ids after `after` (all when `None`), in order of id, and the
    /// cursor of the next page when more follow. Reads only the page's stored headers: call it
    /// from a blocking thread when there is a store.
    #[must_use]
    pub fn page(&self, after: Option<&str>, limit: usize) -> (Vec<Listed>, Option<String>) {
        let held = self.list();
        let mut ids: Vec<(&str, Option<&Arc<VolumeEntry>>)> = held.iter().map(|e| (e.id.as_str(), Some(e))).collect();
        // The store's names as a folder listing only: a name's key is read for this page alone.
        let names: Vec<String> = self
            .store
            .as_ref()
            .and_then(|s| std::fs::read_dir(s.dir().join("names")).ok())
            .map(|rd| rd.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect())
            .unwrap_or_default();
        let in_memory: std::collections::HashSet<&str> = held.iter().map(|e| e.id.as_str()).collect();
        ids.extend(names.iter().filter(|id| !in_memory.contains(id.as_str())).map(|id| (id.as_str(), None)));
        ids.sort_unstable_by(|a, b| a.0.cmp(b.0));
        let start = after.map_or(0, |a| ids.partition_point(|x| x.0 <= a));
        let rest = ids.get(start..).unwrap_or_default();
        let mut page = Vec::with_capacity(limit.min(rest.len()));
        let mut last = None;
        let mut taken = 0;
        for (id, entry) in rest {
            if taken == limit {
                break;
            }
            taken += 1;
            last = Some((*id).to_owned());
            match (entry, &self.store) {
                (Some(e), _) => page.push(Listed::Held(Arc::clone(e))),
                // A name being written, a corrupt or vanished header: left out, as in the full
                // listing.
                (None, Some(store)) => {
                    if let Some(m) = store.key_of(id).and_then(|k| store.meta(k).ok()) {
                        page.push(Listed::Stored((*id).to_owned(), Box::new(m)));
                    }
                }
                (None, None) => {}
            }
        }
        let more = rest.len() > taken;
        (page, if more { last } else { None })
    }
}

/// The store-backed side of the registry: volumes other processes wrote, loaded on demand.
impl Registry {
    /// Drops the in-memory copies of stored volumes whose name left the store (another process
    /// deleted them), so every replica stops serving a deleted volume at its next request.
    pub fn sweep(&self) {
        let stored: Vec<String> = self.read().stored.iter().cloned().collect();
        for id in stored {
            let _ = self.get_current(&id);
        }
    }

    /// [`Registry::get`], but a stored volume whose name no longer holds its content in the
    /// store (deleted by another process) is dropped from memory and not returned.
    #[must_use]
    pub fn get_current(&self, id: &str) -> Option<Arc<VolumeEntry>> {
        let e = self.get(id)?;
        let Some(store) = self.store.as_ref().filter(|_| self.read().stored.contains(id)) else { return Some(e) };
        if store.key_of(id) == Some(crate::store::store_key(&e)) {
            self.touch(id);
            return Some(e);
        }
        let mut inner = self.write();
        if let Some(i) = inner.entries.iter().position(|x| Arc::ptr_eq(x, &e)) {
            inner.take(i);
            inner.stored.remove(id);
        }
        None
    }

    /// Stored volumes not in memory here, with their headers and metadata (no voxels read).
    /// Corrupt ones are reported, moved aside and left out.
    #[must_use]
    pub fn stored_only(&self) -> Vec<(String, crate::store::StoredMeta)> {
        let Some(store) = &self.store else { return Vec::new() };
        let names = store.names().unwrap_or_else(|e| {
            eprintln!("voxcast: {e}");
            Vec::new()
        });
        names
            .into_iter()
            .filter(|(id, _)| self.get(id).is_none())
            .filter_map(|(id, key)| store.meta(key).ok().map(|m| (id, m)))
            .collect()
    }

    /// The volume `id` from memory, else loaded from the store (verified) and kept, evicting the
    /// least recently used stored volumes from memory (they stay in the store) when it would not
    /// fit the budget; `None` when neither has it. Reads the whole file: call it from a blocking
    /// thread.
    pub fn load_stored(&self, id: &str) -> Result<Option<Arc<VolumeEntry>>, AppError> {
        self.load_stored_with(id, true)
    }

    fn touch(&self, id: &str) {
        let mut used = self.used.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        used.0 += 1;
        let tick = used.0;
        used.1.insert(id.to_owned(), tick);
    }

    /// Drops stored volumes from memory, least recently used first, until `need` more bytes fit
    /// (renders in flight keep their own reference until they end). Never drops embedded or
    /// memory-only volumes.
    fn evict_for(&self, need: usize, keep: &str) {
        loop {
            let mut inner = self.write();
            let held = inner.bytes.saturating_add(inner.pinned_bytes());
            if held.saturating_add(need) <= self.max_bytes {
                return;
            }
            let used = self.used.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            let victim = inner
                .entries
                .iter()
                .enumerate()
                .filter(|(_, e)| inner.evictable(e) && e.id != keep)
                .min_by_key(|(_, e)| used.1.get(&e.id).copied().unwrap_or(0))
                .map(|(i, _)| i);
            drop(used);
            let Some(i) = victim else { return };
            let e = inner.take(i);
            inner.stored.remove(&e.id);
        }
    }

    fn load_stored_with(&self, id: &str, evict: bool) -> Result<Option<Arc<VolumeEntry>>, AppError> {
        if let Some(e) = self.get_current(id) {
            return Ok(Some(e));
        }
        let Some(store) = &self.store else { return Ok(None) };
        let _loading = self.loading.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(e) = self.get_current(id) {
            return Ok(Some(e));
        }
        let Some(key) = store.key_of(id) else { return Ok(None) };
        let meta = store.meta(key).map_err(crate::store::app_error)?;
        let need = usize::try_from(meta.voxel_bytes).unwrap_or(usize::MAX).saturating_add(ENTRY_OVERHEAD_BYTES);
        if evict {
            self.evict_for(need, id);
        }
        self.check_room(need).map_err(|e| AppError {
            message: format!("volume `{id}` is in the shared store, but {}", e.message),
            ..e
        })?;
        let (entry, _) = match store.load(id) {
            Ok(loaded) => loaded,
            Err(crate::store::StoreError::NotFound(_)) => return Ok(None),
            Err(e) => return Err(crate::store::app_error(e)),
        };
        self.touch(id);
        match self.insert_as(entry, Some(id.to_owned()))? {
            Inserted::New(e) | Inserted::Existing(e) => Ok(Some(e)),
        }
    }

    /// Loads every stored volume that fits the budget, oldest name first (at start-up): how many
    /// were loaded, and one line for each that was not (corrupt, or past the budget; those past
    /// the budget are still listed and load on demand when room is made).
    pub fn load_store(&self) -> (usize, Vec<String>) {
        let Some(store) = &self.store else { return (0, Vec::new()) };
        let names = match store.names() {
            Ok(n) => n,
            Err(e) => return (0, vec![e.to_string()]),
        };
        let (mut loaded, mut skipped) = (0, Vec::new());
        for (id, _) in names {
            match self.load_stored_with(&id, false) {
                Ok(Some(_)) => loaded += 1,
                Ok(None) => {}
                Err(e) => skipped.push(format!("`{id}`: {}", e.message)),
            }
        }
        (loaded, skipped)
    }
}

/// Largest ratio of the largest to the smallest spacing: the step is a fraction of the smallest,
/// so a ray along the largest axis takes this many times more samples than it crosses voxels.
pub const MAX_ANISOTROPY: f32 = 1000.0;

/// Refuses a volume that would render nothing or absurdly because of its spacing: a spacing
/// that is not a normal positive f32, an anisotropy past [`MAX_ANISOTROPY`], or an extent whose
/// rays underflow or overflow (the default view's central ray must meet the volume with at least
/// one sample).
pub fn check_renderable(volume: &Volume) -> Result<(), String> {
    let s = volume.spacing();
    let text = format!("spacing {} x {} x {}", s.x, s.y, s.z);
    if !s.to_array().iter().all(|v| v.is_normal() && *v > 0.0) {
        return Err(format!("{text}: every spacing must be a positive, normal number"));
    }
    let ratio = s.max_element() / s.min_element();
    if ratio > MAX_ANISOTROPY {
        return Err(format!(
            "{text}: the largest spacing is {ratio:.3e} times the smallest, more than this server's {MAX_ANISOTROPY}"
        ));
    }
    let settings = voxcast_core::RenderSettings { width: 9, height: 9, ..Default::default() };
    let tf = Preset::CtSkinBone.transfer_function();
    let camera = voxcast_core::OrbitCamera::default();
    let hits = voxcast_core::Prepared::new(volume, &tf, &camera, &settings)
        .ok()
        .and_then(|p| p.rays.segment(4, 4))
        .is_some_and(|ray| ray.samples > 0);
    if !hits {
        let e = volume.world_half_extent() * 2.0;
        return Err(format!(
            "{text}: the volume's extent {} x {} x {} is too small or too large to render in f32 (no ray meets \
             it); give the spacing in a unit where it lies between about 1e-6 and 1e6",
            e.x, e.y, e.z
        ));
    }
    Ok(())
}

/// A URL-safe id: lower-case ASCII letters, digits and single dashes, at most 48 characters.
#[must_use]
pub fn slug(name: &str) -> String {
    let mut out = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.is_empty() && !out.ends_with('-') {
            out.push('-');
        }
        if out.len() >= 48 {
            break;
        }
    }
    let out = out.trim_end_matches('-').to_owned();
    if out.is_empty() { "volume".to_owned() } else { out }
}

/// Bytes of voxels sent per chunk of a download.
pub const CHUNK_BYTES: usize = 256 << 10;

/// The body of `GET /api/volumes/{id}/data` ([`vxcv`], version 2): the header, then the voxels in chunks of
/// [`CHUNK_BYTES`] read from the shared volume as the connection takes them, so a download holds
/// one chunk, not a copy of the volume. It holds its download place until it ends, and ends with
/// an error (the connection closes) when the client reads slower than `min_rate` bytes/s on
/// average after `grace`.
#[derive(Debug)]
pub struct VolumeStream {
    entry: Arc<VolumeEntry>,
    header_sent: bool,
    /// Next voxel index to send.
    next: usize,
    sent: usize,
    started: std::time::Instant,
    grace: std::time::Duration,
    min_rate: u64,
    _slot: crate::limit::Slot,
}

impl VolumeStream {
    #[must_use]
    pub fn new(entry: Arc<VolumeEntry>, slot: crate::limit::Slot, grace: std::time::Duration, min_rate: u64) -> Self {
        let started = std::time::Instant::now();
        Self { entry, header_sent: false, next: 0, sent: 0, started, grace, min_rate, _slot: slot }
    }
}

impl http_body::Body for VolumeStream {
    type Data = axum::body::Bytes;
    type Error = std::io::Error;

    fn poll_frame(
        mut self: std::pin::Pin<&mut Self>,
        _cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Option<Result<http_body::Frame<Self::Data>, Self::Error>>> {
        use std::task::Poll;
        let entry = self.entry.clone();
        let elapsed = self.started.elapsed();
        if elapsed > self.grace && (self.sent as f64) < self.min_rate as f64 * elapsed.as_secs_f64() {
            return Poll::Ready(Some(Err(std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                "the client reads the volume slower than the server's minimum rate",
            ))));
        }
        let volume = &entry.volume;
        let chunk = if self.header_sent {
            let per = (CHUNK_BYTES / volume.voxel_type().size()).max(1);
            let from = self.next;
            if from >= volume.data().len() {
                return Poll::Ready(None);
            }
            let to = from.saturating_add(per).min(volume.data().len());
            let bytes = vxcv::voxel_bytes(volume, from, to);
            self.next = to;
            bytes
        } else {
            self.header_sent = true;
            vxcv::encode_header(volume).to_vec()
        };
        self.sent += chunk.len();
        Poll::Ready(Some(Ok(http_body::Frame::data(axum::body::Bytes::from(chunk)))))
    }

    fn is_end_stream(&self) -> bool {
        self.header_sent && self.next >= self.entry.volume.data().len()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        let total = (vxcv::HEADER_BYTES + self.entry.volume.byte_size()) as u64;
        http_body::SizeHint::with_exact(total.saturating_sub(self.sent as u64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs() {
        assert_eq!(slug("CThead"), "cthead");
        assert_eq!(slug("../etc/passwd"), "etc-passwd");
        assert_eq!(slug("<script>"), "script");
        assert_eq!(slug("***"), "volume");
    }
}
