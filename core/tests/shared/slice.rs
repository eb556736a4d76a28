//! Slices with window/level against the voxels they show.

use voxcast_core::slice::{SliceAxis, SliceError, anatomical_plane, render_slice, slice_count, slice_labels, voxel_at};
use voxcast_core::window::{Window, WindowError};
use voxcast_core::{Orientation, Volume, VoxelData};

/// 5 x 4 x 3 voxels valued `i + 5 j + 20 k`.
fn indexed() -> Volume {
    let data = (0..60).map(|n| n as f32).collect();
    Volume::new([5, 4, 3], [1.0, 2.0, 3.0], VoxelData::F32(data)).unwrap()
}

both! {
    fn window_level_maps_linearly_and_clamps() {
        let w = Window::new(100.0, 50.0).unwrap();
        assert_eq!((w.grey(-10.0), w.grey(0.0), w.grey(50.0), w.grey(100.0), w.grey(1e9)), (0, 0, 128, 255, 255));
        assert_eq!(w.grey(25.0), 64); // 63.75 + 0.5, truncated
        assert_eq!(Window::spanning(0.0, 255.0).grey(17.0), 17);
        assert_eq!(Window::new(0.0, 1.0), Err(WindowError::Width(0.0)));
        assert!(matches!(Window::new(f32::NAN, 1.0), Err(WindowError::Width(w)) if w.is_nan()));
        assert!(Window::new(1.0, f32::INFINITY).is_err());
    }

    fn slices_show_the_voxels_in_the_documented_layout() {
        let v = indexed();
        // grey = value exactly for values in 0..=255.
        let w = Window::spanning(0.0, 255.0);
        let value = |i: usize, j: usize, k: usize| (i + 5 * j + 20 * k) as u8;
        for axis in SliceAxis::ALL {
            for index in 0..slice_count(&v, axis) {
                let img = render_slice(&v, axis, index, w).unwrap();
                let (width, height) = match axis {
                    SliceAxis::I => (4, 3),
                    SliceAxis::J => (5, 3),
                    SliceAxis::K => (5, 4),
                };
                assert_eq!((img.width, img.height, img.grey.len()), (width, height, width * height));
                for row in 0..height {
                    for col in 0..width {
                        let want = match axis {
                            SliceAxis::I => value(index, col, 2 - row),
                            SliceAxis::J => value(col, index, 2 - row),
                            SliceAxis::K => value(col, row, index),
                        };
                        assert_eq!(img.grey[row * width + col], want, "{axis:?} {index} ({col}, {row})");
                        let p = voxel_at(&v, axis, index, col, row).unwrap();
                        assert_eq!(v.voxel(p[0], p[1], p[2]) as u8, want);
                    }
                }
            }
        }
        assert_eq!(render_slice(&v, SliceAxis::J, 4, w), Err(SliceError::Index { axis: "j", index: 4, count: 4 }));
        assert_eq!(voxel_at(&v, SliceAxis::K, 0, 5, 0), None);
    }

    fn slices_are_named_anatomically_only_for_axis_aligned_orientations() {
        let id = Orientation::IDENTITY;
        assert_eq!(
            SliceAxis::ALL.map(|a| anatomical_plane(&id, a)),
            [Some("sagittal"), Some("coronal"), Some("axial")]
        );
        // i runs inferior (stacked crown first), j left, k anterior.
        let permuted = Orientation::new([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], [0.0; 3]).unwrap();
        assert_eq!(
            SliceAxis::ALL.map(|a| anatomical_plane(&permuted, a)),
            [Some("axial"), Some("sagittal"), Some("coronal")]
        );
        let oblique = Orientation::new([[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]).unwrap();
        assert_eq!(anatomical_plane(&oblique, SliceAxis::K), None);
    }

    fn slice_edges_are_labelled_with_the_patient_directions() {
        let labels = |o: &Orientation| SliceAxis::ALL.map(|a| slice_labels(o, a));
        // LPS voxel order: the radiological display (the module docs' table).
        assert_eq!(
            labels(&Orientation::IDENTITY),
            [
                ["A", "P", "S", "I"].map(String::from),
                ["R", "L", "S", "I"].map(String::from),
                ["R", "L", "A", "P"].map(String::from),
            ]
        );
        // RAS voxel order (a typical NIfTI): the same head shown mirrored, and the letters say so.
        let ras = Orientation::new([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]).unwrap();
        assert_eq!(labels(&ras)[2], ["L", "R", "P", "A"].map(String::from));
        assert_eq!(labels(&ras)[1], ["L", "R", "S", "I"].map(String::from));
        // The permuted orientation above: slices across i (axial there) have j (left) as columns
        // and k (anterior) as rows upwards.
        let permuted = Orientation::new([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], [0.0; 3]).unwrap();
        assert_eq!(slice_labels(&permuted, SliceAxis::I), ["R", "L", "A", "P"].map(String::from));
        // An oblique axis gets two letters, strongest first.
        let oblique = Orientation::new([[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]).unwrap();
        assert_eq!(slice_labels(&oblique, SliceAxis::K)[1], "LP");
    }
}
