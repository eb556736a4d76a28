//! vtk.js `HttpDataSetReader` image layout: an `index.json` describing a `vtkImageData`, with
//! each array's raw bytes in a separate (usually gzipped) file.

use serde::Deserialize;

use crate::compress::{self, is_gzip};
use crate::convert::{self, Endian, ScalarType};
use crate::error::widen;
use crate::geometry;
use crate::limits::{Declared, Limits};
use crate::resolve::{Resolve, fetch};
use crate::{Format, FormatError, Loaded};

const F: Format = Format::VtkJs;

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct Index {
    vtk_class: Option<String>,
    extent: Vec<i64>,
    spacing: Option<Vec<f64>>,
    origin: Option<Vec<f64>>,
    direction: Option<Vec<f64>>,
    point_data: Option<Attributes>,
    metadata: Option<Metadata>,
}

#[derive(Deserialize)]
struct Attributes {
    #[serde(default)]
    arrays: Vec<ArrayEntry>,
}

#[derive(Deserialize)]
struct ArrayEntry {
    data: DataArray,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct DataArray {
    #[serde(default = "one")]
    number_of_components: u64,
    name: Option<String>,
    data_type: String,
    #[serde(rename = "ref")]
    reference: Option<Ref>,
    size: u64,
}

fn one() -> u64 {
    1
}

#[derive(Deserialize)]
struct Ref {
    id: String,
    basepath: Option<String>,
    encode: Option<String>,
    registration: Option<String>,
}

#[derive(Deserialize)]
struct Metadata {
    name: Option<String>,
}

/// Parses a vtk.js `index.json`; the scalar array file is requested from `resolve` by its path
/// relative to the folder holding `index.json`.
///
/// # Accepted
/// - `vtkClass: "vtkImageData"` (when present), `extent: [x0, x1, y0, y1, z0, z1]`, `spacing`
///   (default 1 with a note), `origin` and `direction` (9 values, column-major as
///   vtk.js keeps them: each three the direction of one voxel axis; taken as LPS), `metadata.name` (the volume name).
/// - `pointData.arrays[]`: the array registered with `setScalars`, else the first one; with
///   `numberOfComponents: 1`, `dataType` one of `Int8Array`, `Uint8Array`,
///   `Uint8ClampedArray`, `Int16Array`, `Uint16Array`, `Int32Array`, `Uint32Array`,
///   `BigInt64Array`, `BigUint64Array`, `Float32Array`, `Float64Array`, and
///   `ref: { id, basepath, encode: "LittleEndian" | "BigEndian" }`.
/// - The array file is requested from the [`Resolve`] as `<basepath>/<id>.gz`, then as
///   `<basepath>/<id>`; it may be gzipped (told by its name or magic) or raw.
///
/// # Rejected
/// Other `vtkClass` values, malformed JSON, a missing scalar array, inline `values` (no `ref`),
/// multiple components, a `size` differing from the extent, truncated or over-long array data,
/// dims past the limits, a spacing outside [`crate::MIN_SPACING`]..=[`crate::MAX_SPACING`], and
/// non-finite float voxels.
pub fn parse_vtkjs(index_json: &[u8], resolve: impl Resolve) -> Result<Loaded, FormatError> {
    parse(index_json, resolve, &Limits::default())
}

/// [`parse_vtkjs`] within `limits`.
pub(crate) fn parse(index_json: &[u8], mut resolve: impl Resolve, limits: &Limits) -> Result<Loaded, FormatError> {
    let index: Index =
        serde_json::from_slice(index_json).map_err(|e| FormatError::field(F, e.line(), "index.json", e.to_string()))?;
    if let Some(c) = &index.vtk_class {
        if c != "vtkImageData" {
            return Err(FormatError::unsupported(F, "vtkClass", c.clone()));
        }
    }
    let &[x0, x1, y0, y1, z0, z1] = index.extent.as_slice() else {
        return Err(FormatError::field(F, 0, "extent", format!("{} values, expected 6", index.extent.len())));
    };
    let mut d = [0u64; 3];
    for (axis, (slot, (lo, hi))) in d.iter_mut().zip([(x0, x1), (y0, y1), (z0, z1)]).enumerate() {
        *slot = hi
            .checked_sub(lo)
            .and_then(|n| n.checked_add(1))
            .and_then(|n| u64::try_from(n).ok())
            .filter(|&n| n > 0)
            .ok_or_else(|| FormatError::field(F, 0, "extent", format!("axis {axis}: [{lo}, {hi}] is empty")))?;
    }
    let count = limits.voxels(F, &d)?;
    let mut notes = Vec::new();
    let spacing = match index.spacing.as_deref() {
        Some(&[x, y, z]) => geometry::spacing(F, "spacing", 0, [Some(x), Some(y), Some(z)], &mut notes)?,
        Some(s) => {
            return Err(FormatError::field(F, 0, "spacing", format!("{} values, expected 3", s.len())));
        }
        None => geometry::spacing(F, "spacing", 0, [None; 3], &mut notes)?,
    };
    let columns = match &index.direction {
        Some(m) => {
            let &[a, b, c, d, e, g, h, i, j] = m.as_slice() else {
                return Err(FormatError::field(F, 0, "direction", format!("{} values, expected 9", m.len())));
            };
            // vtk.js keeps the matrix column-major: each three are one voxel axis's direction.
            Some([[a, b, c], [d, e, g], [h, i, j]])
        }
        None => None,
    };
    let origin = index.origin.as_deref().map(|o| geometry::three(F, "origin", 0, o)).transpose()?;
    let orientation = match (columns, origin) {
        (None, None) => None,
        (columns, origin) => {
            let field = if columns.is_some() { "`direction` and `origin`" } else { "`origin`" };
            let columns = columns.unwrap_or([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
            let origin = origin.unwrap_or([0.0; 3]);
            Some(geometry::orientation(F, field, 0, geometry::Frame::LPS, columns, origin, &mut notes)?)
        }
    };

    let arrays = index.point_data.map(|p| p.arrays).unwrap_or_default();
    let pick = arrays
        .iter()
        .position(|a| a.data.reference.as_ref().and_then(|r| r.registration.as_deref()) == Some("setScalars"))
        .unwrap_or(0);
    let array =
        arrays.get(pick).map(|a| &a.data).ok_or(FormatError::MissingField { format: F, field: "pointData.arrays" })?;
    if arrays.len() > 1 {
        notes.push(format!("{} point arrays: read `{}`", arrays.len(), array.name.as_deref().unwrap_or("?")));
    }
    if array.number_of_components != 1 {
        return Err(FormatError::unsupported(F, "numberOfComponents", array.number_of_components.to_string()));
    }
    let ty = data_type(&array.data_type)?;
    if array.size != widen(count) {
        return Err(FormatError::inconsistent(
            F,
            format!("array size {} differs from the extent's {d:?} = {count} voxels", array.size),
        ));
    }
    let r = array
        .reference
        .as_ref()
        .ok_or_else(|| FormatError::unsupported(F, "array storage", "inline values (no `ref`)"))?;
    let endian = match r.encode.as_deref() {
        None | Some("LittleEndian") => Endian::Little,
        Some("BigEndian") => Endian::Big,
        Some(other) => return Err(FormatError::unsupported(F, "encode", other.to_owned())),
    };
    let base = match r.basepath.as_deref() {
        Some(b) if !b.is_empty() => format!("{b}/{}", r.id),
        _ => r.id.clone(),
    };
    let Declared { bytes: total, .. } = limits.declare(F, &d, ty)?;
    let gz_name = format!("{base}.gz");
    let (file, named_gz) = match fetch(&mut resolve, F, &gz_name) {
        Ok(b) => (b, true),
        Err(FormatError::Resolve { source: first, .. }) => match fetch(&mut resolve, F, &base) {
            Ok(b) => (b, false),
            Err(FormatError::Resolve { name, source, .. }) => {
                let source = format!("{source} (and `{gz_name}`: {first})").into();
                return Err(FormatError::Resolve { format: F, name, source });
            }
            Err(e) => return Err(e),
        },
        Err(e) => return Err(e),
    };
    let what = format!("array `{}`", if named_gz { &gz_name } else { &base });
    let gzipped = named_gz || (is_gzip(&file) && file.len() != total);
    let owned;
    let data: &[u8] = if gzipped {
        owned = compress::gunzip_exact(F, &file, 0, total, &what, &mut notes, &limits.inflation)?;
        &owned
    } else {
        match file.len().cmp(&total) {
            std::cmp::Ordering::Less => {
                return Err(FormatError::truncated(F, what, total, file.len()));
            }
            std::cmp::Ordering::Greater => {
                return Err(FormatError::inconsistent(
                    F,
                    format!("{what} has {} bytes, the header implies {total}", file.len()),
                ));
            }
            std::cmp::Ordering::Equal => &file,
        }
    };
    let voxels = convert::decode(F, data, ty, endian, count, &mut notes)?;
    let volume = convert::make_volume(F, d.map(|x| usize::try_from(x).unwrap_or(usize::MAX)), spacing, voxels)?;
    let volume = match orientation {
        Some(o) => volume.with_orientation(o),
        None => volume,
    };
    let name = index.metadata.and_then(|m| m.name).unwrap_or_default();
    Ok(Loaded { volume, name, format: F, source_type: ty, notes, modality: None, frames: 1 })
}

fn data_type(name: &str) -> Result<ScalarType, FormatError> {
    Ok(match name {
        "Int8Array" => ScalarType::I8,
        "Uint8Array" | "Uint8ClampedArray" => ScalarType::U8,
        "Int16Array" => ScalarType::I16,
        "Uint16Array" => ScalarType::U16,
        "Int32Array" => ScalarType::I32,
        "Uint32Array" => ScalarType::U32,
        "BigInt64Array" => ScalarType::I64,
        "BigUint64Array" => ScalarType::U64,
        "Float32Array" => ScalarType::F32,
        "Float64Array" => ScalarType::F64,
        other => return Err(FormatError::unsupported(F, "dataType", other.to_owned())),
    })
}
