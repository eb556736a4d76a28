//! Front-to-back compositing of premultiplied samples (Porter–Duff "under").

use glam::Vec3;

/// A ray's accumulated premultiplied colour and opacity.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Accum {
    pub rgb: Vec3,
    pub alpha: f32,
}

impl Accum {
    /// Adds a sample behind what is already accumulated: `premul_rgb` is colour times `alpha`.
    #[inline(always)]
    pub fn add(&mut self, premul_rgb: Vec3, alpha: f32) {
        let t = 1.0 - self.alpha;
        self.rgb += premul_rgb * t;
        self.alpha += alpha * t;
    }

    /// Puts the accumulated ray over a `background` (straight RGBA) and returns straight
    /// (un-premultiplied) RGBA, as PNG stores it. Over an opaque background alpha is 1.
    #[must_use]
    pub fn over(self, background: [f32; 4]) -> [f32; 4] {
        let t = 1.0 - self.alpha;
        let bg_a = background[3];
        let alpha = self.alpha + t * bg_a;
        let premul = self.rgb + Vec3::new(background[0], background[1], background[2]) * (t * bg_a);
        let rgb = if alpha > 0.0 { premul / alpha } else { Vec3::ZERO };
        [rgb.x, rgb.y, rgb.z, alpha]
    }
}

/// Back-to-front compositing ("over") of `(premul_rgb, alpha)` samples given front first: the
/// reference that front-to-back [`Accum::add`] must equal.
#[must_use]
pub fn back_to_front(samples: &[(Vec3, f32)]) -> Accum {
    samples
        .iter()
        .rev()
        .fold(Accum::default(), |acc, &(c, a)| Accum { rgb: c + acc.rgb * (1.0 - a), alpha: a + acc.alpha * (1.0 - a) })
}

/// Converts a composited RGBA (premultiplied over the background, so already "display" colour)
/// to 8 bits, rounding to nearest and clamping.
#[inline]
#[must_use]
pub fn to_rgba8(c: [f32; 4]) -> [u8; 4] {
    c.map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
}
