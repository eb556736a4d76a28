//! Version 2 stores: verifying their objects by the rules they were written under, and
//! migrating them to version 3 (see [`crate::store`]).
//!
//! Version 2 keyed an object by a 128-bit hash that is not cryptographic ([`LegacyHasher`]),
//! over the content hash of the same kind and the orientation as written in the metadata, with a
//! 64-byte header (no orientation in it) and a 32-bit check word of the same hash. Its reader
//! renormalised the written directions before hashing, so about a fifth of oblique volumes
//! failed their check on a second read; here the written numbers are hashed as they are, so
//! those verify and are rescued.
//!
//! Migration ([`crate::store`]) runs when the store is opened writable, under its lock: every version 2 object is
//! read and verified, written as version 3 under its new key (its metadata's creation time
//! kept), every name holding the old key is pointed at the new one, then the old file is
//! removed. Each step is idempotent, so a migration killed half way finishes at the next open.
//! An object that fails its old checks is moved to `corrupt/` (it would never have loaded).

use crate::entry::VolumeEntry;
use crate::store_object::{
    MAX_METADATA_BYTES, Metadata, StoredOrientation, check_lengths, metadata_of, modality_from_name, read_voxel_data,
    source_from, u32_at,
};
use std::fs::File;
use std::io::Read;
use voxcast_core::presets::NamedPreset;
use voxcast_core::{Orientation, Volume, VoxelType};
use voxcast_formats::vxcv::{MAGIC, voxel_type_of};

/// Header bytes of a version 2 object.
const HEAD_BYTES: usize = 64;

/// Version 2's streaming 128-bit hash: two lanes of multiply-rotate mixing over 64-bit
/// little-endian words, finalised with the murmur3 avalanche. Kept only to verify files it
/// named; it is not collision-resistant and names nothing new.
#[derive(Clone, Debug)]
pub struct LegacyHasher {
    a: u64,
    b: u64,
    len: u64,
    buf: [u8; 8],
    fill: usize,
}

impl Default for LegacyHasher {
    fn default() -> Self {
        Self { a: 0xcbf2_9ce4_8422_2325, b: 0x9e37_79b9_7f4a_7c15, len: 0, buf: [0; 8], fill: 0 }
    }
}

impl LegacyHasher {
    fn word(&mut self, w: u64) {
        self.a = (self.a ^ w).wrapping_mul(0x0000_0100_0000_01b3).rotate_left(29);
        self.b = (self.b ^ w.rotate_left(32)).wrapping_mul(0xff51_afd7_ed55_8ccd).rotate_left(31);
    }

    pub fn write(&mut self, mut bytes: &[u8]) {
        self.len += bytes.len() as u64;
        if self.fill > 0 {
            let n = (8 - self.fill).min(bytes.len());
            self.buf[self.fill..self.fill + n].copy_from_slice(&bytes[..n]);
            self.fill += n;
            bytes = &bytes[n..];
            if self.fill < 8 {
                return;
            }
            self.word(u64::from_le_bytes(self.buf));
            self.fill = 0;
        }
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            let mut w = [0; 8];
            w.copy_from_slice(c);
            self.word(u64::from_le_bytes(w));
        }
        let rest = chunks.remainder();
        self.buf[..rest.len()].copy_from_slice(rest);
        self.fill = rest.len();
    }

    #[must_use]
    pub fn finish(mut self) -> u128 {
        if self.fill > 0 {
            self.buf[self.fill..].fill(0);
            self.word(u64::from_le_bytes(self.buf));
        }
        self.word(self.len);
        let (a, b) = (fmix(self.a ^ self.b.rotate_left(17)), fmix(self.b ^ self.a));
        (u128::from(a) << 64) | u128::from(b)
    }
}

fn fmix(mut k: u64) -> u64 {
    k ^= k >> 33;
    k = k.wrapping_mul(0xff51_afd7_ed55_8ccd);
    k ^= k >> 33;
    k = k.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    k ^ (k >> 33)
}

/// Version 2's check word of a 64-byte header (bytes 0..60) and its metadata.
#[must_use]
pub fn check_word(head: &[u8], json: &[u8]) -> u32 {
    let mut h = LegacyHasher::default();
    h.write(&head[..60]);
    h.write(json);
    h.finish() as u32
}

/// Version 2's content hash: voxel type name, dims, spacing, the voxels' little-endian bytes
/// and, unless it is the identity, the orientation.
#[must_use]
pub fn content_hash(
    voxel_type: VoxelType,
    dims: [usize; 3],
    spacing: [f32; 3],
    voxels: &[u8],
    o: &StoredOrientation,
) -> u128 {
    let mut h = content_hasher(voxel_type, dims, spacing);
    h.write(voxels);
    finish_content(h, o)
}

fn content_hasher(voxel_type: VoxelType, dims: [usize; 3], spacing: [f32; 3]) -> LegacyHasher {
    let mut h = LegacyHasher::default();
    h.write(voxel_type.name().as_bytes());
    for d in dims {
        h.write(&(d as u64).to_le_bytes());
    }
    for s in spacing {
        h.write(&s.to_bits().to_le_bytes());
    }
    h
}

fn finish_content(mut h: LegacyHasher, o: &StoredOrientation) -> u128 {
    let identity = o.columns == [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] && o.origin == [0.0; 3];
    if !identity {
        h.write(b"orientation");
        for x in o.columns.iter().flatten().chain(o.origin.iter()) {
            h.write(&x.to_bits().to_le_bytes());
        }
    }
    h.finish()
}

/// Version 2's key: its content hash and the orientation as written.
#[must_use]
pub fn store_key(content_hash: u128, o: &StoredOrientation) -> u128 {
    let mut h = LegacyHasher::default();
    h.write(b"voxcast-store-key/2\n");
    h.write(&content_hash.to_le_bytes());
    for v in o.columns.iter().flatten().chain(o.origin.iter()) {
        h.write(&v.to_bits().to_le_bytes());
    }
    h.finish()
}

/// The store version of the object at `path` (its bytes 4..8), if it starts with the magic.
pub(crate) fn version_of(path: &std::path::Path) -> Option<u32> {
    let mut head = [0u8; 8];
    File::open(path).ok()?.read_exact(&mut head).ok()?;
    (&head[..4] == MAGIC).then(|| u32_at(&head, 4))
}

/// Reads a version 2 object and verifies it by version 2's rules: its entry (in version 3's
/// canonical form) and the metadata to write it with.
pub(crate) fn read_v2(f: &mut File, key: u128, file_bytes: u64) -> Result<(VolumeEntry, Metadata), String> {
    let mut head = [0u8; HEAD_BYTES];
    f.read_exact(&mut head).map_err(|e| format!("its header cannot be read: {e}"))?;
    let voxel_type =
        voxel_type_of(u32_at(&head, 8)).ok_or_else(|| format!("unknown voxel type {}", u32_at(&head, 8)))?;
    let dims = [0, 1, 2].map(|i| u32_at(&head, 12 + 4 * i) as usize);
    let spacing = [0, 1, 2].map(|i| f32::from_bits(u32_at(&head, 24 + 4 * i)));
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
    check_lengths(voxel_type, dims, voxel_bytes, offset, file_bytes)?;
    let meta: Metadata = serde_json::from_slice(json).map_err(|e| format!("its metadata is not valid JSON: {e}"))?;
    let written = meta.orientation.unwrap_or(StoredOrientation {
        columns: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        origin: [0.0; 3],
    });
    let mut h = content_hasher(voxel_type, dims, spacing);
    let data = read_voxel_data(f, voxel_type, voxel_bytes, |c| h.write(c))?;
    let got = store_key(finish_content(h, &written), &written);
    if got != key {
        return Err(format!("its content hashes to {got:032x} instead of its name {key:032x}"));
    }
    let o =
        Orientation::new(written.columns, written.origin).map_err(|e| format!("its orientation is invalid: {e}"))?;
    let volume =
        Volume::new(dims, spacing, data).map_err(|e| format!("its voxels are invalid: {e}"))?.with_orientation(o);
    let stated = meta.modality.as_deref().and_then(modality_from_name);
    let mut entry =
        VolumeEntry::new(meta.name.clone(), source_from(&meta.source), meta.format.clone(), volume, meta.notes.clone())
            .with_modality(stated);
    if let Some(p) = NamedPreset::from_name(&meta.default_preset) {
        entry.default_preset = p;
    }
    let meta = Metadata { created_unix: meta.created_unix, ..metadata_of(&entry) };
    Ok((entry, meta))
}
