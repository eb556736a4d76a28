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
        if let (Some(one), Some(eight), Some(alone)) = (case.probes_over(1), case.probes_over(8), case.frame_ratio()) {
            // Frames of a bucket share its probes: per frame they cost less, never less than the frame.
            assert!(one > eight && eight > alone, "{case:?}");
            assert_eq!(case.probe_ratio(), Some(one));
        }
    }
    assert!(o.features_seconds > 0.0 && o.prefilter_seconds > 0.0, "{} {}", o.features_seconds, o.prefilter_seconds);
    assert!(volume.bspline_built(), "the run builds the coefficients before it times probes");
    let summary = oracle::summary(&[o.clone(), o.clone()]);
    assert!(summary.starts_with("# Summary over 2 volumes"), "{summary}");
    for b in &c.budgets {
        let at = |l: &&str| l.contains(&format!(" | {b} | "));
        let held = |l: &&str| l.starts_with("| in sample |") || l.starts_with("| out of sample |");
        let rows = summary.lines().filter(|l| at(l) && !held(l)).count();
        assert_eq!(rows, c.probes.len(), "one row per way of probing and budget {b}:\n{summary}");
        assert_eq!(summary.lines().filter(|l| at(l) && held(l)).count(), 2, "in and out of sample at {b}:\n{summary}");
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

/// The oracle on a 16³ sphere at 20 dB, probing each of `probes` ways.
fn sphere_at_20_db(probes: Vec<voxcast_core::quality_probe::ProbeConfig>) -> Oracle {
    let field = Field::SphereDistance { centre: Vec3::ZERO };
    let volume = sample_field(&field, [16; 3]);
    let tf = iso_shell(volume.value_range(), 0.7, 0.1, 0.8, [0.95, 0.75, 0.55]);
    oracle::run(&volume, &tf, "sphere 16³", "iso shell", &Config { budgets: vec![20.0], probes, ..tiny() }).unwrap()
}

/// Copies of `o`'s cases that have an oracle, the oracle's time set to one second.
fn with_oracle_at_one_second(o: &Oracle) -> impl Iterator<Item = oracle::Case> + '_ {
    o.cases.iter().filter(|c| c.oracle.is_some()).map(|c| {
        let mut c = c.clone();
        c.oracle.as_mut().unwrap().seconds = 1.0;
        c
    })
}

#[test]
fn frames_a_bucket_is_the_fewest_frames_sharing_the_probes_for_the_time_targets() {
    let o = sphere_at_20_db(tiny().probes);
    let timed = |frame: f64, probes: f64| -> Vec<oracle::Case> {
        with_oracle_at_one_second(&o)
            .map(|mut c| {
                c.probe_auto.seconds = frame;
                c.probe_seconds = probes;
                c
            })
            .collect()
    };
    let fewest = |cases: &[oracle::Case]| oracle::frames_a_bucket(&cases.iter().collect::<Vec<_>>());
    assert!(!timed(1.0, 0.0).is_empty(), "the sphere has an oracle at 20 dB");
    // 1 + 1 / k <= 1.3 from k = 4 on (1.33 at 3); the worst is the same, under 2.
    assert_eq!(fewest(&timed(1.0, 1.0)), Some(4));
    assert_eq!(fewest(&timed(1.0, 0.0)), Some(1));
    // A frame over the target is never amortised into it.
    assert_eq!(fewest(&timed(1.5, 0.0)), None);
    assert_eq!(fewest(&timed(1.0, 1e9)), None, "nor probes too dear for the most frames tried");
    // The worst case decides: 1.5 + 1.5 / k <= 2 from k = 3; the others' median is 1.25 from k = 1.
    let mut mixed = [timed(1.0, 0.25), timed(1.0, 0.25), timed(1.0, 0.25)].concat();
    mixed[0].probe_auto.seconds = 1.5;
    mixed[0].probe_seconds = 1.5;
    assert_eq!(fewest(&mixed), Some(3));
    assert_eq!(fewest(&[]), None);
}

#[test]
fn the_way_of_probing_is_picked_by_its_met_share_then_its_frames_a_bucket_then_its_median_time() {
    let other = voxcast_core::quality_probe::ProbeConfig {
        pixels: 16,
        reference_step: 0.25,
        margin_db: 1.0,
        steps_per_octave: 2,
        confidence_z: 1.0,
    };
    let o = sphere_at_20_db(vec![voxcast_core::quality_probe::ProbeConfig::SHIPPED, other]);
    // Every case meets 20 dB at a time over the oracle's of 1 + probes; `miss` of the other way's
    // cases miss it.
    let set = |shipped_probes: f64, other_probes: f64, shipped_miss: usize, other_miss: usize| -> Vec<oracle::Case> {
        let (mut a, mut b) = (0, 0);
        with_oracle_at_one_second(&o)
            .map(|mut c| {
                c.probe_auto.seconds = 1.0;
                let shipped = c.probe == voxcast_core::quality_probe::ProbeConfig::SHIPPED;
                c.probe_seconds = if shipped { shipped_probes } else { other_probes };
                let (seen, misses) = if shipped { (&mut a, shipped_miss) } else { (&mut b, other_miss) };
                let miss = *seen < misses;
                *seen += 1;
                c.probe_auto.psnr = if miss { 18.0 } else { 20.0 };
                c
            })
            .collect()
    };
    let pick = |cases: Vec<oracle::Case>| oracle::pick_probe(&cases.iter().collect::<Vec<_>>());
    let n = set(0.0, 0.0, 0, 0).len() / 2;
    assert!(n >= 1, "both ways have cases with an oracle");
    assert_eq!(pick(set(1.0, 0.5, 0, 0)), Some(other), "both meet: the faster");
    assert_eq!(pick(set(0.5, 1.0, 0, 0)), Some(voxcast_core::quality_probe::ProbeConfig::SHIPPED));
    assert_eq!(
        pick(set(1.0, 0.5, 0, n)),
        Some(voxcast_core::quality_probe::ProbeConfig::SHIPPED),
        "a way that misses is not chosen"
    );
    assert_eq!(
        pick(set(1.0, 0.5, n, n)),
        Some(voxcast_core::quality_probe::ProbeConfig::SHIPPED),
        "none meets: the first most met"
    );
    if n >= 2 {
        assert_eq!(pick(set(0.5, 1.0, n, 1)), Some(other), "none meets: the one met more often");
    }
    // Fewer frames a bucket beats a lower median: the shipped way's first case takes a frame of
    // 2.5x the oracle's (no number of frames brings it under 2x) at no probe cost, the other
    // way's every case 1x with probes of 0.9x (1.9x, three frames a bucket).
    let mut slow_once = set(0.0, 0.9, 0, 0);
    let first = slow_once.iter().position(|c| c.probe == voxcast_core::quality_probe::ProbeConfig::SHIPPED).unwrap();
    slow_once[first].probe_auto.seconds = 2.5;
    let way = |p| slow_once.iter().filter(|c| c.probe == p).collect::<Vec<_>>();
    let median = |p| {
        let mut r: Vec<f64> = way(p).iter().filter_map(|c| c.probe_ratio()).collect();
        r.sort_by(f64::total_cmp);
        (r[(r.len() - 1) / 2] + r[r.len() / 2]) / 2.0
    };
    assert!(
        median(voxcast_core::quality_probe::ProbeConfig::SHIPPED) < median(other),
        "the shipped way is faster at the median"
    );
    assert_eq!(oracle::frames_a_bucket(&way(voxcast_core::quality_probe::ProbeConfig::SHIPPED)), None);
    assert_eq!(oracle::frames_a_bucket(&way(other)), Some(3));
    assert_eq!(pick(slow_once.clone()), Some(other), "the way that meets the time targets in fewer frames");
    // When neither way gets there, the lower worst frame alone beats a lower median: the other
    // way's frames at 2.2x the oracle's (median 2.2), the shipped way's at 2.5x once (median 1.75).
    let mut neither = slow_once;
    for c in neither.iter_mut().filter(|c| c.probe == other) {
        c.probe_auto.seconds = 2.2;
        c.probe_seconds = 0.0;
    }
    assert_eq!(oracle::frames_a_bucket(&neither.iter().filter(|c| c.probe == other).collect::<Vec<_>>()), None);
    assert_eq!(pick(neither), Some(other), "the way whose frame alone is nearer the target");
    // Equal frames a bucket: the way that meets the budget more often, though slower. Ten copies
    // of the cases, so that one miss leaves a share over 90 %.
    let copies = |c: Vec<oracle::Case>| -> Vec<oracle::Case> { (0..10).flat_map(|_| c.clone()).collect() };
    let mut once_missed = copies(set(0.2, 0.1, 0, 0));
    let missed = once_missed.iter().position(|c| c.probe == other).unwrap();
    once_missed[missed].probe_auto.psnr = 18.0;
    let ways = |p| once_missed.iter().filter(|c| c.probe == p).collect::<Vec<_>>();
    assert_eq!(
        oracle::frames_a_bucket(&ways(other)),
        oracle::frames_a_bucket(&ways(voxcast_core::quality_probe::ProbeConfig::SHIPPED))
    );
    assert_eq!(
        pick(once_missed),
        Some(voxcast_core::quality_probe::ProbeConfig::SHIPPED),
        "met more often at equal frames"
    );
    assert_eq!(oracle::pick_probe(&[]), None);
}
