//! Lane arithmetic shared by the batch kernels and the lookup table: below both (it knows only
//! glam).

use glam::Vec4;

/// Samples per batch.
pub const LANES: usize = 4;

/// `a + t (b - a)` on four lanes.
#[inline(always)]
#[must_use]
pub fn lerp4(a: Vec4, b: Vec4, t: Vec4) -> Vec4 {
    a + t * (b - a)
}

/// Integer values of four lanes holding whole numbers in `[0, 2^23)` (already truncated and
/// clamped): adding `2^23` puts the integer in the mantissa bits, with no saturating conversion.
#[inline(always)]
#[must_use]
pub fn whole_lanes(t: Vec4) -> [usize; LANES] {
    const TWO_23: f32 = 8_388_608.0;
    (t + Vec4::splat(TWO_23)).to_array().map(|v| (v.to_bits() - TWO_23.to_bits()) as usize)
}
