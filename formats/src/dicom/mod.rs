//! DICOM series: a set of Part 10 files (one single-frame grey-scale image each) stacked into
//! one volume in LPS patient space, DICOM's own.
//!
//! A hand-written, bounded reader of the few attributes a volume needs (about 20 tags): every
//! length is checked against the bytes left, sequences are skipped without being kept, and the
//! volume is allocated only after its size passed the caller's [`Limits`]. (The dicom-rs crates
//! were considered: they read every element of every file into a tree and pull in a dozen
//! crates; this reader needs neither.)
//!
//! | | |
//! |---|---|
//! | files | Part 10 (128-byte preamble + `DICM` + group 0002), and bare data sets (no preamble, first element (0008,xxxx), explicit or implicit VR little endian guessed from it) |
//! | transfer syntaxes | Implicit VR LE, Explicit VR LE, Explicit VR BE, Deflated Explicit VR LE, RLE Lossless, JPEG Lossless (process 14 and SV1, 2 to 16 bit) and lossy JPEG Baseline and Extended (8 bit; decoded as the compression left the values, with a note saying so; 12-bit Extended refused) via `jpeg-decoder`; JPEG-LS, JPEG 2000 and others are a clear error naming the transfer syntax |
//! | pixels | Samples per Pixel 1, MONOCHROME1/2, Bits Allocated 8, 16 or 32, any Bits Stored with High Bit = Bits Stored - 1, signed or unsigned; one frame a file |
//!
//! **Series.** Files are grouped by Series Instance UID (0020,000E). [`list_dicom_series`] lists
//! the groups (description, modality, slices, dims), the default first: most slices, then the
//! lowest Series Number, then the UID. [`parse_dicom_series`] loads one by UID, or the default.
//!
//! **Geometry.** Slices are sorted by Image Position (Patient) (0020,0032) projected on the normal
//! of Image Orientation (Patient) (0020,0037) (row cosines x column cosines). No two slices may
//! share a position and every position must lie on the line through the first and the last
//! within 1 % of the smallest step (at least 0.001 mm). Voxel axis `i` runs along the row cosines
//! with the column spacing of Pixel Spacing (0028,0030), `j` along the column cosines; the origin
//! is the first slice's position. When every step along the normal is the smallest (within the
//! same tolerance) and the slices are not displaced in their plane, `k` runs along the step
//! between positions, the mean step apart (never Slice Thickness, which is only used for a single
//! slice). A step a whole number of times the smallest between regular ones is missing slices, an
//! error. Otherwise (steps of different sizes, or a gantry tilt displacing each slice in its
//! plane by more than 1 % of a pixel across the stack) the voxels are resampled onto a grid along
//! the normal at the smallest step (`dicom/regrid.rs`: linear between the two slices around each
//! voxel, bilinear within a tilted slice, the series' minimum where no slice covers it), with a
//! note saying so, so a sphere scanned with a tilt is a sphere in patient space. All of it goes
//! into [`voxcast_core::Orientation`].
//!
//! **Values.** Rescale Slope/Intercept (0028,1053/1052), when any slice has one other than 1/0,
//! give `f32` values `stored * slope + intercept` (Hounsfield units for CT, signed); otherwise the
//! crate's type policy applies (unsigned 8/16 bit kept, signed kept as unsigned when no voxel is
//! negative, else `f32`; 32 bit as `f32`). [`crate::Loaded::modality`] comes from Modality
//! (0008,0060): `CT`, `MR`, else other.
//!
//! **Bad sets** are refused whole, with [`FormatError::Dicom`] naming the file (or the two files
//! that clash) and the attribute; where files disagree, the file named is the first, in order of
//! file name, that differs from the first file by name (which the message names as the
//! reference): a series mixing sizes, bit depths or orientations; missing slices (a gap a
//! whole number of steps); duplicate positions; a required attribute missing (Rows, Columns, Bits
//! Allocated, Pixel Representation, Samples per Pixel, Photometric Interpretation, Series
//! Instance UID, and Image Position/Orientation when there is more than one slice); a DICOM file
//! without Pixel Data inside the image series; a Pixel Data length that does not match the
//! header; a DICOM file (one with `DICM`) that cannot be read at all, whichever series it is in. As in 3D Slicer's
//! DICOM import, files that are not DICOM at all (no `DICM`, no data set at byte 0: a
//! `README`, a `.DS_Store`, or bytes that start like a bare data set but do not walk as one) are
//! skipped, and a note names them; `DICOMDIR` and other non-image
//! objects in series of their own are listed but never chosen by default over an image series.

mod archive;
mod body;
mod element;
mod header;
mod jpeg_ls;
mod mosaic;
mod pixels;
mod regrid;
mod rle;
mod series;
mod syntax;

pub use archive::{MAX_ZIP_ENTRIES, unzip_files};
pub use series::{DicomListing, DicomSeries};

use crate::{FormatError, Limits, Loaded};

/// Whether `bytes` look like a DICOM file (Part 10 preamble, or a bare data set).
#[must_use]
pub fn is_dicom(bytes: &[u8]) -> bool {
    matches!(element::preamble(bytes), Ok(Some(_)))
}

/// The series of a set of `(name, bytes)` files (see the module docs), within [`Limits`]
/// (deflated data sets inflate at most `max_bytes`).
pub fn list_dicom_series<S: AsRef<str>, B: AsRef<[u8]>>(
    files: &[(S, B)],
    limits: &Limits,
) -> Result<DicomListing, FormatError> {
    series::list(files, limits)
}

/// Loads the series `uid` (Series Instance UID), or the default series when `None`, from a set
/// of `(name, bytes)` files, with [`Limits::default`].
pub fn parse_dicom_series<S: AsRef<str>, B: AsRef<[u8]>>(
    files: &[(S, B)],
    uid: Option<&str>,
) -> Result<Loaded, FormatError> {
    series::load(files, uid, &Limits::default())
}

/// [`parse_dicom_series`] within the caller's [`Limits`], checked before the volume is allocated.
pub fn parse_dicom_series_with<S: AsRef<str>, B: AsRef<[u8]>>(
    files: &[(S, B)],
    uid: Option<&str>,
    limits: &Limits,
) -> Result<Loaded, FormatError> {
    series::load(files, uid, limits)
}
