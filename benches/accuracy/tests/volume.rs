//! `accuracy --volume FILE`: the real-scan study on any file the formats crate reads.

use std::path::PathBuf;
use voxcast_accuracy::{Sweep, run_volume};
use voxcast_core::{OrbitCamera, Preset};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("voxcast-accuracy-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sweep() -> Sweep {
    Sweep { width: 40, height: 40, steps: vec![0.5, 2.0], reference_step: 0.25, views: 1 }
}

#[test]
fn a_synthetic_nrrd_gets_a_pareto_front_and_auto_picks() {
    let dir = temp_dir("volume");
    // A ball of u8 values written as an attached NRRD.
    let n = 20usize;
    let mut bytes =
        format!("NRRD0004\ntype: uchar\ndimension: 3\nsizes: {n} {n} {n}\nspacings: 1 1 1\nencoding: raw\n\n")
            .into_bytes();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let c = |v: usize| v as f32 - (n as f32 - 1.0) / 2.0;
                let r = (c(i).powi(2) + c(j).powi(2) + c(k).powi(2)).sqrt();
                bytes.push((255.0 * (1.0 - r / 10.0).clamp(0.0, 1.0)) as u8);
            }
        }
    }
    let file = dir.join("ball.nrrd");
    std::fs::write(&file, bytes).unwrap();
    let r = run_volume(&file, Preset::CtSkin.transfer_function(), OrbitCamera::default(), &sweep(), 1, &dir).unwrap();
    assert_eq!(r.result.scene.volume.dims(), [10, 10, 10], "reduced by 2");
    assert!(r.result.rows.iter().any(|row| row.pareto));
    assert_eq!(r.result.auto.len(), voxcast_accuracy::auto::BUDGETS_DB.len());
    assert!(
        r.result.rows.iter().all(|row| row.psnr.is_finite() && row.psnr > 5.0),
        "{:?}",
        r.result.rows.iter().map(|r| r.psnr).collect::<Vec<_>>()
    );
    let md = std::fs::read_to_string(dir.join("accuracy-volume.md")).unwrap();
    assert!(md.contains("**Pareto front**") && md.contains("## Auto's picks"), "{md}");
    assert!(dir.join("accuracy-volume-psnr.svg").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_missing_or_unreadable_file_is_a_clear_error() {
    let dir = temp_dir("volume-bad");
    let err = run_volume(
        &dir.join("nope.nrrd"),
        Preset::CtSkin.transfer_function(),
        OrbitCamera::default(),
        &sweep(),
        1,
        &dir,
    )
    .unwrap_err();
    assert!(err.to_string().contains("nope.nrrd"), "{err}");
    std::fs::write(dir.join("junk.nrrd"), b"not a volume").unwrap();
    let err = run_volume(
        &dir.join("junk.nrrd"),
        Preset::CtSkin.transfer_function(),
        OrbitCamera::default(),
        &sweep(),
        1,
        &dir,
    )
    .unwrap_err();
    assert!(err.to_string().contains("junk.nrrd"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_small_mri_head_of_the_shared_data() {
    let Some(data) = voxcast_accuracy::shared_data() else {
        assert!(std::env::var_os("CI").is_none(), "CI is set but ../shared/data is missing");
        eprintln!("SKIPPED the_small_mri_head_of_the_shared_data: ../shared/data not found");
        return;
    };
    let dir = temp_dir("volume-mri");
    let file = data.join("mri-head-small/HeadMRVolume.mhd");
    let r = run_volume(&file, Preset::CtSkin.transfer_function(), OrbitCamera::default(), &sweep(), 1, &dir).unwrap();
    assert_eq!(r.result.scene.volume.dims(), [24, 31, 21]);
    assert!(r.result.rows.iter().any(|row| row.pareto));
    assert!(r.text.contains("**Pareto front**"));
    let _ = std::fs::remove_dir_all(&dir);
}
