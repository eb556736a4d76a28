use crate::common::constant_volume;
use voxcast_core::procedural::head_phantom;
use voxcast_core::{
    OrbitCamera, Pipeline, Prepared, Preset, Projection, RenderError, RenderSettings, RgboPrecision, render,
    system_clock,
};

both! {
    fn both_pipelines_agree_closely_on_the_head_phantom() {
        // Levoy's pipeline classifies and shades before interpolating, the fused one after: the
        // images differ at material boundaries, but not much on average.
        let volume = head_phantom([64, 64, 30]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera { zoom: 1.5, ..OrbitCamera::default() };
        for precision in RgboPrecision::ALL {
            let s = RenderSettings { width: 96, height: 96, rgbo_precision: precision, ..RenderSettings::default() };
            let levoy = render(&volume, &tf, &cam, &RenderSettings { pipeline: Pipeline::Levoy, ..s }).unwrap();
            let fused = render(&volume, &tf, &cam, &RenderSettings { pipeline: Pipeline::Fused, ..s }).unwrap();
            let (mean, _) = levoy.image.difference(&fused.image);
            assert!(mean < 6.0, "{precision:?}: mean absolute difference {mean} per channel");
        }
    }

    fn rays_that_miss_give_the_background() {
        let volume = constant_volume([4, 4, 4], [1.0; 3], 1.0);
        let tf = Preset::Ramp.transfer_function();
        let bg = [0.2, 0.4, 0.6, 1.0];
        let cam = OrbitCamera { target: glam::Vec3::new(100.0, 0.0, 0.0), ..OrbitCamera::default() };
        for pipeline in Pipeline::ALL {
            let s = RenderSettings { width: 8, height: 8, pipeline, background: bg, ..RenderSettings::default() };
            let frame = render(&volume, &tf, &cam, &s).unwrap();
            assert_eq!(frame.stats.rays, 0);
            assert!(frame.image.rgba.chunks(4).all(|p| p == [51, 102, 153, 255]));
        }
    }

    fn a_camera_inside_the_volume_renders() {
        let volume = head_phantom([32, 32, 16]);
        let tf = Preset::HeadPhantom.transfer_function();
        // At zoom 20 the perspective eye sits well inside the box.
        let cam = OrbitCamera { zoom: 20.0, ..OrbitCamera::default() };
        for pipeline in Pipeline::ALL {
            let s = RenderSettings { width: 32, height: 32, pipeline, ..RenderSettings::default() };
            let frame = render(&volume, &tf, &cam, &s).unwrap();
            assert_eq!(frame.stats.rays, 32 * 32, "every ray starts inside");
            assert!(frame.stats.samples_composited > 0);
            assert!(frame.image.rgba.chunks(4).any(|p| p[0] > 0));
        }
    }

    fn orthographic_and_perspective_both_see_the_volume() {
        let volume = head_phantom([32, 32, 16]);
        let tf = Preset::HeadPhantom.transfer_function();
        for projection in [Projection::Perspective, Projection::Orthographic] {
            let cam = OrbitCamera { projection, ..OrbitCamera::default() };
            let frame = render(&volume, &tf, &cam, &RenderSettings { width: 24, height: 24, ..RenderSettings::default() }).unwrap();
            assert!(frame.stats.rays > 100, "{projection:?}: {}", frame.stats.rays);
            // The centre ray goes through the head.
            assert!(frame.image.pixel(12, 12)[0] > 0);
        }
    }

    fn a_cached_rgbo_volume_is_reused_only_when_it_matches() {
        let volume = head_phantom([32, 32, 16]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera::default();
        let s = RenderSettings { width: 32, height: 32, pipeline: Pipeline::Levoy, ..RenderSettings::default() };
        let prepared = Prepared::new(&volume, &tf, &cam, &s).unwrap();
        let rgbo = prepared.build_rgbo(system_clock);
        let fresh = prepared.render(None, system_clock).unwrap();
        let cached = prepared.render(Some(&rgbo), system_clock).unwrap();
        assert!(fresh.stats.rgbo_built && !cached.stats.rgbo_built);
        assert_eq!(fresh.image, cached.image);
        assert_eq!(cached.stats.intermediate_bytes, rgbo.byte_size() as u64);
        // Another step changes the stored opacities: the cached volume no longer fits.
        let other = Prepared::new(&volume, &tf, &cam, &RenderSettings { step: 1.0, ..s }).unwrap();
        assert_eq!(other.render(Some(&rgbo), system_clock).unwrap_err(), RenderError::RgboMismatch);
    }

    fn absurd_parameters_are_rejected_with_the_field_named() {
        let volume = constant_volume([2, 2, 2], [1.0; 3], 0.0);
        let tf = Preset::Ramp.transfer_function();
        let cam = OrbitCamera::default();
        let ok = RenderSettings { width: 4, height: 4, ..RenderSettings::default() };
        for (bad, field) in [
            (RenderSettings { step: 0.0, ..ok }, "step"),
            (RenderSettings { step: f32::NAN, ..ok }, "step"),
            (RenderSettings { step: 5.0, ..ok }, "step"),
            (RenderSettings { width: 0, ..ok }, "width"),
            (RenderSettings { height: 100_000, ..ok }, "height"),
            (RenderSettings { early_termination: 1.5, ..ok }, "early_termination"),
            (RenderSettings { skip_threshold: -0.1, ..ok }, "skip_threshold"),
        ] {
            match render(&volume, &tf, &cam, &bad) {
                Err(RenderError::OutOfRange { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        let cam_bad = OrbitCamera { zoom: f32::NAN, ..cam };
        assert!(matches!(render(&volume, &tf, &cam_bad, &ok), Err(RenderError::Camera(_))));
        let mut tf_bad = tf.clone();
        tf_bad.opacity[0].alpha = 2.0;
        assert!(matches!(render(&volume, &tf_bad, &cam, &ok), Err(RenderError::Transfer(_))));
    }

    fn rendered_rows_equal_the_rows_of_the_full_image() {
        // The browser's workers render bands with `render_rows`: stitched together they must be
        // the full image, byte for byte, with the same counters (found in the web viewer).
        let volume = head_phantom([40, 40, 20]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera { azimuth_deg: 50.0, ..OrbitCamera::default() };
        for pipeline in Pipeline::ALL {
            let s = RenderSettings { width: 37, height: 29, pipeline, parallel: false, ..RenderSettings::default() };
            let prepared = Prepared::new(&volume, &tf, &cam, &s).unwrap();
            let rgbo = prepared.build_rgbo(system_clock);
            let full = prepared.render(Some(&rgbo), system_clock).unwrap();
            // Bands of uneven heights, not aligned to the core's 8-row scheduling bands.
            let (mut rgba, mut samples, mut shaded, mut pixels) = (Vec::new(), 0, 0, 0);
            for (y0, y1) in [(0, 3), (3, 13), (13, 14), (14, 29)] {
                let band = prepared.render_rows(y0, y1, Some(&rgbo), system_clock).unwrap();
                assert_eq!((band.image.width, band.image.height), (37, y1 - y0));
                assert_eq!(band.stats.intermediate_bytes, full.stats.intermediate_bytes);
                rgba.extend_from_slice(&band.image.rgba);
                samples += band.stats.samples;
                shaded += band.stats.samples_shaded;
                pixels += band.stats.pixels;
            }
            assert!(rgba == full.image.rgba, "{pipeline:?}: stitched bands differ from the full image");
            assert_eq!((samples, shaded, pixels), (full.stats.samples, full.stats.samples_shaded, full.stats.pixels));
            for (y0, y1) in [(0, 0), (5, 4), (0, 30)] {
                assert!(prepared.render_rows(y0, y1, Some(&rgbo), system_clock).is_err(), "rows {y0}..{y1}");
            }
        }
    }
}

/// Images and every counter are identical with 1, 2 and 3 threads (explicit rayon pools, so
/// the thread count really varies) and with the serial loop. Native only, by cfg: wasm32 has no
/// threads here and renders the same bands serially, so there is nothing to vary.
#[cfg(all(not(target_arch = "wasm32"), feature = "parallel"))]
#[test]
fn images_and_counters_are_identical_with_1_2_and_3_threads() {
    let volume = head_phantom([48, 48, 24]);
    let tf = Preset::HeadPhantom.transfer_function();
    let cam = OrbitCamera { azimuth_deg: 35.0, ..OrbitCamera::default() };
    // Timings aside, every field of the stats must match.
    let counters = |mut s: voxcast_core::RenderStats| {
        s.render_seconds = 0.0;
        s.rgbo_build_seconds = 0.0;
        s
    };
    for pipeline in Pipeline::ALL {
        for jitter in [false, true] {
            // 70 x 53: bands and tiles of uneven sizes at the edges.
            let s = RenderSettings { width: 70, height: 53, pipeline, jitter, ..RenderSettings::default() };
            let serial = render(&volume, &tf, &cam, &RenderSettings { parallel: false, ..s }).unwrap();
            assert!(serial.stats.samples_composited > 0, "{pipeline:?}: something is visible");
            for threads in [1, 2, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let frame = pool.install(|| {
                    assert_eq!(rayon::current_num_threads(), threads);
                    render(&volume, &tf, &cam, &RenderSettings { parallel: true, ..s }).unwrap()
                });
                assert!(
                    frame.image == serial.image,
                    "{pipeline:?} jitter {jitter}: image differs with {threads} threads"
                );
                assert_eq!(
                    counters(frame.stats),
                    counters(serial.stats),
                    "{pipeline:?} jitter {jitter}, {threads} threads"
                );
            }
        }
    }
}

/// A label map: a block of label 1 behind a one-voxel sheet of label 5 (the rays, along `-x`,
/// meet the sheet first and cross into the block while still mostly transparent), and labels 2,
/// 3 and 4 in one-voxel corners only (so that the table colours them too).
fn two_labels_side_by_side() -> voxcast_core::Volume {
    let n = 24;
    let mut data = vec![0u8; n * n * n];
    for z in 6..18 {
        for y in 6..18 {
            for x in 4..20 {
                data[(z * n + y) * n + x] = if x < 19 { 1 } else { 5 };
            }
        }
    }
    for (i, label) in [(0, 2), (n - 1, 3), (n * n - 1, 4)] {
        data[i] = label;
    }
    voxcast_core::Volume::new([n; 3], [1.0; 3], voxcast_core::VoxelData::U8(data)).unwrap()
}

/// How far `p` lies from the cone of non-negative blends of `a` and `b` (RGB in 0..1).
fn off_the_blends(p: [f32; 3], a: [f32; 3], b: [f32; 3]) -> f32 {
    let dot = |u: [f32; 3], v: [f32; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let dist = |s: f32, t: f32| {
        let q = [0, 1, 2].map(|i| p[i] - s * a[i] - t * b[i]);
        dot(q, q).sqrt()
    };
    let (aa, bb, ab, pa, pb) = (dot(a, a), dot(b, b), dot(a, b), dot(p, a), dot(p, b));
    let det = aa * bb - ab * ab;
    let (s, t) = ((pa * bb - pb * ab) / det, (pb * aa - pa * ab) / det);
    if s >= 0.0 && t >= 0.0 {
        return dist(s, t);
    }
    dist((pa / aa).max(0.0), 0.0).min(dist(0.0, (pb / bb).max(0.0)))
}

both! {
    fn labels_by_levoys_pipeline_blend_only_the_two_labels_that_meet() {
        use voxcast_core::Lighting;
        use voxcast_core::defaults::VolumeDefaults;
        use voxcast_core::histogram::Histogram;
        use voxcast_core::presets::{NamedPreset, label_colour};
        let volume = two_labels_side_by_side();
        let h = Histogram::of(&volume);
        let d = VolumeDefaults::decide(&volume, &h, None);
        assert_eq!((d.preset, d.pipeline), (NamedPreset::Labels, Pipeline::Levoy));
        let tf = NamedPreset::Labels.transfer_function(&h, false).unwrap();
        // Label n (1..=5) has the n-th colour of the table (label 0 is the background).
        let (one, five) = (label_colour(0), label_colour(4));
        // Looking along -x: every ray of the image's middle crosses label 5, then label 1.
        let cam = crate::common::ortho_along_x();
        let off = |pipeline| {
            let s = RenderSettings {
                width: 48,
                height: 48,
                pipeline,
                lighting: Lighting { enabled: false, ..Lighting::default() },
                ..RenderSettings::default()
            };
            let image = render(&volume, &tf, &cam, &s).unwrap().image;
            let mut worst = 0.0f32;
            for y in 18..30 {
                for x in 18..30 {
                    let p = image.pixel(x, y);
                    worst = worst.max(off_the_blends([0, 1, 2].map(|i| f32::from(p[i]) / 255.0), one, five));
                }
            }
            worst
        };
        let (levoy, fused) = (off(Pipeline::Levoy), off(Pipeline::Fused));
        assert!(levoy < 0.01, "Levoy's pipeline shows a colour off the blends of labels 1 and 5: {levoy}");
        assert!(fused > 0.03, "interpolating the labels first shows the labels in between: {fused} (levoy {levoy})");
    }
}
