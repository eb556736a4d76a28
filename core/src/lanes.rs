//! Lane arithmetic shared by the batch kernels, the lookup table and shading: below all of them
//! (it knows only glam). [`F32s`] is the `N`-lane type of the wide paths ([`crate::wide`]).

// Lane loops index several arrays by the lane in one body; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]

use glam::Vec4;

/// Samples per batch.
pub const LANES: usize = 4;

/// `a + t (b - a)` on four lanes.
#[inline(always)]
#[must_use]
pub fn lerp4(a: Vec4, b: Vec4, t: Vec4) -> Vec4 {
    a + t * (b - a)
}

/// `2^23`: added to a float in `[0, 2^23)` it rounds it to a whole number held in the mantissa
/// bits (the truncations and integer conversions of the lane code and the macrocell walk).
pub const TWO_23: f32 = 8_388_608.0;

/// Integer values of four lanes holding whole numbers in `[0, 2^23)` (already truncated and
/// clamped): adding `2^23` puts the integer in the mantissa bits, with no saturating conversion.
#[inline(always)]
#[must_use]
pub fn whole_lanes(t: Vec4) -> [usize; LANES] {
    (t + Vec4::splat(TWO_23)).to_array().map(|v| (v.to_bits() - TWO_23.to_bits()) as usize)
}

/// A lane mask: all ones where a lane's condition holds, zero elsewhere (`u32` lanes, as
/// vector comparisons give them; `[bool; N]` makes LLVM pack and unpack bits).
pub type Mask<const N: usize> = [u32; N];

/// The mask of the lanes `l` for which `f(l)` holds.
#[inline(always)]
#[must_use]
pub fn mask<const N: usize>(f: impl Fn(usize) -> bool) -> Mask<N> {
    let mut m = [0; N];
    for l in 0..N {
        m[l] = if f(l) { u32::MAX } else { 0 };
    }
    m
}

/// Whether any lane of `m` is set.
#[inline(always)]
#[must_use]
pub fn any<const N: usize>(m: Mask<N>) -> bool {
    m.iter().fold(0, |a, &b| a | b) != 0
}

/// `N` `f32` lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct F32s<const N: usize>(pub [f32; N]);

impl<const N: usize> F32s<N> {
    #[inline(always)]
    #[must_use]
    pub fn splat(v: f32) -> Self {
        Self([v; N])
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        let mut out = [0.0; N];
        for l in 0..N {
            out[l] = f(self.0[l], o.0[l]);
        }
        Self(out)
    }

    /// `self > o ? self : o` per lane (SSE's `maxps` and glam's `Vec4::max`).
    #[inline(always)]
    #[must_use]
    pub fn max(self, o: Self) -> Self {
        self.zip(o, |a, b| if a > b { a } else { b })
    }

    /// `self < o ? self : o` per lane (SSE's `minps` and glam's `Vec4::min`).
    #[inline(always)]
    #[must_use]
    pub fn min(self, o: Self) -> Self {
        self.zip(o, |a, b| if a < b { a } else { b })
    }

    /// Truncation of values in `[0, 2^23)`, exact: `r = (v + 2^23) - 2^23` is `v` rounded to
    /// a whole number, one less where that rounded up (`r - 1` there, `r - 0` elsewhere: the
    /// same bits as a select, `r` being non-negative). A few lane-wise instructions, where `as i32`
    /// (saturating) does not vectorise well; the subtraction of a masked one instead of a
    /// per-lane `if` keeps LLVM from splitting the lanes (it had turned one lane's `if` into a
    /// branch and the rest into half-width pieces).
    #[inline(always)]
    #[must_use]
    pub fn trunc_small(self) -> Self {
        let r = (self + Self::splat(TWO_23)) - Self::splat(TWO_23);
        r - Self::select_mask(r.gt(self), Self::splat(1.0), Self::splat(0.0))
    }

    /// `self > o` per lane, as a mask of all-ones or zero lanes.
    #[inline(always)]
    #[must_use]
    pub fn gt(self, o: Self) -> Mask<N> {
        mask(|l| self.0[l] > o.0[l])
    }

    /// Per lane `a` where `m` is all ones, else `b` (bitwise: LLVM keeps it one blend on full
    /// vectors, where a per-lane `if` may become branches).
    #[inline(always)]
    #[must_use]
    pub fn select_mask(m: Mask<N>, a: Self, b: Self) -> Self {
        let mut out = [0.0; N];
        for l in 0..N {
            out[l] = f32::from_bits((m[l] & a.0[l].to_bits()) | (!m[l] & b.0[l].to_bits()));
        }
        Self(out)
    }

    /// The integers of lanes holding whole numbers in `[0, 2^23)`, as [`crate::lanes::whole_lanes`].
    #[inline(always)]
    #[must_use]
    pub fn whole(self) -> [u32; N] {
        let mut out = [0; N];
        for l in 0..N {
            out[l] = (self.0[l] + TWO_23).to_bits() - TWO_23.to_bits();
        }
        out
    }
}

impl<const N: usize> std::ops::Add for F32s<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.zip(o, |a, b| a + b)
    }
}

impl<const N: usize> std::ops::Sub for F32s<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.zip(o, |a, b| a - b)
    }
}

impl<const N: usize> std::ops::Mul for F32s<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.zip(o, |a, b| a * b)
    }
}

impl<const N: usize> std::ops::Div for F32s<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self.zip(o, |a, b| a / b)
    }
}

impl<const N: usize> F32s<N> {
    /// `f32::sqrt` per lane (correctly rounded, as the scalar one).
    #[inline(always)]
    #[must_use]
    pub fn sqrt(self) -> Self {
        self.each(f32::sqrt)
    }

    /// `f32::abs` per lane.
    #[inline(always)]
    #[must_use]
    pub fn abs(self) -> Self {
        self.each(f32::abs)
    }

    #[inline(always)]
    fn each(self, f: impl Fn(f32) -> f32) -> Self {
        let mut out = self.0;
        for v in &mut out {
            *v = f(*v);
        }
        Self(out)
    }

    /// Per lane `a` where `mask` is set, else `b`.
    #[inline(always)]
    #[must_use]
    pub fn select(mask: [bool; N], a: Self, b: Self) -> Self {
        let mut out = [0.0; N];
        for l in 0..N {
            out[l] = if mask[l] { a.0[l] } else { b.0[l] };
        }
        Self(out)
    }

    /// Lane `lane` of three lane vectors, as a `Vec3`.
    #[inline(always)]
    #[must_use]
    pub fn lane3(v: &[Self; 3], lane: usize) -> glam::Vec3 {
        glam::Vec3::new(v[0].0[lane], v[1].0[lane], v[2].0[lane])
    }
}

/// `a + t (b - a)` per lane.
#[inline(always)]
#[must_use]
pub fn lerp_n<const N: usize>(a: F32s<N>, b: F32s<N>, t: F32s<N>) -> F32s<N> {
    a + t * (b - a)
}
