//! Histograms, per-volume presets and defaults against analytic histograms.

use voxcast_core::defaults::{FRAME_FILL, ModalitySource, VolumeDefaults, default_zoom};
use voxcast_core::histogram::{BINS, Histogram};
use voxcast_core::hounsfield::hounsfield_check;
use voxcast_core::presets::{CtHuPreset, LABEL_OPACITY, MrPreset, NamedPreset, PresetError, label_colour};
use voxcast_core::screen::screen_from_world;
use voxcast_core::window::{Window, WindowPreset};
use voxcast_core::{Modality, OrbitCamera, Pipeline, Preset, Projection, TransferFunction, Volume, VoxelData};

fn f32_volume(values: Vec<f32>) -> Volume {
    let n = values.len();
    Volume::new([n, 1, 1], [1.0; 3], VoxelData::F32(values)).unwrap()
}

fn u16_volume(values: Vec<u16>) -> Volume {
    let n = values.len();
    Volume::new([n, 1, 1], [1.0; 3], VoxelData::U16(values)).unwrap()
}

/// A CT head in HU by composition: 40 % air (-1000), 10 % fat (-100), 40 % soft tissue (40),
/// 10 % bone (1000), each spread evenly over +-20 HU, plus one voxel at `max`.
fn ct_hu(max: f32) -> Volume {
    let mut v = Vec::new();
    for (value, share) in [(-1000.0, 40), (-100.0, 10), (40.0, 40), (1000.0, 10)] {
        v.extend((0..share * 100).map(|i| value + (i % 41) as f32 - 20.0));
    }
    v.push(max);
    f32_volume(v)
}

/// Normalised position of data value `v` on `volume`.
fn x_of(volume: &Volume, v: f32) -> f32 {
    let (lo, hi) = volume.value_range();
    (v - lo) / (hi - lo)
}

both! {
    fn quantiles_of_a_uniform_float_ramp_are_within_one_bin() {
        let n = 20_000;
        let v = f32_volume((0..n).map(|i| (i as f32 + 0.5) / n as f32 * 100.0).collect());
        let h = Histogram::of(&v);
        assert!(!h.is_integer() && h.distinct().is_none());
        let bin = 100.0 / BINS as f32;
        for q in [0.0, 0.01, 0.1, 0.25, 0.5, 0.9, 0.99, 1.0] {
            let got = h.quantile(q);
            let want = (q as f32 * 100.0).clamp(v.value_range().0, v.value_range().1);
            assert!((got - want).abs() <= bin + 100.0 / n as f32, "q {q}: {got} vs {want}");
        }
        assert!((h.fraction_between(25.0, 75.0) - 0.5).abs() < 1e-3);
    }

    fn integer_histograms_have_a_bin_per_value_and_exact_counts() {
        // 0..999, each value 10 times.
        let v = u16_volume((0..10_000).map(|i| (i / 10) as u16).collect());
        let h = Histogram::of(&v);
        assert!(h.is_integer());
        let d = h.distinct().unwrap();
        assert_eq!(d.len(), 1000);
        assert!(d.iter().all(|&(_, c)| c == 10));
        assert_eq!(h.fraction_between(99.5, 199.5), 0.1);
        // Each value's voxels spread over [v - 0.5, v + 0.5]: the median is 499.5 exactly.
        assert_eq!(h.quantile(0.5), 499.5);
        assert!((h.quantile(0.9) - 899.5).abs() < 1e-3);
    }

    fn otsu_splits_background_from_foreground_and_foreground_percentiles_follow() {
        // 60 % background at 0, foreground uniform over 1000..=1999.
        let mut values = vec![0u16; 15_000];
        values.extend((0..10_000).map(|i| 1000 + (i / 10) as u16));
        let h = Histogram::of(&u16_volume(values));
        let t = h.otsu();
        assert!(t > 0.0 && t < 1000.0, "Otsu threshold {t}");
        for q in [0.1, 0.5, 0.9] {
            let want = 999.5 + q as f32 * 1000.0;
            let got = h.quantile_above(t, q);
            assert!((got - want).abs() <= 1.0, "foreground quantile {q}: {got} vs {want}");
        }
    }

    fn ct_in_hu_is_inferred_and_gets_hu_presets_placed_at_hu() {
        let a = ct_hu(3071.0);
        let ha = Histogram::of(&a);
        assert_eq!(hounsfield_check(&ha), Ok(()));
        let d = VolumeDefaults::decide(&a, &ha, None);
        assert_eq!((d.modality, d.modality_source, d.hounsfield), (Modality::Ct, ModalitySource::Inferred, true));
        assert_eq!(d.preset, NamedPreset::CtHu(CtHuPreset::SkinBone));
        assert_eq!(d.window_preset, WindowPreset::CtSoftTissue);
        assert_eq!(d.window, Window { width: 400.0, level: 40.0 });
        assert!(d.offered_presets(&ha).contains(&NamedPreset::CtHu(CtHuPreset::Lung)));
        assert!(!d.offered_presets(&ha).contains(&NamedPreset::Labels));
        // The same HU give the same opacity on two CTs of different ranges.
        let b = ct_hu(1500.0);
        let hb = Histogram::of(&b);
        let bone = NamedPreset::CtHu(CtHuPreset::Bone);
        let (ta, tb) = (bone.transfer_function(&ha, true).unwrap(), bone.transfer_function(&hb, true).unwrap());
        ta.validate().unwrap();
        tb.validate().unwrap();
        for (hu, alpha) in [(-1000.0, 0.0), (150.0, 0.0), (225.0, 0.4), (300.0, 0.8), (1150.0, 0.85)] {
            for (v, tf) in [(&a, &ta), (&b, &tb)] {
                let got = tf.opacity_at(x_of(v, hu));
                assert!((got - alpha).abs() < 1e-4, "{hu} HU: {got} vs {alpha}");
            }
        }
        // Clipped exactly at the range's end: 2000 HU is beyond b's maximum of 1500 HU.
        let end = tb.opacity.last().unwrap();
        assert_eq!(end.x, 1.0);
        assert!((end.alpha - (0.8 + 0.1 * (1500.0 - 300.0) / 1700.0)).abs() < 1e-5);
        // Every HU preset validates on a CT in HU.
        for p in NamedPreset::ALL {
            if let NamedPreset::CtHu(_) = p {
                p.transfer_function(&ha, true).unwrap().validate().unwrap();
            }
        }
    }

    fn a_ct_not_in_hu_says_so_and_falls_back_to_range_presets() {
        // The same CT stored as HU + 1024 in u16.
        let shifted: Vec<u16> = (0..ct_hu(3071.0).voxel_count())
            .map(|i| (ct_hu(3071.0).data().get(i) + 1024.0) as u16)
            .collect();
        let v = u16_volume(shifted);
        let h = Histogram::of(&v);
        assert!(hounsfield_check(&h).unwrap_err().contains("minimum"));
        let d = VolumeDefaults::decide(&v, &h, Some(Modality::Ct));
        assert_eq!((d.modality, d.modality_source, d.hounsfield), (Modality::Ct, ModalitySource::File, false));
        assert_eq!(d.preset, NamedPreset::Range(Preset::CtSkinBone));
        assert!(d.notes.iter().any(|n| n.contains("not Hounsfield units")), "{:?}", d.notes);
        let err = NamedPreset::CtHu(CtHuPreset::Skin).transfer_function(&h, false).unwrap_err();
        assert!(matches!(err, PresetError::NotHounsfield { preset: "ct-hu-skin", .. }), "{err}");
        assert!(WindowPreset::CtLung.window(&h, false).is_err());
        assert!(d.offered_presets(&h).iter().all(|p| !matches!(p, NamedPreset::CtHu(_))));
        assert!(d.offered_windows().iter().all(|w| !w.is_hounsfield()));
        // Unstated, it is not taken for CT.
        assert_eq!(VolumeDefaults::decide(&v, &h, None).modality, Modality::Other);
    }

    fn mr_presets_are_placed_at_foreground_percentiles_whatever_the_scale() {
        let mr = |scale: u16| {
            let mut values = vec![0u16; 10_000];
            values.extend((0..10_000).map(|i| (1000 + i / 10) * scale));
            u16_volume(values)
        };
        let (a, b) = (mr(1), mr(3));
        let (ha, hb) = (Histogram::of(&a), Histogram::of(&b));
        let d = VolumeDefaults::decide(&a, &ha, Some(Modality::Mr));
        assert_eq!(d.preset, NamedPreset::Mr(MrPreset::Surface));
        assert_eq!(d.window_preset, WindowPreset::Foreground);
        // Otsu's threshold falls in the gap; the foreground 1000..=1999: its 2nd and 98th
        // percentiles.
        assert!(ha.otsu() < 1000.0);
        assert!((d.window.level - 1499.5).abs() < 1.0 && (d.window.width - 960.0).abs() < 2.0, "{:?}", d.window);
        let surface = NamedPreset::Mr(MrPreset::Surface);
        let ta = surface.transfer_function(&ha, false).unwrap();
        ta.validate().unwrap();
        // Opacity reaches 0.7 at the foreground's 10th percentile (value 1099.5) and is 0 in the
        // background.
        assert!((ta.opacity_at(x_of(&a, 1099.5)) - 0.7).abs() < 0.01);
        assert_eq!(ta.opacity_at(0.0), 0.0);
        // Percentile placement does not depend on the units: x3 gives the same normalised points.
        let tb = surface.transfer_function(&hb, false).unwrap();
        for (p, q) in ta.opacity.iter().zip(&tb.opacity) {
            assert!((p.x - q.x).abs() < 2e-3 && p.alpha == q.alpha, "{p:?} vs {q:?}");
        }
        for p in [MrPreset::Tissue, MrPreset::Bright] {
            NamedPreset::Mr(p).transfer_function(&ha, false).unwrap().validate().unwrap();
        }
    }

    fn a_volume_that_is_mostly_one_value_gets_a_window_that_shows_its_range() {
        // An angiography: 99.5 % air at 0, vessels spread from 40 to 255 (not whole values
        // only, so not a label map).
        let mut values = vec![0.0f32; 199_000];
        values.extend((0..1000).map(|i| 40.0 + 215.0 * i as f32 / 999.0));
        let v = f32_volume(values);
        let h = Histogram::of(&v);
        let p1_p99 = WindowPreset::Percentiles.window(&h, false).unwrap();
        assert!(p1_p99.width < 255.0 / 64.0, "the case this is about: {p1_p99:?}");
        let d = VolumeDefaults::decide(&v, &h, None);
        assert_eq!(d.modality, Modality::Other);
        // The air is a background: the window lies on the vessels (the 2nd to 98th percentile
        // above Otsu's threshold, which the mass of air puts inside the vessels' range).
        assert!(voxcast_core::defaults::has_background(&h));
        assert_eq!(d.window_preset, WindowPreset::Foreground);
        assert!(d.window.width >= 255.0 / 64.0, "{:?}", d.window);
        let (lo, hi) = (d.window.level - d.window.width / 2.0, d.window.level + d.window.width / 2.0);
        assert!((40.0..100.0).contains(&lo) && (245.0..256.0).contains(&hi), "{:?}", d.window);
        assert_eq!(d.window, d.window_preset.window(&h, false).unwrap(), "the window is its preset's");
        // Without a background, a volume mostly of one value still gets a window that shows its
        // range, with a note: 99.5 % at 100 in the middle of 0..255.
        let mut middle = vec![100.0f32; 199_000];
        middle.extend((0..1000).map(|i| 255.0 * i as f32 / 999.0));
        let m = f32_volume(middle);
        let hm = Histogram::of(&m);
        let d = VolumeDefaults::decide(&m, &hm, None);
        assert!(!voxcast_core::defaults::has_background(&hm));
        assert!(d.window.width >= 255.0 / 64.0, "{:?}", d.window);
        assert!(d.notes.iter().any(|n| n.contains("mostly one value")), "{:?}", d.notes);
        // A volume whose percentiles span its range, without a background, keeps them, without
        // a note.
        let spread = f32_volume((0..10_000).map(|i| i as f32).collect());
        assert!(!voxcast_core::defaults::has_background(&Histogram::of(&spread)));
        let d = VolumeDefaults::decide(&spread, &Histogram::of(&spread), None);
        assert_eq!(d.window_preset, WindowPreset::Percentiles);
        assert!(!d.notes.iter().any(|n| n.contains("mostly one value")), "{:?}", d.notes);
    }

    fn a_label_map_gets_a_distinct_colour_per_label_and_a_clear_background() {
        let labels = [0u8, 3, 7, 12];
        let data: Vec<u8> = (0..4000).map(|i| labels[(i * 7 / 3) % 4]).collect();
        let v = Volume::new([20, 20, 10], [1.0; 3], VoxelData::U8(data)).unwrap();
        let h = Histogram::of(&v);
        let d = VolumeDefaults::decide(&v, &h, None);
        assert_eq!((d.modality, d.preset, d.window_preset), (Modality::Label, NamedPreset::Labels, WindowPreset::Full));
        assert_eq!(d.pipeline, Pipeline::Levoy, "labels are classified before they are interpolated");
        assert_eq!(VolumeDefaults::decide(&ct_hu(3071.0), &Histogram::of(&ct_hu(3071.0)), None).pipeline, Pipeline::Fused);
        let tf = NamedPreset::Labels.transfer_function(&h, false).unwrap();
        tf.validate().unwrap();
        assert_eq!(tf.opacity_at(0.0), 0.0, "label 0 is the background");
        let mut seen: Vec<[f32; 3]> = Vec::new();
        for (n, l) in labels[1..].iter().enumerate() {
            let x = x_of(&v, f32::from(*l));
            assert_eq!(tf.opacity_at(x), LABEL_OPACITY);
            let c = tf.colour_at(x).to_array();
            assert_eq!(c, label_colour(n));
            assert!(seen.iter().all(|s| s.iter().zip(&c).map(|(a, b)| (a - b).abs()).sum::<f32>() > 0.2));
            seen.push(c);
        }
        // Not a label map: a float ramp.
        let ramp = f32_volume((0..100).map(|i| i as f32 * 0.5).collect());
        assert!(NamedPreset::Labels.transfer_function(&Histogram::of(&ramp), false).is_err());
    }

    fn presets_resolve_by_name_and_range_presets_are_the_fixed_ones() {
        for p in NamedPreset::ALL {
            assert_eq!(NamedPreset::from_name(p.name()), Some(p));
        }
        assert_eq!(NamedPreset::from_name("nope"), None);
        let h = Histogram::of(&ct_hu(3071.0));
        let tf: TransferFunction = NamedPreset::Range(Preset::CtBone).transfer_function(&h, true).unwrap();
        assert_eq!(tf, Preset::CtBone.transfer_function());
        for w in WindowPreset::ALL {
            assert_eq!(WindowPreset::from_name(w.name()), Some(w));
        }
    }

    fn the_default_zoom_frames_the_whole_box() {
        for (dims, spacing) in [
            ([64, 64, 64], [1.0, 1.0, 1.0]),
            ([256, 256, 113], [1.0, 1.0, 2.0]),
            ([128, 128, 256], [1.0, 1.0, 1.0]),
            ([200, 200, 8], [1.0, 1.0, 1.0]),
            ([10, 300, 10], [1.0, 1.0, 1.0]),
        ] {
            let n = dims[0] * dims[1] * dims[2];
            let v = Volume::new(dims, spacing, VoxelData::U8(vec![0; n])).unwrap();
            let zoom = default_zoom(&v, &OrbitCamera::default());
            assert!((0.5..=4.0).contains(&zoom), "{dims:?}: {zoom}");
            let camera = OrbitCamera { zoom, ..OrbitCamera::default() };
            let h = v.world_half_extent();
            let view = camera.view(h.length(), 200, 200).unwrap();
            let mut extent = 0.0f32;
            for c in 0..8 {
                let p = glam::Vec3::new(
                    if c & 1 == 0 { -h.x } else { h.x },
                    if c & 2 == 0 { -h.y } else { h.y },
                    if c & 4 == 0 { -h.z } else { h.z },
                );
                let [x, y] = screen_from_world(&view, p).unwrap();
                extent = extent.max((x / 100.0 - 1.0).abs()).max((y / 100.0 - 1.0).abs());
            }
            assert!(extent <= FRAME_FILL + 1e-4, "{dims:?}: the box reaches {extent} of the view");
            if zoom > 0.5 {
                assert!(extent >= FRAME_FILL - 0.01, "{dims:?}: the box fills only {extent} of the view");
            }
        }
    }

    fn screen_from_world_inverts_the_pixel_rays() {
        for projection in [Projection::Perspective, Projection::Orthographic] {
            let camera = OrbitCamera { projection, azimuth_deg: 40.0, elevation_deg: -25.0, ..OrbitCamera::default() };
            let view = camera.view(2.0, 64, 48).unwrap();
            for (px, py) in [(0, 0), (63, 47), (20, 31)] {
                let (o, d) = view.ray(px, py);
                let [x, y] = screen_from_world(&view, o + d * 5.0).unwrap();
                assert!((x - (px as f32 + 0.5)).abs() < 1e-3 && (y - (py as f32 + 0.5)).abs() < 1e-3, "{x} {y}");
            }
        }
    }
}
