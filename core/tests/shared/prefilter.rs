//! The prefiltered cubic B-spline (`core/src/prefilter.rs`): the recursive prefilter against the
//! interpolation equations and the analytic cardinal spline, interpolation of the voxels, linear
//! and quadratic fields, the border rule on both faces of every axis, mirror symmetry, the cache
//! and its bytes, and exact empty-space leaping over the coefficients' ranges.

use crate::common::Rng;
use glam::Vec3;
use voxcast_core::prefilter::{BSplineCoefficients, HORIZON, POLE, prefilter};
use voxcast_core::procedural::head_phantom;
use voxcast_core::reconstruction::bspline_value_grad;
use voxcast_core::sampling::{Grid, Lattice};
use voxcast_core::{
    Accum, OrbitCamera, Pipeline, Prepared, Preset, Projection, Reconstruction, RenderSettings, Volume, VoxelData,
    render, system_clock, to_rgba8,
};

const PREFILTERED: Reconstruction = Reconstruction::CubicBSplinePrefiltered;

fn volume_of(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> f32) -> Volume {
    let mut data = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                data.push(f(i, j, k));
            }
        }
    }
    Volume::new(dims, [1.0; 3], VoxelData::F32(data)).unwrap()
}

fn random_volume(dims: [usize; 3], seed: u64) -> Volume {
    let mut rng = Rng::new(seed);
    let n = dims[0] * dims[1] * dims[2];
    Volume::new(dims, [1.0; 3], VoxelData::F32((0..n).map(|_| rng.range(0.0, 1.0)).collect())).unwrap()
}

/// Mirror index of the extension the prefilter assumes, written here from its definition.
fn reflect(i: isize, n: usize) -> usize {
    if n == 1 {
        return 0;
    }
    let period = 2 * (n as isize - 1);
    let r = i.rem_euclid(period);
    (if r < n as isize { r } else { period - r }) as usize
}

fn at(volume: &Volume, p: Vec3) -> (f32, Vec3) {
    PREFILTERED.value_grad_volume(volume, p)
}

both! {
    fn the_prefiltered_bspline_is_named_and_listed() {
        assert!(Reconstruction::ALL.contains(&PREFILTERED));
        assert_eq!(PREFILTERED.name(), "bspline-prefiltered");
        for r in Reconstruction::ALL {
            assert_eq!(Reconstruction::from_name(r.name()), Some(r), "{r:?}");
        }
        let mut names: Vec<_> = Reconstruction::ALL.iter().map(|r| r.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Reconstruction::ALL.len(), "names are distinct");
        assert_eq!(Reconstruction::from_name("bspline_prefiltered"), None);
    }

    fn the_prefilter_solves_the_interpolation_equations_with_the_mirror_extension() {
        // (c[k-1] + 4 c[k] + c[k+1]) / 6 = s[k] at every sample, the outer taps mirrored; for lines
        // shorter than, equal to and longer than the truncated initialisation's horizon.
        assert!(POLE.abs().powi(HORIZON as i32) < f64::EPSILON);
        assert!((POLE - (3f64.sqrt() - 2.0)).abs() < 1e-15);
        let mut rng = Rng::new(3);
        for n in [2, 3, 4, 7, HORIZON - 1, HORIZON, HORIZON + 1, 100] {
            let s: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
            let mut c = s.clone();
            prefilter(&mut c, [n, 1, 1]);
            let mut worst = 0.0f32;
            for k in 0..n as isize {
                let v = (c[reflect(k - 1, n)] + 4.0 * c[k as usize] + c[reflect(k + 1, n)]) / 6.0;
                worst = worst.max((v - s[k as usize]).abs());
            }
            assert!(worst < 1e-6, "n = {n}: residual {worst}");
        }
        // A single sample is its own coefficient.
        let mut one = vec![0.7f32];
        prefilter(&mut one, [1, 1, 1]);
        assert_eq!(one, [0.7]);
    }

    fn the_coefficients_of_an_impulse_are_the_cardinal_splines() {
        // Far from the borders, the coefficients of a unit impulse are sqrt(3) z^|k|
        // (the cardinal cubic spline's, -6z / (1 - z^2) = sqrt(3)), along each axis.
        for axis in 0..3 {
            let mut dims = [1, 1, 1];
            dims[axis] = 81;
            let mut c = vec![0.0f32; 81];
            c[40] = 1.0;
            prefilter(&mut c, dims);
            for (k, &ck) in c.iter().enumerate() {
                let truth = 3f64.sqrt() * POLE.powi((k as i32 - 40).abs());
                assert!((f64::from(ck) - truth).abs() < 1e-6, "axis {axis}, k {k}: {ck} vs {truth}");
            }
        }
    }

    fn it_reproduces_the_voxels_at_every_centre() {
        // Random data, every voxel centre (borders, edges and corners included), every voxel type,
        // thin axes (1 and 2 voxels) included.
        let mut worst = 0.0f32;
        for (dims, seed) in [([9, 7, 6], 1), ([1, 5, 4], 2), ([2, 2, 3], 3), ([12, 1, 2], 4), ([1, 1, 1], 5)] {
            let f32s = random_volume(dims, seed);
            let VoxelData::F32(d) = f32s.data() else { unreachable!() };
            let u16s = Volume::new(dims, [1.0; 3], VoxelData::U16(d.iter().map(|v| (v * 65535.0) as u16).collect())).unwrap();
            let u8s = Volume::new(dims, [1.0; 3], VoxelData::U8(d.iter().map(|v| (v * 255.0) as u8).collect())).unwrap();
            for (volume, scale) in [(&f32s, 1.0), (&u16s, 65535.0), (&u8s, 255.0)] {
                for k in 0..dims[2] {
                    for j in 0..dims[1] {
                        for i in 0..dims[0] {
                            let p = Vec3::new(i as f32, j as f32, k as f32);
                            let (v, _) = at(volume, p);
                            let err = (v - volume.voxel(i, j, k)).abs() / scale;
                            worst = worst.max(err);
                            // Stated tolerance: 2e-6 of the type's full scale.
                            assert!(err < 2e-6, "{dims:?} {:?} at {p}: {v} vs {}", volume.voxel_type(), volume.voxel(i, j, k));
                        }
                    }
                }
            }
        }
        eprintln!("prefiltered B-spline at voxel centres: worst error {worst:e} of full scale");
    }

    fn linear_fields_are_exact_away_from_the_border_and_the_error_decays_by_the_pole() {
        // The mirror extension folds a ramp at each face, so near a face the spline flattens it;
        // away from the faces value and gradient are exact, and the error falls by |z| = 0.268
        // a voxel from the face.
        let g = Vec3::new(0.75, -1.5, 2.0);
        let volume = volume_of([24, 24, 24], |i, j, k| g.dot(Vec3::new(i as f32, j as f32, k as f32)) + 3.0);
        let mut rng = Rng::new(9);
        // Worst gradient error by distance (whole voxels) to the nearest face voxel centre.
        let mut by_distance = [0.0f32; 12];
        for _ in 0..6000 {
            let p = Vec3::new(rng.range(0.0, 23.0), rng.range(0.0, 23.0), rng.range(0.0, 23.0));
            let (v, grad) = at(&volume, p);
            let d = p.min(Vec3::splat(23.0) - p).min_element();
            let err = (grad - g).abs().max_element().max((v - (g.dot(p) + 3.0)).abs());
            let slot = (d as usize).min(11);
            by_distance[slot] = by_distance[slot].max(err);
        }
        eprintln!("linear field, worst error by distance to the border (voxels): {by_distance:?}");
        // The stated bound: within `d` whole voxels of a face centre, value and gradient are off
        // by at most `|g| |z|^d` (plus f32 rounding); exact within rounding from 10 voxels in.
        for (d, &e) in by_distance.iter().enumerate() {
            let bound = 1.05 * g.abs().max_element() * (POLE.abs().powi(d as i32) as f32) + 2e-5;
            assert!(e <= bound, "distance {d}: {e} above {bound}: {by_distance:?}");
        }
        assert!(by_distance[0] > 0.1, "the fold at the face is real: {by_distance:?}");
    }

    fn quadratic_and_cubic_fields_are_reconstructed_better_than_by_the_unprefiltered_bspline() {
        // The interpolating spline reproduces polynomials up to degree 3 away from the borders;
        // the unprefiltered B-spline (a blur of variance 1/3 voxel^2 per axis) adds a third of the
        // second derivative's half to a quadratic's value and, to a cubic `x^3`, `x` to its value
        // and 1 to its derivative.
        let c = Vec3::new(15.3, 16.1, 14.6);
        let q = |p: Vec3| {
            let d = p - c;
            0.05 * d.x * d.x - 0.03 * d.y * d.y + 0.04 * d.z * d.z + 0.02 * d.x * d.y + 0.01 * d.z * d.z * d.z
        };
        let volume = volume_of([32, 32, 32], |i, j, k| q(Vec3::new(i as f32, j as f32, k as f32)));
        let mut rng = Rng::new(13);
        let (mut pre_v, mut pre_g, mut plain_v, mut plain_g) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for _ in 0..1000 {
            // At least 12 voxels from every face, where the mirror's fold is below 0.268^12.
            let p = Vec3::new(rng.range(12.0, 19.0), rng.range(12.0, 19.0), rng.range(12.0, 19.0));
            let d = p - c;
            let truth_g = Vec3::new(0.1 * d.x + 0.02 * d.y, -0.06 * d.y + 0.02 * d.x, 0.08 * d.z + 0.03 * d.z * d.z);
            let (v, g) = at(&volume, p);
            let (pv, pg) = Reconstruction::CubicBSpline.value_grad_volume(&volume, p);
            pre_v = pre_v.max((v - q(p)).abs());
            pre_g = pre_g.max((g - truth_g).abs().max_element());
            plain_v = plain_v.max((pv - q(p)).abs());
            plain_g = plain_g.max((pg - truth_g).abs().max_element());
        }
        eprintln!("quadratic + cubic: prefiltered value {pre_v:e} gradient {pre_g:e}; unprefiltered value {plain_v:e} gradient {plain_g:e}");
        // Unprefiltered: at least (0.05 - 0.03 + 0.04) / 3 = 0.02 of value bias, 0.01 of gradient.
        assert!(plain_v > 0.02 && plain_g > 0.009, "{plain_v} {plain_g}");
        assert!(pre_v < 1e-4 && pre_g < 1e-4, "{pre_v} {pre_g}");
    }

    fn the_border_rule_holds_on_both_faces_of_every_axis() {
        // In the outer half voxel: value clamp-to-edge, gradient component along the face normal
        // 0, the others those of the border point; at the border voxel centre the spline's own
        // normal derivative is 0, so value and gradient are continuous there.
        let volume = random_volume([7, 6, 5], 21);
        let n = volume.dims_f32() - Vec3::ONE;
        let mut rng = Rng::new(22);
        for axis in 0..3 {
            for high in [false, true] {
                for _ in 0..50 {
                    let mut p = Vec3::new(rng.range(0.0, n.x), rng.range(0.0, n.y), rng.range(0.0, n.z));
                    let face = if high { n[axis] } else { 0.0 };
                    p[axis] = face;
                    let (v0, g0) = at(&volume, p);
                    assert_eq!(g0[axis], 0.0, "axis {axis} high {high}: normal derivative at the centre");
                    for beyond in [1e-4, 0.1, 0.3, 0.5] {
                        let mut o = p;
                        o[axis] = if high { face + beyond } else { face - beyond };
                        let (v, g) = at(&volume, o);
                        assert_eq!(v, v0, "axis {axis} high {high}: clamp-to-edge at {o}");
                        let mut expect = g0;
                        expect[axis] = 0.0;
                        assert_eq!(g, expect, "axis {axis} high {high} at {o}");
                    }
                    // From inside: continuous (the normal derivative falls to 0 linearly).
                    for eps in [1e-2f32, 1e-3] {
                        let mut i = p;
                        i[axis] = if high { face - eps } else { face + eps };
                        let (v, g) = at(&volume, i);
                        assert!((v - v0).abs() < 20.0 * eps * eps + 1e-5, "value jump {v} vs {v0} at {i}");
                        assert!((g - g0).abs().max_element() < 20.0 * eps + 1e-5, "gradient {g} vs {g0} at {i}");
                    }
                }
            }
        }
    }

    fn a_mirrored_volume_gives_the_mirrored_field() {
        let dims = [8, 6, 5];
        let a = random_volume(dims, 31);
        for axis in 0..3 {
            let flip = |i: usize, j: usize, k: usize| {
                let mut idx = [i, j, k];
                idx[axis] = dims[axis] - 1 - idx[axis];
                a.voxel(idx[0], idx[1], idx[2])
            };
            let b = volume_of(dims, flip);
            let n = a.dims_f32() - Vec3::ONE;
            let mut rng = Rng::new(32 + axis as u64);
            for _ in 0..300 {
                let p = Vec3::new(rng.range(-0.5, n.x + 0.5), rng.range(-0.5, n.y + 0.5), rng.range(-0.5, n.z + 0.5));
                let mut m = p;
                m[axis] = n[axis] - p[axis];
                let (va, ga) = at(&a, p);
                let (vb, mut gb) = at(&b, m);
                gb[axis] = -gb[axis];
                assert!((va - vb).abs() < 1e-5, "axis {axis} at {p}: {va} vs {vb}");
                assert!((ga - gb).abs().max_element() < 1e-4, "axis {axis} at {p}: {ga} vs {gb}");
            }
        }
    }

    fn the_coefficients_are_cached_accounted_and_equal_a_fresh_prefilter() {
        let volume = head_phantom([24, 20, 12]);
        let voxels = 24 * 20 * 12;
        let before = volume.cached_bytes();
        assert!(!volume.bspline_built());
        let cached = volume.bspline();
        assert!(volume.bspline_built());
        let fresh = BSplineCoefficients::new(&volume);
        assert_eq!(cached, &fresh);
        assert!(std::ptr::eq(cached, volume.bspline()), "built once");
        let ranges = cached.macrocells.range.len() + cached.macrocells.range_apron.len();
        assert_eq!(cached.byte_size(), 4 * voxels + 8 * ranges);
        assert_eq!(BSplineCoefficients::bytes_for(volume.dims()), cached.byte_size());
        assert_eq!(volume.cached_bytes(), before + cached.byte_size());
        // The per-call prefilter of a grid equals the cached coefficients' evaluation, bit for bit.
        let VoxelData::U8(d) = volume.data() else { panic!("the phantom is u8") };
        let grid = Grid::new(&volume, d);
        let lattice = Lattice::new(volume.dims());
        let mut rng = Rng::new(41);
        for _ in 0..20 {
            let p = Vec3::new(rng.range(-0.5, 23.5), rng.range(-0.5, 19.5), rng.range(-0.5, 11.5));
            let direct = PREFILTERED.value_grad(&grid, p);
            assert_eq!(direct, at(&volume, p));
            assert_eq!(direct, bspline_value_grad(&cached.coefficients, &lattice, p));
        }
        // A clone keeps the cache; equality ignores it.
        assert_eq!(volume.clone().cached_bytes(), volume.cached_bytes());
    }

    fn leaping_over_the_coefficients_ranges_changes_no_pixel_and_no_counter() {
        let phantom = head_phantom([40, 36, 20]);
        let VoxelData::U8(d) = phantom.data() else { panic!("u8 phantom") };
        let as_f32 = Volume::new(phantom.dims(), phantom.spacing().to_array(), VoxelData::F32(d.iter().map(|&v| f32::from(v)).collect())).unwrap();
        let cams = [
            OrbitCamera::default(),
            OrbitCamera { azimuth_deg: 100.0, elevation_deg: -30.0, projection: Projection::Orthographic, ..OrbitCamera::default() },
        ];
        for preset in [Preset::HeadPhantom, Preset::CtBone] {
            let tf = preset.transfer_function();
            for cam in &cams {
                for (jitter, skip_threshold, shading) in [(false, 0.0, true), (true, 0.01, true), (false, 0.0, false)] {
                    let mut s = RenderSettings { width: 40, height: 32, pipeline: Pipeline::Fused, reconstruction: PREFILTERED, jitter, skip_threshold, ..RenderSettings::default() };
                    s.lighting.enabled = shading;
                    let all = render(&phantom, &tf, cam, &RenderSettings { empty_space_skipping: false, ..s }).unwrap();
                    let leap = render(&phantom, &tf, cam, &s).unwrap();
                    let what = format!("{preset:?} {cam:?} jitter {jitter} threshold {skip_threshold}");
                    assert_eq!(all.image, leap.image, "{what}");
                    assert!(leap.stats.samples_leapt > 0, "{what}: something is leapt");
                    assert_eq!(all.stats.samples_leapt, 0);
                    assert_eq!(all.stats.samples, leap.stats.samples + leap.stats.samples_leapt, "{what}");
                    // Only the leapt (transparent) samples' count moves.
                    let mut same = leap.stats;
                    same.samples = all.stats.samples;
                    same.samples_skipped += leap.stats.samples_leapt;
                    same.samples_leapt = 0;
                    same.render_seconds = all.stats.render_seconds;
                    assert_eq!(same, all.stats, "{what}");
                    // The kernel samples the coefficients, whatever the voxel type.
                    let f = render(&as_f32, &tf, cam, &s).unwrap();
                    assert_eq!(f.image, leap.image, "{what}: u8 and f32 voxels");
                }
            }
        }
    }

    fn frames_equal_a_plain_march_over_the_cached_coefficients() {
        // Each pixel marched here by hand, sample by sample, with `value_grad_volume`: the kernel,
        // its macrocell walk and its leaps must give the same bytes.
        let volume = head_phantom([40, 36, 20]);
        let tf = Preset::HeadPhantom.transfer_function();
        let cam = OrbitCamera { azimuth_deg: 40.0, elevation_deg: 15.0, ..OrbitCamera::default() };
        for (jitter, skip_threshold, early_termination) in [(false, 0.0, 0.99), (true, 0.02, 1.0)] {
            let s = RenderSettings { width: 36, height: 30, reconstruction: PREFILTERED, jitter, skip_threshold, early_termination, ..RenderSettings::default() };
            let prepared = Prepared::new(&volume, &tf, &cam, &s).unwrap();
            let frame = prepared.render(None, system_clock).unwrap();
            let inv_spacing = volume.spacing().recip();
            let mut composited = 0u64;
            for y in 0..s.height {
                for x in 0..s.width {
                    let mut acc = Accum::default();
                    if let Some(ray) = prepared.rays.segment(x, y) {
                        for k in 0..ray.samples {
                            let p = ray.start + ray.delta * k as f32;
                            let (v, g) = PREFILTERED.value_grad_volume(&volume, p);
                            let entry = prepared.lut.lookup(v);
                            if entry.alpha <= skip_threshold {
                                continue;
                            }
                            let g = g * inv_spacing;
                            let alpha = prepared.lut.alpha_with_gradient(entry, g.length_squared());
                            if alpha <= skip_threshold {
                                continue;
                            }
                            let rgb = prepared.shader.shade(entry.rgb, g);
                            acc.add(rgb * alpha, alpha);
                            composited += 1;
                            if acc.alpha >= early_termination {
                                break;
                            }
                        }
                    }
                    assert_eq!(frame.image.pixel(x, y), to_rgba8(acc.over(s.background)), "jitter {jitter}: pixel ({x}, {y})");
                }
            }
            assert_eq!(frame.stats.samples_composited, composited);
            assert!(frame.stats.samples_leapt > 0);
        }
    }
}
