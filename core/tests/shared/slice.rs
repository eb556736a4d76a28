//! Slices with window/level against the voxels they show.

use voxcast_core::slice::{
    Convention, SliceAt, SliceAxis, SliceError, anatomical_plane, distance_mm, render_slice, roi_stats, slice_count,
    slice_labels, slice_layout, voxel_at,
};
use voxcast_core::window::{Window, WindowError};
use voxcast_core::{Orientation, Volume, VoxelData};

/// 5 x 4 x 3 voxels valued `i + 5 j + 20 k`.
fn indexed() -> Volume {
    let data = (0..60).map(|n| n as f32).collect();
    Volume::new([5, 4, 3], [1.0, 2.0, 3.0], VoxelData::F32(data)).unwrap()
}

const RAD: Convention = Convention::Radiological;

/// `v` (LPS voxel order) stored another way: axis `t` of the copy is `v`'s axis `perm[t]`, backwards
/// when `flip[t]`, with the orientation that says so (the same anatomy).
fn stored(v: &Volume, perm: [usize; 3], flip: [bool; 3]) -> Volume {
    let d = v.dims();
    let dims = perm.map(|a| d[a]);
    let spacing = perm.map(|a| v.spacing().to_array()[a]);
    let mut data = Vec::with_capacity(v.voxel_count());
    for p2 in 0..dims[2] {
        for p1 in 0..dims[1] {
            for p0 in 0..dims[0] {
                let mut q = [0; 3];
                for (t, p) in [p0, p1, p2].into_iter().enumerate() {
                    q[perm[t]] = if flip[t] { dims[t] - 1 - p } else { p };
                }
                data.push(v.voxel(q[0], q[1], q[2]));
            }
        }
    }
    let rows = std::array::from_fn(|t| {
        let mut r = [0.0; 3];
        r[perm[t]] = if flip[t] { -1.0 } else { 1.0 };
        r
    });
    Volume::new(dims, spacing, VoxelData::F32(data))
        .unwrap()
        .with_orientation(Orientation::new(rows, [0.0; 3]).unwrap())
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
                let img = render_slice(&v, axis, index, w, RAD).unwrap();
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
                        let p = voxel_at(&v, axis, RAD, index, col, row).unwrap();
                        assert_eq!(v.voxel(p[0], p[1], p[2]) as u8, want);
                    }
                }
            }
        }
        assert_eq!(render_slice(&v, SliceAxis::J, 4, w, RAD), Err(SliceError::Index { axis: "j", index: 4, count: 4 }));
        assert_eq!(voxel_at(&v, SliceAxis::K, RAD, 0, 5, 0), None);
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
        let labels = |o: &Orientation| SliceAxis::ALL.map(|a| slice_labels(o, a, RAD));
        // LPS voxel order: the radiological display (the module docs' table).
        assert_eq!(
            labels(&Orientation::IDENTITY),
            [
                ["A", "P", "S", "I"].map(String::from),
                ["R", "L", "S", "I"].map(String::from),
                ["R", "L", "A", "P"].map(String::from),
            ]
        );
        // RAS voxel order (a typical NIfTI): laid out in patient space, the same letters.
        let ras = Orientation::new([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]).unwrap();
        assert_eq!(labels(&ras), labels(&Orientation::IDENTITY));
        // Neurologically: the patient's right on the right of axial and coronal slices.
        let neuro = SliceAxis::ALL.map(|a| slice_labels(&ras, a, Convention::Neurological));
        assert_eq!(neuro[2], ["L", "R", "A", "P"].map(String::from));
        assert_eq!(neuro[1], ["L", "R", "S", "I"].map(String::from));
        assert_eq!(neuro[0], ["A", "P", "S", "I"].map(String::from), "sagittal slices are the same");
        // The permuted orientation above: slices across i (axial there) have j (left) as columns
        // and k (anterior) as rows upwards.
        let permuted = Orientation::new([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], [0.0; 3]).unwrap();
        assert_eq!(slice_labels(&permuted, SliceAxis::I, RAD), ["R", "L", "A", "P"].map(String::from));
        // An oblique axis gets two letters, strongest first.
        let oblique = Orientation::new([[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]).unwrap();
        assert_eq!(slice_labels(&oblique, SliceAxis::K, RAD)[1], "LP");
        // Its axial slices still read from the patient's right (the column axis i points L and
        // P: forward), anterior at the top (the row axis j points R and P: forward too).
        let layout = slice_layout(&oblique, SliceAxis::K, RAD);
        assert_eq!((layout.columns, layout.columns_reversed, layout.rows, layout.rows_reversed), (0, false, 1, false));
        assert_eq!(slice_labels(&oblique, SliceAxis::K, RAD), ["RA", "LP", "LA", "RP"].map(String::from));
    }

    fn the_same_anatomy_stored_in_any_voxel_order_gives_the_same_slices() {
        // An asymmetric head-like volume in LPS order, and the same anatomy stored permuted and
        // flipped (RAS, a DICOM stack crown first, a sagittal acquisition).
        let v = indexed();
        let w = Window::spanning(0.0, 60.0);
        for (perm, flip) in [
            ([0, 1, 2], [true, true, false]),
            ([0, 1, 2], [false, false, true]),
            ([2, 0, 1], [false, true, false]),
            ([1, 2, 0], [true, false, true]),
        ] {
            let s = stored(&v, perm, flip);
            for convention in Convention::ALL {
                for (a, axis) in SliceAxis::ALL.into_iter().enumerate() {
                    let t = perm.iter().position(|&p| p == a).unwrap();
                    let theirs = SliceAxis::ALL[t];
                    assert_eq!(anatomical_plane(s.orientation(), theirs), anatomical_plane(v.orientation(), axis));
                    assert_eq!(
                        slice_labels(s.orientation(), theirs, convention),
                        slice_labels(v.orientation(), axis, convention)
                    );
                    for index in 0..slice_count(&v, axis) {
                        let there = if flip[t] { slice_count(&v, axis) - 1 - index } else { index };
                        let want = render_slice(&v, axis, index, w, convention).unwrap();
                        let got = render_slice(&s, theirs, there, w, convention).unwrap();
                        assert_eq!(got, want, "{perm:?} {flip:?} {convention:?} {axis:?} {index}");
                        // The voxel under each pixel is the same point of the anatomy.
                        for (col, row) in [(0, 0), (want.width - 1, want.height - 1), (1, want.height / 2)] {
                            let p = voxel_at(&v, axis, convention, index, col, row).unwrap();
                            let q = voxel_at(&s, theirs, convention, there, col, row).unwrap();
                            assert_eq!(s.voxel(q[0], q[1], q[2]), v.voxel(p[0], p[1], p[2]));
                        }
                    }
                }
            }
        }
    }

    fn the_neurological_convention_mirrors_axial_and_coronal_slices_only() {
        let v = stored(&indexed(), [0, 1, 2], [true, true, false]);
        let w = Window::spanning(0.0, 60.0);
        for axis in SliceAxis::ALL {
            let rad = render_slice(&v, axis, 1, w, Convention::Radiological).unwrap();
            let neuro = render_slice(&v, axis, 1, w, Convention::Neurological).unwrap();
            let mirrored: Vec<u8> = rad.grey.chunks(rad.width).flat_map(|r| r.iter().rev().copied()).collect();
            let want = if axis == SliceAxis::I { rad.grey.clone() } else { mirrored };
            assert_eq!((neuro.width, neuro.height), (rad.width, rad.height));
            assert_eq!(neuro.grey, want, "{axis:?}");
        }
        assert_eq!(Convention::from_name("neurological"), Some(Convention::Neurological));
        assert_eq!(Convention::default().name(), "radiological");
        assert_eq!(Convention::from_name("Radiological"), None);
    }

    fn distances_on_a_slice_are_millimetres_in_patient_space() {
        // Spacing 1 x 2 x 3 mm: along i 1 mm a pixel, along j 2 mm, along k 3 mm.
        let v = indexed();
        let d = |axis, a, b| distance_mm(&v, SliceAt { axis, index: 1, convention: RAD }, a, b);
        assert!((d(SliceAxis::K, [0.5, 0.5], [3.5, 0.5]) - 3.0).abs() < 1e-5);
        assert!((d(SliceAxis::K, [0.5, 0.5], [0.5, 2.5]) - 4.0).abs() < 1e-5);
        assert!((d(SliceAxis::K, [0.5, 0.5], [3.5, 4.5]) - 3.0f64.hypot(8.0)).abs() < 1e-4);
        assert!((d(SliceAxis::I, [0.5, 0.5], [0.5, 2.5]) - 6.0).abs() < 1e-5, "rows of a sagittal slice run along k");
        // The same anatomy stored otherwise, and the same grid turned obliquely: the same lengths.
        let s = stored(&v, [2, 0, 1], [false, true, false]);
        assert!((distance_mm(&s, SliceAt { axis: SliceAxis::I, index: 1, convention: RAD }, [0.5, 0.5], [3.5, 2.5]) - 3.0f64.hypot(4.0)).abs() < 1e-5);
        let turned = indexed().with_orientation(
            Orientation::new([[0.8, 0.6, 0.0], [-0.6, 0.8, 0.0], [0.0, 0.0, 1.0]], [5.0, -3.0, 2.0]).unwrap(),
        );
        for convention in Convention::ALL {
            let here = distance_mm(&turned, SliceAt { axis: SliceAxis::K, index: 2, convention }, [1.25, 0.5], [4.0, 3.75]);
            let layout = slice_layout(turned.orientation(), SliceAxis::K, convention);
            let sp = turned.spacing().to_array();
            let want = (2.75 * f64::from(sp[layout.columns])).hypot(3.25 * f64::from(sp[layout.rows]));
            assert!((here - want).abs() < 1e-4, "{convention:?}: {here} against {want}");
        }
    }

    fn circle_statistics_are_those_of_the_voxels_whose_centres_are_inside() {
        let v = stored(&indexed(), [0, 1, 2], [true, false, true]);
        let sp = v.spacing().to_array();
        for convention in Convention::ALL {
            for axis in SliceAxis::ALL {
                let layout = slice_layout(v.orientation(), axis, convention);
                let (w, h) = layout.size(v.dims());
                let (cs, rs) = (f64::from(sp[layout.columns]), f64::from(sp[layout.rows]));
                for (centre, edge) in [([1.5, 1.5], [2.6, 1.5]), ([2.0, 1.0], [2.0, 3.7]), ([0.2, 0.2], [0.3, 0.2])] {
                    let got = roi_stats(&v, SliceAt { axis, index: 1, convention }, centre, edge).unwrap();
                    // Independently: every pixel's centre against the radius, in mm by the spacing.
                    let radius = ((edge[0] - centre[0]) * cs).hypot((edge[1] - centre[1]) * rs);
                    let mut inside = Vec::new();
                    for row in 0..h {
                        for col in 0..w {
                            let dx = (col as f64 + 0.5 - centre[0]) * cs;
                            let dy = (row as f64 + 0.5 - centre[1]) * rs;
                            if dx.hypot(dy) <= radius {
                                let p = voxel_at(&v, axis, convention, 1, col, row).unwrap();
                                inside.push(f64::from(v.voxel(p[0], p[1], p[2])));
                            }
                        }
                    }
                    let what = format!("{convention:?} {axis:?} {centre:?} {edge:?}");
                    assert_eq!(got.count, inside.len(), "{what}");
                    if inside.is_empty() {
                        assert_eq!((got.mean, got.sd), (0.0, 0.0), "{what}");
                        continue;
                    }
                    let mean = inside.iter().sum::<f64>() / inside.len() as f64;
                    let sd = if inside.len() > 1 {
                        (inside.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (inside.len() - 1) as f64).sqrt()
                    } else {
                        0.0
                    };
                    assert!((got.mean - mean).abs() < 1e-9 && (got.sd - sd).abs() < 1e-9, "{what}: {got:?} {mean} {sd}");
                    let lo = inside.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = inside.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    assert_eq!((f64::from(got.min), f64::from(got.max)), (lo, hi), "{what}");
                }
            }
        }
        // A circle off the image holds nothing; an index past the stack is the slice's error.
        assert_eq!(roi_stats(&v, SliceAt { axis: SliceAxis::K, index: 0, convention: RAD }, [-50.0, -50.0], [-49.0, -50.0]).unwrap().count, 0);
        assert!(matches!(roi_stats(&v, SliceAt { axis: SliceAxis::K, index: 3, convention: RAD }, [1.0, 1.0], [2.0, 1.0]), Err(SliceError::Index { .. })));
    }
}
