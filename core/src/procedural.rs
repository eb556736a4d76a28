//! Procedural volumes: the embedded defaults and the analytic fields the tests measure against.
//!
//! Analytic fields live on the cube `[-1, 1]^3` and [`sample_field`] puts their voxel centres
//! exactly on it (spacing `2 / (n - 1)`), so world coordinates *are* field coordinates and a
//! world-space gradient from the renderer compares directly with [`Field::gradient`].

use crate::volume::{Volume, VoxelData};
use glam::{Mat3, Vec3};
use std::f32::consts::PI;

/// A scalar field with closed-form value and gradient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Field {
    /// The Marschner–Lobb test signal; values in `[0, 1]`.
    MarschnerLobb { fm: f32, alpha: f32 },
    /// `dot(coeffs, p) + offset`.
    Linear { coeffs: Vec3, offset: f32 },
    /// Distance to `centre`. Its gradient at the centre itself is taken as zero.
    SphereDistance { centre: Vec3 },
    /// A thin sheet across `z = 0`: `exp(-(z / width)^2)`.
    Sheet { width: f32 },
}

impl Field {
    /// Marschner–Lobb with the classic parameters `fM = 6`, `alpha = 0.25`.
    pub const MARSCHNER_LOBB: Self = Self::MarschnerLobb { fm: 6.0, alpha: 0.25 };

    /// The field's value at `p`.
    #[must_use]
    pub fn value(&self, p: Vec3) -> f32 {
        match *self {
            Self::MarschnerLobb { fm, alpha } => {
                let r = (p.x * p.x + p.y * p.y).sqrt();
                let rho_r = (2.0 * PI * fm * (PI * r / 2.0).cos()).cos();
                (1.0 - (PI * p.z / 2.0).sin() + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha))
            }
            Self::Linear { coeffs, offset } => coeffs.dot(p) + offset,
            Self::SphereDistance { centre } => (p - centre).length(),
            Self::Sheet { width } => (-(p.z / width).powi(2)).exp(),
        }
    }

    /// The field's gradient at `p`, in closed form.
    #[must_use]
    pub fn gradient(&self, p: Vec3) -> Vec3 {
        match *self {
            Self::MarschnerLobb { fm, alpha } => {
                let k = 1.0 / (2.0 * (1.0 + alpha));
                let r = (p.x * p.x + p.y * p.y).sqrt();
                // d rho_r / dr = sin(2 pi fM cos(pi r / 2)) * 2 pi fM * (pi / 2) sin(pi r / 2);
                // times x / r, with sin(pi r / 2) / r -> pi / 2 as r -> 0.
                let sin_over_r = if r > 1e-6 { (PI * r / 2.0).sin() / r } else { PI / 2.0 };
                let radial = (2.0 * PI * fm * (PI * r / 2.0).cos()).sin() * 2.0 * PI * fm * (PI / 2.0) * sin_over_r;
                Vec3::new(k * alpha * radial * p.x, k * alpha * radial * p.y, -k * (PI / 2.0) * (PI * p.z / 2.0).cos())
            }
            Self::Linear { coeffs, .. } => coeffs,
            Self::SphereDistance { centre } => (p - centre).normalize_or_zero(),
            Self::Sheet { width } => {
                let u = p.z / width;
                Vec3::new(0.0, 0.0, -2.0 * u / width * (-u * u).exp())
            }
        }
    }
}

/// Samples `field` on an `n`-voxel grid over `[-1, 1]^3` (voxel centres on the cube's corners and
/// faces; spacing `2 / (n - 1)`, or 2 on an axis with one voxel), as `f32`.
///
/// # Panics
/// If any dim is zero.
#[must_use]
pub fn sample_field(field: &Field, dims: [usize; 3]) -> Volume {
    let spacing = dims.map(|n| if n > 1 { 2.0 / (n - 1) as f32 } else { 2.0 });
    let mut data = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    let coord = |i: usize, n: usize| if n > 1 { -1.0 + 2.0 * i as f32 / (n - 1) as f32 } else { 0.0 };
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                data.push(field.value(Vec3::new(coord(i, dims[0]), coord(j, dims[1]), coord(k, dims[2]))));
            }
        }
    }
    Volume::new(dims, spacing, VoxelData::F32(data)).expect("analytic fields are finite")
}

/// One ellipsoid of the 3D Shepp–Logan phantom.
struct Ellipsoid {
    /// Additive intensity.
    a: f32,
    /// Semi-axes.
    axes: Vec3,
    centre: Vec3,
    /// Euler angles (phi, theta, psi) in degrees.
    euler: Vec3,
}

/// The modified 3D Shepp–Logan phantom (Toft's contrast-enhanced intensities, in the ellipsoid
/// form of Kak & Slaney): skull 1.0, brain 0.2, ventricles 0.0, small features 0.3, on
/// `[-1, 1]^3` with the head's long axis along `y`.
const SHEPP_LOGAN: [Ellipsoid; 10] = {
    const fn e(a: f32, ax: [f32; 3], c: [f32; 3], eu: [f32; 3]) -> Ellipsoid {
        Ellipsoid {
            a,
            axes: Vec3::new(ax[0], ax[1], ax[2]),
            centre: Vec3::new(c[0], c[1], c[2]),
            euler: Vec3::new(eu[0], eu[1], eu[2]),
        }
    }
    [
        e(1.0, [0.69, 0.92, 0.81], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        e(-0.8, [0.6624, 0.874, 0.78], [0.0, -0.0184, 0.0], [0.0, 0.0, 0.0]),
        e(-0.2, [0.11, 0.31, 0.22], [0.22, 0.0, 0.0], [-18.0, 0.0, 10.0]),
        e(-0.2, [0.16, 0.41, 0.28], [-0.22, 0.0, 0.0], [18.0, 0.0, 10.0]),
        e(0.1, [0.21, 0.25, 0.41], [0.0, 0.35, -0.15], [0.0, 0.0, 0.0]),
        e(0.1, [0.046, 0.046, 0.05], [0.0, 0.1, 0.25], [0.0, 0.0, 0.0]),
        e(0.1, [0.046, 0.046, 0.05], [0.0, -0.1, 0.25], [0.0, 0.0, 0.0]),
        e(0.1, [0.046, 0.023, 0.05], [-0.08, -0.605, 0.0], [0.0, 0.0, 0.0]),
        e(0.1, [0.023, 0.023, 0.02], [0.0, -0.606, 0.0], [0.0, 0.0, 0.0]),
        e(0.1, [0.023, 0.046, 0.02], [0.06, -0.605, 0.0], [0.0, 0.0, 0.0]),
    ]
};

/// The phantom's ellipsoids prepared for point tests: `|m (p - c)|^2 <= 1` inside.
struct PreparedPhantom {
    parts: Vec<(Mat3, Vec3, f32)>,
}

impl PreparedPhantom {
    fn new() -> Self {
        let parts = SHEPP_LOGAN
            .iter()
            .map(|e| {
                let (phi, theta, psi) = (e.euler.x.to_radians(), e.euler.y.to_radians(), e.euler.z.to_radians());
                let (cf, sf, ct, st, cp, sp) = (phi.cos(), phi.sin(), theta.cos(), theta.sin(), psi.cos(), psi.sin());
                // Rotation (z-x-z Euler angles) from world to ellipsoid axes, rows as listed.
                let rot = Mat3::from_cols(
                    Vec3::new(cp * cf - ct * sf * sp, -sp * cf - ct * sf * cp, st * sf),
                    Vec3::new(cp * sf + ct * cf * sp, -sp * sf + ct * cf * cp, -st * cf),
                    Vec3::new(sp * st, cp * st, ct),
                );
                (Mat3::from_diagonal(e.axes.recip()) * rot, e.centre, e.a)
            })
            .collect();
        Self { parts }
    }

    fn value(&self, p: Vec3) -> f32 {
        let inside = |&(m, c, _): &(Mat3, Vec3, f32)| (m * (p - c)).length_squared() <= 1.0;
        // Every other ellipsoid lies within the skull's.
        if !inside(&self.parts[0]) {
            return 0.0;
        }
        self.parts.iter().filter(|part| inside(part)).map(|part| part.2).sum()
    }
}

/// The phantom's intensity at `p` in `[-1, 1]^3`: the sum of the ellipsoids containing it.
#[must_use]
pub fn shepp_logan_value(p: Vec3) -> f32 {
    PreparedPhantom::new().value(p)
}

/// The head phantom's default dims, those of the paper's MRI head.
pub const HEAD_PHANTOM_DIMS: [usize; 3] = [128, 128, 60];

/// The 3D Shepp–Logan head phantom as 8-bit voxels (intensity 0..1 as 0..255), each voxel the
/// mean of a 2x2x2 supersample of its cube (softened, anti-aliased edges). The phantom fills the
/// domain box: spacing `2 / n` per axis, so `128 x 128 x 60` voxels have slices `128 / 60` times
/// thicker than they are wide, like an MRI head.
///
/// # Panics
/// If any dim is zero.
#[must_use]
pub fn head_phantom(dims: [usize; 3]) -> Volume {
    const SS: usize = 2;
    let phantom = PreparedPhantom::new();
    let spacing = dims.map(|n| 2.0 / n as f32);
    let mut data = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    let sub = |v: usize, s: usize, n: usize| -1.0 + (v as f32 + (s as f32 + 0.5) / SS as f32) * 2.0 / n as f32;
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let mut sum = 0.0;
                for s in 0..SS * SS * SS {
                    let (si, sj, sk) = (s % SS, (s / SS) % SS, s / (SS * SS));
                    // The phantom's y axis runs from the back of the head to the face.
                    let p = Vec3::new(sub(i, si, dims[0]), sub(j, sj, dims[1]), sub(k, sk, dims[2]));
                    sum += phantom.value(p);
                }
                let v = (sum / (SS * SS * SS) as f32).clamp(0.0, 1.0);
                data.push((v * 255.0).round() as u8);
            }
        }
    }
    Volume::new(dims, spacing, VoxelData::U8(data)).expect("phantom dims are valid")
}
