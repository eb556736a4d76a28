//! The volume registry (ids, names, content hashes, a memory budget) and the compact binary
//! form of `GET /api/volumes/{id}/data`.
//!
//! # Binary volume format (`application/x-voxcast-volume`, version 1)
//! A 64-byte header, then the voxels. All numbers little-endian.
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | `[u8; 4]` | magic `VXCV` |
//! | 4 | `u32` | version, 1 |
//! | 8 | `u32` | voxel type: 0 = u8, 1 = u16, 2 = f32 |
//! | 12 | `u32 x 3` | dims `nx, ny, nz` |
//! | 24 | `f32 x 3` | spacing `sx, sy, sz` (world units per voxel) |
//! | 36 | `f32 x 2` | value range `min, max` |
//! | 44 | `u32` | offset of the voxels in bytes (64 in version 1; readers must honour it) |
//! | 48 | `u64` | byte length of the voxels, `nx * ny * nz * bytes_per_voxel` |
//! | 56 | `[u8; 8]` | reserved, zero |
//! | 64 | | voxels, x fastest, then y, then z |
//!
//! The offset 64 keeps the voxels aligned for a `Uint16Array`/`Float32Array` view in a browser.

use crate::error::AppError;
use crate::hash::{hex, volume_hash};
use serde::Serialize;
use std::sync::{Arc, RwLock};
use voxcast_core::{Preset, Volume, VoxelData, VoxelType};

/// Magic bytes of the binary volume format.
pub const MAGIC: &[u8; 4] = b"VXCV";
/// Header bytes; the voxels follow.
pub const HEADER_BYTES: usize = 64;
/// Media type of the binary volume format.
pub const MEDIA_TYPE: &str = "application/x-voxcast-volume";

/// Where a volume came from.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// Built in (procedural).
    Embedded,
    /// A file given on the command line.
    File,
    /// Uploaded through `POST /api/volumes`.
    Upload,
}

/// A loaded volume and what the API says about it.
#[derive(Debug)]
pub struct VolumeEntry {
    pub id: String,
    pub name: String,
    pub source: Source,
    /// The file format it was read from (`procedural` for embedded volumes).
    pub format: String,
    pub volume: Volume,
    /// [`volume_hash`] of the voxels, dims and spacing.
    pub hash: u128,
    /// The preset used when a render request names no transfer function.
    pub default_preset: Preset,
    /// Remarks of the loader (conversions, dropped orientation...).
    pub notes: Vec<String>,
}

/// The JSON description of a volume in `GET /api/volumes`.
#[derive(Debug, Serialize)]
pub struct VolumeInfo<'a> {
    pub id: &'a str,
    pub name: &'a str,
    pub source: &'a Source,
    pub format: &'a str,
    pub dims: [usize; 3],
    pub spacing: [f32; 3],
    pub voxel_type: &'a str,
    pub value_range: [f32; 2],
    pub bytes: usize,
    pub content_hash: String,
    pub default_preset: &'a str,
    pub notes: &'a [String],
    pub data_url: String,
}

impl VolumeEntry {
    #[must_use]
    pub fn new(name: String, source: Source, format: String, volume: Volume, notes: Vec<String>) -> Self {
        let hash = volume_hash(&volume);
        let default_preset = Preset::CtSkinBone;
        Self { id: String::new(), name, source, format, volume, hash, default_preset, notes }
    }

    #[must_use]
    pub fn info(&self) -> VolumeInfo<'_> {
        let v = &self.volume;
        let (lo, hi) = v.value_range();
        VolumeInfo {
            id: &self.id,
            name: &self.name,
            source: &self.source,
            format: &self.format,
            dims: v.dims(),
            spacing: v.spacing().to_array(),
            voxel_type: v.voxel_type().name(),
            value_range: [lo, hi],
            bytes: v.byte_size(),
            content_hash: hex(self.hash),
            default_preset: self.default_preset.name(),
            notes: &self.notes,
            data_url: format!("/api/volumes/{}/data", self.id),
        }
    }
}

#[derive(Debug, Default)]
struct Inner {
    entries: Vec<Arc<VolumeEntry>>,
    bytes: usize,
}

/// Loaded volumes by id, bounded by total voxel bytes and count. Volumes are immutable once
/// inserted; an insert either adds one whole volume or changes nothing.
#[derive(Debug)]
pub struct Registry {
    inner: RwLock<Inner>,
    max_bytes: usize,
    max_count: usize,
}

impl Registry {
    #[must_use]
    pub fn new(max_bytes: usize, max_count: usize) -> Self {
        Self { inner: RwLock::default(), max_bytes, max_count }
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, Inner> {
        self.inner.read().unwrap_or_else(std::sync::PoisonError::into_inner)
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

    /// Total voxel bytes held.
    #[must_use]
    pub fn bytes(&self) -> usize {
        self.read().bytes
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
        let held = self.bytes() + self.cached_bytes();
        if held + need > self.max_bytes {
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

    /// Adds `entry` under a fresh id derived from its name (`CThead` gives `cthead`, then
    /// `cthead-2`...). Fails, changing nothing, when the budget would be exceeded.
    pub fn insert(&self, mut entry: VolumeEntry) -> Result<Arc<VolumeEntry>, AppError> {
        let mut inner = self.inner.write().unwrap_or_else(std::sync::PoisonError::into_inner);
        let size = entry.volume.byte_size();
        if inner.bytes + size > self.max_bytes {
            return Err(AppError::too_large(
                "body",
                format!(
                    "the volume needs {size} bytes; this server holds {} of at most {} bytes of volumes",
                    inner.bytes, self.max_bytes
                ),
                format!("at most {} bytes more", self.max_bytes.saturating_sub(inner.bytes)),
            ));
        }
        if inner.entries.len() >= self.max_count {
            return Err(AppError::too_large(
                "body",
                format!("this server already holds its maximum of {} volumes", self.max_count),
                format!("at most {} volumes", self.max_count),
            ));
        }
        let base = slug(&entry.name);
        let mut id = base.clone();
        let mut n = 2;
        while inner.entries.iter().any(|e| e.id == id) {
            id = format!("{base}-{n}");
            n += 1;
        }
        entry.id = id;
        let entry = Arc::new(entry);
        inner.bytes += size;
        inner.entries.push(entry.clone());
        Ok(entry)
    }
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

/// Encodes `volume` in the binary volume format (module docs).
#[must_use]
pub fn encode_volume(volume: &Volume) -> Vec<u8> {
    let dims = volume.dims();
    let (lo, hi) = volume.value_range();
    let code: u32 = match volume.voxel_type() {
        VoxelType::U8 => 0,
        VoxelType::U16 => 1,
        VoxelType::F32 => 2,
    };
    let mut out = Vec::with_capacity(HEADER_BYTES + volume.byte_size());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&1u32.to_le_bytes());
    out.extend_from_slice(&code.to_le_bytes());
    for d in dims {
        out.extend_from_slice(&(d as u32).to_le_bytes());
    }
    for s in volume.spacing().to_array() {
        out.extend_from_slice(&s.to_le_bytes());
    }
    out.extend_from_slice(&lo.to_le_bytes());
    out.extend_from_slice(&hi.to_le_bytes());
    out.extend_from_slice(&(HEADER_BYTES as u32).to_le_bytes());
    out.extend_from_slice(&(volume.byte_size() as u64).to_le_bytes());
    out.resize(HEADER_BYTES, 0);
    match volume.data() {
        VoxelData::U8(v) => out.extend_from_slice(v),
        VoxelData::U16(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
        VoxelData::F32(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
    }
    out
}

/// Decodes the binary volume format; the inverse of [`encode_volume`].
pub fn decode_volume(bytes: &[u8]) -> Result<Volume, String> {
    let u32_at = |o: usize| bytes.get(o..o + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    let f32_at = |o: usize| u32_at(o).map(f32::from_bits);
    if bytes.len() < HEADER_BYTES || &bytes[..4] != MAGIC {
        return Err("not a voxcast volume (magic VXCV, 64-byte header)".into());
    }
    if u32_at(4) != Some(1) {
        return Err(format!("unsupported version {:?}", u32_at(4)));
    }
    let dims = [0, 1, 2].map(|i| u32_at(12 + 4 * i).unwrap_or(0) as usize);
    let spacing = [0, 1, 2].map(|i| f32_at(24 + 4 * i).unwrap_or(0.0));
    let offset = u32_at(44).unwrap_or(0) as usize;
    let body = bytes.get(offset..).ok_or("voxel offset past the end")?;
    let data = match u32_at(8) {
        Some(0) => VoxelData::U8(body.to_vec()),
        Some(1) => VoxelData::U16(body.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect()),
        Some(2) => VoxelData::F32(body.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()),
        other => return Err(format!("unknown voxel type {other:?}")),
    };
    Volume::new(dims, spacing, data).map_err(|e| e.to_string())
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

    #[test]
    fn binary_round_trip_every_type() {
        for data in [
            VoxelData::U8(vec![1, 2, 3, 4, 5, 6]),
            VoxelData::U16(vec![1, 2, 300, 4, 5, 65535]),
            VoxelData::F32(vec![0.5, -2.0, 3.25, 4.0, 1e9, 6.0]),
        ] {
            let v = Volume::new([3, 2, 1], [1.0, 0.5, 2.0], data).unwrap();
            let bytes = encode_volume(&v);
            assert_eq!(bytes.len(), HEADER_BYTES + v.byte_size());
            assert_eq!(decode_volume(&bytes).unwrap(), v);
        }
    }
}
