//! `GET /api/volumes`, `/api/volumes/{id}` and the binary `/api/volumes/{id}/data`.

use crate::common::{get, router, send, small_phantom};
use axum::body::Body;
use axum::http::{Request, StatusCode};
use voxcast_formats::vxcv::{self, HEADER_BYTES, MEDIA_TYPE};

#[tokio::test]
async fn list_describes_each_volume() {
    let (_, app) = router();
    let r = get(&app, "/api/volumes").await;
    assert_eq!(r.status, StatusCode::OK);
    let j = r.json();
    let v = &j["volumes"][0];
    assert_eq!(v["id"], "head-phantom");
    assert_eq!(v["name"], "head-phantom");
    assert_eq!(v["dims"], serde_json::json!([32, 32, 16]));
    assert_eq!(v["voxel_type"], "u8");
    assert_eq!(v["bytes"], 32 * 32 * 16);
    let (lo, hi) = small_phantom().volume.value_range();
    assert_eq!(v["value_range"], serde_json::json!([lo, hi]));
    assert_eq!(v["spacing"].as_array().unwrap().len(), 3);
    assert_eq!(v["default_preset"], "head-phantom");
    assert_eq!(v["data_url"], "/api/volumes/head-phantom/data");
    assert_eq!(v["content_hash"].as_str().unwrap().len(), 32);
    assert_eq!(get(&app, "/api/volumes/head-phantom").await.json(), *v);
}

#[tokio::test]
async fn data_is_the_documented_binary_form() {
    let (_, app) = router();
    let r = get(&app, "/api/volumes/head-phantom/data").await;
    assert_eq!(r.status, StatusCode::OK);
    assert_eq!(r.header("content-type"), MEDIA_TYPE);
    let b = &r.body;
    assert_eq!(&b[..4], b"VXCV");
    let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
    assert_eq!(u32_at(4), 2, "version");
    assert_eq!(u32_at(8), 0, "u8");
    assert_eq!([u32_at(12), u32_at(16), u32_at(20)], [32, 32, 16]);
    assert_eq!(u32_at(44) as usize, HEADER_BYTES);
    assert_eq!(u64::from_le_bytes(b[48..56].try_into().unwrap()), 32 * 32 * 16);
    assert_eq!(b.len(), HEADER_BYTES + 32 * 32 * 16);
    assert_eq!(vxcv::decode(b).unwrap(), small_phantom().volume);

    let tag = r.header("etag").to_owned();
    let again = send(
        &app,
        Request::get("/api/volumes/head-phantom/data").header("if-none-match", &tag).body(Body::empty()).unwrap(),
    )
    .await;
    assert_eq!(again.status, StatusCode::NOT_MODIFIED);
    assert!(again.body.is_empty());
}
