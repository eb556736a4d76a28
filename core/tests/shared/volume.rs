use voxcast_core::{Volume, VolumeError, VoxelData, VoxelType};

both! {
    fn dims_must_match_data() {
        let err = Volume::new([2, 2, 2], [1.0; 3], VoxelData::U8(vec![0; 7])).unwrap_err();
        assert_eq!(err, VolumeError::LengthMismatch { dims: [2, 2, 2], expected: 8, got: 7 });
        assert!(matches!(Volume::new([0, 2, 2], [1.0; 3], VoxelData::U8(vec![])), Err(VolumeError::EmptyDims(_))));
        assert!(matches!(
            Volume::new([1 << 21, 1 << 21, 1 << 21], [1.0; 3], VoxelData::U8(vec![])),
            Err(VolumeError::TooLarge(_))
        ));
    }

    // A range a volume is given (a multiscale image's, for one of its boxes) only widens its own;
    // its renders then map values by it: the same voxel colours alike in a box and in its image.
    fn a_covering_range_widens_the_range_and_maps_values_by_it() {
        use voxcast_core::{OrbitCamera, Preset, RenderSettings, render};
        let voxels: Vec<u8> = (0..64).map(|i| 100 + (i % 50) as u8).collect();
        let v = Volume::new([4, 4, 4], [1.0; 3], VoxelData::U8(voxels)).unwrap();
        assert_eq!(v.value_range(), (100.0, 149.0));
        let wide = v.clone().covering_range(0.0, 255.0);
        assert_eq!(wide.value_range(), (0.0, 255.0));
        assert_eq!(v.clone().covering_range(120.0, 130.0).value_range(), (100.0, 149.0), "never narrower");
        assert_eq!(v.clone().covering_range(f32::NAN, 1e9).value_range(), (100.0, 149.0), "only finite ranges");
        assert_eq!(wide, v, "voxels and geometry unchanged");
        let tf = Preset::Ramp.transfer_function();
        let settings = RenderSettings { width: 16, height: 16, ..RenderSettings::default() };
        let narrow = render(&v, &tf, &OrbitCamera::default(), &settings).unwrap();
        let widened = render(&wide, &tf, &OrbitCamera::default(), &settings).unwrap();
        assert_ne!(narrow.image.rgba, widened.image.rgba, "the transfer function spans the range given");
    }

    fn spacing_must_be_positive_and_finite() {
        for bad in [[0.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, f32::NAN], [f32::INFINITY, 1.0, 1.0]] {
            assert!(matches!(Volume::new([1, 1, 1], bad, VoxelData::U8(vec![0])), Err(VolumeError::BadSpacing(_))));
        }
    }

    fn non_finite_float_voxels_are_rejected_or_masked() {
        let data = vec![1.0, f32::NAN, 3.0, f32::INFINITY];
        let err = Volume::new([4, 1, 1], [1.0; 3], VoxelData::F32(data.clone())).unwrap_err();
        assert!(matches!(err, VolumeError::NonFinite { index: 1, .. }), "{err}");
        let (v, masked) = Volume::new_masked([4, 1, 1], [1.0; 3], VoxelData::F32(data)).unwrap();
        assert_eq!(masked, 2);
        assert_eq!(v.value_range(), (1.0, 3.0));
        assert_eq!(v.voxel(1, 0, 0), 1.0, "masked with the finite minimum");
    }

    fn sizes_range_and_geometry() {
        let v = Volume::new([3, 2, 1], [1.0, 2.0, 4.0], VoxelData::U16(vec![5, 9, 1, 7, 3, 2])).unwrap();
        assert_eq!(v.voxel_type(), VoxelType::U16);
        assert_eq!(v.byte_size(), 12);
        assert_eq!(v.value_range(), (1.0, 9.0));
        assert_eq!(v.voxel(2, 1, 0), 2.0);
        // Voxel centres are centred on the world origin and scaled by the spacing.
        assert_eq!(v.world_from_voxel(glam::Vec3::new(1.0, 0.5, 0.0)), glam::Vec3::ZERO);
        assert_eq!(v.world_from_voxel(glam::Vec3::new(2.0, 1.0, 0.0)), glam::Vec3::new(1.0, 1.0, 0.0));
        let w = glam::Vec3::new(0.3, -0.7, 1.9);
        assert!((v.world_from_voxel(v.voxel_from_world(w)) - w).abs().max_element() < 1e-6);
        // The domain box spans half a voxel beyond the border centres.
        assert_eq!(v.voxel_box(), (glam::Vec3::splat(-0.5), glam::Vec3::new(2.5, 1.5, 0.5)));
        assert_eq!(v.world_half_extent(), glam::Vec3::new(1.5, 2.0, 2.0));
    }
}
