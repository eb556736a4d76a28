//! Choosing the parser: magic bytes first, then the file name's extension.

use crate::compress::{self, is_gzip};
use crate::limits::Limits;
use crate::resolve::Resolve;
use crate::{Format, FormatError, Loaded, RawSpec, metaimage, nifti, npy, nrrd, parse_raw_with, vtk_legacy, vtkjs};

/// MetaImage header keys that may start a file.
const META_KEYS: &[&str] = &[
    "objecttype",
    "ndims",
    "dimsize",
    "elementtype",
    "objectsubtype",
    "comment",
    "transformtype",
    "binarydata",
    "binarydatabyteordermsb",
    "elementbyteordermsb",
    "compresseddata",
    "elementspacing",
];

/// Tells the format of `bytes`, named `name` (a file name or path; only its last component is
/// used), or `None`.
///
/// Magic bytes win over the extension: `NRRD000`, `# vtk DataFile`, NIfTI-1 `n+1\0`/`ni1\0` at
/// offset 344, `\x93NUMPY`, zip `PK\x03\x04` (a zipped Zarr store when it holds Zarr metadata, else `.npz`), a first line `Key = Value` with a MetaImage key
/// (`ObjectType`, `NDims`, …), and a JSON object for vtk.js. Gzip (`1f 8b`) is NIfTI when the
/// name ends in `.nii.gz` or the inflated header carries the NIfTI magic, raw when the name ends
/// in `.raw.gz`. Otherwise the extension decides: `.nrrd`/`.nhdr`, `.nii`, `.mha`/`.mhd`,
/// `.vtk`, `.json`, `.raw`, `.npy`, `.npz`, `.dcm`; `DICM` at byte 128 is DICOM (one file: a one-slice series).
#[must_use]
pub fn detect_format(name: &str, bytes: &[u8]) -> Option<Format> {
    let base = base_name(name).to_ascii_lowercase();
    if let Some(f) = by_magic(&base, bytes) {
        return Some(f);
    }
    by_extension(&base)
}

fn by_magic(base: &str, bytes: &[u8]) -> Option<Format> {
    if bytes.starts_with(b"NRRD000") {
        return Some(Format::Nrrd);
    }
    if bytes.starts_with(b"# vtk DataFile") {
        return Some(Format::VtkLegacy);
    }
    if matches!(bytes.get(344..348), Some(b"n+1\0" | b"ni1\0")) {
        return Some(Format::Nifti);
    }
    if bytes.get(128..132) == Some(b"DICM") {
        return Some(Format::Dicom);
    }
    if bytes.starts_with(b"\x93NUMPY") {
        return Some(Format::Npy);
    }
    if bytes.starts_with(b"PK\x03\x04") || bytes.starts_with(b"PK\x05\x06") {
        if crate::zarr::is_zarr_zip(bytes) {
            return Some(Format::Zarr);
        }
        return Some(Format::Npz);
    }
    if is_gzip(bytes) {
        if base.ends_with(".nii.gz") || gzip_is_nifti(bytes) {
            return Some(Format::Nifti);
        }
        if base.ends_with(".raw.gz") || base.ends_with(".raw") {
            return Some(Format::Raw);
        }
        return None;
    }
    let text = bytes.get(..256).unwrap_or(bytes);
    let first = text.split(|&b| b == b'\n').next().unwrap_or_default();
    if let Some((key, _)) = std::str::from_utf8(first).ok().and_then(|l| l.split_once('=')) {
        if META_KEYS.contains(&key.trim().to_ascii_lowercase().as_str()) {
            return Some(Format::MetaImage);
        }
    }
    if text.trim_ascii_start().starts_with(b"{") {
        return Some(Format::VtkJs);
    }
    None
}

/// Inflates just the 348-byte header and looks for the NIfTI-1 magic.
fn gzip_is_nifti(bytes: &[u8]) -> bool {
    // A peek of 348 bytes, on a budget of its own: detection takes no limits.
    let peek = crate::Inflation::new(348, "nothing: detection inflates only a NIfTI header");
    compress::gzip(Format::Nifti, bytes, &peek)
        .read_exact_vec(348, "header")
        .is_ok_and(|h| matches!(h.get(344..348), Some(b"n+1\0" | b"ni1\0")))
}

fn by_extension(base: &str) -> Option<Format> {
    let ext = base.strip_suffix(".gz").unwrap_or(base).rsplit_once('.')?.1;
    Some(match ext {
        "nrrd" | "nhdr" => Format::Nrrd,
        "nii" => Format::Nifti,
        "mha" | "mhd" => Format::MetaImage,
        "vtk" => Format::VtkLegacy,
        "json" => Format::VtkJs,
        "raw" => Format::Raw,
        "npy" => Format::Npy,
        "npz" => Format::Npz,
        "ozx" => Format::Zarr,
        "dcm" => Format::Dicom,
        _ => return None,
    })
}

/// Detects the format of `bytes` (see [`detect_format`]) and parses it.
///
/// `resolve` supplies data files named by detached headers, relative to the folder of `name`.
/// The returned name is `name`'s last component without its extensions (`CThead.nhdr` gives
/// `CThead`, `chris_t1.nii.gz` gives `chris_t1`); for a vtk.js `index.json` it is the folder
/// name when `name` has one (`ct-headsq-vtkjs/index.json` gives `ct-headsq-vtkjs`). A title
/// stored in the file is added as a note. When the content contradicts the extension, the
/// content wins and a note says so.
///
/// Raw files must carry their layout in the name (see [`RawSpec::from_file_name`]); otherwise
/// the caller must supply it ([`crate::parse_raw`] with a [`RawSpec`]). Uses [`Limits::default`].
pub fn detect_and_parse(name: &str, bytes: &[u8], resolve: impl Resolve) -> Result<Loaded, FormatError> {
    detect_and_parse_with(name, bytes, resolve, &Limits::default())
}

/// [`detect_and_parse`] within the caller's [`Limits`] (for a server: its volume budget), checked
/// against the header's declared sizes before anything is allocated or inflated.
pub fn detect_and_parse_with(
    name: &str,
    bytes: &[u8],
    resolve: impl Resolve,
    limits: &Limits,
) -> Result<Loaded, FormatError> {
    detect_and_parse_frame(name, bytes, resolve, limits, 0)
}

/// [`detect_and_parse_with`] reading the volume `frame` (0-based) of a 4-D NIfTI file (an fMRI
/// or diffusion series; [`Loaded::frames`] says how many it holds). Every other format holds
/// one volume: a `frame` past 0 is refused for it, naming the format.
pub fn detect_and_parse_frame(
    name: &str,
    bytes: &[u8],
    resolve: impl Resolve,
    limits: &Limits,
    frame: usize,
) -> Result<Loaded, FormatError> {
    let base = base_name(name);
    let lower = base.to_ascii_lowercase();
    let format = detect_format(name, bytes).ok_or_else(|| FormatError::UnknownFormat {
        name: name.to_owned(),
        detail: if is_gzip(bytes) {
            "gzip-compressed, but neither NIfTI (`.nii.gz`) nor raw (`.raw.gz`)".into()
        } else {
            "no known magic bytes and no known extension".into()
        },
    })?;
    if frame > 0 && format != Format::Nifti {
        return Err(FormatError::field(
            format,
            0,
            "frame",
            format!("frame {frame} asked for; only 4-D NIfTI files hold several volumes, and this is a {format} file"),
        ));
    }
    let mut loaded = match format {
        Format::Nrrd => nrrd::parse(bytes, resolve, limits)?,
        Format::Nifti => nifti::parse_frame(bytes, limits, frame)?,
        Format::MetaImage => metaimage::parse(bytes, resolve, limits)?,
        Format::VtkLegacy => vtk_legacy::parse(bytes, limits)?,
        Format::VtkJs => vtkjs::parse(bytes, resolve, limits)?,
        Format::Npy => npy::parse(bytes, limits)?,
        Format::Npz => npy::parse_archive(bytes, limits)?,
        // A zipped store: the finest level that fits the limits.
        Format::Zarr => {
            let mut store = crate::ZipStore::new(bytes, limits)?;
            crate::parse_zarr(&mut store, crate::ZarrOptions::default(), limits)?
        }
        // One file: a series of one slice (a folder or a set of files goes to `parse_dicom_series`).
        Format::Dicom => crate::parse_dicom_series_with(&[(name, bytes)], None, limits)?,
        // Not told by `detect_format`: the server's download form is decoded by `vxcv::decode`
        // where it is expected, not taken for an uploaded or dropped file.
        Format::Vxcv => crate::vxcv::loaded(bytes, limits)?,
        Format::Raw => {
            let spec = RawSpec::from_file_name(base).ok_or_else(|| FormatError::UnknownFormat {
                name: name.to_owned(),
                detail: "raw data needs its layout: dims and voxel type (and byte order for multi-byte types); \
                         none were given, and the file name does not carry them \
                         (as in `head_256x256x113_uint16_be.raw`)"
                    .into(),
            })?;
            parse_raw_with(bytes, &spec, limits)?
        }
    };
    if let Some(ext_format) = by_extension(&lower) {
        if ext_format != format {
            loaded.notes.push(format!("the extension says {ext_format} but the content is {format}"));
        }
    }
    let stem = match name.rsplit(['/', '\\']).nth(1) {
        Some(folder) if format == Format::VtkJs && lower == "index.json" && !folder.is_empty() => folder,
        _ => stem(base),
    };
    if !loaded.name.is_empty() && loaded.name != stem {
        loaded.notes.push(format!("title in file: {}", loaded.name));
    }
    loaded.name = stem.to_owned();
    Ok(loaded)
}

fn base_name(name: &str) -> &str {
    name.rsplit(['/', '\\']).next().unwrap_or(name)
}

/// The file name without `.gz` and one further extension.
fn stem(base: &str) -> &str {
    let b = if base.to_ascii_lowercase().ends_with(".gz") {
        base.char_indices().nth_back(2).and_then(|(i, _)| base.get(..i)).unwrap_or(base)
    } else {
        base
    };
    b.rsplit_once('.').map_or(b, |(s, _)| s)
}
