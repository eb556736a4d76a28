//! What a study or series found by QIDO-RS is, for a person choosing one: read from the DICOM
//! JSON model (PS3.18 annex F), each attribute by its tag, missing ones left empty.

use serde::Serialize;
use serde_json::Value;

/// One study of a search.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct StudySummary {
    pub study_uid: String,
    pub patient_name: String,
    pub patient_id: String,
    /// `YYYYMMDD` as the archive stores it.
    pub study_date: String,
    pub description: String,
    pub accession: String,
    pub modalities: Vec<String>,
    pub series: Option<u64>,
    pub instances: Option<u64>,
}

/// One series of a study.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SeriesSummary {
    pub series_uid: String,
    pub modality: String,
    pub description: String,
    pub number: Option<i64>,
    pub instances: Option<u64>,
    pub body_part: String,
}

/// The attributes QIDO-RS is asked for (`includefield`), besides those it returns by default.
pub const STUDY_FIELDS: &str = "00100010,00100020,00080020,00081030,00080050,00080061,00201206,00201208";
pub const SERIES_FIELDS: &str = "00080060,0008103E,00200011,00201209,00180015";

fn values<'a>(item: &'a Value, tag: &str) -> &'a [Value] {
    item.get(tag).and_then(|a| a.get("Value")).and_then(Value::as_array).map_or(&[], Vec::as_slice)
}

/// A value as text: a string, a number, or a person name's alphabetic form (`^` as spaces).
fn text_of(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Object(o) => o.get("Alphabetic").and_then(Value::as_str).map(|s| s.replace('^', " ").trim().to_owned()),
        _ => None,
    }
}

fn text(item: &Value, tag: &str) -> String {
    values(item, tag).first().and_then(text_of).unwrap_or_default()
}

fn number(item: &Value, tag: &str) -> Option<f64> {
    let v = values(item, tag).first()?;
    v.as_f64().or_else(|| v.as_str().and_then(|s| s.trim().parse().ok()))
}

fn count(item: &Value, tag: &str) -> Option<u64> {
    number(item, tag).filter(|n| n.is_finite() && *n >= 0.0 && n.fract() == 0.0).map(|n| n as u64)
}

/// The UIDs DICOM allows: digits and dots, at most 64 characters.
#[must_use]
pub fn is_uid(s: &str) -> bool {
    !s.is_empty() && s.len() <= 64 && s.bytes().all(|b| b.is_ascii_digit() || b == b'.')
}

/// The studies of a QIDO-RS answer (a JSON array of data sets); entries without a valid Study
/// Instance UID are dropped.
///
/// # Errors
/// When the answer is not a JSON array.
pub fn studies(answer: &Value) -> Result<Vec<StudySummary>, String> {
    let items = answer.as_array().ok_or("the study search did not answer a JSON array")?;
    Ok(items
        .iter()
        .map(|it| StudySummary {
            study_uid: text(it, "0020000D"),
            patient_name: text(it, "00100010"),
            patient_id: text(it, "00100020"),
            study_date: text(it, "00080020"),
            description: text(it, "00081030"),
            accession: text(it, "00080050"),
            modalities: values(it, "00080061").iter().filter_map(text_of).collect(),
            series: count(it, "00201206"),
            instances: count(it, "00201208"),
        })
        .filter(|s| is_uid(&s.study_uid))
        .collect())
}

/// The series of a QIDO-RS answer, by series number then UID; entries without a valid Series
/// Instance UID are dropped.
///
/// # Errors
/// When the answer is not a JSON array.
pub fn series(answer: &Value) -> Result<Vec<SeriesSummary>, String> {
    let items = answer.as_array().ok_or("the series search did not answer a JSON array")?;
    let mut out: Vec<SeriesSummary> = items
        .iter()
        .map(|it| SeriesSummary {
            series_uid: text(it, "0020000E"),
            modality: text(it, "00080060"),
            description: text(it, "0008103E"),
            number: number(it, "00200011").filter(|n| n.fract() == 0.0 && n.abs() < 1e15).map(|n| n as i64),
            instances: count(it, "00201209"),
            body_part: text(it, "00180015"),
        })
        .filter(|s| is_uid(&s.series_uid))
        .collect();
    out.sort_by(|a, b| {
        a.number.unwrap_or(i64::MAX).cmp(&b.number.unwrap_or(i64::MAX)).then(a.series_uid.cmp(&b.series_uid))
    });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn a_study_reads_every_attribute_in_the_json_model() {
        let answer = json!([{
            "0020000D": {"vr": "UI", "Value": ["1.2.3"]},
            "00100010": {"vr": "PN", "Value": [{"Alphabetic": "Doe^Jane"}]},
            "00100020": {"vr": "LO", "Value": ["P-7"]},
            "00080020": {"vr": "DA", "Value": ["20240131"]},
            "00081030": {"vr": "LO", "Value": ["CT head"]},
            "00080061": {"vr": "CS", "Value": ["CT", "SR"]},
            "00201206": {"vr": "IS", "Value": [2]},
            "00201208": {"vr": "IS", "Value": ["41"]}
        }, {"00100010": {"vr": "PN"}}, {"0020000D": {"vr": "UI", "Value": ["1.2.x"]}}]);
        let s = studies(&answer).unwrap();
        assert_eq!(s.len(), 1, "entries without a valid UID are dropped");
        let want = StudySummary {
            study_uid: "1.2.3".into(),
            patient_name: "Doe Jane".into(),
            patient_id: "P-7".into(),
            study_date: "20240131".into(),
            description: "CT head".into(),
            accession: String::new(),
            modalities: vec!["CT".into(), "SR".into()],
            series: Some(2),
            instances: Some(41),
        };
        assert_eq!(s[0], want);
        assert!(studies(&json!({"a": 1})).unwrap_err().contains("JSON array"));
    }

    #[test]
    fn series_sort_by_number_and_keep_what_is_missing_empty() {
        let answer = json!([
            {"0020000E": {"vr": "UI", "Value": ["1.9"]}, "00200011": {"vr": "IS", "Value": [3]}},
            {"0020000E": {"vr": "UI", "Value": ["1.8"]}, "00080060": {"vr": "CS", "Value": ["MR"]},
             "00200011": {"vr": "IS", "Value": ["1"]}, "00201209": {"vr": "IS", "Value": [120]}},
            {"0020000E": {"vr": "UI", "Value": ["1.7"]}}
        ]);
        let s = series(&answer).unwrap();
        assert_eq!(s.iter().map(|s| s.series_uid.as_str()).collect::<Vec<_>>(), ["1.8", "1.9", "1.7"]);
        assert_eq!((s[0].modality.as_str(), s[0].instances, s[2].number), ("MR", Some(120), None));
    }

    #[test]
    fn uids_are_digits_and_dots_up_to_64() {
        assert!(is_uid("1.2.840.10008.5.1.4.1.1.2"));
        for bad in ["", "1.2.a", "../x", &"1".repeat(65), "1.2 3"] {
            assert!(!is_uid(bad), "{bad}");
        }
    }
}
