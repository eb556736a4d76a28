//! The volume registry through the API: uploads deduplicated by content, `DELETE`, a byte
//! budget (not a count), declared sizes checked before reading, spacings that render nothing
//! refused, and volume downloads streamed under a limit.

use crate::common::{config, get, post, send, small_phantom, state_with};
use crate::upload::nrrd;
use axum::body::Body;
use axum::http::{Request, StatusCode};
use voxcast_formats::vxcv;
use voxcast_server::volumes::ENTRY_OVERHEAD_BYTES;
use voxcast_server::{Config, DeletePolicy, app};

fn delete(uri: &str, token: Option<&str>) -> Request<Body> {
    let mut r = Request::delete(uri);
    if let Some(t) = token {
        r = r.header("authorization", format!("Bearer {t}"));
    }
    r.body(Body::empty()).unwrap()
}

#[tokio::test]
async fn the_same_content_uploaded_twice_is_the_same_volume_200_not_201() {
    let s = state_with(config());
    let app = app(s.clone());
    let (bytes, _) = nrrd([6, 5, 4]);
    let first = post(&app, "/api/volumes?name=ch2.nrrd", "x/y", bytes.clone()).await;
    assert_eq!(first.status, StatusCode::CREATED);
    let held = s.volumes.bytes();
    for name in ["ch2.nrrd", "other-name.nrrd"] {
        let again = post(&app, &format!("/api/volumes?name={name}"), "x/y", bytes.clone()).await;
        assert_eq!(again.status, StatusCode::OK, "{}", String::from_utf8_lossy(&again.body));
        assert_eq!(again.json()["id"], "ch2");
        assert_eq!(again.header("location"), "/api/volumes/ch2");
    }
    // The same voxels as raw bytes with the same layout are the same volume too.
    let (_, volume) = nrrd([6, 5, 4]);
    let voxcast_core::VoxelData::U16(values) = volume.data() else { panic!() };
    let raw: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    let r = post(&app, "/api/volumes?name=r.raw&dims=6,5,4&type=uint16&spacing=0.5,1,2", "x/y", raw).await;
    assert_eq!((r.status, r.json()["id"].clone()), (StatusCode::OK, "ch2".into()));
    assert_eq!(s.volumes.bytes(), held, "nothing stored twice");
    assert_eq!(s.volumes.list().len(), 2);
}

#[tokio::test]
async fn after_256_small_uploads_uploads_still_work_the_budget_counts_bytes() {
    let s = state_with(config());
    let app = app(s.clone());
    for i in 0..300u32 {
        let mut body: Vec<u8> = (0..4096u32).map(|j| j.wrapping_mul(31) as u8).collect();
        body[..4].copy_from_slice(&i.to_le_bytes());
        let r = post(&app, &format!("/api/volumes?name=v{i}.raw&dims=16,16,16&type=uint8"), "x/y", body).await;
        assert_eq!(r.status, StatusCode::CREATED, "upload {i}: {}", String::from_utf8_lossy(&r.body));
    }
    assert_eq!(s.volumes.list().len(), 301);
    assert_eq!(s.volumes.bytes(), 32 * 32 * 16 + 300 * 4096 + 301 * ENTRY_OVERHEAD_BYTES);
}

#[tokio::test]
async fn delete_is_refused_unless_enabled_and_never_removes_the_embedded_volume() {
    let (bytes, _) = nrrd([4, 4, 4]);
    // Off by default.
    let s = state_with(config());
    let app0 = app(s.clone());
    assert_eq!(post(&app0, "/api/volumes?name=x.nrrd", "x/y", bytes.clone()).await.status, StatusCode::CREATED);
    let r = send(&app0, delete("/api/volumes/x", None)).await;
    assert_eq!((r.status, r.error().0), (StatusCode::FORBIDDEN, "deletion_disabled".into()));
    assert!(s.volumes.get("x").is_some());
    // With an admin token.
    let s = state_with(Config { delete: DeletePolicy::Token("s3cret".into()), ..config() });
    let app1 = app(s.clone());
    let before = s.volumes.bytes();
    assert_eq!(post(&app1, "/api/volumes?name=x.nrrd", "x/y", bytes.clone()).await.status, StatusCode::CREATED);
    for token in [None, Some("wrong"), Some("s3cre")] {
        let r = send(&app1, delete("/api/volumes/x", token)).await;
        assert_eq!((r.status, r.error().0), (StatusCode::UNAUTHORIZED, "unauthorized".into()), "{token:?}");
    }
    let r = send(&app1, delete("/api/volumes/x", Some("s3cret"))).await;
    assert_eq!(r.status, StatusCode::NO_CONTENT);
    assert_eq!(get(&app1, "/api/volumes/x").await.status, StatusCode::NOT_FOUND);
    assert_eq!(s.volumes.bytes(), before, "its bytes are free again");
    let r = send(&app1, delete("/api/volumes/x", Some("s3cret"))).await;
    assert_eq!((r.status, r.error().0), (StatusCode::NOT_FOUND, "unknown_volume".into()));
    let r = send(&app1, delete("/api/volumes/head-phantom", Some("s3cret"))).await;
    assert_eq!((r.status, r.error().0), (StatusCode::FORBIDDEN, "embedded_volume".into()));
    // Deleted content may be uploaded again: a new volume, 201.
    assert_eq!(post(&app1, "/api/volumes?name=x.nrrd", "x/y", bytes).await.status, StatusCode::CREATED);
}

#[tokio::test]
async fn a_raw_upload_declaring_more_than_the_upload_limit_is_refused_before_its_body_is_read() {
    let s = state_with(Config { max_upload_volume_bytes: 1 << 20, ..config() });
    let app = app(s.clone());
    // A 1 MB body may not declare a 1024^3 volume; nor may dims overflow.
    for dims in ["1024,1024,1024", "1000000000,1000000000,1000000000"] {
        let r = post(&app, &format!("/api/volumes?name=a.raw&dims={dims}&type=uint8"), "x/y", vec![0u8; 1 << 20]).await;
        assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE, "{dims}");
        assert_eq!(r.error(), ("too_large".into(), Some("dims".into())), "{dims}");
    }
    // Past the registry's remaining budget, also before reading.
    let s = state_with(Config { max_volume_bytes: 32 * 32 * 16 + ENTRY_OVERHEAD_BYTES + 1000, ..config() });
    let small = voxcast_server::app(s.clone());
    let r = post(&small, "/api/volumes?name=a.raw&dims=10,10,20&type=uint8", "x/y", vec![0u8; 2000]).await;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(s.volumes.list().len(), 1);
}

#[tokio::test]
async fn spacings_that_would_render_nothing_are_refused_with_the_reason() {
    let (_, app) = crate::common::router();
    for (spacing, says) in [
        // Refused by the parser's spacing range (the query names the field).
        ("1e-40,1e-40,1e-40", "outside the accepted range"),
        ("1e-30,1e-30,1e-30", "outside the accepted range"),
        ("1e30,1e30,1e30", "outside the accepted range"),
        // Within the range, but the default view's rays would miss it: refused by the server.
        ("1,1,10000", "times the smallest"),
    ] {
        let r = post(
            &app,
            &format!("/api/volumes?name=s.raw&dims=4,4,4&type=uint8&spacing={spacing}"),
            "x/y",
            vec![9u8; 64],
        )
        .await;
        assert_eq!(r.status, StatusCode::BAD_REQUEST, "{spacing}: {}", String::from_utf8_lossy(&r.body));
        assert_eq!(r.error(), ("invalid_parameter".into(), Some("spacing".into())), "{spacing}");
        let m = r.json()["error"]["message"].as_str().unwrap().to_owned();
        assert!(m.contains(says), "{spacing}: {m}");
    }
    // An ordinary anisotropic spacing still loads and renders rays.
    let data: Vec<u8> = (0..512u32).map(|i| (i * 37 % 256) as u8).collect();
    let r = post(&app, "/api/volumes?name=ok.raw&dims=8,8,8&type=uint8&spacing=0.5,0.5,2", "x/y", data).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
    let png = get(&app, "/api/render?volume=ok&width=16&height=16").await;
    assert_ne!(png.header("x-rays"), "0", "{:?}", png.headers);
}

#[tokio::test]
async fn downloads_stream_the_documented_bytes_under_a_limit() {
    let s = state_with(Config { max_concurrent_downloads: 1, ..config() });
    let app = app(s.clone());
    // One download whose body is not read yet holds the only place.
    let held = tower::ServiceExt::oneshot(
        app.clone(),
        Request::get("/api/volumes/head-phantom/data").body(Body::empty()).unwrap(),
    )
    .await
    .unwrap();
    assert_eq!(held.status(), StatusCode::OK);
    assert_eq!(held.headers()["content-length"], (vxcv::HEADER_BYTES + 32 * 32 * 16).to_string().as_str());
    let r = get(&app, "/api/volumes/head-phantom/data").await;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE);
    assert!(r.headers.contains_key("retry-after"));
    let body = axum::body::to_bytes(held.into_body(), usize::MAX).await.unwrap();
    assert_eq!(body.as_ref(), vxcv::encode(&small_phantom().volume).as_slice());
    // The place is free once the body ended.
    let r = get(&app, "/api/volumes/head-phantom/data").await;
    assert_eq!(r.status, StatusCode::OK);
    assert_eq!(vxcv::decode(&r.body).unwrap(), small_phantom().volume);
}

#[tokio::test]
async fn a_large_u16_volume_streams_in_chunks_equal_to_the_one_shot_encoding() {
    let s = state_with(config());
    let values: Vec<u16> = (0..300_000u32).map(|i| (i * 7) as u16).collect();
    let volume =
        voxcast_core::Volume::new([100, 100, 30], [1.0, 1.0, 1.0], voxcast_core::VoxelData::U16(values)).unwrap();
    let entry = voxcast_server::entry::VolumeEntry::new(
        "big".into(),
        voxcast_server::entry::Source::File,
        "raw".into(),
        volume.clone(),
        vec![],
    );
    s.volumes.insert(entry).unwrap();
    let r = get(&app(s), "/api/volumes/big/data").await;
    assert_eq!(r.body, vxcv::encode(&volume));
}

#[tokio::test]
async fn raw_upload_messages_speak_the_api_not_the_library() {
    let (_, app) = crate::common::router();
    let r = post(&app, "/api/volumes?name=x.raw", "x/y", vec![1u8; 64]).await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    assert_eq!(r.error(), ("invalid_parameter".into(), Some("dims".into())));
    let m = r.json()["error"]["message"].as_str().unwrap().to_owned();
    assert!(m.contains("dims=X,Y,Z&type=T") && !m.contains("RawSpec"), "{m}");
    let r = post(
        &app,
        "/api/volumes?name=x.raw&dims=2,2,2&type=uint8&header_bytes=18446744073709551615",
        "x/y",
        vec![1u8; 64],
    )
    .await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    assert_eq!(r.error(), ("invalid_parameter".into(), Some("header_bytes".into())));
    let m = r.json()["error"]["message"].as_str().unwrap().to_owned();
    assert!(m.contains("header_bytes = 18446744073709551615") && m.contains("64 bytes"), "{m}");
}

#[tokio::test]
async fn a_compressed_upload_declaring_more_than_the_budget_is_refused_from_its_header() {
    // The crash: a small gzip stream behind a header declaring far more voxels than the
    // budget. The parsers get the budget and refuse from the header, before inflating anything
    // (the stream here would inflate to 1 GiB of zeros if they did not).
    let zeros = {
        use std::io::Write;
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        let chunk = vec![0u8; 1 << 20];
        for _ in 0..1024 {
            e.write_all(&chunk).unwrap();
        }
        e.finish().unwrap()
    };
    let mut body = b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1024 1024 1024\nencoding: gzip\n\n".to_vec();
    body.extend_from_slice(&zeros);
    assert!(body.len() < 2 << 20, "the attack body is {} bytes", body.len());
    for config in
        [Config { max_upload_volume_bytes: 8 << 20, ..config() }, Config { max_volume_bytes: 8 << 20, ..config() }]
    {
        let s = state_with(config);
        let app = app(s.clone());
        let t = std::time::Instant::now();
        let r = post(&app, "/api/volumes?name=bomb.nrrd", "application/octet-stream", body.clone()).await;
        assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE, "{:?}", r.json());
        let message = r.json()["error"]["message"].as_str().unwrap_or_default().to_owned();
        assert!(message.contains("1073741824") && message.contains("budget"), "{message}");
        assert!(t.elapsed() < std::time::Duration::from_secs(2), "took {:?}", t.elapsed());
        assert_eq!(s.volumes.list().len(), 1, "nothing was added");
    }
}
