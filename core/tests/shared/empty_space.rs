use crate::common::Rng;
use glam::Vec3;
use voxcast_core::RaySegment;
use voxcast_core::empty_space::{EmptySpace, MacroGrid, MinMax, ranges};
use voxcast_core::macrocell::{COARSE, FINE, FINE_MAX_MACROCELLS};
use voxcast_core::procedural::{Field, head_phantom, sample_field};
use voxcast_core::reconstruction::CATMULL_ROM_OVERSHOOT;
use voxcast_core::sampling::Grid;
use voxcast_core::sampling::Lattice;
use voxcast_core::{
    Lut, OrbitCamera, Pipeline, Preset, Projection, Reconstruction, RenderSettings, RgboPrecision, Volume, VoxelData,
    render,
};

both! {
    fn leaping_over_empty_space_changes_no_pixel_and_no_counter_for_every_method() {
        let phantom = head_phantom([40, 36, 20]);
        let ml = sample_field(&Field::MARSCHNER_LOBB, [25, 25, 25]);
        // Empty but for a block at one corner: runs leap across cubes of empty macrocells.
        let dims = [57, 41, 33];
        let block: Vec<f32> = (0..dims[0] * dims[1] * dims[2])
            .map(|i| {
                let (x, y, z) = (i % dims[0], i / dims[0] % dims[1], i / (dims[0] * dims[1]));
                if x < 9 && y < 12 && z < 7 { (x + y + z) as f32 } else { 0.0 }
            })
            .collect();
        let sparse = Volume::new(dims, [1.0, 1.0, 1.5], VoxelData::F32(block)).unwrap();
        let cases = [
            (&sparse, Preset::Ramp, OrbitCamera { azimuth_deg: 37.0, elevation_deg: 25.0, ..OrbitCamera::default() }),
            (&phantom, Preset::HeadPhantom, OrbitCamera::default()),
            (&phantom, Preset::CtBone, OrbitCamera { azimuth_deg: 100.0, elevation_deg: -30.0, ..OrbitCamera::default() }),
            (&ml, Preset::MlIso, OrbitCamera { projection: Projection::Orthographic, ..OrbitCamera::default() }),
            (&phantom, Preset::HeadPhantom, OrbitCamera { zoom: 12.0, ..OrbitCamera::default() }),
        ];
        for (volume, preset, cam) in cases {
            let tf = preset.transfer_function();
            for pipeline in Pipeline::ALL {
                let methods: &[Reconstruction] = if pipeline == Pipeline::Fused { &Reconstruction::ALL } else { &[Reconstruction::TrilinearEq6] };
                for &reconstruction in methods {
                    for (jitter, skip_threshold, rgbo_precision) in [(false, 0.0, RgboPrecision::U8), (true, 0.01, RgboPrecision::F32)] {
                        let s = RenderSettings {
                            width: 40,
                            height: 32,
                            pipeline,
                            reconstruction,
                            jitter,
                            skip_threshold,
                            rgbo_precision,
                            ..RenderSettings::default()
                        };
                        let all = render(volume, &tf, &cam, &RenderSettings { empty_space_skipping: false, ..s }).unwrap();
                        let leap = render(volume, &tf, &cam, &RenderSettings { empty_space_skipping: true, ..s }).unwrap();
                        let what = format!("{preset:?} {pipeline:?} {reconstruction:?} jitter {jitter}");
                        assert_eq!(all.image, leap.image, "{what}");
                        // Every counter but the samples taken and leapt is unchanged; leapt
                        // samples are exactly the ones no longer taken.
                        let counters = |f: &voxcast_core::Frame| {
                            let t = &f.stats;
                            [t.rays, t.rays_terminated, t.samples_skipped + (all.stats.samples - t.samples), t.samples_composited, t.samples_gradient, t.samples_shaded]
                        };
                        assert_eq!(counters(&all), counters(&leap), "{what}");
                        assert_eq!(all.stats.samples, leap.stats.samples + leap.stats.samples_leapt, "{what}");
                        assert_eq!(all.stats.samples_leapt, 0);
                        // Widened by its overshoot, every macrocell range of the 25^3 Marschner–Lobb
                        // field (3^3 macrocells, each spanning most of the field) reaches the
                        // iso-value, so Catmull–Rom leaps nothing there; the phantom's air it does.
                        // The same field's B-spline coefficients swing over -0.7 .. 1.6, so every
                        // macrocell's coefficient range meets the iso-value and the prefiltered
                        // B-spline leaps nothing there either.
                        let wide = matches!(
                            reconstruction,
                            Reconstruction::CatmullRom | Reconstruction::CubicBSplinePrefiltered
                        ) && preset == Preset::MlIso;
                        if cam.zoom < 2.0 && !wide {
                            assert!(leap.stats.samples_leapt > 0, "{what}: something is leapt");
                        }
                    }
                }
            }
        }
    }

    fn the_separable_ranges_are_the_ranges_by_definition() {
        // Random volumes of many shapes (one-voxel axes, sizes that are and are not multiples of
        // the macrocell), on both grids, with and without the apron.
        let mut rng = Rng::new(5);
        for dims in [[1, 1, 1], [2, 1, 1], [9, 1, 3], [17, 16, 15], [5, 33, 2], [40, 9, 26], [13, 13, 13]] {
            let n = dims[0] * dims[1] * dims[2];
            let values: Vec<f32> = (0..n).map(|_| rng.range(-50.0, 200.0).round()).collect();
            for size in [FINE, COARSE] {
                let grid = MacroGrid::with_size(dims, size);
                for apron in [0, 1] {
                    let want = ranges_by_definition(dims, grid, apron, &values);
                    assert_eq!(want.len(), grid.count());
                    assert_eq!(ranges(dims, grid, apron, |i| values[i]), want, "{dims:?} size {size} apron {apron}");
                }
            }
        }
    }

    fn a_volume_has_the_fine_grid_up_to_its_bound_and_the_coarse_one_beyond() {
        // 257^3 voxels: 64^3 fine macrocells, exactly the bound. One voxel more along x: 65.
        assert_eq!(64 * 64 * 64, FINE_MAX_MACROCELLS);
        assert_eq!(MacroGrid::of([257, 257, 257]), MacroGrid { size: FINE, cells: [64, 64, 64] });
        assert_eq!(MacroGrid::of([258, 257, 257]), MacroGrid { size: COARSE, cells: [33, 32, 32] });
        assert_eq!(MacroGrid::of([1, 1, 1]), MacroGrid { size: FINE, cells: [1, 1, 1] });
        assert_eq!(MacroGrid::of([256, 256, 113]), MacroGrid { size: FINE, cells: [64, 64, 28] });
    }

    fn a_large_volume_on_the_coarse_grid_leaps_without_changing_a_pixel_or_a_counter() {
        // A slab of 4101x1029x2 voxels has 1025x257 fine macrocells, past the bound, so it gets
        // the coarse grid; blobs in it, air around them.
        let dims = [4101, 1029, 2];
        let voxels: Vec<u8> = (0..dims[0] * dims[1] * dims[2])
            .map(|i| {
                let (x, y) = ((i % dims[0]) as f32, (i / dims[0] % dims[1]) as f32);
                let blob = |cx: f32, cy: f32, r: f32| (x - cx).powi(2) + (y - cy).powi(2) < r * r;
                if blob(700.0, 300.0, 150.0) || blob(2900.0, 800.0, 90.0) || blob(3800.0, 200.0, 40.0) { 220 } else { 0 }
            })
            .collect();
        let volume = Volume::new(dims, [1.0; 3], VoxelData::U8(voxels)).unwrap();
        assert_eq!(volume.macrocells().grid.size, COARSE);
        let tf = Preset::Ramp.transfer_function();
        let cam = OrbitCamera { elevation_deg: 55.0, azimuth_deg: 20.0, ..OrbitCamera::default() };
        for pipeline in Pipeline::ALL {
            let s = RenderSettings { width: 48, height: 32, pipeline, ..RenderSettings::default() };
            let all = render(&volume, &tf, &cam, &RenderSettings { empty_space_skipping: false, ..s }).unwrap();
            let leap = render(&volume, &tf, &cam, &RenderSettings { empty_space_skipping: true, ..s }).unwrap();
            assert_eq!(all.image, leap.image, "{pipeline:?}");
            assert_eq!(all.stats.samples, leap.stats.samples + leap.stats.samples_leapt, "{pipeline:?}");
            assert_eq!(
                [all.stats.rays, all.stats.samples_composited, all.stats.samples_shaded],
                [leap.stats.rays, leap.stats.samples_composited, leap.stats.samples_shaded],
                "{pipeline:?}"
            );
            assert!(leap.stats.samples_composited > 0 && leap.stats.samples_leapt > leap.stats.samples, "{pipeline:?}: {:?}", leap.stats);
        }
    }

    fn a_kept_classification_serves_only_frames_of_its_key() {
        use voxcast_core::{OpacityPoint, Prepared, system_clock};
        let volume = head_phantom([40, 36, 20]);
        let cam = OrbitCamera { azimuth_deg: 30.0, ..OrbitCamera::default() };
        let s = RenderSettings { width: 40, height: 32, ..RenderSettings::default() };
        let skin = Preset::HeadPhantom.transfer_function();
        let mut air = skin.clone();
        air.opacity = vec![OpacityPoint { x: 0.0, alpha: 0.05 }];
        let kept = Prepared::new(&volume, &skin, &cam, &s).unwrap().classify().expect("leaping on: classified");
        for tf in [&skin, &air] {
            let plain = Prepared::new(&volume, tf, &cam, &s).unwrap().render(None, system_clock).unwrap();
            let given = Prepared::new(&volume, tf, &cam, &s).unwrap().with_empty_space(kept.clone());
            assert_eq!(given.class_key() == Some(kept.0.clone()), std::ptr::eq(tf, &skin));
            let given = given.render(None, system_clock).unwrap();
            assert_eq!(plain.image, given.image);
            assert_eq!((plain.stats.samples, plain.stats.samples_leapt), (given.stats.samples, given.stats.samples_leapt));
        }
        // Another volume of the same dims and value range (the phantom with a block of its air
        // made dense): its ranges differ, so the kept classification, which would leap the
        // block, is not taken for it.
        let mut voxels = match volume.data() {
            VoxelData::F32(d) => d.clone(),
            VoxelData::U8(d) => d.iter().map(|&v| f32::from(v)).collect(),
            VoxelData::U16(d) => d.iter().map(|&v| f32::from(v)).collect(),
        };
        let dims = volume.dims();
        let (lo, hi) = volume.value_range();
        for (i, v) in voxels.iter_mut().enumerate() {
            let (x, y, z) = (i % dims[0], i / dims[0] % dims[1], i / (dims[0] * dims[1]));
            if x < 6 && y < 6 && z < 6 {
                *v = hi;
            }
        }
        let other = Volume::new(dims, volume.spacing().to_array(), VoxelData::F32(voxels)).unwrap();
        assert_eq!(other.value_range(), (lo, hi));
        let plain = Prepared::new(&other, &skin, &cam, &s).unwrap().render(None, system_clock).unwrap();
        let given = Prepared::new(&other, &skin, &cam, &s).unwrap().with_empty_space(kept.clone());
        assert_ne!(given.class_key(), Some(kept.0.clone()), "another volume's ranges, another key");
        assert_eq!(plain.image, given.render(None, system_clock).unwrap().image);
        // Nothing to classify with leaping off.
        let off = RenderSettings { empty_space_skipping: false, ..s };
        assert!(Prepared::new(&volume, &skin, &cam, &off).unwrap().classify().is_none());
    }

    fn macrocells_classify_against_the_transfer_function() {
        let volume = head_phantom([64, 64, 32]);
        let minmax = MinMax::new(&volume);
        assert_eq!(minmax.grid, MacroGrid { size: 4, cells: [16, 16, 8] });
        assert_eq!(volume.macrocells(), &minmax, "cached ranges equal a fresh computation");
        let lut = |preset: Preset| Lut::bake(&preset.transfer_function(), volume.value_range(), 0.5, volume.min_spacing());
        // The phantom's corners are air: empty for any preset that hides air.
        let skin = EmptySpace::classify(&minmax, &lut(Preset::HeadPhantom), 0.0, false);
        assert!(skin.empty_fraction() > 0.0 && skin.empty_fraction() < 1.0, "{}", skin.empty_fraction());
        // A transfer function opaque everywhere leaves nothing empty.
        let ramp = EmptySpace::classify(&minmax, &lut(Preset::Ramp), 0.5, false);
        assert!(ramp.empty_fraction() > skin.empty_fraction());
        let mut all_visible = Preset::Ramp.transfer_function();
        all_visible.opacity = vec![voxcast_core::OpacityPoint { x: 0.0, alpha: 0.5 }];
        let none = EmptySpace::classify(&minmax, &Lut::bake(&all_visible, volume.value_range(), 0.5, 1.0), 0.0, true);
        assert_eq!(none.empty_fraction(), 0.0);
    }

    fn a_macrocell_run_never_claims_a_sample_of_another_macrocell() {
        // The walk's exactness rests on this: every sample of a run that is taken lies in the
        // run's macrocell, and every sample of a run that is leapt lies in an empty macrocell (as
        // the sample itself would locate it), so taking or leaping the whole run is what a test
        // at every sample would do. Random rays through a 41x30x17 lattice, including axis-
        // aligned ones and rays that start on macrocell faces: the head phantom's, and one empty
        // but for a corner, whose empty runs leap across several macrocells; on both grids (the
        // volume's own, fine one and the coarse one of large volumes).
        let phantom = head_phantom([41, 30, 17]);
        let dims = [41, 30, 17];
        let corner: Vec<f32> = (0..dims[0] * dims[1] * dims[2])
            .map(|i| if i % dims[0] < 4 && i / dims[0] % dims[1] < 4 && i / (dims[0] * dims[1]) < 4 { 1.0 } else { 0.0 })
            .collect();
        let sparse = Volume::new(dims, [1.0; 3], VoxelData::F32(corner)).unwrap();
        let mut rng = Rng::new(7);
        let (mut runs, mut samples, mut leapt_across) = (0u64, 0u64, 0u64);
        let grids = [(&phantom, Preset::HeadPhantom, FINE), (&sparse, Preset::Ramp, FINE), (&sparse, Preset::Ramp, COARSE)];
        assert_eq!(sparse.macrocells().grid.size, FINE, "a small volume has the fine grid");
        for (volume, preset, size) in grids {
            let lut = Lut::bake(&preset.transfer_function(), volume.value_range(), 0.5, 1.0);
            let minmax = minmax_of_size(volume, size);
            let es = EmptySpace::classify(&minmax, &lut, 0.0, false);
            let lattice = Lattice::new(volume.dims());
            let cells = minmax.grid.cells;
            let macro_of = |p: Vec3| {
                let c = lattice.cell_coords(p);
                std::array::from_fn::<usize, 3, _>(|a| (c[a] / size).min(cells[a] - 1))
            };
            for case in 0..400 {
                let start = if case % 5 == 0 {
                    let face = (rng.unit() * (40 / size) as f32).floor() * size as f32;
                    Vec3::new(face, rng.range(-0.5, 29.5), size as f32)
                } else {
                    Vec3::new(rng.range(-0.5, 40.5), rng.range(-0.5, 29.5), rng.range(-0.5, 16.5))
                };
                let mut dir = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                if case % 7 == 0 {
                    dir.y = 0.0;
                }
                if case % 11 == 0 {
                    dir = Vec3::new(0.0, 0.0, -1.0);
                }
                let step = [0.05, 0.5, 1.0, 3.0][case % 4];
                let ray = RaySegment { start, delta: dir.normalize_or_zero() * step, samples: 1 + (60.0 / step) as u32 };
                let walk = es.walk(&lattice, &ray);
                let mut k = 0;
                while k < ray.samples {
                    let run = es.run(&walk, ray.start + ray.delta * k as f32, &ray, k);
                    assert!(run.end > k && run.end <= ray.samples, "a run advances");
                    let first = macro_of(ray.start + ray.delta * k as f32);
                    assert_eq!(run.empty, es.is_empty(first), "case {case}: the run from {k} is its macrocell's");
                    for j in k..run.end {
                        let at = macro_of(ray.start + ray.delta * j as f32);
                        if run.empty {
                            // An empty run may cross the cube of empty macrocells its reach vouches for.
                            assert!(es.is_empty(at), "case {case}: sample {j} of the empty run from {k} to {} is in {at:?}", run.end);
                            leapt_across += u64::from(at != first);
                        } else {
                            assert_eq!(at, first, "case {case}: sample {j} of the run from {k} to {}", run.end);
                        }
                    }
                    runs += 1;
                    samples += u64::from(run.end - k);
                    k = run.end;
                }
            }
        }

        // The walk is worth it: runs are long (several samples per run on average), and empty
        // runs do cross macrocells.
        assert!(samples > 4 * runs, "{samples} samples in {runs} runs");
        assert!(leapt_across > 100, "only {leapt_across} samples leapt beyond their run's first macrocell");
    }

    fn each_octants_reach_map_is_the_capped_distance_to_the_nearest_non_empty_macrocell_ahead() {
        // Against a brute-force search over random occupancies of grids of several shapes
        // (flat ones included), sparse and dense, and the all-empty and all-full grids: for
        // octant o (bit a: the ray moves down axis a), the nearest non-empty macrocell c with
        // s_a (c_a - b_a) >= 0 on every axis, in the maximum norm.
        use voxcast_core::empty_space::{MAX_REACH, octant, reach_maps};
        let mut rng = Rng::new(11);
        for (case, cells) in [[1, 1, 1], [5, 1, 1], [1, 9, 3], [7, 6, 5], [20, 3, 17], [33, 12, 9], [2, 2, 40]].into_iter().enumerate() {
            for density in [0.0, 0.01, 0.05, 0.3, 1.0] {
                let n = cells[0] * cells[1] * cells[2];
                let empty: Vec<bool> = (0..n).map(|_| rng.unit() >= density).collect();
                let reach = reach_maps(cells, &empty);
                assert_eq!(reach.len(), 8 * n);
                let at = |i: usize| [i % cells[0], i / cells[0] % cells[1], i / (cells[0] * cells[1])];
                let cap = usize::from(MAX_REACH);
                for (i, &got) in reach.iter().enumerate() {
                    let (o, a) = (i / n, at(i % n));
                    // Every macrocell of the quadrant closer than the cap, by its offsets from `a`
                    // (per axis fewer than the cap, and inside the grid).
                    let extent = |k: usize| cap.min(if o >> k & 1 == 1 { a[k] + 1 } else { cells[k] - a[k] });
                    let toward = |k: usize, d: usize| if o >> k & 1 == 1 { a[k] - d } else { a[k] + d };
                    let mut nearest = usize::MAX;
                    for dz in 0..extent(2) {
                        for dy in 0..extent(1) {
                            for dx in 0..extent(0) {
                                let (x, y, z) = (toward(0, dx), toward(1, dy), toward(2, dz));
                                if !empty[x + cells[0] * (y + cells[1] * z)] {
                                    nearest = nearest.min(dx.max(dy).max(dz));
                                }
                            }
                        }
                    }
                    let want = nearest.min(cap) as u8;
                    assert_eq!(got, want, "case {case} {cells:?} density {density}: octant {o} macrocell {a:?}");
                }
            }
        }
        // The octant of a direction: bit a where it moves down axis a; still axes count as up.
        assert_eq!(octant(Vec3::new(1.0, -2.0, 0.0)), 0b010);
        assert_eq!(octant(Vec3::new(-1.0, 0.0, -0.5)), 0b101);
        assert_eq!(octant(Vec3::new(-0.0, 3.0, 1.0)), 0);
    }

    fn catmull_rom_overshoots_its_taps_range_by_the_bound_and_no_more() {
        // The bound (reconstruction::CATMULL_ROM_OVERSHOOT): per axis sum |w| = 1 + t (1-t) <=
        // 1.25, so the tensor product leaves the taps' range [m, M] by at most
        // ((1.25^3 - 1) / 2) (M - m) on each side.
        assert_eq!(CATMULL_ROM_OVERSHOOT, (1.25f32.powi(3) - 1.0) / 2.0);
        let (m, big_m) = (10.0f32, 30.0f32);
        let bound = CATMULL_ROM_OVERSHOOT * (big_m - m);
        // Attained at t = 1/2 on every axis: taps at M under positive weights, m under negative
        // ones (per-axis signs - + + -), and the mirror image for the minimum.
        let sign = |i: usize| if i == 0 || i == 3 { -1.0f32 } else { 1.0 };
        for (high, low, expected) in [(big_m, m, big_m + bound), (m, big_m, m - bound)] {
            let data = (0..64)
                .map(|n| if sign(n % 4) * sign(n / 4 % 4) * sign(n / 16) > 0.0 { high } else { low })
                .collect();
            let volume = Volume::new([4, 4, 4], [1.0; 3], VoxelData::F32(data)).unwrap();
            let VoxelData::F32(d) = volume.data() else { unreachable!() };
            let (v, _) = Reconstruction::CatmullRom.value_grad(&Grid::new(&volume, d), Vec3::splat(1.5));
            assert!((v - expected).abs() < 1e-4, "{v} against the bound {expected}");
        }
        // Random binary data (a label map, where overshoot is common) and positions, borders
        // included: never beyond the bound of the taps' range (the clamped 4x4x4 neighbourhood
        // of the sample's cell).
        let mut rng = Rng::new(99);
        let dims = [9, 7, 6];
        for _ in 0..20 {
            let data: Vec<f32> = (0..dims[0] * dims[1] * dims[2]).map(|_| if rng.unit() < 0.5 { -50.0 } else { 80.0 }).collect();
            let volume = Volume::new(dims, [1.0; 3], VoxelData::F32(data.clone())).unwrap();
            let VoxelData::F32(d) = volume.data() else { unreachable!() };
            let grid = Grid::new(&volume, d);
            let mut worst = 0.0f32;
            for _ in 0..200 {
                let p = Vec3::new(rng.range(-0.5, 8.5), rng.range(-0.5, 6.5), rng.range(-0.5, 5.5));
                let (v, _) = Reconstruction::CatmullRom.value_grad(&grid, p);
                let at = grid.lattice.locate(p);
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for k in 0..4 {
                    for j in 0..4 {
                        for i in 0..4 {
                            let c = |o: usize, a: usize| (at.ijk[a] + o).saturating_sub(1).min(dims[a] - 1);
                            let x = data[grid.lattice.index(c(i, 0), c(j, 1), c(k, 2))];
                            (lo, hi) = (lo.min(x), hi.max(x));
                        }
                    }
                }
                let out = (lo - v).max(v - hi) / (hi - lo);
                worst = worst.max(out);
            }
            assert!(worst <= CATMULL_ROM_OVERSHOOT + 1e-5, "overshoot {worst} of the range");
            assert!(worst > 0.0, "random data do overshoot");
        }
    }
}

/// The macrocell ranges of `volume` on the grid of `size`-cell macrocells (whichever grid the
/// volume itself would choose).
fn minmax_of_size(volume: &Volume, size: usize) -> MinMax {
    let dims = volume.dims();
    let grid = MacroGrid::with_size(dims, size);
    let value = |i: usize| match volume.data() {
        VoxelData::U8(d) => f32::from(d[i]),
        VoxelData::U16(d) => f32::from(d[i]),
        VoxelData::F32(d) => d[i],
    };
    MinMax::from_ranges(grid, ranges(dims, grid, 0, value), ranges(dims, grid, 1, value))
}

/// The plain definition of [`ranges`]: per macrocell, every voxel of its box, one by one.
fn ranges_by_definition(dims: [usize; 3], grid: MacroGrid, apron: usize, value: &[f32]) -> Vec<(f32, f32)> {
    let s = grid.size;
    let span = |b: usize, n: usize| (b * s).saturating_sub(apron)..=(b * s + s + apron).min(n - 1);
    let mut out = Vec::new();
    for bz in 0..grid.cells[2] {
        for by in 0..grid.cells[1] {
            for bx in 0..grid.cells[0] {
                let mut r = (f32::INFINITY, f32::NEG_INFINITY);
                for k in span(bz, dims[2]) {
                    for j in span(by, dims[1]) {
                        for i in span(bx, dims[0]) {
                            let v = value[i + dims[0] * (j + dims[1] * k)];
                            r = (r.0.min(v), r.1.max(v));
                        }
                    }
                }
                out.push(r);
            }
        }
    }
    out
}
