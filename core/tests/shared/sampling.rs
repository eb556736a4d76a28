use crate::common::Rng;
use glam::Vec3;
use voxcast_core::procedural::{Field, sample_field};
use voxcast_core::sampling::Grid;
use voxcast_core::{Volume, VoxelData};

/// Eq. 4's coefficients from the eight corners (index x + 2y + 4z), and eq. 5's derivative.
fn eq5_gradient(c: &[f32; 8], p: Vec3) -> Vec3 {
    let h = c[0];
    let a = c[1] - h;
    let b = c[2] - h;
    let cc = c[4] - h;
    let d = c[3] - c[1] - c[2] + h;
    let e = c[5] - c[1] - c[4] + h;
    let f = c[6] - c[2] - c[4] + h;
    let g = c[7] - c[3] - c[5] - c[6] + c[1] + c[2] + c[4] - h;
    let (x, y, z) = (p.x, p.y, p.z);
    Vec3::new(a + d * y + e * z + g * y * z, b + d * x + f * z + g * x * z, cc + e * x + f * y + g * x * y)
}

fn eq4_value(c: &[f32; 8], p: Vec3) -> f32 {
    let (x, y, z) = (p.x, p.y, p.z);
    let w = |i: usize| {
        let (ix, iy, iz) = ((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32);
        (if ix > 0.0 { x } else { 1.0 - x })
            * (if iy > 0.0 { y } else { 1.0 - y })
            * (if iz > 0.0 { z } else { 1.0 - z })
    };
    (0..8).map(|i| c[i] * w(i)).sum()
}

fn random_volume(rng: &mut Rng, dims: [usize; 3]) -> Volume {
    let data = (0..dims[0] * dims[1] * dims[2]).map(|_| rng.range(-100.0, 100.0)).collect();
    Volume::new(dims, [1.0, 1.5, 0.5], VoxelData::F32(data)).unwrap()
}

both! {
    fn fused_value_equals_trilinear_and_gradient_equals_eq5() {
        let mut rng = Rng::new(7);
        let volume = random_volume(&mut rng, [9, 7, 5]);
        let VoxelData::F32(data) = volume.data() else { unreachable!() };
        let grid = Grid::new(&volume, data);
        for _ in 0..2000 {
            // A random point in a random interior cell.
            let p = Vec3::new(rng.range(0.0, 8.0), rng.range(0.0, 6.0), rng.range(0.0, 4.0));
            let cell = grid.cell(p);
            let fused = cell.value_grad();
            assert_eq!(fused.value, grid.trilinear(p), "fused value is the trilinear value, bit for bit");
            let reference = eq4_value(&cell.c, cell.f);
            assert!((fused.value - reference).abs() <= 1e-3, "{} vs eq. 4 {}", fused.value, reference);
            let g = eq5_gradient(&cell.c, cell.f);
            assert!((fused.grad - g).abs().max_element() <= 1e-3, "{:?} vs eq. 5 {:?} at {p}", fused.grad, g);
        }
    }

    fn fused_gradient_is_exact_on_linear_fields() {
        let coeffs = Vec3::new(0.7, -1.3, 2.1);
        let volume = sample_field(&Field::Linear { coeffs, offset: 0.25 }, [11, 9, 13]);
        let VoxelData::F32(data) = volume.data() else { unreachable!() };
        let grid = Grid::new(&volume, data);
        let mut rng = Rng::new(11);
        for _ in 0..1000 {
            let p = Vec3::new(rng.range(0.0, 10.0), rng.range(0.0, 8.0), rng.range(0.0, 12.0));
            let world = grid.grad_to_world(grid.value_grad(p).grad);
            assert!((world - coeffs).abs().max_element() < 1e-4, "{world} vs {coeffs}");
            let value = coeffs.dot(volume.world_from_voxel(p)) + 0.25;
            assert!((grid.trilinear(p) - value).abs() < 1e-5);
        }
    }

    fn central_differences_agree_with_fused_gradient_on_linear_fields() {
        let coeffs = Vec3::new(-0.4, 0.9, 0.3);
        let volume = sample_field(&Field::Linear { coeffs, offset: 0.0 }, [6, 5, 4]);
        let VoxelData::F32(data) = volume.data() else { unreachable!() };
        let grid = Grid::new(&volume, data);
        for (i, j, k) in [(0, 0, 0), (2, 2, 1), (5, 4, 3), (3, 0, 2)] {
            // One-sided at the borders, centred inside: all exact on a linear field.
            let cd = grid.grad_to_world(grid.central_difference(i, j, k));
            assert!((cd - coeffs).abs().max_element() < 1e-5, "({i},{j},{k}): {cd}");
            let inside = Vec3::new(i as f32, j as f32, k as f32).min(Vec3::new(4.5, 3.5, 2.5)) + 0.25;
            let fused = grid.grad_to_world(grid.value_grad(inside).grad);
            assert!((cd - fused).abs().max_element() < 1e-5);
        }
    }

    fn samples_never_read_outside_the_array() {
        // Positions far outside, on faces, NaN: clamped, finite, no panic.
        let volume = sample_field(&Field::Linear { coeffs: Vec3::ONE, offset: 0.0 }, [2, 2, 2]);
        let VoxelData::F32(data) = volume.data() else { unreachable!() };
        let grid = Grid::new(&volume, data);
        for p in [Vec3::splat(-10.0), Vec3::splat(1e9), Vec3::new(1.0, 1.0, 1.0), Vec3::splat(f32::NAN), Vec3::new(-0.5, 0.5, 1.5)] {
            let vg = grid.value_grad(p);
            assert!(vg.value.is_finite() && vg.grad.is_finite(), "{p}: {vg:?}");
        }
        // Clamp-to-edge in the outer half voxel: the normal component of the gradient is 0 there.
        let out = grid.value_grad(Vec3::new(1.3, 0.5, 0.5));
        assert_eq!(out.grad.x, 0.0);
        assert!(out.grad.y > 0.0);
    }

    fn degenerate_axes_read_the_single_voxel() {
        let volume = Volume::new([1, 3, 2], [1.0; 3], VoxelData::U8(vec![1, 2, 3, 4, 5, 6])).unwrap();
        let VoxelData::U8(data) = volume.data() else { unreachable!() };
        let grid = Grid::new(&volume, data);
        let vg = grid.value_grad(Vec3::new(0.4, 1.5, 0.5));
        assert_eq!(vg.grad.x, 0.0);
        assert!((vg.value - 4.0).abs() < 1e-6, "{}", vg.value);
        assert_eq!(grid.central_difference(0, 1, 1), Vec3::new(0.0, 1.0, 3.0));
    }
}
