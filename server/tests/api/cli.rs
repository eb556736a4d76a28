//! `voxcast render`: the same parameters and the same pixels as `GET /api/render`.

use crate::common::get;
use std::process::Command;
use voxcast_server::{AppState, app};

#[tokio::test]
async fn render_command_writes_the_png_the_server_serves() {
    let out = std::env::temp_dir().join(format!("voxcast-cli-{}.png", std::process::id()));
    let status = Command::new(env!("CARGO_BIN_EXE_voxcast"))
        .args(["render", "--out"])
        .arg(&out)
        .args(["width=80", "height=60", "pipeline=levoy", "azimuth=120", "preset=ct-skin-bone", "step=0.8"])
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    assert!(String::from_utf8_lossy(&status.stderr).contains("levoy 80x60"));
    let cli = image::open(&out).unwrap().to_rgba8().into_raw();
    // The embedded phantom at full size, as `voxcast serve` holds it.
    let app = app(AppState::with_default_volume(crate::common::config()));
    let r = get(&app, "/api/render?width=80&height=60&pipeline=levoy&azimuth=120&preset=ct-skin-bone&step=0.8").await;
    assert!(r.rgba().2 == cli, "the CLI and the server render differently");
    std::fs::remove_file(out).unwrap();
}

#[test]
fn render_command_reports_bad_parameters() {
    let out = Command::new(env!("CARGO_BIN_EXE_voxcast"))
        .args(["render", "--out", "/nonexistent/x.png", "zoom=0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("zoom = 0 is outside") && err.contains("[0.01, 1000]"), "{err}");
    let out =
        Command::new(env!("CARGO_BIN_EXE_voxcast")).args(["render", "--out", "x.png", "novalue"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("KEY=VALUE"));
}
