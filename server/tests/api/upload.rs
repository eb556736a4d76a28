//! `POST /api/volumes`: every supported kind of file in, malformed ones refused with nothing
//! changed.

use crate::common::{config, get, post, router, state_with};
use axum::http::StatusCode;
use voxcast_core::{Volume, VoxelData};
use voxcast_formats::vxcv;

/// An attached NRRD of `dims` uint16 big-endian voxels `i * 7 % 1000`, spacing 0.5 1 2.
pub fn nrrd(dims: [usize; 3]) -> (Vec<u8>, Volume) {
    let n = dims.iter().product::<usize>();
    let values: Vec<u16> = (0..n).map(|i| (i * 7 % 1000) as u16).collect();
    let mut bytes = format!(
        "NRRD0004\n# written by the server tests\ntype: uint16\ndimension: 3\nsizes: {} {} {}\n\
         spacings: 0.5 1 2\nendian: big\nencoding: raw\n\n",
        dims[0], dims[1], dims[2]
    )
    .into_bytes();
    for v in &values {
        bytes.extend_from_slice(&v.to_be_bytes());
    }
    (bytes, Volume::new(dims, [0.5, 1.0, 2.0], VoxelData::U16(values)).unwrap())
}

async fn volume_ids(app: &axum::Router) -> Vec<String> {
    let j = get(app, "/api/volumes").await.json();
    j["volumes"].as_array().unwrap().iter().map(|v| v["id"].as_str().unwrap().to_owned()).collect()
}

#[tokio::test]
async fn a_small_nrrd_uploads_renders_and_round_trips() {
    let (_, app) = router();
    let (bytes, volume) = nrrd([12, 10, 8]);
    let r = post(&app, "/api/volumes?name=tiny.nrrd", "application/octet-stream", bytes).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    let j = r.json();
    assert_eq!(j["id"], "tiny");
    assert_eq!(r.header("location"), "/api/volumes/tiny");
    assert_eq!(j["format"], "NRRD");
    assert_eq!(j["source"], "upload");
    assert_eq!(j["dims"], serde_json::json!([12, 10, 8]));
    assert_eq!(j["voxel_type"], "u16");
    assert_eq!(j["value_range"], serde_json::json!([0.0, 999.0]));
    assert_eq!(volume_ids(&app).await, ["head-phantom", "tiny"]);
    let data = get(&app, "/api/volumes/tiny/data").await;
    assert_eq!(vxcv::decode(&data.body).unwrap(), volume);
    let png = get(&app, "/api/render?volume=tiny&width=24&height=24&pipeline=levoy").await;
    assert_eq!(png.status, StatusCode::OK);
    let reference = voxcast_core::render(
        &volume,
        &voxcast_core::Preset::CtSkinBone.transfer_function(),
        &voxcast_core::OrbitCamera::default(),
        &voxcast_core::RenderSettings {
            width: 24,
            height: 24,
            pipeline: voxcast_core::Pipeline::Levoy,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(png.rgba().2 == reference.image.rgba);
    // The same file again is the same volume (200), another file of that name gets a fresh id.
    let (bytes, _) = nrrd([12, 10, 8]);
    let again = post(&app, "/api/volumes?name=tiny.nrrd", "application/octet-stream", bytes).await;
    assert_eq!((again.status, again.json()["id"].clone()), (StatusCode::OK, "tiny".into()));
    let (other, _) = nrrd([12, 10, 9]);
    let other = post(&app, "/api/volumes?name=tiny.nrrd", "application/octet-stream", other).await;
    assert_eq!((other.status, other.json()["id"].clone()), (StatusCode::CREATED, "tiny-2".into()));
}

#[tokio::test]
async fn a_truncated_nrrd_is_refused_and_changes_nothing() {
    let (_, app) = router();
    let (mut bytes, _) = nrrd([12, 10, 8]);
    bytes.truncate(bytes.len() - 17);
    let r = post(&app, "/api/volumes?name=cut.nrrd", "application/octet-stream", bytes).await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    assert_eq!(r.error(), ("malformed_file".into(), Some("body".into())));
    assert!(r.json()["error"]["message"].as_str().unwrap().contains("truncated"), "{}", r.json());
    assert_eq!(volume_ids(&app).await, ["head-phantom"]);
}

#[tokio::test]
async fn bad_uploads_get_400_413_or_415() {
    let (_, app) = router();
    let header_only = b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: ../secret.raw\n\n";
    let lying = b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\n\nxx";
    let cases: &[(&str, &[u8], u16, &str)] = &[
        ("name=x.bin", b"hello, world", 415, "unsupported_format"),
        ("name=x.nhdr", header_only, 400, "detached_header"),
        ("name=x.nrrd", b"NRRD0004\ntype: banana\n\n", 400, "malformed_file"),
        ("name=x.nrrd", b"NRRD0004\n", 400, "malformed_file"),
        ("name=x.nrrd", lying, 413, "too_large"),
        ("name=x.nii", &[0u8; 400], 400, "malformed_file"),
        ("name=x.nii.gz", &[0x1f, 0x8b, 8, 0, 0, 0, 0, 0, 0, 3, 1, 2, 3], 400, "malformed_file"),
        ("name=x.nrrd", b"", 400, "empty_body"),
        ("name=x.raw&dims=4,4,4&type=uint8", &[1u8; 63], 400, "malformed_file"),
        ("name=x.raw&dims=4,4&type=uint8", &[1u8; 16], 400, "invalid_parameter"),
        ("name=x.raw&dims=4,4,4&type=complex", &[1u8; 64], 400, "invalid_parameter"),
        ("name=x.raw&type=uint8", &[1u8; 64], 400, "invalid_parameter"),
        ("name=x.raw&dims=4,4,4&type=uint8&endian=middle", &[1u8; 64], 400, "invalid_parameter"),
        ("colour=red", b"x", 400, "unknown_parameter"),
    ];
    for &(q, body, status, code) in cases {
        let r = post(&app, &format!("/api/volumes?{q}"), "application/octet-stream", body.to_vec()).await;
        assert_eq!(r.status.as_u16(), status, "{q}: {}", String::from_utf8_lossy(&r.body));
        assert_eq!(r.error().0, code, "{q}");
    }
    let r = post(&app, "/api/volumes?name=x.nrrd", "multipart/form-data; boundary=x", b"--x--".to_vec()).await;
    assert_eq!(r.status, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    assert_eq!(volume_ids(&app).await, ["head-phantom"], "nothing was added");
}

#[tokio::test]
async fn raw_uploads_take_their_layout_from_the_query() {
    let (_, app) = router();
    let bytes: Vec<u8> = (0..4 * 3 * 2u16).flat_map(|v| (v * 100).to_be_bytes()).collect();
    let r = post(
        &app,
        "/api/volumes?name=block.raw&dims=4,3,2&type=uint16&endian=big&spacing=1,1,3",
        "application/octet-stream",
        bytes,
    )
    .await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    let j = r.json();
    assert_eq!(j["id"], "block");
    assert_eq!(j["spacing"], serde_json::json!([1.0, 1.0, 3.0]));
    assert_eq!(j["value_range"], serde_json::json!([0.0, 2300.0]));
    // A raw file whose name carries its layout needs no parameters.
    let r = post(&app, "/api/volumes?name=cube_2x2x2_uint8.raw", "application/octet-stream", vec![9u8; 8]).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
}

#[tokio::test]
async fn the_body_limit_and_the_volume_budget_are_enforced() {
    let s = state_with(voxcast_server::Config {
        max_body_bytes: 4096,
        // The phantom and `a` (2000 bytes), each with its 4 KiB overhead, and 1000 bytes to spare.
        max_volume_bytes: (32 * 32 * 16) + 2000 + 2 * voxcast_server::volumes::ENTRY_OVERHEAD_BYTES + 1000,
        ..config()
    });
    let app = voxcast_server::app(s.clone());
    let (big, _) = nrrd([40, 40, 40]);
    let r = post(&app, "/api/volumes?name=big.nrrd", "application/octet-stream", big).await;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(r.error(), ("too_large".into(), Some("body".into())));
    assert!(r.json()["error"]["allowed"].as_str().unwrap().contains("4096"));
    // Fits the body limit (2 * 1000 bytes + header) but not the remaining volume budget.
    let (a, _) = nrrd([10, 10, 10]);
    assert_eq!(post(&app, "/api/volumes?name=a.nrrd", "x/y", a.clone()).await.status, StatusCode::CREATED);
    let (b, _) = nrrd([10, 10, 11]);
    let r = post(&app, "/api/volumes?name=b.nrrd", "x/y", b).await;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(volume_ids(&app).await, ["head-phantom", "a"]);
    assert_eq!(s.volumes.bytes(), 32 * 32 * 16 + 2000 + 2 * voxcast_server::volumes::ENTRY_OVERHEAD_BYTES);
}

#[tokio::test]
async fn uploads_in_flight_are_bounded() {
    let s = state_with(voxcast_server::Config { max_concurrent_uploads: 1, ..config() });
    let app = voxcast_server::app(s.clone());
    let receiving = s.uploads.acquire().await.unwrap();
    let r = post(&app, "/api/volumes?name=a_2x2x2_uint8.raw", "x/y", vec![1u8; 8]).await;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE);
    assert!(r.headers.contains_key("retry-after"));
    drop(receiving);
    let r = post(&app, "/api/volumes?name=a_2x2x2_uint8.raw", "x/y", vec![1u8; 8]).await;
    assert_eq!(r.status, StatusCode::CREATED);
}

#[tokio::test]
async fn names_cannot_inject_markup_into_the_page() {
    let (_, app) = router();
    let (bytes, _) = nrrd([2, 2, 2]);
    let r = post(&app, "/api/volumes?name=%3Cimg%20src%3Dx%20onerror%3Dalert(1)%3E.nrrd", "x/y", bytes).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    let id = r.json()["id"].as_str().unwrap().to_owned();
    assert!(id.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-'), "{id}");
    let html = String::from_utf8(get(&app, "/").await.body).unwrap();
    assert!(!html.contains("<img src=x"), "the name is escaped");
    assert!(html.contains("&lt;img src=x onerror=alert(1)&gt;"));
}

/// A NIfTI-1 file of `frames` volumes of `dims` u8 voxels, volume `f` holding `f * 10 + i % 7`.
fn nifti_4d(dims: [usize; 3], frames: usize) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    let dim: [i16; 8] = [4, dims[0] as i16, dims[1] as i16, dims[2] as i16, frames as i16, 1, 1, 1];
    for (k, d) in dim.iter().enumerate() {
        h[40 + 2 * k..42 + 2 * k].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&2i16.to_le_bytes()); // uint8
    h[72..74].copy_from_slice(&8i16.to_le_bytes());
    for (k, p) in [1.0f32, 1.0, 1.0, 1.0].iter().enumerate() {
        h[76 + 4 * k..80 + 4 * k].copy_from_slice(&p.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    h[344..348].copy_from_slice(b"n+1\0");
    let n = dims.iter().product::<usize>();
    for f in 0..frames {
        h.extend((0..n).map(|i| (f * 10 + i % 7) as u8));
    }
    h
}

#[tokio::test]
async fn a_4d_nifti_uploads_the_frame_asked_for() {
    let (_, app) = router();
    let file = nifti_4d([4, 3, 2], 3);
    let r = post(&app, "/api/volumes?name=fmri.nii&frame=2", "application/octet-stream", file.clone()).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    let j = r.json();
    assert!(
        j["notes"].as_array().unwrap().iter().any(|n| n.as_str().unwrap().contains("3 volumes: volume 2 loaded")),
        "{j}"
    );
    let id = j["id"].as_str().unwrap().to_owned();
    let data = get(&app, &format!("/api/volumes/{id}/data")).await;
    let v = voxcast_formats::vxcv::decode(&data.body).unwrap();
    assert_eq!(v.data(), &VoxelData::U8((0..24).map(|i| (20 + i % 7) as u8).collect()));
    let first = post(&app, "/api/volumes?name=fmri.nii", "application/octet-stream", file.clone()).await;
    assert_eq!(first.status, StatusCode::CREATED);
    assert_ne!(first.json()["id"], id.as_str(), "another volume of the file, another volume");
    for (query, body) in [
        ("name=fmri.nii&frame=3", file.clone()),
        ("name=fmri.nii&frame=x", file),
        ("name=v.nrrd&frame=1", nrrd([2, 2, 2]).0),
    ] {
        let r = post(&app, &format!("/api/volumes?{query}"), "application/octet-stream", body).await;
        assert_eq!(r.status, StatusCode::BAD_REQUEST, "{query}");
        assert_eq!(r.error(), ("invalid_parameter".to_owned(), Some("frame".to_owned())), "{query}");
    }
}
