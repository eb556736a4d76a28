//! The closed-form fields the analytic scenes are measured against.

use glam::Vec3;
use voxcast_core::procedural::Field;

/// A closed-form field on `[-1, 1]^3` (world units of `sample_field` volumes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Analytic {
    Field(Field),
    /// `clamp((at - inner) / width, 0, 1)`: 1 where `inner < at - width`, falling linearly to 0
    /// across `[at - width, at]` (a solid with a one-ramp-wide boundary: a label's ideal edge, or
    /// a homogeneous plateau).
    Ramp {
        inner: Field,
        at: f32,
        width: f32,
    },
}

impl Analytic {
    #[must_use]
    pub fn value(&self, p: Vec3) -> f32 {
        match self {
            Self::Field(f) => f.value(p),
            Self::Ramp { inner, at, width } => ((at - inner.value(p)) / width).clamp(0.0, 1.0),
        }
    }

    #[must_use]
    pub fn gradient(&self, p: Vec3) -> Vec3 {
        match self {
            Self::Field(f) => f.gradient(p),
            Self::Ramp { inner, at, width } => {
                let v = inner.value(p);
                if v > at - width && v < *at { -inner.gradient(p) / *width } else { Vec3::ZERO }
            }
        }
    }
}
