//! Volume file parsers, from bytes (no file system access), shared by the server and the browser.
//!
//! Each parser takes the file's bytes and returns a [`Loaded`]: a validated
//! [`voxcast_core::Volume`] plus notes on anything that was converted or dropped. Headers that
//! name separate data files (`.nhdr`, `.mhd`, vtk.js `index.json`) get them through a
//! [`Resolve`], which only ever sees names that passed [`safe_relative_path`].
//!
//! | format | function | variants |
//! |---|---|---|
//! | NRRD | [`parse_nrrd`] | attached `.nrrd` and detached `.nhdr` (single file, `LIST`, `%d` pattern); raw, gzip, ascii, hex |
//! | NIfTI-1 | [`parse_nifti`] | `.nii`, `.nii.gz` (by magic), either byte order, `scl_slope`/`scl_inter`, a 4-D file's volumes ([`detect_and_parse_frame`]) |
//! | MetaImage | [`parse_metaimage`] | `.mha` (`LOCAL`) and `.mhd` + data file; raw, zlib, ascii |
//! | legacy VTK | [`parse_vtk_legacy`] | `STRUCTURED_POINTS`, `BINARY` (big-endian) and `ASCII` |
//! | vtk.js | [`parse_vtkjs`] | `HttpDataSetReader` `index.json` + (gzipped) raw array |
//! | raw | [`parse_raw`] | headerless, described by a [`RawSpec`]; gzip by magic |
//! | NumPy | [`parse_npy`], [`parse_npz`] | `.npy` v1–v3, `.npz` (stored or deflated) |
//! | VXCV (voxcast's own) | [`vxcv::decode`], [`vxcv::encode`] | versions 1 and 2 (the server's download form) |
//! | Zarr, OME-Zarr | [`parse_zarr`] (a [`ZarrStore`]; a zip through [`ZipStore`]), [`write_ome_zarr`] | v2 and v3, NGFF 0.1–0.5 multiscales, sharding, blosc/zstd/gzip/zlib/lz4; see [`parse_zarr`] |
//! | DICOM series | [`parse_dicom_series`], [`list_dicom_series`] | a set of files, one slice each: native (implicit/explicit VR LE, explicit BE, deflated), RLE Lossless, JPEG Lossless; see [`dicom`](crate::parse_dicom_series) |
//!
//! [`detect_and_parse`] picks the parser by magic bytes, then by extension. Every size a header
//! states is checked (overflow, [`MAX_VOXELS`], the byte budget of [`Limits`], data length) before
//! anything is allocated or inflated, and decompression is bounded by what the header implies
//! (see [`compress`]); everything inflated in one parse, over all its files and streams, counts
//! against one [`Inflation`] budget. [`detect_and_parse_with`] and [`parse_raw_with`] take the
//! caller's [`Limits`] (a server's volume and inflation budgets); the other functions use
//! [`Limits::default`].
//!
//! The library code denies `unwrap`, `expect`, `panic!`, indexing and slicing that may panic,
//! string slicing, and integer arithmetic that may overflow (clippy's `unwrap_used`,
//! `expect_used`, `panic`, `indexing_slicing`, `string_slice`, `arithmetic_side_effects`):
//! no input can make a parser panic; the tests may use them.
//!
//! ```
//! use voxcast_formats::{detect_and_parse, safe_relative_path};
//!
//! // A detached NRRD header and its data file, as a server would see them in one folder.
//! let header = b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nspacings: 1 1 2\n\
//!                encoding: raw\ndata file: head.raw\n";
//! let folder = |name: &str| -> Result<Vec<u8>, String> {
//!     let name = safe_relative_path(name)?; // a real server joins this to its folder
//!     if name == "head.raw" { Ok((0..8).collect()) } else { Err(format!("no {name}")) }
//! };
//! let loaded = detect_and_parse("scans/head.nhdr", header, folder)?;
//! assert_eq!(loaded.name, "head");
//! assert_eq!(loaded.volume.dims(), [2, 2, 2]);
//! assert_eq!(loaded.volume.spacing().to_array(), [1.0, 1.0, 2.0]);
//! assert_eq!(loaded.volume.value_range(), (0.0, 7.0));
//! # Ok::<(), voxcast_formats::FormatError>(())
//! ```
#![forbid(unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::string_slice,
        clippy::arithmetic_side_effects,
        clippy::unreachable
    )
)]

pub mod compress;
mod convert;
mod detect;
mod dicom;
mod error;
mod geometry;
mod inflation;
pub mod label_names;
mod limits;
mod lines;
mod metaimage;
mod nifti;
mod npy;
mod nrrd;
mod raw;
mod resolve;
mod vtk_legacy;
mod vtkjs;
pub mod vxcv;
mod zarr;

pub use convert::{Endian, MAX_VOXELS, ScalarType};
pub use detect::{detect_and_parse, detect_and_parse_frame, detect_and_parse_with, detect_format};
pub use dicom::{
    DicomListing, DicomSeries, MAX_ZIP_ENTRIES, is_dicom, list_dicom_series, parse_dicom_series,
    parse_dicom_series_with, unzip_files,
};
pub use error::{BoxError, Format, FormatError};
pub use geometry::{MAX_SPACING, MIN_SPACING};
pub use inflation::Inflation;
pub use limits::{DEFAULT_MAX_BYTES, Limits};
pub use metaimage::parse_metaimage;
pub use nifti::parse_nifti;
pub use npy::{parse_npy, parse_npz};
pub use nrrd::parse_nrrd;
pub use raw::{RawSpec, parse_raw, parse_raw_with};
pub use resolve::{NoDataFiles, Resolve, safe_relative_path};
pub use vtk_legacy::parse_vtk_legacy;
pub use vtkjs::parse_vtkjs;
pub use zarr::{
    ZarrChunkCache, ZarrLevel, ZarrOptions, ZarrPyramid, ZarrSink, ZarrStore, ZarrWriteOptions, ZarrWritten, ZipStore,
    parse_zarr, write_ome_zarr,
};

use voxcast_core::{Modality, Volume};

/// A parsed volume and what the parser had to say about it.
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct Loaded {
    /// The voxels, dims and spacing, and (once a reader keeps it) the orientation in LPS
    /// patient space ([`voxcast_core::Orientation`]).
    pub volume: Volume,
    /// A display name. The `parse_*` functions use the file's own title when it has one (NRRD
    /// `content`, VTK title line, NIfTI `descrip`, vtk.js `metadata.name`) and an empty string
    /// otherwise; [`detect_and_parse`] uses the file name without its extensions.
    pub name: String,
    /// The format that was read.
    pub format: Format,
    /// The element type as stored in the file, before the conversions of the type policy.
    pub source_type: ScalarType,
    /// Human-readable remarks: type conversions ("int16 voxels are all >= 0: stored as u16"),
    /// dropped information ("oblique orientation dropped…"), defaults that were assumed.
    pub notes: Vec<String>,
    /// The kind of scan the file states (DICOM Modality, a NIfTI label intent), `None` when it
    /// says nothing.
    pub modality: Option<Modality>,
    /// How many volumes the file holds: more than 1 for a 4-D NIfTI (fMRI, diffusion), of which
    /// `volume` is the one asked for; 1 for every other file.
    pub frames: usize,
}
