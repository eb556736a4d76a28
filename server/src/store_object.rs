//! One object of the volume store ([`crate::store`]): the binary volume format, version 3, its
//! writer and its verifying reader, and the pieces every store version's reader shares (the
//! metadata document, chunked voxel reads).
//!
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

use crate::entry::{Source, VolumeEntry};
use crate::hash::{Geometry, Hasher128, hex};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{self, Read, Write};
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
    pub(crate) fn geometry(&self) -> Geometry<'_> {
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

pub(crate) fn mismatch(got: u128, key: u128) -> String {
    format!("its content hashes to {} instead of its name {}", hex(got), hex(key))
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
pub(crate) fn read_meta(f: &mut File, key: u128, file_bytes: u64) -> Result<StoredMeta, Unreadable> {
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
    check_lengths(voxel_type, dims, voxel_bytes, offset, file_bytes)?;
    let meta: Metadata = serde_json::from_slice(json).map_err(|e| format!("its metadata is not valid JSON: {e}"))?;
    Ok(StoredMeta { key, voxel_type, dims, spacing, direction, origin, value_range, voxel_bytes, file_bytes, meta })
}

/// Whether a header's dims and voxel type make its voxel length, and its voxels at `offset` end
/// where the file does (every store version's reader checks it).
pub(crate) fn check_lengths(
    voxel_type: VoxelType,
    dims: [usize; 3],
    voxel_bytes: u64,
    offset: usize,
    file_bytes: u64,
) -> Result<(), String> {
    let expected = dims
        .iter()
        .try_fold(voxel_type.size() as u64, |a, &d| a.checked_mul(d as u64))
        .filter(|&n| n == voxel_bytes)
        .ok_or_else(|| format!("dims {dims:?} of {} do not make {voxel_bytes} bytes", voxel_type.name()))?;
    if file_bytes != offset as u64 + expected {
        return Err(format!("it is {file_bytes} bytes, its header says {}", offset as u64 + expected));
    }
    Ok(())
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
pub(crate) fn read_voxels(f: &mut File, m: &StoredMeta) -> Result<Result<VolumeEntry, String>, String> {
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
