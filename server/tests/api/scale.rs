//! Volumes bigger than a frame's budget: Levoy's RGBO volume is refused before it is built when
//! it would exceed the RGBO budget, and a fused render builds no cache beyond the macrocell
//! ranges (the B-spline coefficients, 4 bytes a voxel, only when that reconstruction is asked).

use crate::common::{config, get, small_phantom};
use axum::http::StatusCode;
use voxcast_server::{AppState, Config, app};

fn with_rgbo_budget(bytes: usize) -> (AppState, axum::Router) {
    let s = AppState::new(Config { rgbo_cache_bytes: bytes, ..config() });
    s.volumes.insert(small_phantom()).unwrap();
    (s.clone(), app(s))
}

#[tokio::test]
async fn levoy_is_refused_when_its_rgbo_volume_exceeds_the_budget() {
    let voxels = 32 * 32 * 16;
    // Room for the u8 RGBO volume (4 bytes a voxel) but not the f32 one (16).
    let (s, app) = with_rgbo_budget(voxels * 4);
    let ok = get(&app, "/api/render?width=16&height=16&pipeline=levoy").await;
    assert_eq!(ok.status, StatusCode::OK, "{}", String::from_utf8_lossy(&ok.body));
    assert_eq!(ok.header("x-rgbo-bytes"), (voxels * 4).to_string());
    let r = get(&app, "/api/render?width=16&height=16&pipeline=levoy&rgbo=f32").await;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE);
    let (code, field) = r.error();
    assert_eq!((code.as_str(), field.as_deref()), ("too_large", Some("pipeline")));
    let message = r.json()["error"]["message"].as_str().unwrap().to_owned();
    assert!(message.contains(&(voxels * 16).to_string()) && message.contains("--rgbo-cache-mb"), "{message}");
    assert_eq!(s.cache.stats().misses, 1, "the refused render built nothing");
    // One byte short of the u8 volume: refused too; the fused pipeline still renders.
    let (_, app) = with_rgbo_budget(voxels * 4 - 1);
    assert_eq!(get(&app, "/api/render?width=16&height=16&pipeline=levoy").await.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(get(&app, "/api/render?width=16&height=16&pipeline=fused").await.status, StatusCode::OK);
}

#[tokio::test]
async fn a_fused_render_builds_only_the_macrocell_ranges() {
    let (s, app) = with_rgbo_budget(0);
    let r = get(&app, "/api/render?width=32&height=32&pipeline=fused").await;
    assert_eq!(r.status, StatusCode::OK);
    let entry = s.volumes.get("head-phantom").unwrap();
    assert!(!entry.volume.bspline_built(), "no B-spline coefficients unasked");
    // Two f32 ranges a macrocell (plain and with an apron), on the volume's grid.
    let cells = voxcast_core::macrocell::MacroGrid::of(entry.volume.dims()).count();
    assert_eq!(entry.volume.cached_bytes(), cells * 16, "{} bytes cached", entry.volume.cached_bytes());
    assert_eq!(s.cache.stats().bytes, 0);
    // The render's classification of macrocells is kept for the next of the same transfer
    // function (another view, another step), and made anew for another. It holds eight reach
    // maps, one per octant of ray directions, a byte a macrocell each.
    assert_eq!((entry.classified.made(), entry.classified.byte_size()), (1, 8 * cells));
    let again = get(&app, "/api/render?width=32&height=32&pipeline=fused&azimuth=70&step=0.7").await;
    assert_eq!(again.status, StatusCode::OK);
    assert_eq!(entry.classified.made(), 1);
    let other = get(&app, "/api/render?width=32&height=32&pipeline=fused&preset=ramp").await;
    assert_eq!(other.status, StatusCode::OK);
    assert_eq!(entry.classified.made(), 2);
    let plain = get(&app, "/api/render?width=32&height=32&pipeline=fused&azimuth=70&step=0.7&empty_space=off").await;
    assert_eq!(plain.status, StatusCode::OK);
    assert_eq!(entry.classified.made(), 2, "no leaping, nothing classified");
}
