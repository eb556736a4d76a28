//! A content-addressed volume store on disk, shared by every replica that names the same
//! directory (`voxcast serve --store DIR`).
//!
//! # Layout
//! ```text
//! DIR/
//!   lock                      advisory lock (flock) held while names, objects and sizes change
//!   objects/<key>.vxcv        one volume: the binary volume format, version 3 (below)
//!   objects/.tmp-*            objects being written, each flocked by its writer
//!   names/<id>                the key of the volume served as `id` (one line of hex)
//!   names/.tmp-*              a name being written (only ever under `lock`)
//!   corrupt/                  objects that failed verification, moved aside
//! ```
//! `key` is the volume's content hash ([`crate::hash::volume_hash`], BLAKE3: voxel type, dims,
//! spacing, direction, origin, stated modality and every voxel), 32 hex digits. It is
//! cryptographic, so an object under a key that verifies *is* that content: no one can make an
//! upload take another volume's key. An object is written once: to a temporary file in
//! `objects/`, `fsync`ed, then hard-linked to its final name (which fails if the name exists, so
//! the first of two writers of the same content wins and the second drops its copy) and the
//! folder `fsync`ed. A reader therefore sees a whole object or none. Names are made the same way.
//!
//! # Several processes, and healing after a crash
//! Linking an object *and* naming it, checking the size limit and deleting run under one
//! exclusive hold of `lock`, so processes sharing the folder never hand out one id twice or
//! delete under a writer, and under the lock an object no name holds is provably an orphan (its
//! writer died between the two steps, or the disk filled). A writer creates and flocks its
//! temporary object under `lock` and keeps the flock until the file is gone; the kernel drops it
//! when the process dies. So on open, under `lock`, the store removes every temporary file
//! whose flock it can take and every object no name holds: what a killed writer left behind,
//! nothing any live writer is using. No grace period, no clock.
//!
//! # Objects
//! An object file is the binary volume format, version 3 ([`crate::store_object`]).
//!
//! # Version 2 stores
//! Objects of version 2 (keyed by the former, non-cryptographic hash) are migrated when the
//! store is opened writable, under `lock` ([`crate::store_v2`]): verified by the old rules,
//! rewritten as version 3 under their new key, their names pointed at it, the old file removed.
//! A read-only store serves none of them and says so.
//!
//! # Faults
//! A full disk (or quota) is [`StoreError::NoSpace`] (507) and leaves nothing behind; a folder
//! that is not writable opens read-only: it serves what it holds, and uploads and deletes get
//! [`StoreError::ReadOnly`] (507). [`crate::store_faults`] simulates both for the tests.

use crate::entry::VolumeEntry;
use crate::hash::hex;
use crate::store_faults::Faults;
pub use crate::store_object::{
    MAX_METADATA_BYTES, Metadata, STORE_VERSION, StoredMeta, StoredOrientation, metadata_of, store_key, write_object,
    write_object_with,
};
use crate::store_object::{READ_CHUNK, Unreadable, mismatch, read_chunks, read_meta, read_voxels};
use crate::store_v2;
use std::collections::{HashMap, HashSet};
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, PoisonError};
use std::time::SystemTime;

/// Why the store refused or failed.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("the volume store {dir}: {source}")]
    Io { dir: String, source: io::Error },
    #[error(
        "the volume store is full: it holds {held} bytes of at most {max} (--store-max-mb), and this volume needs {need}"
    )]
    Full { held: u64, need: u64, max: u64 },
    #[error("the disk of the volume store {dir} is full (or over its quota); nothing was stored")]
    NoSpace { dir: String },
    #[error(
        "the volume store {dir} is read-only (its folder is not writable): it serves its volumes but stores and deletes none"
    )]
    ReadOnly { dir: String },
    #[error("stored volume {path} is corrupt: {reason}")]
    Corrupt { path: String, reason: String },
    #[error(
        "stored volume {path} is of store version {version}; it is migrated to version {STORE_VERSION} when the store is opened writable"
    )]
    OldVersion { path: String, version: u32 },
    #[error("no volume `{0}` in the store")]
    NotFound(String),
}

pub(crate) fn parse_key(text: &str) -> Option<u128> {
    let t = text.trim();
    (t.len() == 32 && t.bytes().all(|b| b.is_ascii_hexdigit())).then(|| u128::from_str_radix(t, 16).ok()).flatten()
}

/// Whether `id` may name a file in `names/` (the registry's slugs always may).
fn valid_id(id: &str) -> bool {
    !id.is_empty() && id.len() <= 64 && id.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
}

#[derive(Debug, PartialEq, Eq)]
enum Linked {
    New,
    Existed,
}

/// What [`Store::put`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Put {
    /// The id the volume is served under, in every process sharing the store.
    pub id: String,
    /// `false` when the store already held this content under `id` (written by this process
    /// before, or by another one).
    pub new: bool,
}

/// What opening the store cleaned up or converted (see the module docs).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Healed {
    /// Temporary files of writers that are gone, and their bytes.
    pub tmp_files: u64,
    pub tmp_bytes: u64,
    /// Objects no name held, and their bytes.
    pub orphans: u64,
    pub orphan_bytes: u64,
    /// Version 2 objects rewritten as version 3, and those that failed their old checks.
    pub migrated: u64,
    pub migration_failed: u64,
}

/// The store (see the module docs). Cheap to share: methods take `&self`.
#[derive(Debug)]
pub struct Store {
    dir: PathBuf,
    max_bytes: u64,
    /// Opened on a folder that is not writable: reads only.
    read_only: bool,
    faults: Faults,
    /// What opening it cleaned up.
    healed: Healed,
    /// Headers and metadata of objects already read, by key (objects never change).
    metas: Mutex<HashMap<u128, StoredMeta>>,
    /// Objects found corrupt and moved aside since start.
    corrupt: AtomicU64,
    /// Volumes read (and verified) since start.
    loads: AtomicU64,
}

pub(crate) fn io_err(dir: &Path) -> impl Fn(io::Error) -> StoreError + '_ {
    move |source| match source.kind() {
        io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded => {
            StoreError::NoSpace { dir: dir.display().to_string() }
        }
        _ => StoreError::Io { dir: dir.display().to_string(), source },
    }
}

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

pub(crate) fn tmp_name(tag: &str) -> String {
    let n = TMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let t = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    format!(".tmp-{}-{n}-{t}-{tag}", std::process::id())
}

pub(crate) fn sync_dir(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

fn is_tmp(name: &std::ffi::OsStr) -> bool {
    name.to_string_lossy().starts_with(".tmp-")
}

/// A temporary object: its writer's flock is held while the file exists, and the file is
/// removed when this is dropped (after linking it, or on failure).
#[derive(Debug)]
pub(crate) struct Tmp {
    path: PathBuf,
    size: u64,
    /// Holds the flock that tells [`Store::heal`] a live writer owns the file.
    _file: File,
}

impl Tmp {
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Tmp {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}

/// The default store folder: `$XDG_DATA_HOME/voxcast/store`, else `~/.local/share/voxcast/store`.
#[must_use]
pub fn default_dir() -> Option<PathBuf> {
    let data = std::env::var_os("XDG_DATA_HOME").filter(|v| !v.is_empty()).map(PathBuf::from).or_else(|| {
        std::env::var_os("HOME").filter(|v| !v.is_empty()).map(|h| PathBuf::from(h).join(".local/share"))
    })?;
    Some(data.join("voxcast").join("store"))
}

/// Whether an I/O error says the folder cannot be written (permissions or a read-only mount).
fn refuses_writes(e: &io::Error) -> bool {
    matches!(e.kind(), io::ErrorKind::PermissionDenied | io::ErrorKind::ReadOnlyFilesystem)
}

impl Store {
    /// Opens (creating) the store in `dir`, holding at most `max_bytes` of object files; heals
    /// and migrates it (module docs). A folder that exists but is not writable opens read-only.
    pub fn open(dir: impl Into<PathBuf>, max_bytes: u64) -> Result<Self, StoreError> {
        Self::open_with(dir, max_bytes, Faults::default())
    }

    /// [`Store::open`] with simulated `faults` (tests).
    pub fn open_with(dir: impl Into<PathBuf>, max_bytes: u64, faults: Faults) -> Result<Self, StoreError> {
        let dir: PathBuf = dir.into();
        let mut read_only = faults.is_read_only();
        if !read_only {
            for sub in ["objects", "names", "corrupt"] {
                match fs::create_dir_all(dir.join(sub)) {
                    Ok(()) => {}
                    Err(e) if refuses_writes(&e) && dir.join("objects").is_dir() => read_only = true,
                    Err(e) => return Err(io_err(&dir)(e)),
                }
            }
        }
        if !read_only {
            match OpenOptions::new().create(true).truncate(false).write(true).open(dir.join("lock")) {
                Ok(_) => {}
                Err(e) if refuses_writes(&e) => read_only = true,
                Err(e) => return Err(io_err(&dir)(e)),
            }
        }
        // The lock file may be writable in a folder that is not: try each folder written to.
        for sub in ["objects", "names"] {
            if read_only {
                break;
            }
            let probe = dir.join(sub).join(tmp_name("probe"));
            match File::create(&probe) {
                Ok(_) => drop(fs::remove_file(&probe)),
                Err(e) if refuses_writes(&e) => read_only = true,
                Err(e) => return Err(io_err(&dir)(e)),
            }
        }
        if read_only && !dir.join("objects").is_dir() {
            return Err(StoreError::ReadOnly { dir: dir.display().to_string() });
        }
        let mut store = Self {
            dir,
            max_bytes,
            read_only,
            faults,
            healed: Healed::default(),
            metas: Mutex::default(),
            corrupt: AtomicU64::new(0),
            loads: AtomicU64::new(0),
        };
        if read_only {
            eprintln!(
                "voxcast: the volume store {} is not writable: serving its volumes read-only; uploads and deletes get 507",
                store.dir.display()
            );
        } else {
            let lock = store.lock()?;
            store.healed = store.heal(&lock)?;
        }
        Ok(store)
    }

    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    #[must_use]
    pub fn max_bytes(&self) -> u64 {
        self.max_bytes
    }

    /// Whether the store was opened on a folder it cannot write.
    #[must_use]
    pub fn is_read_only(&self) -> bool {
        self.read_only
    }

    /// What opening the store cleaned up and migrated.
    #[must_use]
    pub fn healed(&self) -> &Healed {
        &self.healed
    }

    /// The store's part of `/healthz`: its folder, whether it takes writes, and why not.
    #[must_use]
    pub fn health(&self) -> serde_json::Value {
        serde_json::json!({
            "dir": self.dir.display().to_string(),
            "writable": !self.read_only,
            "note": self.read_only.then_some("the store folder is not writable: stored volumes are served, uploads and deletes answer 507 store_read_only"),
        })
    }

    /// Volumes this process has read from the store (each a whole file, verified).
    #[must_use]
    pub fn load_count(&self) -> u64 {
        self.loads.load(Ordering::Relaxed)
    }

    /// Objects found corrupt (and moved to `corrupt/`) by this process.
    #[must_use]
    pub fn corrupt_count(&self) -> u64 {
        self.corrupt.load(Ordering::Relaxed)
    }

    pub(crate) fn object_path(&self, key: u128) -> PathBuf {
        self.dir.join("objects").join(format!("{}.vxcv", hex(key)))
    }

    pub(crate) fn name_path(&self, id: &str) -> PathBuf {
        self.dir.join("names").join(id)
    }

    fn writable(&self) -> Result<(), StoreError> {
        if self.read_only { Err(StoreError::ReadOnly { dir: self.dir.display().to_string() }) } else { Ok(()) }
    }

    /// The exclusive lock of the store folder (released when the file is dropped).
    fn lock(&self) -> Result<File, StoreError> {
        let f = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(self.dir.join("lock"))
            .map_err(io_err(&self.dir))?;
        f.lock().map_err(io_err(&self.dir))?;
        Ok(f)
    }

    /// Under the lock (`lock`): migrates version 2 objects, then removes the temporary files
    /// no live writer holds and the objects no name holds.
    fn heal(&self, lock: &File) -> Result<Healed, StoreError> {
        let mut healed = Healed::default();
        migrate_v2(self, lock, &mut healed)?;
        for sub in ["objects", "names"] {
            let rd = fs::read_dir(self.dir.join(sub)).map_err(io_err(&self.dir))?;
            for e in rd.flatten() {
                if !is_tmp(&e.file_name()) {
                    continue;
                }
                // Names are only written under the lock; objects are flocked by their writer.
                let orphan = sub == "names"
                    || File::open(e.path()).is_ok_and(|f| match f.try_lock() {
                        Ok(()) => true,
                        Err(std::fs::TryLockError::WouldBlock) => false,
                        Err(std::fs::TryLockError::Error(_)) => false,
                    });
                if orphan {
                    let bytes = e.metadata().map_or(0, |m| m.len());
                    if fs::remove_file(e.path()).is_ok() {
                        healed.tmp_files += 1;
                        healed.tmp_bytes += bytes;
                    }
                }
            }
        }
        let named: HashSet<u128> = self.names()?.into_iter().map(|(_, k)| k).collect();
        for (key, path, bytes) in self.object_files()? {
            if !named.contains(&key) && fs::remove_file(&path).is_ok() {
                healed.orphans += 1;
                healed.orphan_bytes += bytes;
                self.metas.lock().unwrap_or_else(PoisonError::into_inner).remove(&key);
            }
        }
        if healed != Healed::default() {
            sync_dir(&self.dir.join("objects")).map_err(io_err(&self.dir))?;
            eprintln!(
                "voxcast: volume store {}: removed {} temporary files ({} bytes) of writers that are gone and {} objects no name held ({} bytes); migrated {} objects of version 2 ({} failed their checks)",
                self.dir.display(),
                healed.tmp_files,
                healed.tmp_bytes,
                healed.orphans,
                healed.orphan_bytes,
                healed.migrated,
                healed.migration_failed
            );
        }
        Ok(healed)
    }

    /// Every `(key, path, bytes)` of `objects/` (final names only).
    pub(crate) fn object_files(&self) -> Result<Vec<(u128, PathBuf, u64)>, StoreError> {
        let rd = fs::read_dir(self.dir.join("objects")).map_err(io_err(&self.dir))?;
        Ok(rd
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                let key = parse_key(name.strip_suffix(".vxcv")?)?;
                Some((key, e.path(), e.metadata().ok()?.len()))
            })
            .collect())
    }

    /// Bytes of all object files.
    pub fn bytes(&self) -> Result<u64, StoreError> {
        let rd = fs::read_dir(self.dir.join("objects")).map_err(io_err(&self.dir))?;
        Ok(rd
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().ends_with(".vxcv"))
            .filter_map(|e| e.metadata().ok())
            .map(|m| m.len())
            .sum())
    }

    /// Every `(id, key)` of `names/`, sorted by the name's creation (then id).
    pub fn names(&self) -> Result<Vec<(String, u128)>, StoreError> {
        let rd = fs::read_dir(self.dir.join("names")).map_err(io_err(&self.dir))?;
        let mut out = Vec::new();
        for e in rd.flatten() {
            let id = e.file_name().to_string_lossy().into_owned();
            if !valid_id(&id) {
                continue;
            }
            let Ok(text) = fs::read_to_string(e.path()) else { continue };
            let Some(key) = parse_key(&text) else {
                eprintln!("voxcast: store name {} does not hold a key, skipped", e.path().display());
                continue;
            };
            let when = e.metadata().ok().and_then(|m| m.modified().ok()).unwrap_or(SystemTime::UNIX_EPOCH);
            out.push((when, id, key));
        }
        out.sort();
        Ok(out.into_iter().map(|(_, id, key)| (id, key)).collect())
    }

    /// The key stored under `id`, if any.
    #[must_use]
    pub fn key_of(&self, id: &str) -> Option<u128> {
        if !valid_id(id) {
            return None;
        }
        fs::read_to_string(self.name_path(id)).ok().as_deref().and_then(parse_key)
    }

    /// Writes `entry` (once per content) and gives it an id shared by every process: the id
    /// already naming this content, else the first free of `slug`, `slug-2`, ... for which
    /// `taken` is false (the caller's ids that are not in the store, e.g. embedded volumes).
    /// On any failure nothing of it is left in the store.
    pub fn put(&self, entry: &VolumeEntry, slug: &str, taken: impl Fn(&str) -> bool) -> Result<Put, StoreError> {
        self.writable()?;
        let key = store_key(entry);
        let object = self.object_path(key);
        let mut tmp = None;
        // A second round only when the object went away (a DELETE, a healer, or it failed its
        // check) between looking for it and taking the lock; by then this writer has its copy.
        for _ in 0..3 {
            if tmp.is_none() && !object.exists() {
                tmp = Some(self.write_tmp(entry)?);
            }
            let _lock = self.lock()?;
            let linked = match &tmp {
                Some(t) => self.link_object(t, &object)?,
                None => Linked::Existed,
            };
            if linked == Linked::Existed && !self.verify(&object, key)? {
                continue;
            }
            if let Some((id, _)) = self.names()?.into_iter().find(|(_, k)| *k == key) {
                return Ok(Put { id, new: false });
            }
            let mut id = slug.to_owned();
            let mut n = 2;
            while taken(&id) || self.name_path(&id).exists() {
                id = format!("{slug}-{n}");
                n += 1;
            }
            if let Err(e) = self.write_name(&id, key) {
                // No name holds it: an orphan if it stayed (a full disk fails here too).
                if linked == Linked::New {
                    let _ = fs::remove_file(&object);
                    let _ = sync_dir(&self.dir.join("objects"));
                }
                return Err(e);
            }
            return Ok(Put { id, new: true });
        }
        Err(StoreError::Io {
            dir: self.dir.display().to_string(),
            source: io::Error::other("the object kept disappearing while it was being stored"),
        })
    }

    /// Whether the object under `key` (present when this was called under the lock) holds that
    /// content: `false` when it is gone or failed its check (then it was moved aside).
    fn verify(&self, object: &Path, key: u128) -> Result<bool, StoreError> {
        let mut f = match File::open(object) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(false),
            Err(e) => return Err(io_err(&self.dir)(e)),
        };
        let file_bytes = f.metadata().map_err(io_err(&self.dir))?.len();
        let checked = read_meta(&mut f, key, file_bytes).and_then(|m| {
            let mut h = m.geometry().hasher();
            read_chunks(&mut f, m.voxel_bytes, |c| h.write(c))?;
            let got = h.finish();
            if got == key { Ok(()) } else { Err(mismatch(got, key).into()) }
        });
        match checked {
            Ok(()) => Ok(true),
            Err(Unreadable::Old(_)) => Ok(false),
            Err(Unreadable::Corrupt(reason)) => {
                self.quarantine(object, key, reason);
                Ok(false)
            }
        }
    }

    fn link_object(&self, tmp: &Tmp, object: &Path) -> Result<Linked, StoreError> {
        if object.exists() {
            return Ok(Linked::Existed);
        }
        let held = self.bytes()?;
        if held.saturating_add(tmp.size) > self.max_bytes {
            return Err(StoreError::Full { held, need: tmp.size, max: self.max_bytes });
        }
        match fs::hard_link(&tmp.path, object) {
            Ok(()) => {}
            // Another writer linked the same content first: theirs is identical.
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => return Ok(Linked::Existed),
            Err(e) => return Err(io_err(&self.dir)(e)),
        }
        if let Err(e) = sync_dir(&self.dir.join("objects")) {
            let _ = fs::remove_file(object);
            return Err(io_err(&self.dir)(e));
        }
        Ok(Linked::New)
    }

    /// Writes `names/<id>` holding `key` (under the lock, so a `names/.tmp-*` is never a live
    /// writer's when the lock is free).
    pub(crate) fn write_name(&self, id: &str, key: u128) -> Result<(), StoreError> {
        self.write_name_with(id, key, |tmp, name| fs::hard_link(tmp, name))
    }

    /// [`Store::write_name`], replacing an existing name (migration).
    pub(crate) fn replace_name(&self, id: &str, key: u128) -> Result<(), StoreError> {
        self.write_name_with(id, key, |tmp, name| fs::rename(tmp, name))
    }

    fn write_name_with(
        &self,
        id: &str,
        key: u128,
        place: impl Fn(&Path, &Path) -> io::Result<()>,
    ) -> Result<(), StoreError> {
        let names = self.dir.join("names");
        let tmp = names.join(tmp_name(id));
        let write = || -> io::Result<()> {
            let mut f = self.faults.writer(File::create(&tmp)?);
            f.write_all(format!("{}\n", hex(key)).as_bytes())?;
            f.into_inner().sync_all()?;
            place(&tmp, &names.join(id))?;
            sync_dir(&names)
        };
        let result = write();
        let _ = fs::remove_file(&tmp);
        result.map_err(io_err(&self.dir))
    }

    /// Writes the object of `entry` to a synced temporary file, flocked from its creation on
    /// (created under the store lock, so a healer never sees it unlocked); the bulk write
    /// happens after the lock is released.
    fn write_tmp(&self, entry: &VolumeEntry) -> Result<Tmp, StoreError> {
        let (path, file) = {
            let lock = self.lock()?;
            self.create_tmp(&lock, store_key(entry))?
        };
        self.fill_tmp(path, file, entry, &metadata_of(entry))
    }

    /// [`Store::write_tmp`] with `meta`, for a caller that holds the store lock.
    pub(crate) fn write_tmp_locked(
        &self,
        lock: &File,
        entry: &VolumeEntry,
        meta: &Metadata,
    ) -> Result<Tmp, StoreError> {
        let (path, file) = self.create_tmp(lock, store_key(entry))?;
        self.fill_tmp(path, file, entry, meta)
    }

    /// A new temporary object file, flocked (the caller holds the store lock: `_lock`).
    fn create_tmp(&self, _lock: &File, key: u128) -> Result<(PathBuf, File), StoreError> {
        let path = self.dir.join("objects").join(tmp_name(&hex(key)));
        let f = File::create(&path).map_err(io_err(&self.dir))?;
        if let Err(e) = f.lock() {
            let _ = fs::remove_file(&path);
            return Err(io_err(&self.dir)(e));
        }
        Ok((path, f))
    }

    fn fill_tmp(&self, path: PathBuf, file: File, entry: &VolumeEntry, meta: &Metadata) -> Result<Tmp, StoreError> {
        let written = (|| -> io::Result<(File, u64)> {
            let mut w = io::BufWriter::with_capacity(READ_CHUNK, self.faults.writer(file.try_clone()?));
            let size = write_object_with(&mut w, &entry.volume, meta)?;
            w.into_inner().map_err(io::IntoInnerError::into_error)?.into_inner().sync_all()?;
            Ok((file, size))
        })();
        match written {
            Ok((file, size)) => Ok(Tmp { path, size, _file: file }),
            Err(e) => {
                let _ = fs::remove_file(&path);
                Err(io_err(&self.dir)(e))
            }
        }
    }

    /// Removes the name `id`, and its object when no other name holds it. Whether it existed.
    pub fn remove(&self, id: &str) -> Result<bool, StoreError> {
        if !valid_id(id) {
            return Ok(false);
        }
        self.writable()?;
        let _lock = self.lock()?;
        let Some(key) = self.key_of(id) else { return Ok(false) };
        match fs::remove_file(self.name_path(id)) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(false),
            Err(e) => return Err(io_err(&self.dir)(e)),
        }
        sync_dir(&self.dir.join("names")).map_err(io_err(&self.dir))?;
        if !self.names()?.iter().any(|(_, k)| *k == key) {
            match fs::remove_file(self.object_path(key)) {
                Ok(()) => sync_dir(&self.dir.join("objects")).map_err(io_err(&self.dir))?,
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(io_err(&self.dir)(e)),
            }
            self.metas.lock().unwrap_or_else(PoisonError::into_inner).remove(&key);
        }
        Ok(true)
    }

    /// The header and metadata of `key` (checked, cached); a corrupt object is moved aside.
    pub fn meta(&self, key: u128) -> Result<StoredMeta, StoreError> {
        if let Some(m) = self.metas.lock().unwrap_or_else(PoisonError::into_inner).get(&key) {
            return Ok(m.clone());
        }
        let path = self.object_path(key);
        let mut f = File::open(&path).map_err(|e| match e.kind() {
            io::ErrorKind::NotFound => StoreError::NotFound(hex(key)),
            _ => io_err(&self.dir)(e),
        })?;
        let file_bytes = f.metadata().map_err(io_err(&self.dir))?.len();
        let meta = read_meta(&mut f, key, file_bytes).map_err(|u| self.unreadable(&path, key, u))?;
        self.metas.lock().unwrap_or_else(PoisonError::into_inner).insert(key, meta.clone());
        Ok(meta)
    }

    /// Reads and verifies the volume named `id`: one pass over the file into the voxel buffer
    /// (plus a chunk of `READ_CHUNK` bytes, 1 MiB), hashing the bytes as they are read.
    pub fn load(&self, id: &str) -> Result<(VolumeEntry, StoredMeta), StoreError> {
        let key = self.key_of(id).ok_or_else(|| StoreError::NotFound(id.to_owned()))?;
        let path = self.object_path(key);
        let mut f = File::open(&path).map_err(|e| match e.kind() {
            io::ErrorKind::NotFound => StoreError::NotFound(id.to_owned()),
            _ => io_err(&self.dir)(e),
        })?;
        let file_bytes = f.metadata().map_err(io_err(&self.dir))?.len();
        let meta = read_meta(&mut f, key, file_bytes).map_err(|u| self.unreadable(&path, key, u))?;
        let entry = read_voxels(&mut f, &meta).map_err(|reason| self.quarantine(&path, key, reason))?;
        let mut entry = entry.map_err(|reason| StoreError::Io {
            dir: self.dir.display().to_string(),
            source: io::Error::other(format!("stored volume {} verified, but {reason}", path.display())),
        })?;
        entry.id = id.to_owned();
        self.loads.fetch_add(1, Ordering::Relaxed);
        self.metas.lock().unwrap_or_else(PoisonError::into_inner).insert(key, meta.clone());
        Ok((entry, meta))
    }

    fn unreadable(&self, path: &Path, key: u128, u: Unreadable) -> StoreError {
        match u {
            Unreadable::Old(version) => StoreError::OldVersion { path: path.display().to_string(), version },
            Unreadable::Corrupt(reason) => self.quarantine(path, key, reason),
        }
    }

    /// Reports a corrupt object and moves it to `corrupt/` so no process serves it again.
    pub(crate) fn quarantine(&self, path: &Path, key: u128, reason: String) -> StoreError {
        self.corrupt.fetch_add(1, Ordering::Relaxed);
        self.metas.lock().unwrap_or_else(PoisonError::into_inner).remove(&key);
        let err = StoreError::Corrupt { path: path.display().to_string(), reason };
        eprintln!("voxcast: {err}; moved to corrupt/ and skipped");
        if let Some(name) = path.file_name().filter(|_| !self.read_only) {
            let to = self.dir.join("corrupt").join(name);
            if fs::rename(path, &to).is_err() {
                let _ = fs::remove_file(path);
            }
        }
        err
    }
}

/// Migrates every version 2 object of `store` (the caller holds its lock).
fn migrate_v2(store: &Store, lock: &File, healed: &mut Healed) -> Result<(), StoreError> {
    let dir = store.dir().to_path_buf();
    for (old_key, path, file_bytes) in store.object_files()? {
        if store_v2::version_of(&path) != Some(2) {
            continue;
        }
        let read = File::open(&path)
            .map_err(|e| e.to_string())
            .and_then(|mut f| store_v2::read_v2(&mut f, old_key, file_bytes));
        let (entry, meta) = match read {
            Ok(read) => read,
            Err(reason) => {
                store.quarantine(&path, old_key, format!("(store version 2) {reason}"));
                healed.migration_failed += 1;
                continue;
            }
        };
        let new_key = entry.hash;
        let object = store.object_path(new_key);
        if !object.exists() {
            let tmp = store.write_tmp_locked(lock, &entry, &meta)?;
            match fs::hard_link(tmp.path(), &object) {
                Ok(()) => {}
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(io_err(&dir)(e)),
            }
            sync_dir(&dir.join("objects")).map_err(io_err(&dir))?;
        }
        for (id, k) in store.names()? {
            if k == old_key {
                store.replace_name(&id, new_key)?;
            }
        }
        if new_key != old_key {
            fs::remove_file(&path).map_err(io_err(&dir))?;
            sync_dir(&dir.join("objects")).map_err(io_err(&dir))?;
        }
        healed.migrated += 1;
    }
    Ok(())
}

/// The store's lines of `GET /metrics` (Prometheus text format): volumes and bytes stored (the
/// folder, shared by every replica using it), the limit, and this process's reads and corrupt
/// files found.
#[must_use]
pub fn metrics_text(store: &Store) -> String {
    use std::fmt::Write as _;
    let volumes = store.names().map_or(0, |n| n.len());
    let bytes = store.bytes().unwrap_or(0);
    let mut out = String::new();
    for (name, kind, help, value) in [
        ("voxcast_store_volumes", "gauge", "Volume names in the store folder.", volumes as u64),
        ("voxcast_store_bytes", "gauge", "Bytes of volume files in the store folder.", bytes),
        ("voxcast_store_budget_bytes", "gauge", "The store's byte limit (--store-max-mb).", store.max_bytes()),
        ("voxcast_store_loads_total", "counter", "Volumes read and verified from the store.", store.load_count()),
        (
            "voxcast_store_corrupt_total",
            "counter",
            "Stored files that failed verification (set aside).",
            store.corrupt_count(),
        ),
    ] {
        let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {value}");
    }
    out
}

/// The API's answer to a store failure: 507 when full (naming the limit), when the disk is
/// full and when the store is read-only; 500 for a corrupt object (it was moved aside; the
/// message says which) and for I/O (logged).
#[must_use]
pub fn app_error(e: StoreError) -> crate::AppError {
    use axum::http::StatusCode;
    match &e {
        StoreError::Full { max, .. } => crate::AppError {
            field: Some("body".into()),
            allowed: Some(format!("at most {max} bytes of stored volumes; delete some or raise --store-max-mb")),
            ..crate::AppError::new_status(StatusCode::INSUFFICIENT_STORAGE, "store_full", e.to_string())
        },
        StoreError::NoSpace { .. } => {
            eprintln!("voxcast: {e}");
            crate::AppError::new_status(
                StatusCode::INSUFFICIENT_STORAGE,
                "store_no_space",
                "the disk of the volume store is full; nothing was stored",
            )
        }
        StoreError::ReadOnly { .. } => crate::AppError::new_status(
            StatusCode::INSUFFICIENT_STORAGE,
            "store_read_only",
            "the volume store is read-only (its folder is not writable): stored volumes are served, but nothing is stored or deleted",
        ),
        StoreError::Corrupt { .. } => {
            eprintln!("voxcast: {e}");
            crate::AppError::new_status(
                StatusCode::INTERNAL_SERVER_ERROR,
                "stored_volume_corrupt",
                "the volume's stored file failed verification; it was set aside and is no longer served",
            )
        }
        StoreError::OldVersion { .. } => {
            eprintln!("voxcast: {e}");
            crate::AppError::new_status(
                StatusCode::SERVICE_UNAVAILABLE,
                "stored_volume_old_version",
                "the volume is stored in an older store version, migrated when the store is next opened writable",
            )
        }
        StoreError::NotFound(id) => {
            crate::AppError::not_found("unknown_volume", format!("no volume with id `{id}`")).with_field("volume")
        }
        StoreError::Io { .. } => crate::AppError::internal(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip_and_reject_garbage() {
        assert_eq!(parse_key(&format!("{}\n", hex(0xabc))), Some(0xabc));
        assert_eq!(parse_key("xyz"), None);
        assert_eq!(parse_key(""), None);
        assert!(valid_id("cthead-2"));
        assert!(!valid_id("../x") && !valid_id(".tmp-1") && !valid_id(""));
    }
}
