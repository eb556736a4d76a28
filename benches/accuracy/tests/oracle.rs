//! `accuracy --oracle`: the oracle path end to end on a small analytic volume, and on the small
//! MRI head of the shared data.

use glam::Vec3;
use voxcast_accuracy::measure::{self, Picture};
use voxcast_accuracy::oracle::{self, Config, Oracle, REFERENCE};
use voxcast_accuracy::scenes::iso_shell;
use voxcast_core::procedural::{Field, sample_field};
use voxcast_core::{Pipeline, Preset, RenderSettings, TransferFunction, Volume};

fn tiny() -> Config {
    Config { size: 24, views: 2, budgets: vec![20.0, 30.0, 60.0], frames: 1, ..Config::default() }
}

/// The checks every oracle run must pass, against renders made here.
fn check(o: &Oracle, volume: &Volume, tf: &TransferFunction) {
    let c = &o.config;
    assert_eq!(o.rows.len(), voxcast_core::Reconstruction::ALL.len() * c.steps.len());
    assert!(o.rows.iter().all(|r| r.psnr.is_finite() && r.seconds > 0.0), "{:?}", o.rows);
    // The reference: halved from the start down to the floor at most; converged only when its last
    // halving changed no deciding frame by the tolerance.
    let r = &o.reference;
    assert!((oracle::REFERENCE_FLOOR..=oracle::REFERENCE_START).contains(&r.step), "{r:?}");
    let last = r.halvings.last().expect("at least the first halving");
    assert_eq!(r.converged, last.converged && last.step == r.step, "{r:?}");
    assert_eq!(last.converged, last.max_change_db < oracle::CONVERGED_DB, "{r:?}");
    assert!(r.halvings.iter().rev().skip(1).all(|h| !h.converged), "halving stops at the first pass: {r:?}");
    // The reported PSNRs are those of a frame against the reference rendered again here.
    let render = |recon, step| -> Vec<Picture> {
        o.views
            .iter()
            .map(|v| {
                let s = RenderSettings {
                    width: c.size,
                    height: c.size,
                    pipeline: Pipeline::Fused,
                    reconstruction: recon,
                    step,
                    ..RenderSettings::default()
                };
                Picture::from_image(&voxcast_core::render(volume, tf, v, &s).unwrap().image)
            })
            .collect()
    };
    let reference = render(REFERENCE, r.step);
    let psnr = |p: &[Picture]| {
        let mse = p.iter().zip(&reference).map(|(a, b)| a.error(b).mse).sum::<f64>() / p.len() as f64;
        measure::psnr(mse.sqrt())
    };
    assert_eq!(o.budgets.len(), c.budgets.len());
    for b in &o.budgets {
        let meeting: Vec<_> = o.rows.iter().filter(|r| r.psnr >= f64::from(b.budget_db)).collect();
        match &b.oracle {
            Some(pick) => {
                assert!(pick.psnr >= f64::from(b.budget_db), "{b:?}");
                assert!(meeting.iter().all(|r| r.seconds >= pick.seconds), "not the cheapest meeting row: {b:?}");
                assert!(o.rows.contains(pick), "the pick is a row of the grid");
                let again = psnr(&render(pick.reconstruction, pick.step));
                assert!((again - pick.psnr).abs() < 1e-9, "{b:?}: {again} dB measured here");
            }
            None => assert!(meeting.is_empty(), "{b:?}"),
        }
        // Auto's pick is the shipped model's on the measured features, measured like the rows.
        let choice = voxcast_core::quality::choose(volume, tf, b.budget_db).unwrap();
        assert_eq!((b.choice.reconstruction, b.choice.step), (choice.reconstruction, choice.step));
        assert_eq!((b.auto.reconstruction, b.auto.step), (choice.reconstruction, choice.step));
        let again = psnr(&render(choice.reconstruction, choice.step));
        assert!((again - b.auto.psnr).abs() < 1e-9, "{b:?}: {again} dB measured here");
        assert_eq!(b.met(), b.auto.psnr >= f64::from(b.budget_db));
        assert_eq!(b.ratio().is_some(), b.oracle.is_some());
    }
    // Per view and budget: probed auto is the core's probing of that view, and every frame is
    // measured in that view against the reference rendered here.
    assert_eq!(o.cases.len(), c.probes.len() * o.views.len() * c.budgets.len());
    let features = voxcast_core::quality::SceneFeatures::measure(volume, tf);
    for case in &o.cases {
        let s = RenderSettings { width: c.size, height: c.size, parallel: false, ..RenderSettings::default() };
        let probed = voxcast_core::quality_probe::choose_by_probe_with(
            &case.probe,
            volume,
            tf,
            &o.views[case.view],
            &s,
            &features,
            case.budget_db,
        )
        .unwrap();
        assert_eq!(case.probed, probed);
        let view_psnr = |recon, step| {
            let p = &render(recon, step)[case.view];
            measure::psnr(p.error(&reference[case.view]).mse.sqrt())
        };
        let a = &case.probe_auto;
        assert_eq!((a.reconstruction, a.step), (probed.choice.reconstruction, probed.choice.step));
        assert!((view_psnr(a.reconstruction, a.step) - a.psnr).abs() < 1e-9, "{case:?}");
        if let Some(pick) = &case.oracle {
            assert!(pick.psnr >= f64::from(case.budget_db), "{case:?}");
            assert!((view_psnr(pick.reconstruction, pick.step) - pick.psnr).abs() < 1e-9, "{case:?}");
        }
        assert_eq!(case.probe_ratio().is_some(), case.oracle.is_some());
        assert!(case.probe_seconds > 0.0, "{case:?}");
    }
    let summary = oracle::summary(&[o.clone(), o.clone()]);
    assert!(summary.starts_with("# Summary over 2 volumes"), "{summary}");
    for b in &c.budgets {
        let rows = summary.lines().filter(|l| l.contains(&format!(" | {b} | "))).count();
        assert_eq!(rows, c.probes.len(), "one row per way of probing and budget {b}:\n{summary}");
    }
    let md = o.markdown();
    for needle in
        ["## Converged reference", "## Every fused reconstruction and step", "## Per budget", "| budget (dB) |"]
    {
        assert!(md.contains(needle), "{needle:?} missing from\n{md}");
    }
    let json = o.json();
    assert_eq!(json["budgets"].as_array().unwrap().len(), c.budgets.len());
    assert_eq!(json["reference"]["step"].as_f64().unwrap() as f32, r.step);
    assert_eq!(json["rows"].as_array().unwrap().len(), o.rows.len());
}

#[test]
fn the_oracle_picks_the_cheapest_configuration_that_meets_each_budget() {
    let field = Field::SphereDistance { centre: Vec3::ZERO };
    let volume = sample_field(&field, [20; 3]);
    let tf = iso_shell(volume.value_range(), 0.7, 0.1, 0.8, [0.95, 0.75, 0.55]);
    let o = oracle::run(&volume, &tf, "sphere 20³", "iso shell", &tiny()).unwrap();
    check(&o, &volume, &tf);
    // 20 dB is met by some configuration and 60 dB by none but the reference's own frames.
    assert!(o.budgets[0].oracle.is_some(), "{:?}", o.budgets[0]);
}

#[test]
fn out_of_range_budgets_and_empty_grids_are_refused() {
    let volume = sample_field(&Field::SphereDistance { centre: Vec3::ZERO }, [8; 3]);
    let tf = Preset::MlIso.transfer_function();
    let e = oracle::run(&volume, &tf, "v", "t", &Config { budgets: vec![5.0], ..tiny() }).unwrap_err();
    assert!(e.to_string().contains("budget_db"), "{e}");
    let e = oracle::run(&volume, &tf, "v", "t", &Config { steps: Vec::new(), ..tiny() }).unwrap_err();
    assert!(e.to_string().contains("steps"), "{e}");
}

#[test]
fn the_oracle_on_the_small_mri_head_of_the_shared_data() {
    let Some(data) = voxcast_accuracy::shared_data() else {
        assert!(std::env::var_os("CI").is_none(), "CI is set but ../shared/data is missing");
        eprintln!("SKIPPED the_oracle_on_the_small_mri_head_of_the_shared_data: ../shared/data not found");
        return;
    };
    let volume = voxcast_accuracy::load_volume(&data.join("mri-head-small/HeadMRVolume.mhd")).unwrap();
    let tf = Preset::CtSkin.transfer_function();
    let o = oracle::run(&volume, &tf, "HeadMRVolume.mhd", "ct-skin", &Config { views: 1, ..tiny() }).unwrap();
    check(&o, &volume, &tf);
}
