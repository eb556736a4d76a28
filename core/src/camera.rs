//! Orbit camera, perspective or orthographic, and the rays it casts.
//!
//! World frame: LPS patient space (mm) with the volume's centre at the origin (see
//! [`crate::Volume::world_from_voxel`]): `+x` the patient's left, `+y` posterior, `+z` superior.
//! The camera orbits about its [`UpAxis`], `+z` (superior) by default: azimuth turns about `z`
//! from the `+x` axis (left) towards `+y` (posterior), and elevation tilts towards `+z`. The
//! default view, azimuth -90° and elevation 20°, puts the camera anterior of the patient, a little
//! above, looking posterior with superior up: a head whose file states its orientation comes up
//! upright and facing the viewer. A file without orientation is taken as LPS voxel axes
//! ([`crate::Orientation::IDENTITY`]); one stored head-down (slice 0 at the crown) then looks
//! upright with `UpAxis::MinusZ`, or with the orientation it lacks given (`LPI`).

use glam::Vec3;

/// How rays leave the camera.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Projection {
    Perspective,
    Orthographic,
}

impl Projection {
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Perspective => "perspective",
            Self::Orthographic => "orthographic",
        }
    }
}

/// The world axis that points up on screen at zero roll; the orbit turns about it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum UpAxis {
    PlusX,
    MinusX,
    PlusY,
    MinusY,
    #[default]
    PlusZ,
    MinusZ,
}

impl UpAxis {
    pub const ALL: [Self; 6] = [Self::PlusX, Self::MinusX, Self::PlusY, Self::MinusY, Self::PlusZ, Self::MinusZ];

    /// `x`, `-x`, `y`, `-y`, `z`, `-z` (no `+`, which a query string decodes to a space).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::PlusX => "x",
            Self::MinusX => "-x",
            Self::PlusY => "y",
            Self::MinusY => "-y",
            Self::PlusZ => "z",
            Self::MinusZ => "-z",
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == name)
    }

    /// `(up, a, b)`: the up vector and the right-handed pair spanning the orbit's plane, azimuth 0
    /// along `a` and 90° along `b = up × a` (for `+z`: `x` and `y`).
    #[must_use]
    pub fn frame(self) -> (Vec3, Vec3, Vec3) {
        let (up, a) = match self {
            Self::PlusX => (Vec3::X, Vec3::Y),
            Self::MinusX => (Vec3::NEG_X, Vec3::Y),
            Self::PlusY => (Vec3::Y, Vec3::Z),
            Self::MinusY => (Vec3::NEG_Y, Vec3::Z),
            Self::PlusZ => (Vec3::Z, Vec3::X),
            Self::MinusZ => (Vec3::NEG_Z, Vec3::X),
        };
        (up, a, up.cross(a))
    }
}

/// An orbit view around `target`.
///
/// At `zoom = 1` the volume's bounding sphere fits the view with a 10 % margin; larger zooms move
/// a perspective camera closer (past `zoom ≈ 2.7` at the default field of view it is inside the
/// bounding sphere, and further on inside the volume itself) and shrink an orthographic view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    pub azimuth_deg: f32,
    pub elevation_deg: f32,
    pub zoom: f32,
    /// World point the camera looks at and orbits.
    pub target: Vec3,
    pub projection: Projection,
    /// Vertical field of view of the perspective projection.
    pub fov_y_deg: f32,
    /// The world axis the orbit turns about and the screen shows as up.
    pub up: UpAxis,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            azimuth_deg: -90.0,
            elevation_deg: 20.0,
            zoom: 1.0,
            target: Vec3::ZERO,
            projection: Projection::Perspective,
            fov_y_deg: 30.0,
            up: UpAxis::PlusZ,
        }
    }
}

/// Why a camera cannot produce a view.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    #[error("{field} must be finite, got {value}")]
    NotFinite { field: &'static str, value: f32 },
    #[error("zoom must be in [0.01, 1000], got {0}")]
    Zoom(f32),
    #[error("fov_y_deg must be in [1, 170], got {0}")]
    Fov(f32),
    #[error("image size must be at least 1x1, got {0}x{1}")]
    ImageSize(u32, u32),
}

/// A camera resolved for one image: an orthonormal frame and a projection scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    pub eye: Vec3,
    /// Unit viewing direction.
    pub forward: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    pub projection: Projection,
    /// Perspective: tangent of half the vertical field of view. Orthographic: half the view
    /// height in world units.
    pub scale: f32,
    pub width: u32,
    pub height: u32,
}

impl OrbitCamera {
    /// Checks every parameter; a camera that passes always yields finite rays.
    pub fn validate(&self) -> Result<(), CameraError> {
        for (field, value) in [
            ("azimuth_deg", self.azimuth_deg),
            ("elevation_deg", self.elevation_deg),
            ("zoom", self.zoom),
            ("target.x", self.target.x),
            ("target.y", self.target.y),
            ("target.z", self.target.z),
            ("fov_y_deg", self.fov_y_deg),
        ] {
            if !value.is_finite() {
                return Err(CameraError::NotFinite { field, value });
            }
        }
        if !(0.01..=1000.0).contains(&self.zoom) {
            return Err(CameraError::Zoom(self.zoom));
        }
        if !(1.0..=170.0).contains(&self.fov_y_deg) {
            return Err(CameraError::Fov(self.fov_y_deg));
        }
        Ok(())
    }

    /// Resolves the camera for a `width x height` image of a scene whose bounding sphere (centred
    /// on the world origin) has radius `radius`.
    pub fn view(&self, radius: f32, width: u32, height: u32) -> Result<View, CameraError> {
        self.validate()?;
        if width == 0 || height == 0 {
            return Err(CameraError::ImageSize(width, height));
        }
        let (az, el) = (self.azimuth_deg.to_radians(), self.elevation_deg.to_radians());
        let (axis, a, b) = self.up.frame();
        let around = a * az.cos() + b * az.sin();
        let offset = around * el.cos() + axis * el.sin();
        let forward = -offset;
        // Straight up or down: the up axis is no longer a usable up vector, so fall back to the
        // azimuth's own frame (continuous as the elevation approaches ±90°).
        let world_up = if forward.cross(axis).length_squared() < 1e-8 { -around * el.signum() } else { axis };
        let right = forward.cross(world_up).normalize();
        let up = right.cross(forward);
        let half_fov = (self.fov_y_deg.to_radians() * 0.5).max(1e-3);
        let fit = 1.1 * radius.max(1e-6);
        let (eye, scale) = match self.projection {
            Projection::Perspective => {
                let distance = fit / half_fov.sin() / self.zoom;
                (self.target + offset * distance, half_fov.tan())
            }
            Projection::Orthographic => {
                // Far enough out that the whole scene is in front of the eye plane.
                let distance = 2.0 * fit + self.target.length();
                (self.target + offset * distance, fit / self.zoom)
            }
        };
        Ok(View { eye, forward, right, up, projection: self.projection, scale, width, height })
    }
}

impl View {
    /// The ray through the centre of pixel `(px, py)` (row 0 at the top): origin and unit
    /// direction, in world units.
    #[inline]
    #[must_use]
    pub fn ray(&self, px: u32, py: u32) -> (Vec3, Vec3) {
        let aspect = self.width as f32 / self.height as f32;
        let u = (2.0 * (px as f32 + 0.5) / self.width as f32 - 1.0) * aspect;
        let v = 1.0 - 2.0 * (py as f32 + 0.5) / self.height as f32;
        match self.projection {
            Projection::Perspective => {
                let d = self.forward + (self.right * u + self.up * v) * self.scale;
                (self.eye, d.normalize())
            }
            Projection::Orthographic => {
                let o = self.eye + (self.right * u + self.up * v) * self.scale;
                (o, self.forward)
            }
        }
    }
}

/// Intersects the ray `o + t d` with the axis-aligned box `[lo, hi]`; returns the parameter
/// interval `(t_near, t_far)` with `t_near <= t_far`, or `None` on a miss. A direction component of
/// zero is handled exactly (a ray in the plane of a face, or grazing along it, is inside when its
/// origin is within the slab, faces included), so no `0 * inf` NaN arises.
#[must_use]
pub fn intersect_box(o: Vec3, d: Vec3, lo: Vec3, hi: Vec3) -> Option<(f32, f32)> {
    let mut t_near = f32::NEG_INFINITY;
    let mut t_far = f32::INFINITY;
    for axis in 0..3 {
        let (o, d, lo, hi) = (o[axis], d[axis], lo[axis], hi[axis]);
        if d == 0.0 {
            if o < lo || o > hi {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d;
        let (t0, t1) = ((lo - o) * inv, (hi - o) * inv);
        t_near = t_near.max(t0.min(t1));
        t_far = t_far.min(t0.max(t1));
    }
    (t_near <= t_far).then_some((t_near, t_far))
}
