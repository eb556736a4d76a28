//! Blinn–Phong shading with normals from gradients.
//!
//! # Normals and the zero-gradient rule
//! The normal is the unit gradient; lighting is **two-sided** (`|N·L|`, `|N·H|`), so the sign of
//! the gradient (inward or outward) does not matter.
//!
//! A zero gradient has no direction, and a tiny one (quantisation noise in a flat region) has a
//! random one. So the *flat* colour `rgb * (ambient + diffuse)` (lit as if facing the light, with
//! no specular highlight: there is no surface to reflect from) is blended with the Blinn–Phong
//! colour by `w = min(1, |grad| / surface_gradient)`. A gradient at or below
//! [`Shader::grad_epsilon`] gives exactly the flat colour without computing a normal; the result
//! is always finite and continuous in the gradient.

use crate::lanes::F32s;
use glam::Vec3;

/// Material coefficients of the Blinn–Phong model.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Material {
    pub ambient: f32,
    pub diffuse: f32,
    pub specular: f32,
    pub shininess: f32,
}

impl Default for Material {
    fn default() -> Self {
        Self { ambient: 0.25, diffuse: 0.7, specular: 0.3, shininess: 24.0 }
    }
}

/// Where the light comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// A directional light along the viewing direction, following the camera.
    Headlight,
    /// A directional light fixed in the world; the vector points towards the light.
    Directional(Vec3),
}

/// Shading configuration of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Off: samples keep their classified colour, and no gradient is needed for them.
    pub enabled: bool,
    pub material: Material,
    pub light: Light,
    /// Gradient magnitude, in normalised value units (range 1) per reference step, from which a
    /// sample is fully shaded as a surface; weaker gradients blend towards the flat colour.
    pub surface_gradient: f32,
}

impl Default for Lighting {
    fn default() -> Self {
        Self { enabled: true, material: Material::default(), light: Light::Headlight, surface_gradient: 0.02 }
    }
}

/// What is wrong with a lighting configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LightingError {
    #[error("{field} = {value} must be in [{min}, {max}]")]
    OutOfRange { field: &'static str, value: f32, min: f32, max: f32 },
    #[error("the light direction must be finite and non-zero")]
    LightDirection,
}

impl Lighting {
    pub fn validate(&self) -> Result<(), LightingError> {
        let m = &self.material;
        for (field, value, min, max) in [
            ("ambient", m.ambient, 0.0, 4.0),
            ("diffuse", m.diffuse, 0.0, 4.0),
            ("specular", m.specular, 0.0, 4.0),
            ("shininess", m.shininess, 1.0, 1024.0),
            ("surface_gradient", self.surface_gradient, 1e-6, 1.0),
        ] {
            if !(min..=max).contains(&value) {
                return Err(LightingError::OutOfRange { field, value, min, max });
            }
        }
        if let Light::Directional(d) = self.light {
            if !d.is_finite() || d.length_squared() == 0.0 {
                return Err(LightingError::LightDirection);
            }
        }
        Ok(())
    }
}

/// Lighting resolved for one frame: unit light and half vectors, and the zero-gradient bound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shader {
    pub enabled: bool,
    pub material: Material,
    /// Unit vector towards the light.
    pub light: Vec3,
    /// Unit Blinn half vector between the light and the viewer (a directional viewer along the
    /// view direction, so shading is the same per frame in both pipelines).
    pub half: Vec3,
    /// Squared gradient magnitude (world units) at or below which a gradient counts as zero.
    pub grad_epsilon2: f32,
    /// `1 / surface_gradient`, with the gradient in world units.
    pub inv_surface_gradient: f32,
    /// `|N·H|` below which the highlight `specular * |N·H|^shininess` is under 1/1024 and is
    /// dropped without calling `powf` (most samples, at the default shininess of 24).
    pub specular_cutoff: f32,
}

impl Shader {
    /// Resolves `lighting` for a camera looking along `forward`, for a volume whose values span
    /// `value_width` with reference step `min_spacing` (world units).
    #[must_use]
    pub fn new(lighting: &Lighting, forward: Vec3, value_width: f32, min_spacing: f32) -> Self {
        let to_viewer = -forward.normalize();
        let light = match lighting.light {
            Light::Headlight => to_viewer,
            Light::Directional(d) => d.normalize(),
        };
        let half = (light + to_viewer).try_normalize().unwrap_or(light);
        let eps = Self::grad_epsilon(value_width, min_spacing);
        let surface = lighting.surface_gradient * value_width.max(f32::MIN_POSITIVE) / min_spacing;
        Self {
            enabled: lighting.enabled,
            material: lighting.material,
            light,
            half,
            grad_epsilon2: eps * eps,
            inv_surface_gradient: surface.recip(),
            specular_cutoff: specular_cutoff(&lighting.material),
        }
    }

    /// The zero-gradient bound: `1e-6` of the value range per reference step, in world units.
    #[must_use]
    pub fn grad_epsilon(value_width: f32, min_spacing: f32) -> f32 {
        1e-6 * value_width.max(f32::MIN_POSITIVE) / min_spacing
    }

    /// Shades colour `rgb` at a sample with world gradient `grad`, clamped to `[0, 1]`.
    #[inline(always)]
    #[must_use]
    pub fn shade(&self, rgb: Vec3, grad: Vec3) -> Vec3 {
        let m = &self.material;
        let flat = rgb * (m.ambient + m.diffuse);
        let g2 = grad.length_squared();
        // Zero-gradient rule (module docs): the flat colour, no normal computed.
        if g2 <= self.grad_epsilon2 {
            return flat.clamp(Vec3::ZERO, Vec3::ONE);
        }
        let g = g2.sqrt();
        let inv = g.recip();
        let n_dot_l = (grad.dot(self.light) * inv).abs().min(1.0);
        let n_dot_h = (grad.dot(self.half) * inv).abs().min(1.0);
        let highlight = if n_dot_h > self.specular_cutoff { m.specular * n_dot_h.powf(m.shininess) } else { 0.0 };
        let phong = rgb * (m.ambient + m.diffuse * n_dot_l) + Vec3::splat(highlight);
        let w = (g * self.inv_surface_gradient).min(1.0);
        flat.lerp(phong, w).clamp(Vec3::ZERO, Vec3::ONE)
    }
}

impl Shader {
    /// [`Shader::shade`] of `N` samples at once, lane by lane bit-identical to it: colours `rgb`
    /// and world gradients `grad` (with `g2` their squared lengths, as `Vec3::length_squared`
    /// gives them), one lane a sample. Every lane performs the scalar operations in their order
    /// (no fused multiply-add; the `max` / `min` operand order of glam's `clamp`), so only the
    /// highlight's `powf` stays scalar, and it runs only for lanes in `needed` (the others'
    /// results are not used).
    #[inline(always)]
    #[must_use]
    #[allow(clippy::needless_range_loop)] // lane loops index several arrays by the lane
    pub fn shade_n<const N: usize>(
        &self,
        rgb: &[F32s<N>; 3],
        grad: &[F32s<N>; 3],
        g2: F32s<N>,
        needed: &[bool; N],
    ) -> [F32s<N>; 3] {
        let m = &self.material;
        let (zero, one) = (F32s::splat(0.0), F32s::splat(1.0));
        let flat_scale = F32s::splat(m.ambient + m.diffuse);
        let flat = [rgb[0] * flat_scale, rgb[1] * flat_scale, rgb[2] * flat_scale];
        let mut zero_gradient = [false; N];
        for l in 0..N {
            zero_gradient[l] = g2.0[l] <= self.grad_epsilon2;
        }
        let g = g2.sqrt();
        let inv = one / g;
        let dot = |v: Vec3| grad[0] * F32s::splat(v.x) + grad[1] * F32s::splat(v.y) + grad[2] * F32s::splat(v.z);
        let n_dot_l = (dot(self.light) * inv).abs().min(one);
        let n_dot_h = (dot(self.half) * inv).abs().min(one);
        let mut highlight = [0.0; N];
        for l in 0..N {
            if needed[l] && !zero_gradient[l] && n_dot_h.0[l] > self.specular_cutoff {
                highlight[l] = m.specular * n_dot_h.0[l].powf(m.shininess);
            }
        }
        let lit = F32s::splat(m.ambient) + F32s::splat(m.diffuse) * n_dot_l;
        let w = (g * F32s::splat(self.inv_surface_gradient)).min(one);
        let keep = one - w;
        // A loop, not `array::from_fn`: its closure would be compiled on its own, without the
        // target features of the dispatch function that inlines this.
        let mut out = [zero; 3];
        for i in 0..3 {
            let phong = rgb[i] * lit + F32s(highlight);
            let blend = (flat[i] * keep + phong * w).max(zero).min(one);
            out[i] = F32s::select(zero_gradient, flat[i].max(zero).min(one), blend);
        }
        out
    }
}

/// The `|N·H|` under which `specular * |N·H|^shininess < 1/1024` (a quarter of an 8-bit level).
fn specular_cutoff(m: &Material) -> f32 {
    if m.specular <= 0.0 { 1.0 } else { (1.0 / (1024.0 * m.specular)).min(1.0).powf(1.0 / m.shininess) }
}
