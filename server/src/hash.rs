//! Content identity and cache keys: BLAKE3, truncated to 128 bits.
//!
//! One hash for everything that names content: store keys, upload dedup, ETags, the RGBO cache
//! and the auto-feature cache. It is cryptographic because those names are trusted across
//! clients and replicas: with a forgeable hash, an upload made to collide with another volume
//! poisons the shared caches, makes ETags answer 304 for the wrong volume, or takes the other
//! volume's store key first. BLAKE3 (the `blake3` crate, pure Rust) is collision- and
//! preimage-resistant and faster than the memory it reads.
//!
//! Ids keep the first 128 bits of the 256-bit digest: finding any collision then takes about
//! 2^64 hash evaluations (the birthday bound), a second preimage of a given volume about 2^128,
//! both far out of reach, while the hex stays 32 digits (the form of every existing URL and
//! ETag). The `u128` is the digest's first 16 bytes read big-endian, so [`hex`] prints the first
//! 32 hex digits of the digest.
//!
//! [`volume_hash`] is the API's `content_hash` (docs/api.md defines its bytes): BLAKE3 in key
//! derivation mode with the context [`CONTENT_CONTEXT`] over a fixed record of every field that
//! changes a render, then the voxels. Stable across runs, platforms and releases.

use voxcast_core::{Modality, Volume, VoxelData, VoxelType};

/// The key derivation context of [`volume_hash`]; a change of the record's layout changes it.
pub const CONTENT_CONTEXT: &str = "voxcast 2026-12-24 volume content v3";
/// The context of [`Hasher128::default`] (render and slice ETags, check words).
const GENERAL_CONTEXT: &str = "voxcast 2026-12-24 keys v1";

/// Streaming 128-bit hasher: the first 128 bits of a BLAKE3 digest.
#[derive(Clone, Debug)]
pub struct Hasher128(blake3::Hasher);

impl Default for Hasher128 {
    /// A hasher for ETags and check words; callers start their input with a tag of their own.
    fn default() -> Self {
        Self::with_context(GENERAL_CONTEXT)
    }
}

impl Hasher128 {
    /// A hasher in BLAKE3's key derivation mode for `context` (domain separation).
    #[must_use]
    pub fn with_context(context: &str) -> Self {
        Self(blake3::Hasher::new_derive_key(context))
    }

    pub fn write(&mut self, bytes: &[u8]) {
        self.0.update(bytes);
    }

    #[must_use]
    pub fn finish(&self) -> u128 {
        let d = self.0.finalize();
        let mut first = [0u8; 16];
        first.copy_from_slice(&d.as_bytes()[..16]);
        u128::from_be_bytes(first)
    }
}

/// Hash of arbitrary bytes.
#[must_use]
pub fn hash_bytes(bytes: &[u8]) -> u128 {
    let mut h = Hasher128::default();
    h.write(bytes);
    h.finish()
}

/// The fields besides the voxels that [`volume_hash`] covers, as exact bits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geometry<'a> {
    pub voxel_type: VoxelType,
    pub dims: [u64; 3],
    pub spacing: [f32; 3],
    /// The unit LPS directions of voxel axes `i`, `j`, `k`, three each.
    pub direction: [f32; 9],
    pub origin: [f32; 3],
    /// The modality the file states (`ct`, `mr`, `label`, `other`), which picks defaults.
    pub modality: Option<&'a str>,
}

impl<'a> Geometry<'a> {
    /// The geometry of `volume` stated to be `modality`.
    #[must_use]
    pub fn of(volume: &Volume, modality: Option<Modality>) -> Self {
        let o = volume.orientation();
        Self {
            voxel_type: volume.voxel_type(),
            dims: volume.dims().map(|d| d as u64),
            spacing: volume.spacing().to_array(),
            direction: o.direction().to_cols_array(),
            origin: o.origin().to_array(),
            modality: modality.map(Modality::name),
        }
    }

    /// A hasher that has taken this record; the voxels (little-endian, x fastest) follow.
    #[must_use]
    pub fn hasher(&self) -> Hasher128 {
        let mut h = Hasher128::with_context(CONTENT_CONTEXT);
        let code: u32 = match self.voxel_type {
            VoxelType::U8 => 0,
            VoxelType::U16 => 1,
            VoxelType::F32 => 2,
        };
        h.write(&code.to_le_bytes());
        for d in self.dims {
            h.write(&d.to_le_bytes());
        }
        for v in self.spacing.iter().chain(&self.direction).chain(&self.origin) {
            h.write(&v.to_bits().to_le_bytes());
        }
        let m = self.modality.unwrap_or("").as_bytes();
        h.write(&(m.len() as u32).to_le_bytes());
        h.write(m);
        h
    }
}

/// The content identity of a volume stated to be `modality`: the record of
/// [`Geometry::hasher`] (voxel type, dims, spacing, direction, origin, modality) and every voxel.
/// Readers apply rescaling to the voxels, so there is no rescale field.
#[must_use]
pub fn volume_hash(volume: &Volume, modality: Option<Modality>) -> u128 {
    let mut h = Geometry::of(volume, modality).hasher();
    match volume.data() {
        VoxelData::U8(v) => h.write(v),
        VoxelData::U16(v) => v.chunks(4096).for_each(|c| h.write(&le_bytes(c, |x| x.to_le_bytes()))),
        VoxelData::F32(v) => v.chunks(4096).for_each(|c| h.write(&le_bytes(c, |x| x.to_bits().to_le_bytes()))),
    }
    h.finish()
}

fn le_bytes<T: Copy, const N: usize>(c: &[T], f: impl Fn(T) -> [u8; N]) -> Vec<u8> {
    c.iter().flat_map(|&x| f(x)).collect()
}

/// 32 lower-case hex digits.
#[must_use]
pub fn hex(h: u128) -> String {
    format!("{h:032x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streaming_equals_one_shot_and_is_blake3() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 7) as u8).collect();
        let mut h = Hasher128::default();
        for c in data.chunks(13) {
            h.write(c);
        }
        assert_eq!(h.finish(), hash_bytes(&data));
        assert_ne!(hash_bytes(b"a"), hash_bytes(b"a\0"));
        assert_ne!(hash_bytes(b""), hash_bytes(b"\0"));
        // The first 16 bytes of BLAKE3's derive-key digest, as `b3sum --derive-key` prints them.
        let full = blake3::derive_key(GENERAL_CONTEXT, b"abc");
        assert_eq!(hex(hash_bytes(b"abc")), &blake3::Hash::from(full).to_hex()[..32]);
    }

    #[test]
    fn every_field_of_the_record_changes_the_hash() {
        let base = Geometry {
            voxel_type: VoxelType::U16,
            dims: [2, 2, 2],
            spacing: [1.0, 1.0, 2.0],
            direction: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            origin: [0.0; 3],
            modality: None,
        };
        let mut variants = vec![base];
        variants.push(Geometry { voxel_type: VoxelType::F32, ..base });
        variants.push(Geometry { dims: [2, 4, 1], ..base });
        for i in 0..3 {
            let mut g = base;
            g.spacing[i] = f32::from_bits(g.spacing[i].to_bits() + 1);
            variants.push(g);
            let mut g = base;
            g.origin[i] = f32::from_bits(g.origin[i].to_bits() ^ 0x8000_0000);
            variants.push(g);
        }
        for i in 0..9 {
            let mut g = base;
            g.direction[i] = f32::from_bits(g.direction[i].to_bits() + 1);
            variants.push(g);
        }
        variants.push(Geometry { modality: Some("ct"), ..base });
        variants.push(Geometry { modality: Some("mr"), ..base });
        let hashes: Vec<u128> = variants.iter().map(|g| g.hasher().finish()).collect();
        for (i, a) in hashes.iter().enumerate() {
            for b in &hashes[i + 1..] {
                assert_ne!(a, b, "{:?}", variants[i]);
            }
        }
    }
}
