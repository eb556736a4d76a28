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
    let cli = crate::common::decode_png(&std::fs::read(&out).unwrap()).1;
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

/// `voxcast` with no subcommand serves the embedded phantom, loads `--volume` files, and stops
/// cleanly on SIGTERM.
#[cfg(unix)]
#[test]
fn serve_is_the_default_and_stops_on_sigterm() {
    use std::io::{BufRead, BufReader, Read, Write};
    let dir = std::env::temp_dir().join(format!("voxcast-serve-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("cube_4x4x4_uint8.raw"), [7u8; 64]).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_voxcast"))
        .args(["--addr", "127.0.0.1:0", "--web-dir", "/nonexistent", "--store", "none", "--volume"])
        .arg(dir.join("cube_4x4x4_uint8.raw"))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut addr = None;
    let mut line = String::new();
    while stderr.read_line(&mut line).unwrap() > 0 {
        if let Some(rest) = line.split("listening on http://").nth(1) {
            addr = Some(rest.split('/').next().unwrap().to_owned());
            break;
        }
        line.clear();
    }
    let addr = addr.expect("the server said where it listens");
    let request = |path: &str| {
        let mut s = std::net::TcpStream::connect(&addr).unwrap();
        write!(s, "GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").unwrap();
        let mut out = Vec::new();
        s.read_to_end(&mut out).unwrap();
        String::from_utf8_lossy(&out).into_owned()
    };
    let volumes = request("/api/volumes");
    assert!(volumes.starts_with("HTTP/1.1 200"), "{volumes}");
    assert!(volumes.contains("\"id\":\"head-phantom\"") && volumes.contains("\"id\":\"cube-4x4x4-uint8\""));
    let png = request("/api/render?width=64&height=64");
    assert!(png.starts_with("HTTP/1.1 200") && png.contains("content-type: image/png"), "{}", &png[..200]);
    let status = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let exit = child.wait().unwrap();
    let mut rest = String::new();
    stderr.read_to_string(&mut rest).unwrap();
    assert!(exit.success(), "exit {exit:?}: {rest}");
    assert!(rest.contains("stopped"), "{rest}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn render_command_with_a_bad_volume_file_exits_with_an_error_not_a_panic() {
    let dir = std::env::temp_dir().join(format!("voxcast-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases: [(&str, &[u8]); 3] = [
        // The attack of issue 12: a data-file list whose step overflows.
        (
            "overflow.nhdr",
            b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: s%d.raw 0 -9223372036854775808 -1\n\n",
        ),
        ("truncated.nrrd", b"NRRD0004\ntype: uint16\ndimension: 3\nsizes: 9 9 9\nencoding: raw\n\n\x01\x02"),
        ("garbage.nii", b"\x00\x01not a nifti header"),
    ];
    for (name, bytes) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_voxcast"))
            .args(["render", "--out"])
            .arg(dir.join("x.png"))
            .arg("--volume")
            .arg(&path)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: exit {:?}, {err}", out.status);
        assert!(err.contains(name), "{name}: the error names the file: {err}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}
