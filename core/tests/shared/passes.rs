//! Refinement passes (`voxcast_core::passes`): pass 0 is the plain frame, the offsets are a fixed
//! low-discrepancy sequence, the running mean is exact integer arithmetic, and passes bring a
//! coarse step's image towards a fine step's.

use voxcast_core::passes::{Accumulator, MAX_PASSES, render_passes};
use voxcast_core::pipeline::pass_offset;
use voxcast_core::procedural::head_phantom;
use voxcast_core::{Image, OrbitCamera, Pipeline, Preset, RenderMode, RenderSettings, render, system_clock};

fn mean_abs(a: &Image, b: &Image) -> f64 {
    a.difference(b).0
}

both! {
    fn pass_zero_and_a_single_pass_are_the_plain_frame() {
        let volume = head_phantom([30, 28, 20]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera::default();
        for pipeline in Pipeline::ALL {
            for jitter in [false, true] {
                let s = RenderSettings { width: 32, height: 30, pipeline, jitter, ..RenderSettings::default() };
                let plain = render(&volume, &tf, &cam, &s).unwrap();
                let one = render_passes(&volume, &tf, &cam, &s, 1, system_clock).unwrap();
                assert_eq!(one.image, plain.image);
                assert_eq!(one.stats.samples, plain.stats.samples);
                let second = render(&volume, &tf, &cam, &RenderSettings { pass: 1, ..s }).unwrap();
                assert_ne!(second.image, plain.image, "pass 1 samples elsewhere");
            }
        }
    }

    fn the_offsets_are_the_golden_ratio_sequence_evenly_spread() {
        assert_eq!(pass_offset(0), 0.0);
        for n in [2u32, 5, 8, 13, 21, 64] {
            let mut o: Vec<f32> = (0..n).map(pass_offset).collect();
            assert!(o.iter().all(|v| (0.0..1.0).contains(v)));
            o.sort_by(f32::total_cmp);
            o.push(1.0);
            let widest = o.windows(2).map(|w| w[1] - w[0]).fold(0.0, f32::max);
            // The three-gap theorem: gaps of at most about 2.618 / n.
            assert!(widest <= 2.62 / n as f32, "{n} passes: a gap of {widest}");
        }
        assert!((pass_offset(1) - 0.618_034).abs() < 1e-6);
    }

    fn the_running_mean_rounds_halves_up_and_reports_its_change() {
        let img = |v: u8| Image { width: 2, height: 1, rgba: vec![v; 8] };
        let mut acc = Accumulator::new(2, 1);
        assert_eq!(acc.add(&img(10)), f64::INFINITY);
        assert_eq!(acc.add(&img(11)), 0.5); // 10 -> 10.5
        assert_eq!(acc.image().rgba, vec![11; 8]); // 10.5 rounds up
        let c = acc.add(&img(10)); // 10.5 -> 10.333
        assert!((c - 1.0 / 6.0).abs() < 1e-12, "{c}");
        assert_eq!(acc.image().rgba, vec![10; 8]);
        assert_eq!(acc.passes(), 3);
        let volume = head_phantom([8, 8, 8]);
        let tf = Preset::HeadPhantom.transfer_function();
        let s = RenderSettings { width: 8, height: 8, ..RenderSettings::default() };
        for bad in [0, MAX_PASSES + 1] {
            let e = render_passes(&volume, &tf, &OrbitCamera::default(), &s, bad, system_clock).unwrap_err();
            assert!(e.to_string().contains("passes"), "{e}");
        }
    }

    fn passes_bring_a_coarse_step_towards_a_fine_one_and_settle() {
        // Step rings: at step 2 the rays' samples fall on the same shells; passes offset them.
        let volume = head_phantom([48, 48, 32]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera { azimuth_deg: 20.0, elevation_deg: 10.0, ..OrbitCamera::default() };
        // (Not MIP: the mean of coarse maxima stays below the fine maximum; passes do not buy a
        // MIP what a smaller step does.)
        for (mode, jitter) in [(RenderMode::Composite, false), (RenderMode::Composite, true), (RenderMode::Average, false)] {
            let s = RenderSettings { width: 48, height: 48, step: 2.0, mode, jitter, ..RenderSettings::default() };
            let fine = render(&volume, &tf, &cam, &RenderSettings { step: 0.125, ..s }).unwrap().image;
            let single = render(&volume, &tf, &cam, &s).unwrap().image;
            let many = render_passes(&volume, &tf, &cam, &s, 16, system_clock).unwrap();
            let (e1, e16) = (mean_abs(&single, &fine), mean_abs(&many.image, &fine));
            assert!(e16 < 0.7 * e1, "{mode:?} jitter {jitter}: error {e1:.3} with one pass, {e16:.3} with 16");
            // The same passes again: the same image (deterministic).
            let again = render_passes(&volume, &tf, &cam, &RenderSettings { parallel: false, ..s }, 16, system_clock).unwrap();
            assert_eq!(again.image, many.image);
            assert_eq!(again.stats.samples, many.stats.samples);
            // The change per pass falls below half a level.
            let mut acc = Accumulator::new(48, 48);
            let changes: Vec<f64> = (0..16)
                .map(|pass| acc.add(&render(&volume, &tf, &cam, &RenderSettings { pass, ..s }).unwrap().image))
                .collect();
            assert_eq!(acc.image(), many.image);
            assert!(changes[15] < 0.5 && changes[15] < changes[1], "{changes:?}");
        }
    }
}
