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
//! # Binary volume format, version 3 (the store's form)
//! The download form's 128-byte header (`voxcast_formats::vxcv`, version 2 there) with
//! `version = 3` and its first reserved words used, then a metadata document, then the voxels:
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0..56 | | as the download (magic, version 3, type, dims, spacing, range, voxel offset, voxel length) |
//! | 56 | `u32` | metadata length in bytes |
//! | 60 | `u32` | check: the low 32 bits of BLAKE3 (its own context) over bytes 0..60, 64..128 and the metadata |
//! | 64 | `f32 x 9` | unit LPS directions of voxel axes `i`, `j`, `k`, three each |
//! | 100 | `f32 x 3` | LPS position (mm) of voxel `(0, 0, 0)` |
//! | 112 | `[u8; 16]` | reserved, zero |
//! | 128 | | metadata: UTF-8 JSON ([`Metadata`]), zero-padded to the voxel offset (a multiple of 64) |
//! | offset | | voxels, little-endian, x fastest |
//!
//! The metadata is JSON so fields can be added without a new version: readers ignore fields
//! they do not know and default the ones that are missing. Every load verifies the bytes as
//! written: the key is recomputed from the header's fields, the metadata's modality and the
//! voxel bytes as they are read (never from values recomputed through floating point), the
//! header and metadata by the check word (a listing reads only them). A file that fails either
//! is reported, moved to `corrupt/` and skipped. Orientations are canonical before they are
//! hashed (`Orientation::new` normalises idempotently), so the volume built from a verified
//! file has the same bits, hence the same content hash, as the one that was written.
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

use crate::entry::{Source, VolumeEntry};
use crate::hash::{Geometry, Hasher128, hex};
use crate::store_faults::Faults;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, PoisonError};
use std::time::SystemTime;
use voxcast_core::presets::NamedPreset;
use voxcast_core::{Modality, Orientation, Volume, VoxelData, VoxelType};
use voxcast_formats::vxcv::{self, MAGIC, voxel_type_of};

/// Version of the store's binary form.
pub const STORE_VERSION: u32 = 3;

/// The store file's fixed header (the download form's 128 bytes).
const HEAD_BYTES: usize = vxcv::HEADER_BYTES;
/// Largest metadata document accepted on read.
pub const MAX_METADATA_BYTES: usize = 1 << 20;
/// Bytes read per chunk when loading voxels (the only buffer besides the voxels themselves).
pub(crate) const READ_CHUNK: usize = 1 << 20;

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

/// What the listing needs besides the header's geometry; JSON in the file (see module docs).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Metadata {
    pub name: String,
    /// `file` or `upload`.
    pub source: String,
    pub format: String,
    pub default_preset: String,
    pub notes: Vec<String>,
    /// [`crate::hash::volume_hash`] in hex (the API's `content_hash`, the object's key).
    pub content_hash: String,
    /// Version 2 only: the orientation (version 3 keeps it in the header).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orientation: Option<StoredOrientation>,
    /// What the file said the scan is (`ct`, `mr`, `label`, `other`), when it said. Part of the
    /// key: it picks the volume's defaults.
    pub modality: Option<String>,
    /// The volume's `GET /api/volumes` entry when it was written (defaults, orientation and every
    /// other listed field), so a replica lists a stored volume without reading its voxels.
    pub listing: Option<serde_json::Value>,
    /// Seconds since the Unix epoch when the object was written.
    pub created_unix: u64,
}

/// An orientation in version 2's metadata: unit LPS directions of the voxel axes (columns) and
/// the LPS origin of voxel 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredOrientation {
    pub columns: [[f32; 3]; 3],
    pub origin: [f32; 3],
}

/// A stored volume's header and metadata: what `GET /api/volumes` shows without its voxels.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredMeta {
    pub key: u128,
    pub voxel_type: VoxelType,
    pub dims: [usize; 3],
    pub spacing: [f32; 3],
    /// The header's direction (columns `i`, `j`, `k`) and origin, as written.
    pub direction: [f32; 9],
    pub origin: [f32; 3],
    pub value_range: [f32; 2],
    pub voxel_bytes: u64,
    pub file_bytes: u64,
    pub meta: Metadata,
}

impl StoredMeta {
    /// The listing entry of this volume under `id`, as [`VolumeEntry::info`] gave it when it was
    /// written (with this replica's id, source and data URL); the header's fields alone for an
    /// object written without one.
    #[must_use]
    pub fn info(&self, id: &str, source: &Source) -> serde_json::Value {
        let mut v = self.meta.listing.clone().unwrap_or_else(|| {
            serde_json::json!({
                "name": self.meta.name,
                "format": self.meta.format,
                "dims": self.dims,
                "spacing": self.spacing,
                "voxel_type": self.voxel_type.name(),
                "value_range": self.value_range,
                "bytes": self.voxel_bytes,
                "content_hash": self.meta.content_hash,
                "default_preset": self.meta.default_preset,
                "notes": self.meta.notes,
            })
        });
        if let Some(o) = v.as_object_mut() {
            o.insert("id".into(), serde_json::json!(id));
            o.insert("source".into(), serde_json::to_value(source).unwrap_or_default());
            o.insert("data_url".into(), serde_json::json!(format!("/api/volumes/{id}/data")));
        }
        v
    }

    /// [`Source`] from the metadata's name.
    #[must_use]
    pub fn source(&self) -> Source {
        source_from(&self.meta.source)
    }

    /// The record the key covers besides the voxels, from the bytes as written.
    fn geometry(&self) -> Geometry<'_> {
        Geometry {
            voxel_type: self.voxel_type,
            dims: self.dims.map(|d| d as u64),
            spacing: self.spacing,
            direction: self.direction,
            origin: self.origin,
            modality: self.meta.modality.as_deref(),
        }
    }
}

pub(crate) fn source_from(name: &str) -> Source {
    match name {
        "upload" => Source::Upload,
        _ => Source::File,
    }
}

fn source_name(s: &Source) -> &'static str {
    match s {
        Source::Upload => "upload",
        Source::File | Source::Embedded => "file",
    }
}

/// The content address of a volume: its content hash (which covers its orientation).
#[must_use]
pub fn store_key(entry: &VolumeEntry) -> u128 {
    entry.hash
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

/// Why reading an object's header failed.
pub(crate) enum Unreadable {
    /// An older store version (not corrupt: migrated when the store opens writable).
    Old(u32),
    Corrupt(String),
}

impl From<String> for Unreadable {
    fn from(reason: String) -> Self {
        Self::Corrupt(reason)
    }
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
        crate::store_v2::migrate(self, lock, &mut healed)?;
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

fn mismatch(got: u128, key: u128) -> String {
    format!("its content hashes to {} instead of its name {}", hex(got), hex(key))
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

pub(crate) fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}

/// The metadata document of `entry`.
#[must_use]
pub fn metadata_of(entry: &VolumeEntry) -> Metadata {
    Metadata {
        name: entry.name.clone(),
        source: source_name(&entry.source).to_owned(),
        format: entry.format.clone(),
        default_preset: entry.default_preset.name().to_owned(),
        notes: entry.notes.clone(),
        content_hash: hex(entry.hash),
        orientation: None,
        modality: entry.stated_modality.map(|m| m.name().to_owned()),
        listing: serde_json::to_value(entry.info()).ok(),
        created_unix: SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_secs()),
    }
}

/// Writes `entry` in the store's form (module docs) with [`metadata_of`]; the bytes written.
pub fn write_object(out: &mut impl Write, entry: &VolumeEntry) -> io::Result<u64> {
    write_object_with(out, &entry.volume, &metadata_of(entry))
}

/// Writes `volume` with `meta` in the store's form; the bytes written.
pub fn write_object_with(out: &mut impl Write, volume: &Volume, meta: &Metadata) -> io::Result<u64> {
    let json = serde_json::to_vec(meta).map_err(io::Error::other)?;
    let offset = (HEAD_BYTES + json.len()).div_ceil(64) * 64;
    // The download form's fixed header with this version; the metadata length in its first
    // reserved word, the check word (below) in the second.
    let mut head = Vec::with_capacity(offset);
    head.extend_from_slice(&vxcv::header(volume, STORE_VERSION, u32::try_from(offset).map_err(io::Error::other)?));
    head[56..60].copy_from_slice(&u32::try_from(json.len()).map_err(io::Error::other)?.to_le_bytes());
    let check = check_word(&head, &json);
    head[60..64].copy_from_slice(&check.to_le_bytes());
    head.extend_from_slice(&json);
    head.resize(offset, 0);
    out.write_all(&head)?;
    // Voxels in chunks, little-endian.
    let per = READ_CHUNK / volume.voxel_type().size();
    let n = volume.voxel_count();
    let mut from = 0;
    while from < n {
        let to = (from + per).min(n);
        out.write_all(&vxcv::voxel_bytes(volume, from, to))?;
        from = to;
    }
    out.flush()?;
    Ok(offset as u64 + volume.byte_size() as u64)
}

/// The check word of a header (its bytes 60..64 are not covered) and metadata.
fn check_word(head: &[u8], json: &[u8]) -> u32 {
    let mut h = Hasher128::with_context("voxcast 2026-12-24 store header check v3");
    h.write(&head[..60]);
    h.write(&head[64..HEAD_BYTES]);
    h.write(json);
    h.finish() as u32
}

/// Reads and checks the header and metadata; leaves `f` at the voxels.
fn read_meta(f: &mut File, key: u128, file_bytes: u64) -> Result<StoredMeta, Unreadable> {
    let mut head = [0u8; HEAD_BYTES];
    f.read_exact(&mut head[..8]).map_err(|e| format!("its header cannot be read: {e}"))?;
    if &head[..4] != MAGIC {
        return Err("it does not start with VXCV".to_owned().into());
    }
    let version = u32_at(&head, 4);
    if version == 2 {
        return Err(Unreadable::Old(version));
    }
    if version != STORE_VERSION {
        return Err(format!("version {version}, this server reads {STORE_VERSION}").into());
    }
    f.read_exact(&mut head[8..]).map_err(|e| format!("its header cannot be read: {e}"))?;
    let voxel_type =
        voxel_type_of(u32_at(&head, 8)).ok_or_else(|| format!("unknown voxel type {}", u32_at(&head, 8)))?;
    let dims = [0, 1, 2].map(|i| u32_at(&head, 12 + 4 * i) as usize);
    let f32_at = |o: usize| f32::from_bits(u32_at(&head, o));
    let spacing = [0, 1, 2].map(|i| f32_at(24 + 4 * i));
    let value_range = [f32_at(36), f32_at(40)];
    let offset = u32_at(&head, 44) as usize;
    let voxel_bytes = u64::from_le_bytes(head[48..56].try_into().map_err(|_| "short header".to_owned())?);
    let meta_len = u32_at(&head, 56) as usize;
    let direction = std::array::from_fn(|i| f32_at(64 + 4 * i));
    let origin = [0, 1, 2].map(|i| f32_at(100 + 4 * i));
    if meta_len > MAX_METADATA_BYTES || offset < HEAD_BYTES + meta_len {
        return Err(format!("metadata of {meta_len} bytes does not fit before the voxels at {offset}").into());
    }
    let mut rest = vec![0u8; offset - HEAD_BYTES];
    f.read_exact(&mut rest).map_err(|e| format!("its metadata cannot be read: {e}"))?;
    let json = &rest[..meta_len];
    if check_word(&head, json) != u32_at(&head, 60) {
        return Err("its header or metadata fails its check word".to_owned().into());
    }
    let expected = dims
        .iter()
        .try_fold(voxel_type.size() as u64, |a, &d| a.checked_mul(d as u64))
        .filter(|&n| n == voxel_bytes)
        .ok_or_else(|| format!("dims {dims:?} of {} do not make {voxel_bytes} bytes", voxel_type.name()))?;
    if file_bytes != offset as u64 + expected {
        return Err(format!("it is {file_bytes} bytes, its header says {}", offset as u64 + expected).into());
    }
    let meta: Metadata = serde_json::from_slice(json).map_err(|e| format!("its metadata is not valid JSON: {e}"))?;
    Ok(StoredMeta { key, voxel_type, dims, spacing, direction, origin, value_range, voxel_bytes, file_bytes, meta })
}

/// Reads `bytes` bytes from `f` in chunks of at most [`READ_CHUNK`], handing each to `take`.
pub(crate) fn read_chunks(f: &mut impl Read, bytes: u64, mut take: impl FnMut(&[u8])) -> Result<(), String> {
    let mut chunk = vec![0u8; READ_CHUNK.min(usize::try_from(bytes).unwrap_or(READ_CHUNK))];
    let mut left = bytes;
    while left > 0 {
        let n = usize::try_from(left).unwrap_or(usize::MAX).min(chunk.len());
        let c = &mut chunk[..n];
        f.read_exact(c).map_err(|e| format!("its voxels cannot be read: {e}"))?;
        take(c);
        left -= n as u64;
    }
    Ok(())
}

/// Reads `voxel_bytes` of little-endian `voxel_type` voxels into one buffer of that type, chunk
/// by chunk, handing each chunk's bytes as read to `hash` too.
pub(crate) fn read_voxel_data(
    f: &mut impl Read,
    voxel_type: VoxelType,
    voxel_bytes: u64,
    mut hash: impl FnMut(&[u8]),
) -> Result<VoxelData, String> {
    let n = usize::try_from(voxel_bytes).map_err(|_| "too large for this machine")? / voxel_type.size();
    let mut data = match voxel_type {
        VoxelType::U8 => VoxelData::U8(Vec::with_capacity(n)),
        VoxelType::U16 => VoxelData::U16(Vec::with_capacity(n)),
        VoxelType::F32 => VoxelData::F32(Vec::with_capacity(n)),
    };
    read_chunks(f, voxel_bytes, |c| {
        hash(c);
        match &mut data {
            VoxelData::U8(v) => v.extend_from_slice(c),
            VoxelData::U16(v) => v.extend(c.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]]))),
            VoxelData::F32(v) => v.extend(c.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
        }
    })?;
    Ok(data)
}

/// Reads the voxels into one buffer of their final type, chunk by chunk, hashing the bytes as
/// read with the header's record. `Err`: the file is corrupt (its bytes do not hash to its
/// key). `Ok(Err)`: the bytes verified but do not make the volume they were written from (an
/// orientation that is not canonical: a writer's fault, the file is left where it is).
fn read_voxels(f: &mut File, m: &StoredMeta) -> Result<Result<VolumeEntry, String>, String> {
    let mut h = m.geometry().hasher();
    let data = read_voxel_data(f, m.voxel_type, m.voxel_bytes, |c| h.write(c))?;
    let got = h.finish();
    if got != m.key {
        return Err(mismatch(got, m.key));
    }
    Ok(build_entry(m, data))
}

/// The entry of a verified object's voxels: the same volume, bit for bit, as was written.
fn build_entry(m: &StoredMeta, data: VoxelData) -> Result<VolumeEntry, String> {
    let volume = Volume::new(m.dims, m.spacing, data).map_err(|e| format!("its voxels are invalid: {e}"))?;
    let d = m.direction;
    let o = Orientation::new([[d[0], d[1], d[2]], [d[3], d[4], d[5]], [d[6], d[7], d[8]]], m.origin)
        .map_err(|e| format!("its orientation is invalid: {e}"))?;
    let volume = volume.with_orientation(o);
    let source = source_from(&m.meta.source);
    let stated = m.meta.modality.as_deref().and_then(modality_from_name);
    let mut entry = VolumeEntry::new(m.meta.name.clone(), source, m.meta.format.clone(), volume, m.meta.notes.clone())
        .with_modality(stated);
    if let Some(p) = NamedPreset::from_name(&m.meta.default_preset) {
        entry.default_preset = p;
    }
    if entry.hash != m.key {
        return Err(format!(
            "the volume built from it hashes to {} (its orientation or modality is not in canonical form)",
            hex(entry.hash)
        ));
    }
    Ok(entry)
}

/// The modality of its API name (`ct`, `mr`, `label`, `other`).
pub(crate) fn modality_from_name(name: &str) -> Option<Modality> {
    [Modality::Ct, Modality::Mr, Modality::Label, Modality::Other].into_iter().find(|m| m.name() == name)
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
