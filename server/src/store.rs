//! A content-addressed volume store on disk, shared by every replica that names the same
//! directory (`voxcast serve --store DIR`).
//!
//! # Layout
//! ```text
//! DIR/
//!   lock                      advisory lock (flock) held while names and sizes change
//!   objects/<key>.vxcv        one volume: the binary volume format, version 2 (below)
//!   objects/.tmp-*            files being written (never read; stale ones removed on open)
//!   names/<id>                the key of the volume served as `id` (one line of hex)
//!   corrupt/                  objects that failed verification, moved aside
//! ```
//! `key` is [`store_key`]: the volume's content hash (voxel type, dims, spacing, every voxel)
//! and its orientation, 32 hex digits. An object is written once: to a temporary file in
//! `objects/`, `fsync`ed, then hard-linked to its final name (which fails if the name exists, so
//! the first of two writers of the same content wins and the second drops its copy) and the
//! folder `fsync`ed. A reader therefore sees a whole object or none. Names are made the same way.
//! Allocating a name, checking the size limit and deleting run under the exclusive `lock`, so
//! processes sharing the folder never hand out one id twice or delete under a writer.
//!
//! # Binary volume format, version 2 (the store's form)
//! Version 1's 64-byte header (see [`crate::volumes`]) with `version = 2` and two of its reserved
//! words used, then a metadata document, then the voxels at the header's voxel offset:
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0..56 | | as version 1 (magic, version 2, type, dims, spacing, range, voxel offset, voxel length) |
//! | 56 | `u32` | metadata length in bytes |
//! | 60 | `u32` | check: the low 32 bits of [`hash_bytes`] over bytes 0..60 and the metadata |
//! | 64 | | metadata: UTF-8 JSON ([`Metadata`]), zero-padded to the voxel offset (a multiple of 64) |
//! | offset | | voxels, little-endian, x fastest |
//!
//! The metadata is JSON so fields can be added without a new version: readers ignore fields
//! they do not know and default the ones that are missing. The voxels are verified on every
//! load by recomputing the key; the header and metadata by the check word (a listing reads only
//! them). A file that fails either is reported, moved to `corrupt/` and skipped.

use crate::hash::{Hasher128, hex};
use crate::volumes::{MAGIC, Source, VolumeEntry};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, PoisonError};
use std::time::{Duration, SystemTime};
use voxcast_core::presets::NamedPreset;
use voxcast_core::{Modality, Orientation, Volume, VoxelData, VoxelType};

/// Version of the store's binary form.
pub const STORE_VERSION: u32 = 2;

/// The store file's fixed header: the transfer form's version-1 64 bytes (the download's
/// version 2 grew to 128 for the orientation, which the store keeps in its metadata instead).
const HEAD_BYTES: usize = 64;
/// Largest metadata document accepted on read.
pub const MAX_METADATA_BYTES: usize = 1 << 20;
/// Bytes read per chunk when loading voxels (the only buffer besides the voxels themselves).
const READ_CHUNK: usize = 1 << 20;
/// Temporary files older than this are taken for a crashed writer's and removed on open.
const STALE_TMP: Duration = Duration::from_secs(3600);

/// Why the store refused or failed.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("the volume store {dir}: {source}")]
    Io { dir: String, source: io::Error },
    #[error(
        "the volume store is full: it holds {held} bytes of at most {max} (--store-max-mb), and this volume needs {need}"
    )]
    Full { held: u64, need: u64, max: u64 },
    #[error("stored volume {path} is corrupt: {reason}")]
    Corrupt { path: String, reason: String },
    #[error("no volume `{0}` in the store")]
    NotFound(String),
    #[error(
        "the volume's content hash {0} names a stored volume with other voxels (a hash collision); it was not stored"
    )]
    Collision(String),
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
    /// [`crate::hash::volume_hash`] in hex (the API's `content_hash`).
    pub content_hash: String,
    /// Unit LPS directions of the voxel axes i, j, k (columns) and the LPS origin of voxel 0.
    pub orientation: Option<StoredOrientation>,
    /// What the file said the scan is (`ct`, `mr`, `label`, `other`), when it said.
    pub modality: Option<String>,
    /// The volume's `GET /api/volumes` entry when it was written (defaults, orientation and every
    /// other listed field), so a replica lists a stored volume without reading its voxels.
    pub listing: Option<serde_json::Value>,
    /// Seconds since the Unix epoch when the object was written.
    pub created_unix: u64,
}

/// [`Orientation`] in the metadata.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredOrientation {
    pub columns: [[f32; 3]; 3],
    pub origin: [f32; 3],
}

impl StoredOrientation {
    #[must_use]
    pub fn of(o: &Orientation) -> Self {
        let d = o.direction();
        Self { columns: [d.x_axis.to_array(), d.y_axis.to_array(), d.z_axis.to_array()], origin: o.origin().to_array() }
    }
}

/// A stored volume's header and metadata: what `GET /api/volumes` shows without its voxels.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredMeta {
    pub key: u128,
    pub voxel_type: VoxelType,
    pub dims: [usize; 3],
    pub spacing: [f32; 3],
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
}

fn source_from(name: &str) -> Source {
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

/// The content address of a volume: its content hash and its orientation.
#[must_use]
pub fn store_key(entry: &VolumeEntry) -> u128 {
    key_from(entry.hash, &StoredOrientation::of(entry.volume.orientation()))
}

/// [`store_key`] from a content hash and the orientation as written in the metadata (a reader
/// verifies against the written numbers, not against what `Orientation::new` renormalises).
#[must_use]
pub fn key_from(content_hash: u128, o: &StoredOrientation) -> u128 {
    let mut h = Hasher128::default();
    h.write(b"voxcast-store-key/2\n");
    h.write(&content_hash.to_le_bytes());
    for v in o.columns.iter().flatten().chain(o.origin.iter()) {
        h.write(&v.to_bits().to_le_bytes());
    }
    h.finish()
}

fn parse_key(text: &str) -> Option<u128> {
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

/// The store (see the module docs). Cheap to share: methods take `&self`.
#[derive(Debug)]
pub struct Store {
    dir: PathBuf,
    max_bytes: u64,
    /// Headers and metadata of objects already read, by key (objects never change).
    metas: Mutex<HashMap<u128, StoredMeta>>,
    /// Objects found corrupt and moved aside since start.
    corrupt: AtomicU64,
    /// Volumes read (and verified) since start.
    loads: AtomicU64,
}

fn io_err(dir: &Path) -> impl Fn(io::Error) -> StoreError + '_ {
    move |source| StoreError::Io { dir: dir.display().to_string(), source }
}

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

fn tmp_name(tag: &str) -> String {
    let n = TMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let t = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    format!(".tmp-{}-{n}-{t}-{tag}", std::process::id())
}

fn sync_dir(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

/// The default store folder: `$XDG_DATA_HOME/voxcast/store`, else `~/.local/share/voxcast/store`.
#[must_use]
pub fn default_dir() -> Option<PathBuf> {
    let data = std::env::var_os("XDG_DATA_HOME").filter(|v| !v.is_empty()).map(PathBuf::from).or_else(|| {
        std::env::var_os("HOME").filter(|v| !v.is_empty()).map(|h| PathBuf::from(h).join(".local/share"))
    })?;
    Some(data.join("voxcast").join("store"))
}

impl Store {
    /// Opens (creating) the store in `dir`, holding at most `max_bytes` of object files.
    pub fn open(dir: impl Into<PathBuf>, max_bytes: u64) -> Result<Self, StoreError> {
        let dir: PathBuf = dir.into();
        for sub in ["objects", "names", "corrupt"] {
            fs::create_dir_all(dir.join(sub)).map_err(io_err(&dir))?;
        }
        let store =
            Self { dir, max_bytes, metas: Mutex::default(), corrupt: AtomicU64::new(0), loads: AtomicU64::new(0) };
        drop(store.lock()?);
        store.remove_stale_tmp();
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

    fn object_path(&self, key: u128) -> PathBuf {
        self.dir.join("objects").join(format!("{}.vxcv", hex(key)))
    }

    fn name_path(&self, id: &str) -> PathBuf {
        self.dir.join("names").join(id)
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

    fn remove_stale_tmp(&self) {
        for sub in ["objects", "names"] {
            let Ok(rd) = fs::read_dir(self.dir.join(sub)) else { continue };
            for e in rd.flatten() {
                let stale = e.metadata().ok().and_then(|m| m.modified().ok()).and_then(|t| t.elapsed().ok());
                if e.file_name().to_string_lossy().starts_with(".tmp-") && stale.is_some_and(|a| a > STALE_TMP) {
                    let _ = fs::remove_file(e.path());
                }
            }
        }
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
    pub fn put(&self, entry: &VolumeEntry, slug: &str, taken: impl Fn(&str) -> bool) -> Result<Put, StoreError> {
        let key = store_key(entry);
        let object = self.object_path(key);
        // The bulk write happens outside the lock; only the link is decided under it.
        let tmp = if object.exists() { None } else { Some(self.write_tmp(entry)?) };
        let _lock = self.lock()?;
        match tmp {
            Some((tmp, size)) => {
                let result = self.link_object(&tmp, &object, size);
                let _ = fs::remove_file(&tmp);
                if result? == Linked::Existed {
                    self.check_same(&object, key, entry)?;
                }
            }
            None => self.check_same(&object, key, entry)?,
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
        self.write_name(&id, key)?;
        Ok(Put { id, new: true })
    }

    /// The content is addressed by a 128-bit hash that is not cryptographic: an object already
    /// under `key` must hold exactly `entry`'s voxels (compared chunk by chunk) before `entry`
    /// is taken for it.
    fn check_same(&self, object: &Path, key: u128, entry: &VolumeEntry) -> Result<(), StoreError> {
        let mut f = File::open(object).map_err(io_err(&self.dir))?;
        let file_bytes = f.metadata().map_err(io_err(&self.dir))?.len();
        let same = read_meta(&mut f, key, file_bytes).and_then(|m| {
            let v = &entry.volume;
            if m.dims != v.dims() || m.voxel_type != v.voxel_type() || m.spacing != v.spacing().to_array() {
                return Ok(false);
            }
            let per = READ_CHUNK / v.voxel_type().size();
            let mut chunk = vec![0u8; READ_CHUNK];
            let mut from = 0;
            while from < v.voxel_count() {
                let to = (from + per).min(v.voxel_count());
                let want = crate::volumes::voxel_bytes(v, from, to);
                let got = &mut chunk[..want.len()];
                f.read_exact(got).map_err(|e| format!("its voxels cannot be read: {e}"))?;
                if *got != *want {
                    return Ok(false);
                }
                from = to;
            }
            Ok(true)
        });
        match same {
            Ok(true) => Ok(()),
            Ok(false) => Err(StoreError::Collision(hex(key))),
            Err(reason) => Err(self.quarantine(object, key, reason)),
        }
    }

    fn link_object(&self, tmp: &Path, object: &Path, size: u64) -> Result<Linked, StoreError> {
        if object.exists() {
            return Ok(Linked::Existed);
        }
        let held = self.bytes()?;
        if held.saturating_add(size) > self.max_bytes {
            return Err(StoreError::Full { held, need: size, max: self.max_bytes });
        }
        match fs::hard_link(tmp, object) {
            Ok(()) => {}
            // Another writer linked the same content first: theirs is identical.
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => return Ok(Linked::Existed),
            Err(e) => return Err(io_err(&self.dir)(e)),
        }
        sync_dir(&self.dir.join("objects")).map_err(io_err(&self.dir))?;
        Ok(Linked::New)
    }

    fn write_name(&self, id: &str, key: u128) -> Result<(), StoreError> {
        let names = self.dir.join("names");
        let tmp = names.join(tmp_name(id));
        let write = || -> io::Result<()> {
            let mut f = File::create(&tmp)?;
            f.write_all(format!("{}\n", hex(key)).as_bytes())?;
            f.sync_all()?;
            fs::hard_link(&tmp, names.join(id))?;
            sync_dir(&names)
        };
        let result = write();
        let _ = fs::remove_file(&tmp);
        result.map_err(io_err(&self.dir))
    }

    /// Writes the object of `entry` to a synced temporary file; its path and size.
    fn write_tmp(&self, entry: &VolumeEntry) -> Result<(PathBuf, u64), StoreError> {
        let key = store_key(entry);
        let tmp = self.dir.join("objects").join(tmp_name(&hex(key)));
        let result = (|| -> io::Result<u64> {
            let mut f = io::BufWriter::with_capacity(READ_CHUNK, File::create(&tmp)?);
            let size = write_object(&mut f, entry)?;
            let f = f.into_inner().map_err(io::IntoInnerError::into_error)?;
            f.sync_all()?;
            Ok(size)
        })();
        match result {
            Ok(size) => Ok((tmp, size)),
            Err(e) => {
                let _ = fs::remove_file(&tmp);
                Err(io_err(&self.dir)(e))
            }
        }
    }

    /// Removes the name `id`, and its object when no other name holds it. Whether it existed.
    pub fn remove(&self, id: &str) -> Result<bool, StoreError> {
        if !valid_id(id) {
            return Ok(false);
        }
        let _lock = self.lock()?;
        let Some(key) = self.key_of(id) else { return Ok(false) };
        fs::remove_file(self.name_path(id)).map_err(io_err(&self.dir))?;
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
        let meta = read_meta(&mut f, key, file_bytes).map_err(|reason| self.quarantine(&path, key, reason))?;
        self.metas.lock().unwrap_or_else(PoisonError::into_inner).insert(key, meta.clone());
        Ok(meta)
    }

    /// Reads and verifies the volume named `id`: one pass over the file into the voxel buffer
    /// (plus a chunk of [`READ_CHUNK`] bytes), then its key recomputed from the voxels.
    pub fn load(&self, id: &str) -> Result<(VolumeEntry, StoredMeta), StoreError> {
        let key = self.key_of(id).ok_or_else(|| StoreError::NotFound(id.to_owned()))?;
        let path = self.object_path(key);
        let mut f = File::open(&path).map_err(|e| match e.kind() {
            io::ErrorKind::NotFound => StoreError::NotFound(id.to_owned()),
            _ => io_err(&self.dir)(e),
        })?;
        let file_bytes = f.metadata().map_err(io_err(&self.dir))?.len();
        let loaded = read_meta(&mut f, key, file_bytes).and_then(|meta| {
            let entry = read_voxels(&mut f, &meta)?;
            let written = meta.meta.orientation.unwrap_or_else(|| StoredOrientation::of(&Orientation::IDENTITY));
            let got = key_from(entry.hash, &written);
            if got != key {
                return Err(format!("its content hashes to {} instead of its name {}", hex(got), hex(key)));
            }
            Ok((entry, meta))
        });
        let (mut entry, meta) = loaded.map_err(|reason| self.quarantine(&path, key, reason))?;
        entry.id = id.to_owned();
        self.loads.fetch_add(1, Ordering::Relaxed);
        self.metas.lock().unwrap_or_else(PoisonError::into_inner).insert(key, meta.clone());
        Ok((entry, meta))
    }

    /// Reports a corrupt object and moves it to `corrupt/` so no process serves it again.
    fn quarantine(&self, path: &Path, key: u128, reason: String) -> StoreError {
        self.corrupt.fetch_add(1, Ordering::Relaxed);
        self.metas.lock().unwrap_or_else(PoisonError::into_inner).remove(&key);
        let err = StoreError::Corrupt { path: path.display().to_string(), reason };
        eprintln!("voxcast: {err}; moved to corrupt/ and skipped");
        if let Some(name) = path.file_name() {
            let to = self.dir.join("corrupt").join(name);
            if fs::rename(path, &to).is_err() {
                let _ = fs::remove_file(path);
            }
        }
        err
    }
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

/// The API's answer to a store failure: 507 when full (naming the limit), 500 for a corrupt
/// object (it was moved aside; the message says which), 500 for I/O (logged).
#[must_use]
pub fn app_error(e: StoreError) -> crate::AppError {
    use axum::http::StatusCode;
    match &e {
        StoreError::Full { max, .. } => crate::AppError {
            field: Some("body".into()),
            allowed: Some(format!("at most {max} bytes of stored volumes; delete some or raise --store-max-mb")),
            ..crate::AppError::new_status(StatusCode::INSUFFICIENT_STORAGE, "store_full", e.to_string())
        },
        StoreError::Corrupt { .. } => {
            eprintln!("voxcast: {e}");
            crate::AppError::new_status(
                StatusCode::INTERNAL_SERVER_ERROR,
                "stored_volume_corrupt",
                "the volume's stored file failed verification; it was set aside and is no longer served",
            )
        }
        StoreError::NotFound(id) => {
            crate::AppError::not_found("unknown_volume", format!("no volume with id `{id}`")).with_field("volume")
        }
        StoreError::Collision(_) => {
            crate::AppError::new_status(StatusCode::CONFLICT, "hash_collision", e.to_string()).with_field("body")
        }
        StoreError::Io { .. } => crate::AppError::internal(e),
    }
}

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}

fn type_code(t: VoxelType) -> u32 {
    match t {
        VoxelType::U8 => 0,
        VoxelType::U16 => 1,
        VoxelType::F32 => 2,
    }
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
        orientation: Some(StoredOrientation::of(entry.volume.orientation())),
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
    let dims = volume.dims();
    let (lo, hi) = volume.value_range();
    let mut head = Vec::with_capacity(offset);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&STORE_VERSION.to_le_bytes());
    head.extend_from_slice(&type_code(volume.voxel_type()).to_le_bytes());
    for d in dims {
        head.extend_from_slice(&u32::try_from(d).map_err(io::Error::other)?.to_le_bytes());
    }
    for s in volume.spacing().to_array() {
        head.extend_from_slice(&s.to_le_bytes());
    }
    head.extend_from_slice(&lo.to_le_bytes());
    head.extend_from_slice(&hi.to_le_bytes());
    head.extend_from_slice(&u32::try_from(offset).map_err(io::Error::other)?.to_le_bytes());
    head.extend_from_slice(&(volume.byte_size() as u64).to_le_bytes());
    head.extend_from_slice(&u32::try_from(json.len()).map_err(io::Error::other)?.to_le_bytes());
    head.extend_from_slice(&check_word(&head, &json).to_le_bytes());
    head.extend_from_slice(&json);
    head.resize(offset, 0);
    out.write_all(&head)?;
    // Voxels in chunks, little-endian.
    let per = READ_CHUNK / volume.voxel_type().size();
    let mut buf = Vec::with_capacity(READ_CHUNK);
    let n = volume.voxel_count();
    let mut from = 0;
    while from < n {
        let to = (from + per).min(n);
        buf.clear();
        match volume.data() {
            VoxelData::U8(v) => buf.extend_from_slice(&v[from..to]),
            VoxelData::U16(v) => v[from..to].iter().for_each(|x| buf.extend_from_slice(&x.to_le_bytes())),
            VoxelData::F32(v) => v[from..to].iter().for_each(|x| buf.extend_from_slice(&x.to_le_bytes())),
        }
        out.write_all(&buf)?;
        from = to;
    }
    out.flush()?;
    Ok(offset as u64 + volume.byte_size() as u64)
}

fn check_word(head60: &[u8], json: &[u8]) -> u32 {
    let mut h = Hasher128::default();
    h.write(&head60[..60]);
    h.write(json);
    h.finish() as u32
}

/// Reads and checks the header and metadata; leaves `f` at the voxels.
fn read_meta(f: &mut File, key: u128, file_bytes: u64) -> Result<StoredMeta, String> {
    let mut head = [0u8; HEAD_BYTES];
    f.read_exact(&mut head).map_err(|e| format!("its header cannot be read: {e}"))?;
    if &head[..4] != MAGIC {
        return Err("it does not start with VXCV".into());
    }
    let version = u32_at(&head, 4);
    if version != STORE_VERSION {
        return Err(format!("version {version}, this server reads {STORE_VERSION}"));
    }
    let voxel_type = match u32_at(&head, 8) {
        0 => VoxelType::U8,
        1 => VoxelType::U16,
        2 => VoxelType::F32,
        t => return Err(format!("unknown voxel type {t}")),
    };
    let dims = [0, 1, 2].map(|i| u32_at(&head, 12 + 4 * i) as usize);
    let spacing = [0, 1, 2].map(|i| f32::from_bits(u32_at(&head, 24 + 4 * i)));
    let value_range = [f32::from_bits(u32_at(&head, 36)), f32::from_bits(u32_at(&head, 40))];
    let offset = u32_at(&head, 44) as usize;
    let voxel_bytes = u64::from_le_bytes(head[48..56].try_into().map_err(|_| "short header")?);
    let meta_len = u32_at(&head, 56) as usize;
    if meta_len > MAX_METADATA_BYTES || offset < HEAD_BYTES + meta_len {
        return Err(format!("metadata of {meta_len} bytes does not fit before the voxels at {offset}"));
    }
    let mut rest = vec![0u8; offset - HEAD_BYTES];
    f.read_exact(&mut rest).map_err(|e| format!("its metadata cannot be read: {e}"))?;
    let json = &rest[..meta_len];
    if check_word(&head, json) != u32_at(&head, 60) {
        return Err("its header or metadata fails its check word".into());
    }
    let expected = dims
        .iter()
        .try_fold(voxel_type.size() as u64, |a, &d| a.checked_mul(d as u64))
        .filter(|&n| n == voxel_bytes)
        .ok_or_else(|| format!("dims {dims:?} of {} do not make {voxel_bytes} bytes", voxel_type.name()))?;
    if file_bytes != offset as u64 + expected {
        return Err(format!("it is {file_bytes} bytes, its header says {}", offset as u64 + expected));
    }
    let meta: Metadata = serde_json::from_slice(json).map_err(|e| format!("its metadata is not valid JSON: {e}"))?;
    Ok(StoredMeta { key, voxel_type, dims, spacing, value_range, voxel_bytes, file_bytes, meta })
}

/// Reads the voxels into one buffer of their final type, chunk by chunk.
fn read_voxels(f: &mut File, m: &StoredMeta) -> Result<VolumeEntry, String> {
    let n = usize::try_from(m.voxel_bytes).map_err(|_| "too large for this machine")? / m.voxel_type.size();
    let mut chunk = vec![0u8; READ_CHUNK];
    let mut left = m.voxel_bytes as usize;
    let mut data = match m.voxel_type {
        VoxelType::U8 => VoxelData::U8(Vec::with_capacity(n)),
        VoxelType::U16 => VoxelData::U16(Vec::with_capacity(n)),
        VoxelType::F32 => VoxelData::F32(Vec::with_capacity(n)),
    };
    while left > 0 {
        let take = left.min(READ_CHUNK);
        let c = &mut chunk[..take];
        f.read_exact(c).map_err(|e| format!("its voxels cannot be read: {e}"))?;
        match &mut data {
            VoxelData::U8(v) => v.extend_from_slice(c),
            VoxelData::U16(v) => v.extend(c.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]]))),
            VoxelData::F32(v) => v.extend(c.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
        }
        left -= take;
    }
    let mut volume = Volume::new(m.dims, m.spacing, data).map_err(|e| format!("its voxels are invalid: {e}"))?;
    if let Some(o) = m.meta.orientation {
        let o = Orientation::new(o.columns, o.origin).map_err(|e| format!("its orientation is invalid: {e}"))?;
        volume = volume.with_orientation(o);
    }
    let source = source_from(&m.meta.source);
    let stated = m.meta.modality.as_deref().and_then(modality_from_name);
    let mut entry = VolumeEntry::new(m.meta.name.clone(), source, m.meta.format.clone(), volume, m.meta.notes.clone())
        .with_modality(stated);
    if let Some(p) = NamedPreset::from_name(&m.meta.default_preset) {
        entry.default_preset = p;
    }
    Ok(entry)
}

/// The modality of its API name (`ct`, `mr`, `label`, `other`).
fn modality_from_name(name: &str) -> Option<Modality> {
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
