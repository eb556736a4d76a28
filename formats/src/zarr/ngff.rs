//! OME-NGFF (OME-Zarr) `multiscales` metadata: the axes (their types, units and, as the
//! anatomical-orientation proposal writes it, their patient directions), the pyramid's levels
//! and each level's scale and translation.

use serde_json::Value;

use crate::error::shown;
use crate::{Format, FormatError};

const F: Format = Format::Zarr;

/// What an axis holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum AxisKind {
    Space,
    Time,
    Channel,
    /// Any other type, or none stated.
    Other,
}

/// One axis of the image.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Axis {
    pub name: String,
    pub kind: AxisKind,
    /// Millimetres per unit of this axis, `None` when the unit is unstated or unknown.
    pub mm_per_unit: Option<f64>,
    pub unit: Option<String>,
    /// The LPS patient direction the axis increases towards, when the axis states one.
    pub anatomical: Option<[f64; 3]>,
}

/// A coordinate transformation (`identity` is dropped when parsed).
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Transform {
    Scale(Vec<f64>),
    Translation(Vec<f64>),
}

/// One level of the pyramid.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Dataset {
    pub path: String,
    pub transforms: Vec<Transform>,
}

/// The first image of a `multiscales` list.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Multiscale {
    pub version: Option<String>,
    pub name: Option<String>,
    /// `None` before NGFF 0.4 wrote axes as objects (0.1, 0.2: none; 0.3: names only).
    pub axes: Option<Vec<Axis>>,
    pub datasets: Vec<Dataset>,
    /// Applied after each dataset's own.
    pub global: Vec<Transform>,
    /// How many images the list holds (only the first is read).
    pub images: usize,
}

fn bad(field: &str, message: impl Into<String>) -> FormatError {
    FormatError::field(F, 0, format!("multiscales: {field}"), message)
}

/// Parses the `multiscales` list `v` (the value of the attribute).
pub(crate) fn parse(v: &Value, version_outside: Option<&str>) -> Result<Multiscale, FormatError> {
    let list = v.as_array().ok_or_else(|| bad("", "must be a list"))?;
    let first = list.first().ok_or_else(|| bad("", "is empty: the group holds no image"))?;
    let version = first.get("version").and_then(Value::as_str).or(version_outside).map(str::to_owned);
    let name = first.get("name").and_then(Value::as_str).map(str::to_owned);
    let axes = match first.get("axes") {
        None | Some(Value::Null) => None,
        Some(Value::Array(a)) => Some(a.iter().enumerate().map(|(i, x)| axis(i, x)).collect::<Result<Vec<_>, _>>()?),
        Some(other) => return Err(bad("axes", format!("{other} is not a list"))),
    };
    let datasets = first.get("datasets").and_then(Value::as_array).ok_or_else(|| bad("datasets", "must be a list"))?;
    if datasets.is_empty() {
        return Err(bad("datasets", "is empty: the image has no level"));
    }
    let datasets = datasets
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let path =
                d.get("path").and_then(Value::as_str).ok_or_else(|| bad(&format!("datasets[{i}]"), "has no `path`"))?;
            let transforms =
                transforms(&format!("datasets[{i}].coordinateTransformations"), d.get("coordinateTransformations"))?;
            Ok(Dataset { path: path.to_owned(), transforms })
        })
        .collect::<Result<Vec<_>, FormatError>>()?;
    let global = transforms("coordinateTransformations", first.get("coordinateTransformations"))?;
    Ok(Multiscale { version, name, axes, datasets, global, images: list.len() })
}

fn axis(i: usize, v: &Value) -> Result<Axis, FormatError> {
    // NGFF 0.3 wrote names only.
    if let Some(name) = v.as_str() {
        let kind = match name {
            "x" | "y" | "z" => AxisKind::Space,
            "t" => AxisKind::Time,
            "c" => AxisKind::Channel,
            _ => AxisKind::Other,
        };
        return Ok(Axis { name: name.to_owned(), kind, mm_per_unit: None, unit: None, anatomical: None });
    }
    let name = v.get("name").and_then(Value::as_str).ok_or_else(|| bad(&format!("axes[{i}]"), "has no `name`"))?;
    let kind = match v.get("type").and_then(Value::as_str) {
        Some("space") => AxisKind::Space,
        Some("time") => AxisKind::Time,
        Some("channel") => AxisKind::Channel,
        // No type: x, y, z by name, as readers do.
        None if matches!(name, "x" | "y" | "z") => AxisKind::Space,
        _ => AxisKind::Other,
    };
    let unit = v.get("unit").and_then(Value::as_str).map(str::to_owned);
    let mm_per_unit = unit.as_deref().and_then(mm_per);
    let anatomical = v.get("orientation").and_then(|o| {
        let value = o.get("value").and_then(Value::as_str).or_else(|| o.as_str())?;
        direction(value)
    });
    Ok(Axis { name: name.to_owned(), kind, mm_per_unit, unit, anatomical })
}

/// Millimetres in one of the UDUNITS-2 length units NGFF names.
fn mm_per(unit: &str) -> Option<f64> {
    Some(match unit {
        "angstrom" => 1e-7,
        "nanometer" => 1e-6,
        "micrometer" | "micron" => 1e-3,
        "millimeter" => 1.0,
        "centimeter" => 10.0,
        "decimeter" => 100.0,
        "meter" => 1e3,
        "inch" => 25.4,
        "foot" => 304.8,
        _ => return None,
    })
}

/// An anatomical orientation value (`left-to-right`, ...) as the LPS direction the axis increases
/// towards.
fn direction(value: &str) -> Option<[f64; 3]> {
    Some(match value {
        "right-to-left" => [1.0, 0.0, 0.0],
        "left-to-right" => [-1.0, 0.0, 0.0],
        "anterior-to-posterior" => [0.0, 1.0, 0.0],
        "posterior-to-anterior" => [0.0, -1.0, 0.0],
        "inferior-to-superior" => [0.0, 0.0, 1.0],
        "superior-to-inferior" => [0.0, 0.0, -1.0],
        _ => return None,
    })
}

/// The anatomical orientation value of the LPS axis direction `d` (a signed unit axis), for the
/// writer.
pub(crate) fn value_of(d: [f32; 3]) -> Option<&'static str> {
    let [x, y, z] = d;
    Some(match (x.round() as i32, y.round() as i32, z.round() as i32) {
        (1, 0, 0) => "right-to-left",
        (-1, 0, 0) => "left-to-right",
        (0, 1, 0) => "anterior-to-posterior",
        (0, -1, 0) => "posterior-to-anterior",
        (0, 0, 1) => "inferior-to-superior",
        (0, 0, -1) => "superior-to-inferior",
        _ => return None,
    })
}

fn transforms(field: &str, v: Option<&Value>) -> Result<Vec<Transform>, FormatError> {
    let Some(v) = v else {
        return Ok(Vec::new());
    };
    let list = v.as_array().ok_or_else(|| bad(field, "must be a list"))?;
    let mut out = Vec::new();
    for t in list {
        let kind = t.get("type").and_then(Value::as_str).ok_or_else(|| bad(field, "a transformation has no `type`"))?;
        let numbers = |key: &str| -> Result<Vec<f64>, FormatError> {
            if t.get("path").is_some() {
                return Err(FormatError::unsupported(
                    F,
                    "NGFF transformation",
                    format!("{kind} stored in a file (`path`)"),
                ));
            }
            let a = t
                .get(key)
                .and_then(Value::as_array)
                .ok_or_else(|| bad(field, format!("`{kind}` has no `{key}` list")))?;
            a.iter()
                .map(|x| {
                    x.as_f64()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| bad(field, format!("`{kind}`: {x} is not a finite number")))
                })
                .collect()
        };
        match kind {
            "identity" => {}
            "scale" => out.push(Transform::Scale(numbers("scale")?)),
            "translation" => out.push(Transform::Translation(numbers("translation")?)),
            other => return Err(FormatError::unsupported(F, "NGFF transformation", format!("`{}`", shown(other)))),
        }
    }
    Ok(out)
}

/// Where index `(0, ..)` of a level lies and how far one step of each axis goes, in the axes'
/// units: the level's transformations, then the image's.
pub(crate) fn scale_and_translation(
    dataset: &Dataset,
    global: &[Transform],
    rank: usize,
) -> Result<(Vec<f64>, Vec<f64>), FormatError> {
    let mut scale = vec![1.0; rank];
    let mut shift = vec![0.0; rank];
    for t in dataset.transforms.iter().chain(global) {
        match t {
            Transform::Scale(s) => {
                if s.len() != rank {
                    return Err(bad(
                        "coordinateTransformations",
                        format!("a scale of {} values for {rank} axes", s.len()),
                    ));
                }
                for ((a, b), &k) in scale.iter_mut().zip(shift.iter_mut()).zip(s) {
                    *a *= k;
                    *b *= k;
                }
            }
            Transform::Translation(t) => {
                if t.len() != rank {
                    return Err(bad(
                        "coordinateTransformations",
                        format!("a translation of {} values for {rank} axes", t.len()),
                    ));
                }
                for (b, &k) in shift.iter_mut().zip(t) {
                    *b += k;
                }
            }
        }
    }
    Ok((scale, shift))
}
