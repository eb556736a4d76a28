use crate::common::{Rng, constant_volume};
use glam::Vec3;
use voxcast_core::procedural::{Field, sample_field};
use voxcast_core::sampling::Grid;
use voxcast_core::{OrbitCamera, Pipeline, Preset, Reconstruction, RenderSettings, Volume, VoxelData, render};

fn grid_of(volume: &Volume) -> Grid<'_, f32> {
    let VoxelData::F32(d) = volume.data() else { panic!("f32 volume expected") };
    Grid::new(volume, d)
}

/// (value, gradient in voxel units) by each method, for direct comparison.
fn sample(grid: &Grid<'_, f32>, method: Reconstruction, p: Vec3) -> (f32, Vec3) {
    method.value_grad(grid, p)
}

/// The same from a volume: the prefiltered B-spline reads its cached coefficients.
fn sample_volume(volume: &Volume, method: Reconstruction, p: Vec3) -> (f32, Vec3) {
    method.value_grad_volume(volume, p)
}

both! {
    fn every_method_is_exact_on_linear_fields_away_from_borders() {
        let coeffs = Vec3::new(0.5, -1.25, 2.0);
        let volume = sample_field(&Field::Linear { coeffs, offset: 0.1 }, [12, 12, 12]);
        let grid = grid_of(&volume);
        let mut rng = Rng::new(5);
        // The prefiltered B-spline's mirror extension bends a ramp within a few voxels of a face
        // (by |z|^d at d voxels, asserted in `prefilter.rs`); 12 voxels have no interior that far in.
        for method in Reconstruction::ALL.into_iter().filter(|&m| m != Reconstruction::CubicBSplinePrefiltered) {
            for _ in 0..300 {
                let p = Vec3::new(rng.range(2.0, 9.0), rng.range(2.0, 9.0), rng.range(2.0, 9.0));
                let (v, g) = sample_volume(&volume, method, p);
                let truth = coeffs.dot(volume.world_from_voxel(p)) + 0.1;
                assert!((v - truth).abs() < 1e-4, "{method:?} value {v} vs {truth}");
                let gw = grid.grad_to_world(g);
                assert!((gw - coeffs).abs().max_element() < 1e-3, "{method:?} grad {gw} vs {coeffs}");
            }
        }
    }

    fn flat_regions_give_zero_gradients_and_finite_images_for_every_method() {
        let volume = constant_volume([6, 5, 4], [1.0, 2.0, 0.5], 7.0);
        let grid = grid_of(&volume);
        for method in Reconstruction::ALL {
            for p in [Vec3::ZERO, Vec3::new(2.5, 2.0, 1.5), Vec3::new(5.0, 4.0, 3.0), Vec3::splat(-0.4)] {
                let (v, g) = sample(&grid, method, p);
                assert!((v - 7.0).abs() < 1e-5 && g.abs().max_element() < 1e-5, "{method:?} at {p}: {v} {g}");
            }
            let mut tf = Preset::Ramp.transfer_function();
            tf.opacity[0].alpha = 0.2;
            tf.colour[0].rgb = [0.5; 3];
            let s = RenderSettings { width: 16, height: 16, reconstruction: method, ..RenderSettings::default() };
            let frame = render(&volume, &tf, &OrbitCamera::default(), &s).unwrap();
            assert!(frame.stats.samples_shaded > 0);
            assert!(frame.image.pixel(8, 8)[0] > 0, "{method:?}");
        }
    }

    fn the_eq6_gradient_jumps_across_cell_faces_and_the_smooth_ones_do_not() {
        // Random data: approach the face x = 4 from both sides and compare the gradients.
        let mut rng = Rng::new(17);
        let data = (0..10 * 10 * 10).map(|_| rng.range(0.0, 1.0)).collect();
        let volume = Volume::new([10, 10, 10], [1.0; 3], VoxelData::F32(data)).unwrap();
        let eps = 1e-4;
        let mut jumps = [0.0f32; Reconstruction::ALL.len()];
        for _ in 0..200 {
            let (y, z) = (rng.range(2.0, 7.0), rng.range(2.0, 7.0));
            for (slot, method) in Reconstruction::ALL.into_iter().enumerate() {
                let (_, a) = sample_volume(&volume, method, Vec3::new(4.0 - eps, y, z));
                let (_, b) = sample_volume(&volume, method, Vec3::new(4.0 + eps, y, z));
                jumps[slot] = jumps[slot].max((a - b).length());
            }
        }
        let [eq6, central, bspline, catmull, prefiltered] = jumps;
        // The tangential components of eq. 6 change slope at the face: a jump of the order of the
        // data's variation. The interpolated central differences and the cubics are continuous.
        assert!(eq6 > 0.1, "eq6 jump {eq6}");
        for (name, j) in
            [("central", central), ("bspline", bspline), ("catmull-rom", catmull), ("bspline-prefiltered", prefiltered)]
        {
            assert!(j < 0.01, "{name} jump {j}");
        }
    }

    fn smooth_methods_estimate_marschner_lobb_normals_better_than_eq6_on_a_fine_grid() {
        // On a grid fine enough to resolve the signal, the C1/C2 reconstructions track the analytic
        // gradient more closely than the piecewise-bilinear eq. 6 derivative.
        let field = Field::MARSCHNER_LOBB;
        let volume = sample_field(&field, [81, 81, 81]);
        let grid = grid_of(&volume);
        let mut rng = Rng::new(23);
        let mut err = [0.0f64; Reconstruction::ALL.len()];
        let n = 400;
        for _ in 0..n {
            let p = Vec3::new(rng.range(8.0, 72.0), rng.range(8.0, 72.0), rng.range(8.0, 72.0));
            let truth = field.gradient(volume.world_from_voxel(p));
            for (slot, method) in Reconstruction::ALL.into_iter().enumerate() {
                let g = grid.grad_to_world(sample_volume(&volume, method, p).1);
                err[slot] += f64::from((g - truth).length() / truth.length().max(1e-3));
            }
        }
        let [eq6, central, bspline, catmull, prefiltered] = err.map(|e| e / n as f64);
        assert!(catmull < eq6, "catmull-rom {catmull} vs eq6 {eq6}");
        assert!(prefiltered < bspline, "prefiltered B-spline {prefiltered} vs B-spline {bspline}");
        assert!(central.is_finite() && eq6.is_finite());
    }

    fn jitter_is_reproducible_and_breaks_up_rings() {
        let volume = voxcast_core::procedural::head_phantom([32, 32, 16]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera::default();
        for pipeline in Pipeline::ALL {
            let s = RenderSettings { width: 40, height: 40, pipeline, jitter: true, ..RenderSettings::default() };
            let a = render(&volume, &tf, &cam, &s).unwrap();
            let b = render(&volume, &tf, &cam, &RenderSettings { parallel: false, ..s }).unwrap();
            assert_eq!(a.image, b.image, "jittered images are reproducible");
            let plain = render(&volume, &tf, &cam, &RenderSettings { jitter: false, ..s }).unwrap();
            let (mean, _) = a.image.difference(&plain.image);
            assert!(mean > 0.0 && mean < 4.0, "{pipeline:?}: jitter moves samples by less than a step: {mean}");
        }
        for (px, py) in [(0, 0), (1, 0), (0, 1), (511, 77)] {
            let f = voxcast_core::jitter_fraction(px, py);
            assert!((0.0..1.0).contains(&f));
        }
    }
}
