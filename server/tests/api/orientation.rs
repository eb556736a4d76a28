//! Patient space through the API: the listing shows a volume's orientation, the binary form
//! carries it, renders say which patient direction each image edge shows, and a volume stored
//! permuted renders the axis-aligned one's PNG.

use crate::common::{get, post, router};
use axum::http::StatusCode;
use voxcast_formats::vxcv;
use voxcast_server::entry::{Source, VolumeEntry};
use voxcast_server::orientation::assume;

/// An attached NRRD (uint8) of a small asymmetric block, stored with `space directions`.
fn block_nrrd(dims: [usize; 3], directions: &str, value: impl Fn(usize, usize, usize) -> u8) -> Vec<u8> {
    let mut bytes = format!(
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: {} {} {}\nspace: right-anterior-superior\n\
         space directions: {directions}\nspace origin: (5,6,7)\nencoding: raw\n\n",
        dims[0], dims[1], dims[2]
    )
    .into_bytes();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                bytes.push(value(i, j, k));
            }
        }
    }
    bytes
}

/// 1 inside an L-shaped block of a 12 x 14 x 16 mm box (in LPS mm from its corner), else 0.
fn shape(x: usize, y: usize, z: usize) -> u8 {
    let inside = (2..10).contains(&x) && (3..11).contains(&y) && (2..14).contains(&z);
    let notch = x > 6 && z > 9;
    if inside && !notch { 200 } else { 0 }
}

#[tokio::test]
async fn the_listing_shows_the_orientation_and_the_data_carries_it() {
    let (_, app) = router();
    // RAS (-1, 0, 0) is LPS (+1, 0, 0): i towards the patient's left, and so on.
    let bytes = block_nrrd([12, 14, 16], "(-1,0,0) (0,-1,0) (0,0,1)", shape);
    let r = post(&app, "/api/volumes?name=block.nrrd", "application/octet-stream", bytes).await;
    assert_eq!(r.status, StatusCode::CREATED);
    let v = r.json();
    assert_eq!(v["patient_space"], "LPS");
    assert_eq!(v["axes"], "LPS");
    assert_eq!(v["direction"], serde_json::json!([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]));
    assert_eq!(v["origin"], serde_json::json!([-5.0, -6.0, 7.0]));
    assert_eq!(v["centre"], serde_json::json!([0.5, 0.5, 14.5]));
    assert_eq!(v["oblique"], false);
    assert!(v["notes"].as_array().unwrap().iter().any(|n| n.as_str().unwrap().contains("RAS frame")), "{v}");

    let oblique = block_nrrd([12, 14, 16], "(0.6,0.8,0) (-0.8,0.6,0) (0,0,2)", shape);
    let r = post(&app, "/api/volumes?name=oblique.nrrd", "application/octet-stream", oblique).await;
    let v = r.json();
    assert_eq!(v["oblique"], true);
    assert_eq!(v["axes"], "ALS");
    let id = v["id"].as_str().unwrap().to_owned();
    let listed = get(&app, &format!("/api/volumes/{id}")).await.json();
    assert_eq!(listed["direction"], v["direction"]);
    let data = get(&app, &format!("/api/volumes/{id}/data")).await;
    let decoded = vxcv::decode(&data.body).unwrap();
    assert_eq!(decoded.orientation().code(), "ALS");
    assert_eq!(decoded.orientation().origin().to_array(), [-5.0, -6.0, 7.0]);
}

#[tokio::test]
async fn renders_label_their_edges_and_a_permuted_volume_renders_the_aligned_png() {
    let (_, app) = router();
    let aligned = block_nrrd([12, 14, 16], "(-1,0,0) (0,-1,0) (0,0,1)", shape);
    // The same block stored with i along z, j along x, k along y (LPS), in that voxel order.
    let permuted = block_nrrd([16, 12, 14], "(0,0,1) (-1,0,0) (0,-1,0)", |i, j, k| shape(j, k, i));
    let a = post(&app, "/api/volumes?name=aligned.nrrd", "application/octet-stream", aligned).await.json();
    let b = post(&app, "/api/volumes?name=permuted.nrrd", "application/octet-stream", permuted).await.json();
    assert_eq!(b["axes"], "SLP");
    assert_ne!(a["content_hash"], b["content_hash"]);
    for view in ["", "&azimuth=40&elevation=-30", "&azimuth=170&elevation=60&up=-y", "&pipeline=levoy&azimuth=10"] {
        let q = |id: &serde_json::Value| {
            format!("/api/render?volume={}&width=48&height=40&preset=ct-skin{view}", id.as_str().unwrap())
        };
        let (ra, rb) = (get(&app, &q(&a["id"])).await, get(&app, &q(&b["id"])).await);
        assert_eq!(ra.status, StatusCode::OK);
        let (_, _, pa) = ra.rgba();
        let (_, _, pb) = rb.rgba();
        let max = pa.iter().zip(&pb).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
        assert!(max <= 1, "{view}: max difference {max}");
        assert!(pa.chunks(4).filter(|p| p[0] > 30).count() > 100, "{view}: the block is visible");
        assert_eq!(ra.header("x-orientation-labels"), rb.header("x-orientation-labels"));
    }
    let r = get(&app, &format!("/api/render?volume={}&width=16&height=16", a["id"].as_str().unwrap())).await;
    assert_eq!(r.header("x-orientation-labels"), "left=R right=L top=S bottom=I", "the default view faces the patient");
    let r = get(&app, "/api/render?width=16&height=16&azimuth=0&elevation=0").await;
    assert_eq!(r.header("x-orientation-labels"), "left=A right=P top=S bottom=I", "from the patient's left");
    let r = get(&app, "/api/render?width=16&height=16&elevation=90").await;
    assert_eq!(r.header("x-orientation-labels"), "left=R right=L top=P bottom=A", "from above, the face at the bottom");
    let r = get(&app, "/api/render?width=16&height=16&up=-z&azimuth=90&elevation=0").await;
    assert_eq!(r.header("x-orientation-labels"), "left=L right=R top=I bottom=S", "up=-z turns the view over");
}

#[test]
fn an_orientation_given_on_the_command_line_replaces_the_files() {
    let v = voxcast_core::Volume::new([2, 3, 4], [1.0, 1.0, 2.0], voxcast_core::VoxelData::U8(vec![1; 24])).unwrap();
    let entry = VolumeEntry::new("CThead".into(), Source::File, "NRRD".into(), v, vec![]);
    let before = entry.hash;
    let e = assume(entry, "LPI").unwrap();
    assert_eq!(e.volume.orientation().code(), "LPI");
    assert_ne!(e.hash, before, "the content hash (ETag) covers the orientation");
    assert!(e.notes.iter().any(|n| n.contains("command line") && n.contains("LPS")), "{:?}", e.notes);
    let v = voxcast_core::Volume::new([1, 1, 1], [1.0; 3], voxcast_core::VoxelData::U8(vec![1])).unwrap();
    for bad in ["LPX", "LLS", "LP", ""] {
        let entry = VolumeEntry::new("x".into(), Source::File, "NRRD".into(), v.clone(), vec![]);
        assert!(assume(entry, bad).is_err(), "{bad}");
    }
    assert!(voxcast_server::orientation::parse_assumed(&["CThead".into()]).is_err());
    assert_eq!(
        voxcast_server::orientation::parse_assumed(&["CThead=lpi".into()]).unwrap(),
        [("CThead".into(), "lpi".into())]
    );
}
