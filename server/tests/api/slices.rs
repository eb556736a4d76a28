//! Per-volume defaults and presets in the listing and in renders, and `GET /api/slice`.

use crate::common::{get, state};
use axum::http::StatusCode;
use voxcast_core::slice::{Convention, SliceAxis, render_slice};
use voxcast_core::window::Window;
use voxcast_core::{Modality, Volume, VoxelData};
use voxcast_server::app;
use voxcast_server::entry::{Source, VolumeEntry};

/// A 24 x 20 x 16 CT in HU: air (-1000) around a ball of soft tissue (40) with a bone core
/// (1000), plus a +-10 HU ripple so it is not a label map.
fn ct_hu(name: &str, bone: f32) -> VolumeEntry {
    let (nx, ny, nz) = (24, 20, 16);
    let mut data = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let r = ((i as f32 - 11.5).powi(2) + (j as f32 - 9.5).powi(2) + (k as f32 - 7.5).powi(2)).sqrt();
                let base = if r < 3.0 {
                    bone
                } else if r < 7.0 {
                    40.0
                } else {
                    -1000.0
                };
                data.push(base + ((i * 7 + j * 3 + k) % 21) as f32 - 10.0);
            }
        }
    }
    let v = Volume::new([nx, ny, nz], [1.0, 1.0, 1.5], VoxelData::F32(data)).unwrap();
    VolumeEntry::new(name.into(), Source::File, "nrrd".into(), v, vec![])
}

fn grey(reply: &crate::common::Reply) -> (u32, u32, Vec<u8>) {
    assert_eq!(reply.header("content-type"), "image/png");
    let (info, grey) = crate::common::decode_png(&reply.body);
    assert_eq!(
        (info.color_type, info.bit_depth),
        (png::ColorType::Grayscale, png::BitDepth::Eight),
        "an 8-bit grey PNG"
    );
    (info.width, info.height, grey)
}

#[tokio::test]
async fn the_listing_carries_each_volumes_defaults() {
    let s = state();
    s.volumes.insert(ct_hu("ct", 1000.0)).unwrap();
    let stated = ct_hu("stated-mr", 1200.0).with_modality(Some(Modality::Mr));
    s.volumes.insert(stated).unwrap();
    let app = app(s);
    let j = get(&app, "/api/volumes").await.json();
    let vols = j["volumes"].as_array().unwrap();
    let ph = &vols[0];
    assert_eq!(ph["default_preset"], "head-phantom", "the server keeps the phantom's own preset");
    assert_eq!(ph["defaults"]["preset"], "head-phantom");
    assert_eq!(ph["defaults"]["slice_planes"], serde_json::json!(["sagittal", "coronal", "axial"]));
    let ct = &vols[1];
    assert_eq!((ct["modality"].as_str(), ct["default_preset"].as_str()), (Some("ct"), Some("ct-hu-skin-bone")));
    let d = &ct["defaults"];
    assert_eq!((d["modality_source"].as_str(), d["hounsfield"].as_bool()), (Some("inferred"), Some(true)));
    assert_eq!(d["window"], serde_json::json!({ "preset": "ct-soft-tissue", "width": 400.0, "level": 40.0 }));
    assert!(d["zoom"].as_f64().unwrap() >= 0.5);
    let presets: Vec<&str> = d["presets"].as_array().unwrap().iter().map(|p| p.as_str().unwrap()).collect();
    for p in ["ct-hu-skin", "ct-hu-bone", "ct-hu-soft-tissue", "ct-hu-lung", "ct-hu-vessels", "mr-surface", "ct-skin"] {
        assert!(presets.contains(&p), "{p} in {presets:?}");
    }
    assert!(!presets.contains(&"labels"));
    assert!(d["windows"].as_array().unwrap().iter().any(|w| w == "ct-lung"));
    // A file that states MR gets MR defaults whatever its values.
    let mr = &vols[2];
    assert_eq!((mr["modality"].as_str(), mr["default_preset"].as_str()), (Some("mr"), Some("mr-surface")));
    assert_eq!(mr["defaults"]["modality_source"], "file");
    assert_eq!(mr["defaults"]["hounsfield"], false);
}

#[tokio::test]
async fn preset_names_resolve_per_volume() {
    let s = state();
    s.volumes.insert(ct_hu("a", 1000.0)).unwrap();
    s.volumes.insert(ct_hu("b", 2500.0)).unwrap();
    let app = app(s);
    // A HU preset on the phantom (not CT) is refused, naming the field and the phantom's presets.
    let r = get(&app, "/api/render?volume=head-phantom&width=16&height=16&preset=ct-hu-bone").await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    assert_eq!(r.error(), ("preset_not_applicable".to_owned(), Some("preset".to_owned())));
    let j = r.json();
    assert!(j["error"]["message"].as_str().unwrap().contains("Hounsfield"), "{j}");
    assert!(j["error"]["allowed"].as_str().unwrap().contains("mr-surface"), "{j}");
    // On the CTs it renders; the control points are placed per volume, so the ETags differ though
    // the renders are of one preset name.
    let a = get(&app, "/api/render?volume=a&width=16&height=16&preset=ct-hu-bone").await;
    let b = get(&app, "/api/render?volume=b&width=16&height=16&preset=ct-hu-bone").await;
    assert_eq!((a.status, b.status), (StatusCode::OK, StatusCode::OK));
    // Unknown names are refused before any volume is looked at.
    let r = get(&app, "/api/render?volume=a&preset=ct-hu-nope").await;
    assert_eq!(r.error(), ("invalid_parameter".to_owned(), Some("preset".to_owned())));
    // The presets endpoint places every preset for a volume.
    let p = get(&app, "/api/presets?volume=a").await.json();
    let bone = p["presets"].as_array().unwrap().iter().find(|x| x["name"] == "ct-hu-bone").unwrap();
    assert_eq!(bone["placement"], "hounsfield");
    let tf: voxcast_core::TransferFunction = serde_json::from_value(bone["transfer_function"].clone()).unwrap();
    let entry = ct_hu("a", 1000.0);
    let (lo, hi) = entry.volume.value_range();
    assert!((tf.opacity_at((300.0 - lo) / (hi - lo)) - 0.8).abs() < 1e-4, "ct-hu-bone is 0.8 at 300 HU");
    let labels = p["presets"].as_array().unwrap().iter().find(|x| x["name"] == "labels").unwrap();
    assert!(labels["error"].as_str().unwrap().contains("label map"));
    let all = get(&app, "/api/presets").await.json();
    assert_eq!(all["presets"].as_array().unwrap().len(), voxcast_core::presets::NamedPreset::ALL.len());
    assert_eq!(get(&app, "/api/presets?volume=nope").await.status, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn a_slice_is_the_cores_slice_with_an_etag() {
    let s = state();
    s.volumes.insert(ct_hu("ct", 1000.0)).unwrap();
    let app = app(s);
    let entry = ct_hu("ct", 1000.0);
    let (rad, neuro) = (Convention::Radiological, Convention::Neurological);
    for (query, axis, index, window, convention) in [
        ("axis=k&index=7&window=400&level=40", SliceAxis::K, 7, Window { width: 400.0, level: 40.0 }, rad),
        ("axis=i&index=0&window=1800&level=400", SliceAxis::I, 0, Window { width: 1800.0, level: 400.0 }, rad),
        ("axis=coronal&index=19&window_preset=ct-lung", SliceAxis::J, 19, Window { width: 1500.0, level: -600.0 }, rad),
        (
            "axis=k&index=7&window=400&level=40&convention=neurological",
            SliceAxis::K,
            7,
            Window { width: 400.0, level: 40.0 },
            neuro,
        ),
        // Defaults: the middle slice across k, the volume's window (soft tissue), radiological.
        ("", SliceAxis::K, 8, Window { width: 400.0, level: 40.0 }, rad),
    ] {
        let r = get(&app, &format!("/api/slice?volume=ct&{query}")).await;
        assert_eq!(r.status, StatusCode::OK, "{query}: {}", String::from_utf8_lossy(&r.body));
        let want = render_slice(&entry.volume, axis, index, window, convention).unwrap();
        let (w, h, px) = grey(&r);
        assert_eq!((w as usize, h as usize), (want.width, want.height), "{query}");
        assert!(px == want.grey, "{query}: the PNG holds the core's slice bytes");
        assert_eq!(r.header("x-slice-axis"), axis.name());
        assert_eq!(r.header("x-slice-index"), index.to_string());
        let [left, right, top, bottom] =
            voxcast_core::slice::slice_labels(entry.volume.orientation(), axis, convention);
        assert_eq!(r.header("x-orientation-labels"), format!("left={left} right={right} top={top} bottom={bottom}"));
        assert_eq!(r.header("x-slice-convention"), convention.name());
        let tag = r.header("etag").to_owned();
        let again = crate::common::send(
            &app,
            axum::http::Request::get(format!("/api/slice?volume=ct&{query}"))
                .header("if-none-match", &tag)
                .body(axum::body::Body::empty())
                .unwrap(),
        )
        .await;
        assert_eq!(again.status, StatusCode::NOT_MODIFIED);
    }
    let a = get(&app, "/api/slice?volume=ct&index=3").await;
    let b = get(&app, "/api/slice?volume=ct&index=4").await;
    assert_ne!(a.header("etag"), b.header("etag"));
    assert_eq!(get(&app, "/api/slice?volume=ct&axis=axial&index=3").await.header("etag"), a.header("etag"));
    // The CT here is in LPS voxel order: the axial slice is the radiological display.
    assert_eq!(a.header("x-orientation-labels"), "left=R right=L top=A bottom=P");
    let n = get(&app, "/api/slice?volume=ct&index=3&convention=neurological").await;
    assert_eq!(n.header("x-orientation-labels"), "left=L right=R top=A bottom=P");
    assert_ne!(n.header("etag"), a.header("etag"), "the convention is part of the tag");
    // Mirrored left to right, row by row.
    let ((w, _, ra), (_, _, ne)) = (grey(&a), grey(&n));
    let mirrored: Vec<u8> = ra.chunks(w as usize).flat_map(|r| r.iter().rev().copied()).collect();
    assert!(ne == mirrored);
}

#[tokio::test]
async fn bad_slice_requests_name_the_field() {
    let s = state();
    s.volumes.insert(ct_hu("ct", 1000.0)).unwrap();
    let app = app(s);
    for (query, code, field) in [
        ("axis=z", "invalid_parameter", "axis"),
        ("index=16", "out_of_range", "index"),
        ("axis=i&index=24", "out_of_range", "index"),
        ("index=-1", "invalid_parameter", "index"),
        ("index=1.5", "invalid_parameter", "index"),
        ("window=0&level=1", "invalid_parameter", "window"),
        ("window=NaN&level=1", "invalid_parameter", "window"),
        ("window=100", "invalid_parameter", "level"),
        ("level=100", "invalid_parameter", "window"),
        ("window_preset=ct-brain&window=1&level=1", "invalid_parameter", "window_preset"),
        ("window_preset=nope", "invalid_parameter", "window_preset"),
        ("zoom=2", "unknown_parameter", "zoom"),
        ("index=1&index=2", "invalid_parameter", "index"),
        ("convention=upside-down", "invalid_parameter", "convention"),
        ("convention=Radiological", "invalid_parameter", "convention"),
    ] {
        let r = get(&app, &format!("/api/slice?volume=ct&{query}")).await;
        assert_eq!(r.status, StatusCode::BAD_REQUEST, "{query}");
        assert_eq!(r.error(), (code.to_owned(), Some(field.to_owned())), "{query}");
    }
    // A CT window on a volume not in HU.
    let r = get(&app, "/api/slice?volume=head-phantom&window_preset=ct-bone").await;
    assert_eq!(r.error(), ("invalid_parameter".to_owned(), Some("window_preset".to_owned())));
    assert_eq!(get(&app, "/api/slice?volume=nope").await.status, StatusCode::NOT_FOUND);
}
