//! The volumes of the study's scenes that are not plain samples of a field: noise, quantisation,
//! a label map, the reduction of a scan by 2.

use crate::analytic::Analytic;
use glam::Vec3;
use voxcast_core::{Volume, VoxelData, VoxelType};

/// Standard deviations of the additive Gaussian noise, as fractions of the value range.
pub const NOISE_LEVELS: [f32; 3] = [0.01, 0.03, 0.1];

/// A small deterministic generator (SplitMix64), so that noisy volumes are the same every run.
#[derive(Debug)]
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `(0, 1]`.
    fn uniform(&mut self) -> f64 {
        ((self.next() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    fn normal(&mut self) -> f32 {
        let (u, v) = (self.uniform(), self.uniform());
        ((-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()) as f32
    }
}

/// `volume` as f32 plus Gaussian noise of standard deviation `sigma` times its value range.
#[must_use]
pub fn add_noise(volume: &Volume, sigma: f32, seed: u64) -> Volume {
    let (lo, hi) = volume.value_range();
    let s = sigma * (hi - lo);
    let mut rng = SplitMix(seed);
    let d = volume.data();
    let data: Vec<f32> = (0..d.len()).map(|i| d.get(i) + s * rng.normal()).collect();
    volume.regridded(volume.dims(), VoxelData::F32(data)).expect("finite noise")
}

#[must_use]
pub fn type_name(ty: VoxelType) -> &'static str {
    match ty {
        VoxelType::U8 => "u8",
        VoxelType::U16 => "u16",
        VoxelType::F32 => "f32",
    }
}

/// `volume` (f32) stored as `ty`: its value range mapped onto the type's full range and rounded
/// (f32: unchanged). Returns the volume and `(scale, offset)` with `stored = scale * value +
/// offset`.
#[must_use]
pub fn quantise(volume: &Volume, ty: VoxelType) -> (Volume, (f32, f32)) {
    let (lo, hi) = volume.value_range();
    let d = volume.data();
    let top = match ty {
        VoxelType::U8 => 255.0,
        VoxelType::U16 => 65535.0,
        VoxelType::F32 => return (volume.clone(), (1.0, 0.0)),
    };
    let scale = top / (hi - lo);
    let q = |i: usize| ((d.get(i) - lo) * scale).round().clamp(0.0, top);
    let data = match ty {
        VoxelType::U8 => VoxelData::U8((0..d.len()).map(|i| q(i) as u8).collect()),
        _ => VoxelData::U16((0..d.len()).map(|i| q(i) as u16).collect()),
    };
    (volume.regridded(volume.dims(), data).expect("valid"), (scale, -lo * scale))
}

/// Samples `field` on the voxel grid over `[-1, 1]^3`, as `voxcast_core::procedural::sample_field`.
#[must_use]
pub fn sample_analytic(field: &Analytic, dims: [usize; 3]) -> Volume {
    let spacing = dims.map(|n| if n > 1 { 2.0 / (n - 1) as f32 } else { 2.0 });
    let coord = |i: usize, n: usize| if n > 1 { -1.0 + 2.0 * i as f32 / (n - 1) as f32 } else { 0.0 };
    let mut data = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                data.push(field.value(Vec3::new(coord(i, dims[0]), coord(j, dims[1]), coord(k, dims[2]))));
            }
        }
    }
    Volume::new(dims, spacing, VoxelData::F32(data)).expect("finite")
}

/// A binary label map at `n^3` over `[-1, 1]^3`: 255 inside the ball of `radius`, 0 outside.
#[must_use]
pub fn label_ball(n: usize, radius: f32) -> Volume {
    let coord = |i: usize| -1.0 + 2.0 * i as f32 / (n - 1) as f32;
    let mut data = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                data.push(if Vec3::new(coord(i), coord(j), coord(k)).length() < radius { 255 } else { 0 });
            }
        }
    }
    Volume::new([n; 3], [2.0 / (n - 1) as f32; 3], VoxelData::U8(data)).expect("valid")
}

/// `volume` reduced by 2 per axis (axes of 1 voxel stay): a `[1 2 1] / 4` binomial per axis
/// (clamp-to-edge), then each output voxel the mean of two linear taps over its own footprint,
/// `n' = ceil(n / 2)` voxels over the same domain box (spacing `s * n / n'`). For an even `n` the
/// taps fall on voxels `2j` and `2j + 1`, so the whole filter is `[1 3 3 1] / 8` at the output
/// voxel's centre: its response at the new Nyquist frequency is `cos^3(pi / 4) = 0.35` (a
/// 2x2x2 box alone passes 0.71 there, and plain decimation aliases everything above it), while
/// a surface moves by no more than the filter's half-width. Integer voxels are rounded; the
/// element type is kept, as a scanner at half the resolution would store it.
#[must_use]
pub fn reduce_by_2(volume: &Volume) -> Volume {
    let dims = volume.dims();
    let mut cur: Vec<f32> = (0..volume.data().len()).map(|i| volume.data().get(i)).collect();
    let mut cur_dims = dims;
    for (axis, &n) in dims.iter().enumerate() {
        if n < 2 {
            continue;
        }
        let (next, nd) = reduce_axis(&cur, cur_dims, axis);
        cur = next;
        cur_dims = nd;
    }
    let data = match volume.data() {
        VoxelData::U8(_) => VoxelData::U8(cur.iter().map(|v| v.round().clamp(0.0, 255.0) as u8).collect()),
        VoxelData::U16(_) => VoxelData::U16(cur.iter().map(|v| v.round().clamp(0.0, 65535.0) as u16).collect()),
        VoxelData::F32(_) => VoxelData::F32(cur),
    };
    // Placed where the scan is (`Volume::regridded`): dropping the orientation turned an
    // oriented scan, the MRI head's, away from its reference.
    volume.regridded(cur_dims, data).expect("a reduced valid volume is valid")
}

fn reduce_axis(src: &[f32], dims: [usize; 3], axis: usize) -> (Vec<f32>, [usize; 3]) {
    let n = dims[axis];
    let m = n.div_ceil(2);
    let stride = [1, dims[0], dims[0] * dims[1]][axis];
    let mut out_dims = dims;
    out_dims[axis] = m;
    let out_stride = [1, out_dims[0], out_dims[0] * out_dims[1]][axis];
    let mut out = vec![0.0; out_dims[0] * out_dims[1] * out_dims[2]];
    let ratio = n as f32 / m as f32;
    let mut line = vec![0.0f32; n];
    let mut smooth = vec![0.0f32; n];
    // Every line along `axis`: its first voxel's index in src and out.
    let others: Vec<(usize, usize)> = {
        let mut v = Vec::new();
        let [nx, ny, nz] = dims;
        for k in 0..if axis == 2 { 1 } else { nz } {
            for j in 0..if axis == 1 { 1 } else { ny } {
                for i in 0..if axis == 0 { 1 } else { nx } {
                    v.push((
                        i + j * dims[0] + k * dims[0] * dims[1],
                        i + j * out_dims[0] + k * out_dims[0] * out_dims[1],
                    ));
                }
            }
        }
        v
    };
    for (s0, o0) in others {
        for (t, l) in line.iter_mut().enumerate() {
            *l = src[s0 + t * stride];
        }
        for t in 0..n {
            let (a, b) = (line[t.saturating_sub(1)], line[(t + 1).min(n - 1)]);
            smooth[t] = 0.25 * a + 0.5 * line[t] + 0.25 * b;
        }
        let lerp_at = |x: f32| {
            let x = x.clamp(0.0, (n - 1) as f32);
            let i = (x as usize).min(n - 1);
            let f = x - i as f32;
            let j = (i + 1).min(n - 1);
            smooth[i] + f * (smooth[j] - smooth[i])
        };
        for j in 0..m {
            let centre = (j as f32 + 0.5) * ratio - 0.5;
            let v = 0.5 * (lerp_at(centre - 0.25 * ratio) + lerp_at(centre + 0.25 * ratio));
            out[o0 + j * out_stride] = v;
        }
    }
    (out, out_dims)
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::Orientation;
    use voxcast_core::procedural::{Field, sample_field};

    #[test]
    fn reduction_keeps_the_box_and_reproduces_linear_data_inside() {
        let f = Field::Linear { coeffs: Vec3::new(1.0, -2.0, 0.5), offset: 3.0 };
        let v = sample_field(&f, [16, 9, 1]);
        let r = reduce_by_2(&v);
        assert_eq!(r.dims(), [8, 5, 1]);
        assert!((r.world_half_extent() - v.world_half_extent()).abs().max_element() < 1e-5);
        for j in 1..4 {
            for i in 1..7 {
                let w = r.world_from_voxel(Vec3::new(i as f32, j as f32, 0.0));
                let expect = f.value(Vec3::new(w.x, w.y, 0.0));
                assert!((r.voxel(i, j, 0) - expect).abs() < 1e-4, "{i} {j}: {} {expect}", r.voxel(i, j, 0));
            }
        }
    }

    #[test]
    fn a_reduced_scan_stays_where_the_scan_is() {
        // An oriented scan (axes permuted and flipped, origin off zero): the reduced volume has
        // the same axes, and its domain box (voxel centres +- half a spacing) is the scan's.
        let o = Orientation::new([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], [10.0, -4.0, 2.5]).unwrap();
        let v = Volume::new([9, 6, 5], [0.5, 1.0, 2.0], VoxelData::U8(vec![7; 270])).unwrap().with_orientation(o);
        let r = reduce_by_2(&v);
        assert_eq!(r.orientation().direction(), o.direction());
        for corner in [Vec3::splat(-0.5), Vec3::new(8.5, 5.5, 4.5)] {
            let far = corner.x > 0.0;
            let rc = if far { Vec3::new(4.5, 2.5, 2.5) } else { corner };
            let a = v.orientation().patient_from_voxel(corner, v.spacing());
            let b = r.orientation().patient_from_voxel(rc, r.spacing());
            assert!((a - b).abs().max_element() < 1e-5, "{a} against {b}");
        }
        let noisy = add_noise(&v, 0.01, 1);
        assert_eq!(noisy.orientation(), v.orientation());
        assert_eq!(quantise(&noisy, VoxelType::U16).0.orientation(), v.orientation());
    }

    #[test]
    fn even_axes_get_the_1_3_3_1_filter() {
        let data: Vec<f32> = (0..8).map(|i| if i == 3 { 8.0 } else { 0.0 }).collect();
        let v = Volume::new([8, 1, 1], [1.0; 3], VoxelData::F32(data)).unwrap();
        let r = reduce_by_2(&v);
        let got: Vec<f32> = (0..4).map(|i| r.voxel(i, 0, 0)).collect();
        // Voxel 3 feeds output 1 (taps 2, 3: weight 3/8) and output 2 (taps 4, 5: weight 1/8).
        assert_eq!(got, vec![0.0, 3.0, 1.0, 0.0]);
    }

    #[test]
    fn quantisation_maps_the_range_onto_the_type() {
        let v = sample_field(&Field::SphereDistance { centre: Vec3::ZERO }, [8; 3]);
        let (q, (scale, offset)) = quantise(&v, VoxelType::U8);
        assert_eq!(q.value_range(), (0.0, 255.0));
        let (lo, _) = v.value_range();
        assert!((scale * lo + offset).abs() < 1e-3);
        let noisy = add_noise(&v, 0.1, 1);
        assert_eq!(noisy.dims(), v.dims());
        assert_eq!(noisy, add_noise(&v, 0.1, 1), "deterministic");
    }
}
