//! Slice views: one plane of voxels across a voxel axis, mapped through a window/level to 8-bit
//! grey. The service's `GET /api/slice` and the browser viewer both call [`render_slice`], so
//! their images are the same bytes.
//!
//! # Layout
//! A slice across voxel axis `a` at index `n` holds the voxels whose `a` coordinate is `n`, one
//! pixel per voxel (no resampling; a viewer scales it by the spacing). It is laid out in patient
//! space ([`slice_layout`]): the slice is the sagittal, coronal or axial plane its axis points
//! nearest to in LPS, and its columns and rows run along the two other voxel axes, each forward or
//! backward, so that the image reads as a radiologist expects whatever order the file stores
//! its voxels in:
//!
//! | plane | screen right (radiological) | screen right (neurological) | screen down |
//! |---|---|---|---|
//! | axial | patient left (L) | patient right (R) | posterior (P) |
//! | coronal | patient left (L) | patient right (R) | inferior (I) |
//! | sagittal | posterior (P) | posterior (P) | inferior (I) |
//!
//! The radiological convention (the default) shows the patient as if facing them, their right on
//! the image's left; the neurological one as if from behind. An RAS NIfTI and an LPS DICOM of the
//! same head therefore give the same slice images. For an axis-aligned orientation the edges are
//! exactly those directions; for an oblique one the slice is still one voxel plane (not
//! resliced), laid out along the axes nearest to them, and [`slice_labels`] gives the patient
//! direction at each edge of any slice (two letters where oblique).
//!
//! # Measuring
//! A point of a slice image is `[column, row]` in pixels, fractional: pixel `(c, r)` covers
//! `[c, c + 1) x [r, r + 1)`, its voxel's centre at `(c + 0.5, r + 0.5)`. [`slice_point`] places a
//! point in patient space (mm), so [`distance_mm`] and the circles of [`roi_stats`] are true
//! lengths whatever the spacing and orientation.

use crate::orientation::{Orientation, screen_labels};
use crate::volume::Volume;
use crate::window::Window;
use glam::Vec3;

/// The voxel axis a slice is taken across.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SliceAxis {
    I,
    J,
    K,
}

impl SliceAxis {
    pub const ALL: [Self; 3] = [Self::I, Self::J, Self::K];

    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::I => "i",
            Self::J => "j",
            Self::K => "k",
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == name)
    }

    /// The axis as an index 0, 1, 2.
    #[must_use]
    pub const fn index(self) -> usize {
        match self {
            Self::I => 0,
            Self::J => 1,
            Self::K => 2,
        }
    }

    /// The two other voxel axes, lower first.
    #[must_use]
    pub const fn others(self) -> (usize, usize) {
        match self {
            Self::I => (1, 2),
            Self::J => (0, 2),
            Self::K => (0, 1),
        }
    }
}

/// Which side a slice shows the patient from (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Convention {
    /// As if facing the patient: their right on the image's left (radiology's convention).
    #[default]
    Radiological,
    /// As if from behind: their right on the image's right (neurology's convention).
    Neurological,
}

impl Convention {
    pub const ALL: [Self; 2] = [Self::Radiological, Self::Neurological];

    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Radiological => "radiological",
            Self::Neurological => "neurological",
        }
    }

    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// Where a slice's pixels come from: the voxel axes its columns and rows run along, and whether
/// each runs against the voxel order (column 0 or row 0 at the axis's last voxel).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SliceLayout {
    pub columns: usize,
    pub columns_reversed: bool,
    pub rows: usize,
    pub rows_reversed: bool,
}

impl SliceLayout {
    /// `(width, height)` of the slice image of a volume of `dims`.
    #[must_use]
    pub const fn size(self, dims: [usize; 3]) -> (usize, usize) {
        (dims[self.columns], dims[self.rows])
    }
}

/// How slices across `axis` of a volume in `orientation` are laid out for `convention` (module
/// docs): of the two other voxel axes, the one nearer the screen's right direction runs along the
/// columns (the lower axis on a tie), the other along the rows, each reversed when it points
/// away from the screen's right or down.
#[must_use]
pub fn slice_layout(orientation: &Orientation, axis: SliceAxis, convention: Convention) -> SliceLayout {
    let d = orientation.direction();
    let dirs = [d.x_axis, d.y_axis, d.z_axis];
    let normal = dirs[axis.index()].abs();
    let left = match convention {
        Convention::Radiological => Vec3::X,
        Convention::Neurological => -Vec3::X,
    };
    // Screen right and down in LPS for the plane the axis points nearest to.
    let (right, down) = if normal.x >= normal.y && normal.x >= normal.z {
        (Vec3::Y, -Vec3::Z)
    } else if normal.y >= normal.z {
        (left, -Vec3::Z)
    } else {
        (left, Vec3::Y)
    };
    let (a, b) = axis.others();
    let (columns, rows) = if dirs[a].dot(right).abs() >= dirs[b].dot(right).abs() { (a, b) } else { (b, a) };
    SliceLayout {
        columns,
        columns_reversed: dirs[columns].dot(right) < 0.0,
        rows,
        rows_reversed: dirs[rows].dot(down) < 0.0,
    }
}

/// An 8-bit grey slice image, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SliceImage {
    pub width: usize,
    pub height: usize,
    pub grey: Vec<u8>,
}

/// Why a slice was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SliceError {
    #[error("index {index} is outside the {count} slices across axis {axis} (0..={last})", last = count - 1)]
    Index { axis: &'static str, index: usize, count: usize },
}

/// Number of slices across `axis`.
#[must_use]
pub fn slice_count(volume: &Volume, axis: SliceAxis) -> usize {
    volume.dims()[axis.index()]
}

/// The voxel shown at pixel `(column, row)` of slice `index` across `axis` laid out for
/// `convention`, or `None` outside the image.
#[must_use]
pub fn voxel_at(
    volume: &Volume,
    axis: SliceAxis,
    convention: Convention,
    index: usize,
    column: usize,
    row: usize,
) -> Option<[usize; 3]> {
    pixel_voxel(volume.dims(), axis, slice_layout(volume.orientation(), axis, convention), index, column, row)
}

fn pixel_voxel(
    dims: [usize; 3],
    axis: SliceAxis,
    layout: SliceLayout,
    index: usize,
    column: usize,
    row: usize,
) -> Option<[usize; 3]> {
    let (width, height) = layout.size(dims);
    if index >= dims[axis.index()] || column >= width || row >= height {
        return None;
    }
    let mut p = [0; 3];
    p[axis.index()] = index;
    p[layout.columns] = if layout.columns_reversed { width - 1 - column } else { column };
    p[layout.rows] = if layout.rows_reversed { height - 1 - row } else { row };
    Some(p)
}

/// The layout of slice `index` across `axis` and its image's width and height, or the error of
/// an index past the stack.
fn checked_layout(
    volume: &Volume,
    axis: SliceAxis,
    index: usize,
    convention: Convention,
) -> Result<(SliceLayout, usize, usize), SliceError> {
    let count = volume.dims()[axis.index()];
    if index >= count {
        return Err(SliceError::Index { axis: axis.name(), index, count });
    }
    let layout = slice_layout(volume.orientation(), axis, convention);
    let (width, height) = layout.size(volume.dims());
    Ok((layout, width, height))
}

/// Slice `index` across `axis` through `window`, laid out for `convention` (module docs).
pub fn render_slice(
    volume: &Volume,
    axis: SliceAxis,
    index: usize,
    window: Window,
    convention: Convention,
) -> Result<SliceImage, SliceError> {
    let (layout, width, height) = checked_layout(volume, axis, index, convention)?;
    let dims = volume.dims();
    let data = volume.data();
    let mut grey = Vec::with_capacity(width * height);
    for row in 0..height {
        for column in 0..width {
            // In range by construction: index, column and row are inside their axes.
            let p = pixel_voxel(dims, axis, layout, index, column, row).unwrap_or([0; 3]);
            grey.push(window.grey(data.get(volume.index(p[0], p[1], p[2]))));
        }
    }
    Ok(SliceImage { width, height, grey })
}

/// One slice of a volume, as measurements name it: across `axis` at `index`, laid out for
/// `convention`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SliceAt {
    pub axis: SliceAxis,
    pub index: usize,
    pub convention: Convention,
}

/// Where the point `at` of `slice` lies in the volume's world frame (patient space, mm, the
/// volume's centre at the origin: see [`Volume::world_from_voxel`]).
#[must_use]
pub fn slice_point(volume: &Volume, slice: SliceAt, at: [f64; 2]) -> Vec3 {
    let SliceAt { axis, index, convention } = slice;
    let dims = volume.dims();
    let layout = slice_layout(volume.orientation(), axis, convention);
    let (width, height) = layout.size(dims);
    // Pixel centres at whole voxel coordinates; reversed axes count from their far end.
    let along = |x: f64, n: usize, reversed: bool| {
        let v = x - 0.5;
        (if reversed { (n as f64 - 1.0) - v } else { v }) as f32
    };
    let mut p = Vec3::ZERO;
    p[axis.index()] = index as f32;
    p[layout.columns] = along(at[0], width, layout.columns_reversed);
    p[layout.rows] = along(at[1], height, layout.rows_reversed);
    volume.world_from_voxel(p)
}

/// The distance in mm between the points `a` and `b` of `slice`.
#[must_use]
pub fn distance_mm(volume: &Volume, slice: SliceAt, a: [f64; 2], b: [f64; 2]) -> f64 {
    f64::from((slice_point(volume, slice, a) - slice_point(volume, slice, b)).length())
}

/// The values of a slice's voxels inside a circle: how many, their mean, standard deviation
/// (over `count - 1`; 0 for one voxel), least and greatest, in the volume's units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoiStats {
    pub count: usize,
    pub mean: f64,
    pub sd: f64,
    pub min: f32,
    pub max: f32,
}

/// The statistics of the voxels of `slice` whose centres lie within the circle about `centre`
/// through `edge` (points of the slice, module docs), measured in mm in patient space. `count` is
/// 0 (and the rest 0) when no voxel centre is inside.
pub fn roi_stats(volume: &Volume, slice: SliceAt, centre: [f64; 2], edge: [f64; 2]) -> Result<RoiStats, SliceError> {
    let SliceAt { axis, index, convention } = slice;
    let (layout, width, height) = checked_layout(volume, axis, index, convention)?;
    let dims = volume.dims();
    let c = slice_point(volume, slice, centre);
    let radius = distance_mm(volume, slice, centre, edge);
    // The pixels whose centres can be inside: the circle's box in pixels, by the smaller spacing.
    let spacing = volume.spacing();
    let step = f64::from(spacing[layout.columns].min(spacing[layout.rows]));
    let reach = (radius / step).ceil() + 1.0;
    let span = |x: f64, n: usize| {
        let lo = (x - reach).floor().max(0.0) as usize;
        let hi = ((x + reach).ceil().max(0.0) as usize).min(n);
        lo..hi
    };
    let (columns, rows) = (span(centre[0], width), span(centre[1], height));
    let data = volume.data();
    // Welford's running mean and sum of squared differences.
    let (mut n, mut mean, mut m2, mut min, mut max) = (0usize, 0.0f64, 0.0f64, f32::INFINITY, f32::NEG_INFINITY);
    for row in rows {
        for column in columns.clone() {
            let at = [column as f64 + 0.5, row as f64 + 0.5];
            if f64::from((slice_point(volume, slice, at) - c).length()) > radius {
                continue;
            }
            let Some(p) = pixel_voxel(dims, axis, layout, index, column, row) else { continue };
            let v = data.get(volume.index(p[0], p[1], p[2]));
            n += 1;
            let d = f64::from(v) - mean;
            mean += d / n as f64;
            m2 += d * (f64::from(v) - mean);
            min = min.min(v);
            max = max.max(v);
        }
    }
    if n == 0 {
        return Ok(RoiStats { count: 0, mean: 0.0, sd: 0.0, min: 0.0, max: 0.0 });
    }
    let sd = if n > 1 { (m2 / (n - 1) as f64).sqrt() } else { 0.0 };
    Ok(RoiStats { count: n, mean, sd, min, max })
}

/// The anatomical name of slices across `axis` (`axial`, `coronal` or `sagittal`) when the
/// orientation is axis-aligned: the voxel axis runs along S/I (axial), A/P (coronal) or L/R
/// (sagittal) in LPS. `None` for an oblique orientation.
#[must_use]
pub fn anatomical_plane(orientation: &Orientation, axis: SliceAxis) -> Option<&'static str> {
    if !orientation.is_axis_aligned() {
        return None;
    }
    let d = orientation.direction();
    let column = [d.x_axis, d.y_axis, d.z_axis][axis.index()];
    let a = column.abs();
    Some(if a.x == 1.0 {
        "sagittal"
    } else if a.y == 1.0 {
        "coronal"
    } else {
        "axial"
    })
}

/// The patient directions at the edges of slices across `axis` laid out for `convention`:
/// `[left, right, top, bottom]` ([`screen_labels`] of the directions the image's columns and rows
/// run along in LPS), e.g. `["R", "L", "A", "P"]` for a radiological axial slice of an axis-aligned
/// volume.
#[must_use]
pub fn slice_labels(orientation: &Orientation, axis: SliceAxis, convention: Convention) -> [String; 4] {
    let d = orientation.direction();
    let dirs = [d.x_axis, d.y_axis, d.z_axis];
    let layout = slice_layout(orientation, axis, convention);
    let right = if layout.columns_reversed { -dirs[layout.columns] } else { dirs[layout.columns] };
    let down = if layout.rows_reversed { -dirs[layout.rows] } else { dirs[layout.rows] };
    screen_labels(right, -down)
}
