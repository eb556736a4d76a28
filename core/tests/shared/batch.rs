//! The four-lane sample path (`RenderSettings::simd`, `voxcast_core::batch`) against the scalar
//! loop: identical images and counters for both pipelines and every reconstruction, and its
//! building blocks lane for lane.

use crate::common::Rng;
use glam::{Vec3, Vec4};
use voxcast_core::batch::{Cells4, whole_lanes};
use voxcast_core::procedural::{Field, head_phantom, sample_field};
use voxcast_core::sampling::{Grid, Lattice};
use voxcast_core::wide::{CellsN, F32s};
use voxcast_core::{
    Light, Lighting, Lut, Material, OrbitCamera, Pipeline, Preset, Projection, RaySegment, Reconstruction,
    RenderSettings, RgboPrecision, Shader, SimdPath, Volume, VoxelData, render,
};

/// The phantom as u16 (the CT head's type), to cover every voxel type.
fn phantom_u16(dims: [usize; 3]) -> Volume {
    let v = head_phantom(dims);
    let VoxelData::U8(d) = v.data() else { panic!("the phantom is u8") };
    Volume::new(dims, [1.0, 1.0, 2.0], VoxelData::U16(d.iter().map(|&x| u16::from(x) * 13).collect())).unwrap()
}

/// Renders every case of the batched path with `settings` against the scalar loop; the frames
/// and counters must be identical.
fn assert_lanes_match_scalar(simd_path: Option<SimdPath>) {
    // Samples that eq. 1's gradient opacity made transparent after their gradient.
    let mut eq1_skips = 0;
    {
        let u8_phantom = head_phantom([40, 36, 20]);
        let u16_phantom = phantom_u16([33, 40, 18]);
        let f32_ml = sample_field(&Field::MARSCHNER_LOBB, [25, 25, 25]);
        let cases = [
            (&u8_phantom, Preset::HeadPhantom, OrbitCamera::default()),
            (
                &u16_phantom,
                Preset::CtSkin,
                OrbitCamera { azimuth_deg: 100.0, elevation_deg: -30.0, ..OrbitCamera::default() },
            ),
            (
                &u16_phantom,
                Preset::CtBone,
                OrbitCamera { azimuth_deg: 0.0, elevation_deg: 0.0, ..OrbitCamera::default() },
            ),
            (&f32_ml, Preset::MlIso, OrbitCamera { projection: Projection::Orthographic, ..OrbitCamera::default() }),
            (&u8_phantom, Preset::HeadPhantom, OrbitCamera { zoom: 12.0, ..OrbitCamera::default() }),
        ];
        // Besides each preset as it is: shading off, eq. 1's gradient opacity under a
        // directional light with a sharp highlight (the lanes' shading, their second skip test
        // and their zero-gradient rule against the scalar ones), and eq. 1 with shading off
        // (gradients on lanes without shading).
        let lightings = [
            Lighting::default(),
            Lighting { enabled: false, ..Lighting::default() },
            Lighting {
                light: Light::Directional(Vec3::new(0.3, -0.8, 0.5)),
                material: Material { specular: 0.9, shininess: 7.0, ..Material::default() },
                surface_gradient: 0.2,
                ..Lighting::default()
            },
            Lighting { enabled: false, ..Lighting::default() },
        ];
        for ((volume, preset, cam), (variant, lighting)) in
            cases.into_iter().flat_map(|case| lightings.iter().enumerate().map(move |l| (case, l)))
        {
            let mut tf = preset.transfer_function();
            if variant >= 2 {
                tf.gradient_opacity = Some(0.05);
            }
            for (pipeline, reconstruction) in Reconstruction::ALL
                .into_iter()
                .map(|r| (Pipeline::Fused, r))
                .chain([(Pipeline::Levoy, Reconstruction::TrilinearEq6)])
            {
                for (jitter, skip_threshold, rgbo_precision, empty_space_skipping, step, early_termination) in [
                    (false, 0.0, RgboPrecision::U8, true, 0.5, 0.99),
                    (true, 0.01, RgboPrecision::F32, true, 0.3, 0.95),
                    (false, 0.0, RgboPrecision::U8, false, 1.0, 1.0),
                ]
                .into_iter()
                // The lighting variants with the first settings only: each test must stay well
                // under the 20 s a headless browser's page may be busy.
                .take(if variant == 0 { 3 } else { 1 })
                {
                    let s = RenderSettings {
                        width: 40,
                        height: 32,
                        pipeline,
                        reconstruction,
                        jitter,
                        skip_threshold,
                        rgbo_precision,
                        empty_space_skipping,
                        step,
                        early_termination,
                        lighting: *lighting,
                        ..RenderSettings::default()
                    };
                    let scalar = render(volume, &tf, &cam, &RenderSettings { simd: false, ..s }).unwrap();
                    let lanes = render(volume, &tf, &cam, &RenderSettings { simd: true, simd_path, ..s }).unwrap();
                    let what = format!(
                        "{simd_path:?}: {preset:?} lighting {variant} {pipeline:?} {reconstruction:?} jitter {jitter} ess {empty_space_skipping} step {step}"
                    );
                    assert_eq!(scalar.image, lanes.image, "{what}");
                    let counters = |f: &voxcast_core::Frame| {
                        let t = &f.stats;
                        [
                            t.rays,
                            t.rays_terminated,
                            t.samples,
                            t.samples_leapt,
                            t.samples_skipped,
                            t.samples_composited,
                            t.samples_gradient,
                            t.samples_shaded,
                        ]
                    };
                    assert_eq!(counters(&scalar), counters(&lanes), "{what}");
                    assert!(lanes.stats.samples_composited > 0, "{what}: something is visible");
                    if pipeline == Pipeline::Fused && lighting.enabled {
                        assert!(lanes.stats.samples_shaded > 0, "{what}: gradients are taken");
                    }
                    if pipeline == Pipeline::Fused && tf.gradient_opacity.is_some() {
                        eq1_skips += lanes.stats.samples_gradient - lanes.stats.samples_shaded;
                    }
                }
            }
        }
    }
    assert!(eq1_skips > 0, "{simd_path:?}: eq. 1 made some sample transparent after its gradient");
}

/// [`Shader::shade_n`] on `N` lanes against [`Shader::shade`] of each lane, bit for bit, for
/// gradients of every size: zero, under the zero-gradient bound, about the surface gradient,
/// large, overflowing and not a number.
fn assert_shading_on_lanes_is_shading_lane_by_lane<const N: usize>(rng: &mut Rng, shader: &Shader) {
    let same = |a: f32, b: f32| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
    for round in 0..400 {
        let (mut rgb, mut grad) = ([F32s([0.0; N]); 3], [F32s([0.0; N]); 3]);
        for l in 0..N {
            let scale = match (l + round) % 7 {
                0 => 0.0,
                1 => 1e-9,
                2 => rng.range(0.0, 2.0),
                3 => rng.range(2.0, 500.0),
                4 => rng.range(0.0, 0.2),
                5 => 1e30,
                _ => [f32::INFINITY, f32::NAN][round % 2],
            };
            let dir = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            for (a, v) in (dir * scale).to_array().into_iter().enumerate() {
                grad[a].0[l] = v;
            }
            for c in &mut rgb {
                c.0[l] = rng.unit();
            }
        }
        let g2 = grad[0] * grad[0] + grad[1] * grad[1] + grad[2] * grad[2];
        // Every lane needed, or some: the needed lanes' colours must not depend on the others.
        let some: [bool; N] = std::array::from_fn(|_| rng.unit() < 0.5);
        let needed = if round % 2 == 0 { [true; N] } else { some };
        let shaded = shader.shade_n(&rgb, &grad, g2, &needed);
        for l in (0..N).filter(|&l| needed[l]) {
            let (c, g) = (F32s::lane3(&rgb, l), F32s::lane3(&grad, l));
            assert!(same(g2.0[l], g.length_squared()), "{g}: g2");
            let (want, got) = (shader.shade(c, g), F32s::lane3(&shaded, l));
            assert!(
                want.to_array().into_iter().zip(got.to_array()).all(|(w, g)| same(w, g)),
                "{c} {g}: {want} vs {got}"
            );
        }
    }
}

both! {
    fn shading_on_lanes_is_shading_lane_by_lane() {
        let mut rng = Rng::new(21);
        let forward = Vec3::new(0.2, -0.9, 0.4);
        for lighting in [
            Lighting::default(),
            Lighting {
                light: Light::Directional(Vec3::new(-0.5, 0.1, 0.8)),
                material: Material { specular: 1.5, shininess: 3.0, ..Material::default() },
                surface_gradient: 0.5,
                ..Lighting::default()
            },
            Lighting { material: Material { specular: 0.0, ..Material::default() }, ..Lighting::default() },
        ] {
            let shader = Shader::new(&lighting, forward, 1000.0, 0.8);
            assert_shading_on_lanes_is_shading_lane_by_lane::<4>(&mut rng, &shader);
            assert_shading_on_lanes_is_shading_lane_by_lane::<8>(&mut rng, &shader);
            assert_shading_on_lanes_is_shading_lane_by_lane::<16>(&mut rng, &shader);
        }
    }

    fn four_lanes_render_the_scalar_image_and_counters_for_every_method() {
        assert_lanes_match_scalar(Some(SimdPath::Baseline));
    }

    // Every SIMD path this CPU has (AVX2: 8 lanes, AVX-512F: 16; on wasm32 only the baseline)
    // renders the scalar loop's image and counters.
    fn every_simd_path_renders_the_scalar_image_and_counters() {
        let paths = SimdPath::available();
        eprintln!("SIMD paths on this machine: {paths:?}");
        for path in paths.into_iter().filter(|&p| p != SimdPath::Baseline) {
            assert_lanes_match_scalar(Some(path));
        }
        // The default (the detected path).
        assert_lanes_match_scalar(None);
    }

    fn an_unsupported_simd_path_is_a_clear_error() {
        let volume = head_phantom([8, 8, 8]);
        let tf = Preset::HeadPhantom.transfer_function();
        for path in SimdPath::ALL {
            let s = RenderSettings { width: 8, height: 8, simd_path: Some(path), ..RenderSettings::default() };
            match render(&volume, &tf, &OrbitCamera::default(), &s) {
                Ok(_) => assert!(path.supported(), "{path}"),
                Err(e) => {
                    assert!(!path.supported(), "{path}: {e}");
                    assert!(e.to_string().contains(path.name()) && e.to_string().contains("does not support"), "{e}");
                }
            }
        }
    }

    fn n_located_and_interpolated_cells_equal_scalar_ones() {
        fn check<const N: usize>(rng: &mut Rng) {
            let volume = phantom_u16([21, 17, 9]);
            let VoxelData::U16(data) = volume.data() else { unreachable!("built as u16") };
            let grid = Grid::new(&volume, data);
            let lattice = Lattice::new(volume.dims());
            let lut = Lut::bake(&Preset::CtSkin.transfer_function(), volume.value_range(), 0.5, 1.0);
            for _ in 0..200 {
                let start = Vec3::new(rng.range(-3.0, 23.0), rng.range(-3.0, 19.0), rng.range(-3.0, 11.0));
                let delta = Vec3::new(rng.range(-1.5, 1.5), rng.range(-1.5, 1.5), rng.range(-1.5, 1.5));
                let ray = RaySegment { start, delta, samples: 96 };
                let k = (rng.unit() * 70.0) as u32;
                let cells = CellsN::<N>::gather(data, &lattice, &ray, k);
                let index = lut.index_n(cells.value);
                for (lane, &index) in index.iter().enumerate() {
                    let p = ray.start + ray.delta * (k + lane as u32) as f32;
                    let at = lattice.locate(p);
                    let scalar = grid.cell(p);
                    let it = scalar.interpolate();
                    let (lane_at, cell, lane_it) = cells.lane(lane);
                    assert_eq!((lane_at.ijk, lane_at.base, lane_at.dx, lane_at.dy, lane_at.dz), (at.ijk, at.base, at.dx, at.dy, at.dz));
                    assert_eq!(cell.c, scalar.c);
                    assert_eq!(cell.f.to_array().map(f32::to_bits), scalar.f.to_array().map(f32::to_bits));
                    assert_eq!(lane_it.value.to_bits(), it.value.to_bits());
                    assert_eq!((lane_it.edges, lane_it.faces), (it.edges, it.faces));
                    assert_eq!(index as usize, lut.index(it.value), "table index of {}", it.value);
                }
            }
        }
        let mut rng = Rng::new(12);
        check::<8>(&mut rng);
        check::<16>(&mut rng);
        let lut = Lut::bake(&Preset::Ramp.transfer_function(), (0.0, 1.0), 1.0, 1.0);
        let values = [-5.0, 0.0, 0.5 / 1023.0, 1.0, 7.0, 0.25, 1e30, -1e30];
        let got = lut.index_n(F32s(values));
        for (g, &x) in got.iter().zip(&values) {
            assert_eq!(*g as usize, lut.index(x), "{x}");
        }
    }

    fn pair_reads_give_each_corner_for_every_voxel_type_and_border() {
        // `gather_n` reads the x-adjacent corners as pairs and fixes two cases by selection: a
        // cell without a far x corner, and the array's last voxel. Every voxel here differs from
        // every other, so a corner taken from the wrong half of a pair shows. Thin and one-voxel
        // axes, and rays starting outside the domain on every side, reach both cases.
        fn check<const N: usize, T: voxcast_core::Voxel + PartialEq + std::fmt::Debug>(
            rng: &mut Rng,
            dims: [usize; 3],
            data: &[T],
        ) {
            let volume = Volume::new(dims, [1.0; 3], VoxelData::F32(data.iter().map(|v| v.to_f32()).collect())).unwrap();
            let grid = Grid::new(&volume, data);
            let lattice = Lattice::new(dims);
            let hi = dims.map(|n| n as f32 + 1.5);
            for _ in 0..150 {
                let start = Vec3::new(rng.range(-2.0, hi[0]), rng.range(-2.0, hi[1]), rng.range(-2.0, hi[2]));
                let delta = Vec3::new(rng.range(-0.7, 0.7), rng.range(-0.7, 0.7), rng.range(-0.7, 0.7));
                let ray = RaySegment { start, delta, samples: 40 };
                let k = (rng.unit() * 30.0) as u32;
                let cells = CellsN::<N>::gather(data, &lattice, &ray, k);
                let four = Cells4::gather(data, &lattice, &ray, k);
                for lane in 0..N {
                    let p = ray.start + ray.delta * (k + lane as u32) as f32;
                    let (_, cell, _) = cells.lane(lane);
                    let want = grid.cell(p).c.map(f32::to_bits);
                    assert_eq!(cell.c.map(f32::to_bits), want, "{N} lanes, {dims:?} at {p}");
                    if lane < 4 {
                        assert_eq!(four.lane(lane).0.c.map(f32::to_bits), want, "four lanes, {dims:?} at {p}");
                    }
                }
            }
        }
        fn all<const N: usize>(rng: &mut Rng) {
            for dims in [[1, 1, 1], [2, 1, 1], [1, 3, 2], [2, 2, 2], [3, 1, 4], [5, 4, 3]] {
                let n = dims.iter().product::<usize>();
                let u8s: Vec<u8> = (0..n).map(|i| (i * 7 % 251) as u8 + 1).collect();
                let u16s: Vec<u16> = (0..n).map(|i| (i * 977 % 65_521) as u16 + 3).collect();
                let f32s: Vec<f32> = (0..n).map(|i| i as f32 * -1.25 + 0.375).collect();
                check::<N, u8>(rng, dims, &u8s);
                check::<N, u16>(rng, dims, &u16s);
                check::<N, f32>(rng, dims, &f32s);
            }
        }
        let mut rng = Rng::new(31);
        all::<4>(&mut rng);
        all::<8>(&mut rng);
        all::<16>(&mut rng);
    }

    fn four_located_and_interpolated_cells_equal_four_scalar_ones() {
        let volume = phantom_u16([21, 17, 9]);
        let VoxelData::U16(data) = volume.data() else { unreachable!("built as u16") };
        let grid = Grid::new(&volume, data);
        let lattice = Lattice::new(volume.dims());
        let lut = Lut::bake(&Preset::CtSkin.transfer_function(), volume.value_range(), 0.5, 1.0);
        let mut rng = Rng::new(11);
        for _ in 0..300 {
            // Starts and steps reaching past the domain on every side, so the clamps are exercised.
            let start = Vec3::new(rng.range(-3.0, 23.0), rng.range(-3.0, 19.0), rng.range(-3.0, 11.0));
            let delta = Vec3::new(rng.range(-1.5, 1.5), rng.range(-1.5, 1.5), rng.range(-1.5, 1.5));
            let ray = RaySegment { start, delta, samples: 64 };
            let k = (rng.unit() * 60.0) as u32;
            let cells = Cells4::gather(data, &lattice, &ray, k);
            let index = lut.index4(cells.value);
            for (lane, &index) in index.iter().enumerate() {
                let p = ray.start + ray.delta * (k + lane as u32) as f32;
                let scalar = grid.cell(p);
                let it = scalar.interpolate();
                let (cell, lane_it) = cells.lane(lane);
                assert_eq!(cell.c, scalar.c);
                assert_eq!(cell.f.to_array().map(f32::to_bits), scalar.f.to_array().map(f32::to_bits));
                assert_eq!(lane_it.value.to_bits(), it.value.to_bits());
                assert_eq!((lane_it.edges, lane_it.faces), (it.edges, it.faces));
                assert_eq!(cell.grad_from(&lane_it), scalar.grad_from(&it));
                assert_eq!(index, lut.index(it.value), "table index of {}", it.value);
            }
            // wasm's four-lane path shades visible batches on N-lane cells made from these.
            let from = CellsN::<4>::from_cells4(&cells);
            let direct = CellsN::<4>::gather(data, &lattice, &ray, k);
            let bits = |v: &[F32s<4>]| v.iter().flat_map(|l| l.0.map(f32::to_bits)).collect::<Vec<_>>();
            assert_eq!((from.at.ijk, from.at.base, from.at.d), (direct.at.ijk, direct.at.base, direct.at.d));
            assert_eq!(bits(&from.at.f), bits(&direct.at.f));
            assert_eq!(bits(&from.c), bits(&direct.c));
            assert_eq!(bits(&[from.value]), bits(&[direct.value]));
            assert_eq!((bits(&from.edges), bits(&from.faces)), (bits(&direct.edges), bits(&direct.faces)));
        }
    }

    fn whole_lanes_are_the_integers_of_whole_floats() {
        let v = Vec4::new(0.0, 1.0, 255.0, 8_388_607.0);
        assert_eq!(whole_lanes(v), [0, 1, 255, 8_388_607]);
        let lut = Lut::bake(&Preset::Ramp.transfer_function(), (0.0, 1.0), 1.0, 1.0);
        // Out of range, exactly between entries and at the ends: the scalar index, lane for lane.
        let values = [-5.0, 0.0, 0.5 / 1023.0, 1.0, 7.0, 0.25, 1e30, -1e30];
        for chunk in values.chunks(4) {
            let got = lut.index4(Vec4::from_slice(chunk));
            for (g, &x) in got.iter().zip(chunk) {
                assert_eq!(*g, lut.index(x), "{x}");
            }
        }
    }
}
