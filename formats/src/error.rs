//! The one error type of this crate.

use std::fmt;

use voxcast_core::VolumeError;

/// The error a resolver may return; any `Into<BoxError>` (such as `std::io::Error`, `String` or
/// `&str`) converts.
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// The file formats this crate reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Format {
    /// NRRD, attached (`.nrrd`) or detached (`.nhdr`) header.
    Nrrd,
    /// NIfTI-1 single file (`.nii`, `.nii.gz`).
    Nifti,
    /// MetaImage, local (`.mha`) or detached (`.mhd`) data.
    MetaImage,
    /// Legacy VTK `STRUCTURED_POINTS` (`.vtk`).
    VtkLegacy,
    /// vtk.js `HttpDataSetReader` image layout (`index.json` + arrays).
    VtkJs,
    /// Headerless raw voxels described by a [`crate::RawSpec`].
    Raw,
    /// NumPy `.npy`.
    Npy,
    /// NumPy `.npz` (a zip of `.npy` files).
    Npz,
    /// A DICOM series (a set of Part 10 files, one slice each).
    Dicom,
    /// voxcast's own binary form (`VXCV`, [`crate::vxcv`]).
    Vxcv,
    /// A Zarr array or OME-Zarr image (a folder of chunks, or a zip of one).
    Zarr,
}

impl Format {
    /// A short human-readable name, e.g. `NRRD`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Nrrd => "NRRD",
            Self::Nifti => "NIfTI-1",
            Self::MetaImage => "MetaImage",
            Self::VtkLegacy => "legacy VTK",
            Self::VtkJs => "vtk.js",
            Self::Raw => "raw",
            Self::Npy => "NumPy .npy",
            Self::Npz => "NumPy .npz",
            Self::Dicom => "DICOM",
            Self::Vxcv => "VXCV",
            Self::Zarr => "Zarr",
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a volume file could not be read.
///
/// Every variant names the format, and where it helps the header line or field at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FormatError {
    /// The bytes do not start the way this format requires.
    #[error("not a {format} file: {detail}")]
    BadMagic { format: Format, detail: String },

    /// A header line or field could not be parsed or has an invalid value. `line` is 1-based;
    /// 0 means the field has no line (binary headers, JSON).
    #[error("{format} header{}: field `{field}`: {message}", line_suffix(.line))]
    BadField { format: Format, line: usize, field: String, message: String },

    /// A field the format requires is absent.
    #[error("{format} header: required field `{field}` is missing")]
    MissingField { format: Format, field: &'static str },

    /// The header is valid but describes something this crate does not read.
    #[error("{format}: unsupported {what}: {value}")]
    Unsupported { format: Format, what: &'static str, value: String },

    /// Fewer data bytes than the header implies.
    #[error("{format}: truncated {what}: expected {expected} bytes, got {got}")]
    Truncated { format: Format, what: String, expected: u64, got: u64 },

    /// The header contradicts itself or the data (e.g. `POINT_DATA` differs from the dims).
    #[error("{format}: inconsistent header: {detail}")]
    Inconsistent { format: Format, detail: String },

    /// The compressed stream is corrupt.
    #[error("{format}: {codec} decompression failed: {detail}")]
    Decompress { format: Format, codec: &'static str, detail: String },

    /// The compressed stream inflates to more than the header implies (a lying header or a
    /// decompression bomb); decompression was stopped at `limit` bytes.
    #[error("{format}: {codec} data inflates past the {limit} bytes the header implies")]
    DecompressedTooLarge { format: Format, codec: &'static str, limit: u64 },

    /// Inflating would take the parse past its inflation budget ([`crate::Inflation`]): the
    /// bytes every decompressing path of one parse produced together. `raise` says how.
    #[error(
        "{format}: inflating {what} ({codec}) needs {needed} more bytes, past this request's inflation budget of \
         {limit} bytes ({used} already inflated); raise it with {raise}"
    )]
    InflationBudget {
        format: Format,
        codec: &'static str,
        what: String,
        needed: u64,
        used: u64,
        limit: u64,
        raise: String,
    },

    /// The header declares more than the parse may hold: more voxels than
    /// [`crate::Limits::max_voxels`], more bytes than [`crate::Limits::max_bytes`] (the volume
    /// budget), or a product that overflows. Checked before anything is allocated or inflated.
    #[error("{format}: {what} need {}, over the {limit_name} of {limit} {unit}", needed_text(*.needed, .unit))]
    TooLarge {
        format: Format,
        /// The dims as declared (empty when the size is not a grid's).
        dims: Vec<u64>,
        /// What was measured, e.g. "dims [2048, 1024, 1024] of float".
        what: String,
        /// The size asked for; `None` when it overflows 64 bits.
        needed: Option<u64>,
        /// The limit it exceeds.
        limit: u64,
        /// `voxels` or `bytes`.
        unit: &'static str,
        /// `voxel limit` or `volume budget`.
        limit_name: &'static str,
    },

    /// A float voxel is NaN or infinite (also after conversion from `f64` or scaling).
    #[error("{format}: voxel {index} is {value}; float volumes must be finite")]
    NonFinite { format: Format, index: usize, value: f64 },

    /// A data file name in the header is absolute or escapes its folder.
    #[error("{format}: refusing data file `{name}`: {reason}")]
    UnsafePath { format: Format, name: String, reason: &'static str },

    /// The resolver could not provide a data file.
    #[error("{format}: cannot read data file `{name}`: {source}")]
    Resolve {
        format: Format,
        name: String,
        #[source]
        source: BoxError,
    },

    /// [`crate::detect_and_parse`] found no format for the file.
    #[error("cannot tell the format of `{name}`: {detail}")]
    UnknownFormat { name: String, detail: String },

    /// A DICOM file of a series is unreadable or does not fit the series: names the file (or
    /// the files, for a pair that clash) and the attribute, as `(gggg,eeee) Name`.
    #[error("DICOM file `{file}`: {tag}: {message}")]
    Dicom { file: String, tag: String, message: String },

    /// The parsed grid was rejected by [`voxcast_core::Volume::new`].
    #[error("{format}: invalid volume: {source}")]
    Volume {
        format: Format,
        #[source]
        source: VolumeError,
    },
}

/// `s` for an error message: at most 40 characters, control characters escaped (so a binary
/// line never shows as an empty name).
pub(crate) fn shown(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars().take(40) {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    if s.chars().nth(40).is_some() {
        out.push('…');
    }
    out
}

/// `usize` to `u64` (lossless on every target Rust supports here; saturates otherwise).
pub(crate) fn widen(n: usize) -> u64 {
    u64::try_from(n).unwrap_or(u64::MAX)
}

fn needed_text(needed: Option<u64>, unit: &str) -> String {
    match needed {
        Some(n) => format!("{n} {unit}"),
        None => format!("more than 2^64 {unit}"),
    }
}

fn line_suffix(line: &usize) -> String {
    if *line == 0 { String::new() } else { format!(" line {line}") }
}

impl FormatError {
    /// The format the error arose in, if any.
    #[must_use]
    pub fn format(&self) -> Option<Format> {
        match self {
            Self::BadMagic { format, .. }
            | Self::BadField { format, .. }
            | Self::MissingField { format, .. }
            | Self::Unsupported { format, .. }
            | Self::Truncated { format, .. }
            | Self::Inconsistent { format, .. }
            | Self::Decompress { format, .. }
            | Self::DecompressedTooLarge { format, .. }
            | Self::InflationBudget { format, .. }
            | Self::TooLarge { format, .. }
            | Self::NonFinite { format, .. }
            | Self::UnsafePath { format, .. }
            | Self::Resolve { format, .. }
            | Self::Volume { format, .. } => Some(*format),
            Self::Dicom { .. } => Some(Format::Dicom),
            Self::UnknownFormat { .. } => None,
        }
    }

    pub(crate) fn field(format: Format, line: usize, field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::BadField { format, line, field: field.into(), message: message.into() }
    }

    pub(crate) fn unsupported(format: Format, what: &'static str, value: impl Into<String>) -> Self {
        Self::Unsupported { format, what, value: value.into() }
    }

    pub(crate) fn inconsistent(format: Format, detail: impl Into<String>) -> Self {
        Self::Inconsistent { format, detail: detail.into() }
    }

    pub(crate) fn truncated(format: Format, what: impl Into<String>, expected: usize, got: usize) -> Self {
        Self::Truncated { format, what: what.into(), expected: widen(expected), got: widen(got) }
    }
}
