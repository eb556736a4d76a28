//! A transfer function in a request body (`transfer_function`): its JSON, every key checked,
//! then validated by the core, each refusal naming its JSON path.

use crate::RequestError;
use crate::fields::Raw;
use serde_json::Value;
use voxcast_core::{TransferError, TransferFunction};

/// A transfer function from JSON: `{"colour": [{"x", "rgb"}], "opacity": [{"x", "alpha"}],
/// "gradient_opacity"?}`, validated by the core.
pub(crate) fn parse_transfer(raw: Raw) -> Result<TransferFunction, RequestError> {
    let field = "transfer_function";
    let allowed = "{\"colour\": [{\"x\": 0..1, \"rgb\": [r, g, b]}...], \"opacity\": [{\"x\": 0..1, \"alpha\": 0..1}...], \
                   \"gradient_opacity\": null | number > 0}; x sorted, at most 256 points each";
    let value = match raw {
        Raw::Json(v) => v,
        Raw::Text(s) => crate::json::parse_strict(s.as_bytes())
            .map_err(|e| RequestError::invalid(field, format!("transfer_function is not JSON: {e}"), allowed))?,
    };
    check_transfer_keys(&value)?;
    let tf: TransferFunction = serde_json::from_value(value)
        .map_err(|e| RequestError::invalid(field, format!("malformed transfer_function: {e}"), allowed))?;
    tf.validate().map_err(|e| {
        let path = match &e {
            TransferError::Empty { list } | TransferError::TooMany { list, .. } => format!("{field}.{list}"),
            TransferError::OutOfRange { list, index, field: f, .. } => format!("{field}.{list}[{index}].{f}"),
            TransferError::Unsorted { list, index, .. } => format!("{field}.{list}[{index}].x"),
            TransferError::GradientReference(_) => format!("{field}.gradient_opacity"),
            _ => field.to_owned(),
        };
        RequestError { code: "invalid_transfer_function", ..RequestError::invalid(path, e.to_string(), allowed) }
    })?;
    Ok(tf)
}

/// Names a transfer function's JSON may use, by level; anything else is refused like an unknown
/// query parameter (`transfer_function.colour[0].rbg`).
fn check_transfer_keys(value: &Value) -> Result<(), RequestError> {
    const TOP: [&str; 3] = ["colour", "opacity", "gradient_opacity"];
    const COLOUR: [&str; 2] = ["x", "rgb"];
    const OPACITY: [&str; 2] = ["x", "alpha"];
    let unknown = |path: String, known: &[&str]| RequestError {
        code: "unknown_parameter",
        ..RequestError::invalid(path.clone(), format!("unknown field `{path}`"), known.join(", "))
    };
    let Value::Object(top) = value else { return Ok(()) };
    for (k, v) in top {
        if !TOP.contains(&k.as_str()) {
            return Err(unknown(format!("transfer_function.{k}"), &TOP));
        }
        let known: &[&str] = match k.as_str() {
            "colour" => &COLOUR,
            "opacity" => &OPACITY,
            _ => continue,
        };
        let Value::Array(points) = v else { continue };
        for (i, p) in points.iter().enumerate() {
            if let Value::Object(point) = p {
                if let Some(bad) = point.keys().find(|n| !known.contains(&n.as_str())) {
                    return Err(unknown(format!("transfer_function.{k}[{i}].{bad}"), known));
                }
            }
        }
    }
    Ok(())
}
