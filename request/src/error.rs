//! The one error of a request: a stable code, the field it is about, what was wrong and what the
//! field accepts. The server answers it as a 400 (`{"error": {...}}`), the viewer shows its text.

use voxcast_core::RenderError;

/// A request refused: the field, what was wrong, what is allowed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RequestError {
    /// Stable identifier of the error class: `invalid_parameter`, `out_of_range`,
    /// `unknown_parameter`, `malformed_json`, `invalid_transfer_function`,
    /// `preset_not_applicable`.
    pub code: &'static str,
    /// The request field the error is about (parameter name or JSON path).
    pub field: Option<String>,
    pub message: String,
    /// What the field accepts.
    pub allowed: Option<String>,
}

impl RequestError {
    /// A parameter whose value is out of its range or not one of its names.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>, allowed: impl Into<String>) -> Self {
        Self {
            code: "invalid_parameter",
            field: Some(field.into()),
            message: message.into(),
            allowed: Some(allowed.into()),
        }
    }

    /// A number outside `[min, max]` (or not finite).
    pub fn out_of_range(
        field: &str,
        value: impl std::fmt::Display,
        min: impl std::fmt::Display,
        max: impl std::fmt::Display,
    ) -> Self {
        let allowed = format!("[{min}, {max}]");
        Self {
            code: "out_of_range",
            ..Self::invalid(field, format!("{field} = {value} is outside {allowed} (or not finite)"), allowed)
        }
    }

    /// A parameter name the request does not know.
    pub fn unknown_parameter(field: &str, known: &[&str]) -> Self {
        Self {
            code: "unknown_parameter",
            ..Self::invalid(field, format!("unknown parameter `{field}`"), known.join(", "))
        }
    }

    /// A body that is not a JSON object (no field to name).
    pub fn malformed_json(message: impl Into<String>) -> Self {
        Self { code: "malformed_json", field: None, message: message.into(), allowed: None }
    }

    /// The core's refusal of a frame's settings in this request's names (`skip_threshold` is
    /// `threshold`), or `None` for what no field of a request causes (a cancelled frame, an RGBO volume of another frame, a SIMD path this
    /// CPU lacks).
    #[must_use]
    pub fn from_render(e: &RenderError) -> Option<Self> {
        let see = "see /api/openapi.json";
        Some(match e {
            RenderError::OutOfRange { field, min, max, value } => {
                let name = match *field {
                    "skip_threshold" => "threshold",
                    other => other,
                };
                Self::out_of_range(name, value, min, max)
            }
            RenderError::Transfer(t) => Self::invalid("transfer_function", t.to_string(), see),
            RenderError::Camera(c) => Self::invalid("camera", c.to_string(), see),
            RenderError::Lighting(l) => Self::invalid("lighting", l.to_string(), see),
            RenderError::Crop(c) => Self::invalid("crop", c.to_string(), see),
            _ => return None,
        })
    }
}

/// The message, and what is allowed when the error says.
impl std::fmt::Display for RequestError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.allowed {
            Some(a) => write!(f, "{} (allowed: {a})", self.message),
            None => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for RequestError {}
