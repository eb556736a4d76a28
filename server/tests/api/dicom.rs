//! DICOM series into the service: `--volume DIR` (recursive, `DIR#UID`) and a zip upload, with
//! the modality in the listing, a series chosen by UID and bad series refused with nothing added.

use std::io::Write;

use crate::common::{get, post, router};
use axum::http::StatusCode;

pub(crate) use voxcast_testfiles::dicom as writer;

use writer::{SliceSpec, files, series};

const CT: &str = "1.2.3.100";
const MR: &str = "1.2.3.200";

fn two_series() -> Vec<(String, Vec<u8>)> {
    let mut set = files("ct/slice", &series(CT, 8, 10, 6, -20.0, 2.0, |i, j, k| (i * 90 + j * 20 + k * 30) as i64));
    let mut mr: Vec<SliceSpec> = series(MR, 4, 4, 3, 0.0, 4.0, |i, _, _| i as i64 * 10);
    for s in &mut mr {
        s.modality = Some("MR".into());
        s.slope = None;
        s.intercept = None;
        s.signed = false;
    }
    set.extend(files("mr/img", &mr));
    set.push(("notes.txt".into(), b"scanned on a Tuesday".to_vec()));
    set
}

fn zip_of(set: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes) in set {
        z.start_file(name.as_str(), opts).unwrap();
        z.write_all(bytes).unwrap();
    }
    z.finish().unwrap().into_inner()
}

#[tokio::test]
async fn a_zipped_series_uploads_with_its_modality_and_renders() {
    let (_, app) = router();
    let body = zip_of(&two_series());
    let r = post(&app, "/api/volumes?name=study.zip", "application/zip", body.clone()).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    let j = r.json();
    assert_eq!(j["id"], "study");
    assert_eq!(j["format"], "DICOM");
    assert_eq!(j["modality"], "ct");
    assert_eq!(j["dims"], serde_json::json!([10, 8, 6]));
    assert_eq!(j["spacing"], serde_json::json!([0.75, 0.5, 2.0]));
    assert_eq!(j["value_range"][0], -1024.0);
    let notes = j["notes"].to_string();
    assert!(notes.contains("notes.txt") && notes.contains(MR), "{notes}");
    let listed = get(&app, "/api/volumes").await.json();
    assert!(listed["volumes"].as_array().unwrap().iter().any(|v| v["id"] == "study" && v["modality"] == "ct"));
    let png = get(&app, "/api/render?volume=study&width=32&height=32").await;
    assert_eq!(png.status, StatusCode::OK);

    let r = post(&app, &format!("/api/volumes?name=mr.zip&series={MR}"), "application/zip", body.clone()).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.json()["modality"], "mr");
    assert_eq!(r.json()["dims"], serde_json::json!([4, 4, 3]));

    let r = post(&app, "/api/volumes?name=x.zip&series=9.9.9", "application/zip", body).await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    let msg = r.json()["error"]["message"].to_string();
    assert!(msg.contains("9.9.9") && msg.contains(CT) && msg.contains("(0020,000E)"), "{msg}");
}

#[tokio::test]
async fn a_bad_series_is_refused_naming_file_and_tag_and_adds_nothing() {
    let (_, app) = router();
    let before = get(&app, "/api/volumes").await.json()["volumes"].as_array().unwrap().len();
    let mut set = two_series();
    set.remove(2); // a missing CT slice: a gap
    let r = post(&app, "/api/volumes?name=gap.zip", "application/zip", zip_of(&set)).await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    let msg = r.json()["error"]["message"].to_string();
    assert!(msg.contains("ct/slice001.dcm and ct/slice003.dcm") && msg.contains("(0020,0032)"), "{msg}");
    assert_eq!(get(&app, "/api/volumes").await.json()["volumes"].as_array().unwrap().len(), before);
}

#[test]
fn a_folder_loads_recursively_and_a_series_is_picked_by_uid() {
    let dir = std::env::temp_dir().join(format!("voxcast-dicom-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for (name, bytes) in two_series() {
        let path = dir.join("study").join(&name);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, bytes).unwrap();
    }
    std::fs::write(dir.join("study/.DS_Store"), b"junk").unwrap();
    let e = voxcast_server::load::load_path(&dir.join("study")).unwrap();
    assert_eq!((e.name.as_str(), e.format.as_str()), ("study", "DICOM"));
    assert_eq!(e.volume.dims(), [10, 8, 6]);
    assert_eq!(e.stated_modality, Some(voxcast_core::Modality::Ct));
    assert_eq!(e.volume.orientation().origin().to_array(), [-10.0, -20.0, -20.0]);
    let mr = voxcast_server::load::load_path(&dir.join(format!("study#{MR}"))).unwrap();
    assert_eq!(mr.volume.dims(), [4, 4, 3]);
    let err = voxcast_server::load::load_path(&dir.join("study#1.2")).unwrap_err().to_string();
    assert!(err.contains("no series `1.2`"), "{err}");
    // Over the budget: refused from the files' sizes.
    let err = voxcast_server::load::load_path_within(&dir.join("study"), 100).unwrap_err().to_string();
    assert!(err.contains("twice the volume budget"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
