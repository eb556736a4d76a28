//! A stable 128-bit content hash for ETags and cache keys.
//!
//! Not cryptographic: two lanes of multiply-rotate mixing over 64-bit little-endian words
//! (FNV-style constants), finalised with the murmur3 avalanche. Stable across runs, platforms
//! and Rust releases (unlike `std`'s `DefaultHasher`), so ETags survive a restart. A client can
//! at worst make its own renders collide, which only costs it a wrong cached image.

use voxcast_core::{Volume, VoxelData};

/// Streaming 128-bit hasher.
#[derive(Clone, Debug)]
pub struct Hasher128 {
    a: u64,
    b: u64,
    len: u64,
    buf: [u8; 8],
    fill: usize,
}

impl Default for Hasher128 {
    fn default() -> Self {
        Self { a: 0xcbf2_9ce4_8422_2325, b: 0x9e37_79b9_7f4a_7c15, len: 0, buf: [0; 8], fill: 0 }
    }
}

impl Hasher128 {
    #[inline]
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

/// Hash of arbitrary bytes.
#[must_use]
pub fn hash_bytes(bytes: &[u8]) -> u128 {
    let mut h = Hasher128::default();
    h.write(bytes);
    h.finish()
}

/// Hash of a volume's content: voxel type, dims, spacing, every voxel (little-endian) and, when it
/// is not the identity, the orientation (direction and origin; so a volume without orientation
/// keeps the hash it had before orientations were read).
#[must_use]
pub fn volume_hash(volume: &Volume) -> u128 {
    let mut h = Hasher128::default();
    h.write(volume.voxel_type().name().as_bytes());
    for d in volume.dims() {
        h.write(&(d as u64).to_le_bytes());
    }
    for s in volume.spacing().to_array() {
        h.write(&s.to_bits().to_le_bytes());
    }
    match volume.data() {
        VoxelData::U8(v) => h.write(v),
        VoxelData::U16(v) => v.chunks(4096).for_each(|c| h.write(&le_bytes(c, |x| x.to_le_bytes()))),
        VoxelData::F32(v) => v.chunks(4096).for_each(|c| h.write(&le_bytes(c, |x| x.to_bits().to_le_bytes()))),
    }
    let o = volume.orientation();
    if *o != voxcast_core::Orientation::IDENTITY {
        h.write(b"orientation");
        for x in o.direction().to_cols_array().iter().chain(o.origin().to_array().iter()) {
            h.write(&x.to_bits().to_le_bytes());
        }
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
    fn streaming_equals_one_shot_and_length_matters() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 7) as u8).collect();
        let mut h = Hasher128::default();
        for c in data.chunks(13) {
            h.write(c);
        }
        assert_eq!(h.finish(), hash_bytes(&data));
        assert_ne!(hash_bytes(b"a"), hash_bytes(b"a\0"));
        assert_ne!(hash_bytes(b""), hash_bytes(b"\0"));
    }
}
