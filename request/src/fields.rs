//! A request's raw fields, from query text or a JSON body, and the readers that turn one into a
//! checked value. Both sources go through the same readers, so a query string and a JSON body
//! with the same values give the same request. Fields are consumed as they are read, so what is
//! left is unknown names.

use crate::RequestError;
use crate::names::RANGES;
use serde_json::Value;
use std::collections::BTreeMap;

/// A raw field: query text, or a JSON value.
#[derive(Clone, Debug)]
pub(crate) enum Raw {
    Text(String),
    Json(Value),
}

/// Raw fields by name, consumed as they are read so that leftovers are unknown names.
#[derive(Debug, Default)]
pub struct Fields(pub(crate) BTreeMap<String, Raw>);

impl Fields {
    /// Fields from `(name, value)` query pairs; a name given twice is an error.
    pub fn from_query<I: IntoIterator<Item = (String, String)>>(pairs: I) -> Result<Self, RequestError> {
        let mut map = BTreeMap::new();
        for (k, v) in pairs {
            if map.contains_key(&k) {
                return Err(RequestError::invalid(&k, format!("`{k}` is given more than once"), "one value"));
            }
            map.insert(k, Raw::Text(v));
        }
        Ok(Self(map))
    }

    /// Fields from a JSON object.
    pub fn from_json(bytes: &[u8]) -> Result<Self, RequestError> {
        let value: Value = crate::json::parse_strict(bytes)
            .map_err(|e| RequestError::malformed_json(format!("the body is not valid JSON: {e}")))?;
        Self::from_value(value)
    }

    /// Fields from a JSON value, which must be an object.
    pub fn from_value(value: Value) -> Result<Self, RequestError> {
        let Value::Object(obj) = value else {
            return Err(RequestError::malformed_json("the body must be a JSON object"));
        };
        Ok(Self(obj.into_iter().map(|(k, v)| (k, Raw::Json(v))).collect()))
    }

    /// The fields of the JSON object `name` holds (a body nested in another, as the viewer sends
    /// its request), taken out of these fields.
    pub fn take_object(&mut self, name: &str) -> Result<Option<Self>, RequestError> {
        match self.take(name) {
            None => Ok(None),
            Some(Raw::Json(v @ Value::Object(_))) => Self::from_value(v).map(Some),
            Some(_) => Err(RequestError::invalid(name, format!("{name} must be a JSON object"), "a JSON object")),
        }
    }

    /// Sets `name` to query text, replacing any earlier value.
    pub fn set_text(&mut self, name: &str, value: &str) {
        self.0.insert(name.to_owned(), Raw::Text(value.to_owned()));
    }

    pub(crate) fn take(&mut self, name: &str) -> Option<Raw> {
        self.0.remove(name)
    }

    /// A text value (query text or JSON string; JSON numbers and booleans as written).
    pub(crate) fn text(&mut self, name: &str) -> Result<Option<String>, RequestError> {
        match self.take(name) {
            None => Ok(None),
            Some(Raw::Text(s)) => Ok(Some(s)),
            Some(Raw::Json(Value::String(s))) => Ok(Some(s)),
            Some(Raw::Json(v @ (Value::Number(_) | Value::Bool(_)))) => Ok(Some(v.to_string())),
            Some(Raw::Json(_)) => Err(RequestError::invalid(name, format!("{name} must be a string"), "a string")),
        }
    }

    /// A finite number in `[min, max]`.
    pub(crate) fn number(&mut self, name: &str, min: f64, max: f64) -> Result<Option<f64>, RequestError> {
        let v = match self.take(name) {
            None => return Ok(None),
            Some(Raw::Text(s)) => parse_number(name, &s, min, max)?,
            Some(Raw::Json(Value::String(s))) => parse_number(name, &s, min, max)?,
            Some(Raw::Json(Value::Number(n))) => {
                n.as_f64().ok_or_else(|| RequestError::out_of_range(name, &n, min as f32, max as f32))?
            }
            Some(Raw::Json(other)) => {
                return Err(RequestError::invalid(
                    name,
                    format!("{name} must be a number, got {other}"),
                    range(min, max),
                ));
            }
        };
        // Compared as the f32 the renderer will get, so a documented bound such as step = 0.05
        // (an f32 constant) is accepted exactly as written.
        let (v32, min32, max32) = (v as f32, min as f32, max as f32);
        if !(v.is_finite() && v32.is_finite() && (min32..=max32).contains(&v32)) {
            return Err(RequestError::out_of_range(name, v, min32, max32));
        }
        Ok(Some(v))
    }

    /// A number with its range from [`RANGES`].
    pub(crate) fn ranged(&mut self, name: &str) -> Result<Option<f64>, RequestError> {
        let (_, min, max) = RANGES.iter().find(|r| r.0 == name).copied().unwrap_or((name, f64::MIN, f64::MAX));
        self.number(name, min, max)
    }

    /// An integer in `[min, max]`.
    pub(crate) fn integer(&mut self, name: &str) -> Result<Option<u32>, RequestError> {
        let Some(v) = self.ranged(name)? else { return Ok(None) };
        if v.fract() != 0.0 {
            return Err(RequestError::invalid(name, format!("{name} = {v} must be a whole number"), "an integer"));
        }
        Ok(Some(v as u32))
    }

    /// Three finite numbers: `x,y,z` text or a JSON array.
    pub(crate) fn vec3(&mut self, name: &str) -> Result<Option<[f32; 3]>, RequestError> {
        let Some(parts) = self.list(name)? else { return Ok(None) };
        let allowed = "three finite numbers `x,y,z`";
        if parts.len() != 3 {
            return Err(RequestError::invalid(name, format!("{name} needs 3 numbers, got {}", parts.len()), allowed));
        }
        let mut out = [0.0; 3];
        for (o, p) in out.iter_mut().zip(&parts) {
            *o = *p as f32;
            if !o.is_finite() {
                return Err(RequestError::invalid(name, format!("{name} has a non-finite component {p}"), allowed));
            }
        }
        Ok(Some(out))
    }

    /// A list of numbers: comma-separated text or a JSON array.
    pub(crate) fn list(&mut self, name: &str) -> Result<Option<Vec<f64>>, RequestError> {
        let bad = |what: String| RequestError::invalid(name, format!("{name}: {what}"), "comma-separated numbers");
        match self.take(name) {
            None => Ok(None),
            Some(Raw::Text(s) | Raw::Json(Value::String(s))) => s
                .split(',')
                .map(|p| p.trim().parse::<f64>().map_err(|_| bad(format!("`{p}` is not a number"))))
                .collect::<Result<_, _>>()
                .map(Some),
            Some(Raw::Json(Value::Array(a))) => a
                .iter()
                .map(|v| v.as_f64().ok_or_else(|| bad(format!("{v} is not a number"))))
                .collect::<Result<_, _>>()
                .map(Some),
            Some(Raw::Json(other)) => Err(bad(format!("expected a list, got {other}"))),
        }
    }

    /// One of `names`.
    pub(crate) fn choice<T: Copy>(&mut self, name: &str, names: &[(&str, T)]) -> Result<Option<T>, RequestError> {
        let Some(s) = self.text(name)? else { return Ok(None) };
        names.iter().find(|(n, _)| n.eq_ignore_ascii_case(s.trim())).map(|(_, v)| Some(*v)).ok_or_else(|| {
            let list: Vec<&str> = names.iter().map(|(n, _)| *n).collect();
            RequestError::invalid(name, format!("{name} = `{s}` is not one of {}", list.join(", ")), list.join(", "))
        })
    }

    /// Whether `name` is given as none: JSON `null`, or the text `null` or `off`.
    pub(crate) fn is_null(&self, name: &str) -> bool {
        match self.0.get(name) {
            Some(Raw::Json(Value::Null)) => true,
            Some(Raw::Text(s) | Raw::Json(Value::String(s))) => {
                s.trim().eq_ignore_ascii_case("null") || s.trim().eq_ignore_ascii_case("off")
            }
            _ => false,
        }
    }

    /// Whether `name` is (still) given.
    pub(crate) fn has(&self, name: &str) -> bool {
        self.0.contains_key(name)
    }

    /// A name left over after parsing: one no reader took.
    pub(crate) fn leftover(&self) -> Option<&str> {
        self.0.keys().next().map(String::as_str)
    }
}

pub(crate) fn range(min: f64, max: f64) -> String {
    format!("[{min}, {max}]")
}

pub(crate) fn parse_number(name: &str, s: &str, min: f64, max: f64) -> Result<f64, RequestError> {
    let t = s.trim();
    t.parse::<f64>().map_err(|_| {
        RequestError::invalid(
            name,
            format!("{name} = `{s}` is not a number"),
            format!("a number in {}", range(min, max)),
        )
    })
}

pub(crate) const ON_OFF: [(&str, bool); 6] =
    [("on", true), ("off", false), ("true", true), ("false", false), ("1", true), ("0", false)];
