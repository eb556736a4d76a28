//! Slice views: one plane of voxels across a voxel axis, mapped through a window/level to 8-bit
//! grey. The service's `GET /api/slice` and the browser viewer both call [`render_slice`], so
//! their images are the same bytes.
//!
//! # Layout
//! A slice across voxel axis `a` at index `n` holds the voxels whose `a` coordinate is `n`, one
//! pixel per voxel (no resampling; a viewer scales it by the spacing). Its columns run along the
//! lower of the two other axes, left to right; its rows along the higher one:
//!
//! | slice across | columns | rows (top to bottom) |
//! |---|---|---|
//! | `i` | `j` ascending | `k` descending |
//! | `j` | `i` ascending | `k` descending |
//! | `k` | `i` ascending | `j` ascending |
//!
//! For the identity LPS orientation (`i` to the patient's left, `j` posterior, `k` superior) this
//! is the radiological display: the axial (`k`) slice has the patient's right on the left of the
//! image and anterior at the top, the coronal (`j`) and sagittal (`i`) slices have superior at the
//! top. Other orientations are shown in voxel order; [`anatomical_plane`] names a slice when the
//! orientation is axis-aligned, and [`slice_labels`] gives the patient direction at each edge of
//! any slice (so a mirrored file reads as mirrored).

use crate::orientation::{Orientation, screen_labels};
use crate::volume::Volume;
use crate::window::Window;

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

    /// The voxel axes of the image's columns and rows, and whether the rows run downwards in
    /// voxel order (module docs).
    #[must_use]
    pub const fn image_axes(self) -> (usize, usize, bool) {
        match self {
            Self::I => (1, 2, false),
            Self::J => (0, 2, false),
            Self::K => (0, 1, true),
        }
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

/// The voxel shown at pixel `(column, row)` of slice `index` across `axis`, or `None` outside the
/// image.
#[must_use]
pub fn voxel_at(volume: &Volume, axis: SliceAxis, index: usize, column: usize, row: usize) -> Option<[usize; 3]> {
    let dims = volume.dims();
    let (u, v, down) = axis.image_axes();
    if index >= dims[axis.index()] || column >= dims[u] || row >= dims[v] {
        return None;
    }
    let mut p = [0; 3];
    p[axis.index()] = index;
    p[u] = column;
    p[v] = if down { row } else { dims[v] - 1 - row };
    Some(p)
}

/// Slice `index` across `axis` through `window` (module docs).
pub fn render_slice(volume: &Volume, axis: SliceAxis, index: usize, window: Window) -> Result<SliceImage, SliceError> {
    let dims = volume.dims();
    let count = dims[axis.index()];
    if index >= count {
        return Err(SliceError::Index { axis: axis.name(), index, count });
    }
    let (u, v, _) = axis.image_axes();
    let (width, height) = (dims[u], dims[v]);
    let data = volume.data();
    let mut grey = Vec::with_capacity(width * height);
    for row in 0..height {
        for column in 0..width {
            // In range by construction: index, column and row are inside their axes.
            let p = voxel_at(volume, axis, index, column, row).unwrap_or([0; 3]);
            grey.push(window.grey(data.get(volume.index(p[0], p[1], p[2]))));
        }
    }
    Ok(SliceImage { width, height, grey })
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

/// The patient directions at the edges of slices across `axis`: `[left, right, top, bottom]`
/// ([`screen_labels`] of the directions the image's columns and rows run along in LPS), e.g.
/// `["R", "L", "A", "P"]` for the axial slice of the identity orientation.
#[must_use]
pub fn slice_labels(orientation: &Orientation, axis: SliceAxis) -> [String; 4] {
    let d = orientation.direction();
    let dirs = [d.x_axis, d.y_axis, d.z_axis];
    let (columns, rows, rows_down) = axis.image_axes();
    let right = dirs[columns];
    // Rows top to bottom run along `rows` ascending when `rows_down`, else descending.
    let down = if rows_down { dirs[rows] } else { -dirs[rows] };
    screen_labels(right, -down)
}
