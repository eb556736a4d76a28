//! The study's reference renderer against the core: written separately (only the rays are
//! shared), they must agree where both are exact, and its shading must equal the core's shader.

use glam::Vec3;
use voxcast_accuracy::analytic::Analytic;
use voxcast_accuracy::measure::{self, Lit, Picture};
use voxcast_accuracy::scenes::{Group, Method, Scene, Truth, views};
use voxcast_core::procedural::{Field, sample_field};
use voxcast_core::{ColourPoint, Lighting, OpacityPoint, OrbitCamera, Shader, TransferFunction};

/// A field linear in z (every trilinear method reconstructs it exactly, eq. 6 its gradient too)
/// under a translucent ramp with a colour ramp, visible only away from the z faces (the border
/// convention at faces is the core's to decide, not what this test is about).
fn linear_scene() -> Scene {
    let field = Field::Linear { coeffs: Vec3::new(0.0, 0.0, 0.4), offset: 0.5 };
    let volume = sample_field(&field, [20, 18, 16]);
    let tf = TransferFunction {
        colour: vec![ColourPoint { x: 0.0, rgb: [0.2, 0.4, 0.9] }, ColourPoint { x: 1.0, rgb: [1.0, 0.8, 0.3] }],
        opacity: vec![
            OpacityPoint { x: 0.0, alpha: 0.0 },
            OpacityPoint { x: 0.3, alpha: 0.0 },
            OpacityPoint { x: 0.7, alpha: 0.12 },
            OpacityPoint { x: 0.75, alpha: 0.0 },
            OpacityPoint { x: 1.0, alpha: 0.0 },
        ],
        gradient_opacity: None,
    };
    let range = volume.value_range();
    let cam = OrbitCamera { azimuth_deg: 35.0, elevation_deg: 20.0, zoom: 1.3, ..OrbitCamera::default() };
    Scene::new(
        "linear".into(),
        "linear".into(),
        Group::Analytic,
        Truth::Analytic(Analytic::Field(field)),
        range,
        volume,
        tf,
        views(cam, 2),
        (1.0, 0.0),
    )
}

/// The core's eq. 6 frame of view `v` against the reference: the error and the largest
/// channel difference.
fn eq6_against_reference(scene: &Scene, v: usize, w: u32, h: u32, step: f32) -> (measure::ImageError, f32) {
    let reference = measure::reference(scene, v, w, h, step);
    let settings = Method::EQ6.settings(w, h, step);
    let frame = measure::time_frames(scene, &scene.views[v], &settings, 1).unwrap();
    let core = Picture::from_image(&frame.image);
    let max = core.rgb.iter().zip(&reference.rgb).map(|(a, b)| (*a - *b).abs().max_element()).fold(0.0, f32::max);
    (core.error(&reference), max)
}

#[test]
fn reference_and_core_agree_within_two_levels_on_a_linear_field() {
    let scene = linear_scene();
    let (w, h, step) = (64, 56, 0.25);
    for v in 0..scene.views.len() {
        let (err, max) = eq6_against_reference(&scene, v, w, h, step);
        // The core's 8-bit output (half a level), its 1024-entry lookup table and its dropped
        // highlights under 1/1024: together at most 2 levels a channel, 0.5 levels RMS.
        assert!(max <= 2.0 / 255.0, "view {v}: max difference {} levels", max * 255.0);
        assert!(err.mse.sqrt() <= 0.5 / 255.0, "view {v}: RMSE {} levels", err.mse.sqrt() * 255.0);
        assert!(err.masked > (w * h / 4) as usize, "view {v}: the volume covers the frame ({} pixels)", err.masked);
    }
}

#[test]
fn reference_and_core_agree_on_an_oriented_scan() {
    // The linear scene's volume placed in patient space with its z axis along -x: a scan truth
    // (the same volume, eq. 6) against the core's eq. 6. Gradients are in the volume's axes, so
    // the reference must light them from the view direction in those axes, as the core does (it
    // lit them from the patient-space direction, and the MRI head's reference disagreed).
    let base = linear_scene();
    let o =
        voxcast_core::Orientation::new([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]], [3.0, -2.0, 1.0]).unwrap();
    let volume = base.volume.clone().with_orientation(o);
    let truth = Truth::Scan {
        name: "oriented linear".into(),
        volume: std::sync::Arc::new(volume.clone()),
        reconstruction: voxcast_core::Reconstruction::TrilinearEq6,
    };
    let scene = Scene::new(
        "oriented".into(),
        "oriented".into(),
        Group::Scan,
        truth,
        base.truth_range,
        volume,
        base.transfer.clone(),
        base.views.clone(),
        (1.0, 0.0),
    );
    let (w, h, step) = (64, 56, 0.25);
    for v in 0..scene.views.len() {
        let (err, max) = eq6_against_reference(&scene, v, w, h, step);
        assert!(max <= 2.0 / 255.0, "view {v}: max difference {} levels", max * 255.0);
        assert!(err.masked > (w * h / 4) as usize, "view {v}: the volume covers the frame");
    }
}

#[test]
fn reference_converges_to_the_core_on_a_curved_shell() {
    // The sphere shell at a fine step: the reference (closed form) and the core's most accurate
    // reconstructions differ only by reconstruction error, which is small on a smooth field.
    let mut scene = Scene::sphere();
    scene.views = views(scene.views[0], 1);
    let (w, h) = (64, 64);
    let reference = measure::reference(&scene, 0, w, h, 0.05);
    let settings = Method::Fused(voxcast_core::Reconstruction::CatmullRom).settings(w, h, 0.1);
    let frame = measure::time_frames(&scene, &scene.views[0], &settings, 1).unwrap();
    let psnr = measure::psnr(Picture::from_image(&frame.image).rmse(&reference));
    assert!(psnr > 40.0, "{psnr} dB");
}

#[test]
fn the_reference_shading_equals_the_cores_shader_within_its_highlight_cutoff() {
    let forward = Vec3::new(0.3, -0.5, -0.8).normalize();
    let (width, spacing) = (2.5, 0.7);
    let lit = Lit::headlight(forward, width, spacing);
    let core = Shader::new(&Lighting::default(), forward, width, spacing);
    let mut seed = 1u32;
    let mut rnd = || {
        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (seed >> 8) as f32 / (1u32 << 24) as f32
    };
    for i in 0..2000 {
        let rgb = Vec3::new(rnd(), rnd(), rnd());
        // Magnitudes from zero through the flat blend to full surfaces (surface = 0.02 * 2.5 / 0.7).
        let scale = [0.0, 1e-7, 0.01, 0.05, 0.2, 3.0][i % 6];
        let g = (Vec3::new(rnd(), rnd(), rnd()) * 2.0 - Vec3::ONE) * scale;
        let (a, b) = (measure::blinn_phong(&lit, rgb, g), core.shade(rgb, g));
        assert!((a - b).abs().max_element() <= 1.0 / 1024.0 + 1e-5, "{rgb} {g}: {a} against the core's {b}");
    }
}

#[test]
fn opacity_correction_is_beer_lambert() {
    // Two half steps compose to one full step.
    for a in [0.0, 0.1, 0.5, 0.9, 1.0] {
        let half = measure::correct(a, 0.5);
        assert!(((1.0 - (1.0 - half) * (1.0 - half)) - a).abs() < 1e-6, "{a}");
        assert!((measure::correct(a, 1.0) - a).abs() < 1e-7);
    }
}
