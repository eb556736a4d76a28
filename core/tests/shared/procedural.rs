use glam::Vec3;
use voxcast_core::VoxelType;
use voxcast_core::procedural::{Field, HEAD_PHANTOM_DIMS, head_phantom, sample_field, shepp_logan_value};

both! {
    fn analytic_gradients_match_finite_differences_of_the_values() {
        let fields = [
            Field::MARSCHNER_LOBB,
            Field::Linear { coeffs: Vec3::new(1.0, -2.0, 0.5), offset: 3.0 },
            Field::SphereDistance { centre: Vec3::new(0.1, 0.2, -0.3) },
            Field::Sheet { width: 0.2 },
        ];
        let h = 1e-3;
        for field in fields {
            for p in [Vec3::new(0.3, -0.2, 0.1), Vec3::new(-0.7, 0.5, 0.6), Vec3::new(0.05, 0.02, -0.4)] {
                let fd = Vec3::new(
                    field.value(p + Vec3::X * h) - field.value(p - Vec3::X * h),
                    field.value(p + Vec3::Y * h) - field.value(p - Vec3::Y * h),
                    field.value(p + Vec3::Z * h) - field.value(p - Vec3::Z * h),
                ) / (2.0 * h);
                let g = field.gradient(p);
                let tol = 2e-2 * g.length().max(1.0);
                assert!((fd - g).length() < tol, "{field:?} at {p}: {g} vs {fd}");
            }
        }
        // Marschner–Lobb's value spans [0, 1] and its gradient is finite on the axis r = 0.
        assert!(Field::MARSCHNER_LOBB.gradient(Vec3::new(0.0, 0.0, 0.3)).is_finite());
    }

    fn sampled_fields_put_voxel_centres_on_the_cube() {
        let v = sample_field(&Field::MARSCHNER_LOBB, [41, 41, 41]);
        assert_eq!(v.world_from_voxel(Vec3::ZERO), Vec3::splat(-1.0));
        assert!((v.world_from_voxel(Vec3::splat(40.0)) - Vec3::ONE).abs().max_element() < 1e-6);
        let (lo, hi) = v.value_range();
        assert!(lo >= 0.0 && hi <= 1.0 && hi - lo > 0.9, "{lo}..{hi}");
    }

    fn head_phantom_has_the_papers_size_and_its_tissues() {
        assert_eq!(HEAD_PHANTOM_DIMS, [128, 128, 60]);
        let v = head_phantom([32, 32, 16]);
        assert_eq!(v.dims(), [32, 32, 16]);
        assert_eq!(v.voxel_type(), VoxelType::U8);
        let (lo, hi) = v.value_range();
        assert!(lo == 0.0 && hi > 200.0, "{lo}..{hi}: the thin skull is partial-volumed at this size");
        // Skull 1.0, brain 0.2, outside 0.
        assert_eq!(shepp_logan_value(Vec3::new(0.0, 0.9, 0.0)), 1.0);
        assert!((shepp_logan_value(Vec3::new(0.0, -0.3, 0.3)) - 0.2).abs() < 1e-6);
        assert_eq!(shepp_logan_value(Vec3::splat(0.95)), 0.0);
        assert_eq!(v.voxel(0, 0, 0), 0.0);
    }
}
