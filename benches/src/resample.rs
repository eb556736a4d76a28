//! Resampling a volume to other dims over the same physical box, with the core's trilinear
//! sampler (a candidate for `voxcast-core`; kept here until a second user needs it).

use glam::Vec3;
use voxcast_core::sampling::Grid;
use voxcast_core::{Volume, Voxel, VoxelData};

/// Resamples `volume` to `dims` over the same domain box (the box `[-0.5, n - 0.5]` of the core's
/// voxel-centre convention on each axis), so the spacing becomes `spacing * n / n'` and the world
/// extent is unchanged.
///
/// Each output voxel is the mean of `s` trilinear samples per axis spread evenly over its own
/// footprint, `s = ceil(n / n')` (1 when upsampling): a box prefilter, so that shrinking 190
/// slices to 60 averages them rather than aliasing. Integer voxels are rounded to nearest; the
/// element type is kept.
///
/// # Panics
/// If any of `dims` is zero.
#[must_use]
pub fn resample_trilinear(volume: &Volume, dims: [usize; 3]) -> Volume {
    assert!(!dims.contains(&0), "resample_trilinear: dims must be at least 1, got {dims:?}");
    let data = match volume.data() {
        VoxelData::U8(d) => VoxelData::U8(resample(volume, d, dims, |v| v.round().clamp(0.0, 255.0) as u8)),
        VoxelData::U16(d) => VoxelData::U16(resample(volume, d, dims, |v| v.round().clamp(0.0, 65535.0) as u16)),
        VoxelData::F32(d) => VoxelData::F32(resample(volume, d, dims, |v| v)),
    };
    let src = volume.dims();
    let s = volume.spacing();
    let spacing = [0, 1, 2].map(|a| s[a] * src[a] as f32 / dims[a] as f32);
    Volume::new(dims, spacing, data).expect("dims and spacing of a resampled valid volume are valid")
}

fn resample<T: Voxel, U>(volume: &Volume, data: &[T], dims: [usize; 3], to: impl Fn(f32) -> U) -> Vec<U> {
    let grid = Grid::new(volume, data);
    let src = volume.dims();
    let ratio = [0, 1, 2].map(|a| src[a] as f32 / dims[a] as f32);
    let taps = ratio.map(|r| r.ceil().max(1.0) as usize);
    // Source coordinates of the taps of output voxel `i` on axis `a`.
    let coords = |a: usize| -> Vec<Vec<f32>> {
        (0..dims[a])
            .map(|i| (0..taps[a]).map(|t| (i as f32 + (t as f32 + 0.5) / taps[a] as f32) * ratio[a] - 0.5).collect())
            .collect()
    };
    let (cx, cy, cz) = (coords(0), coords(1), coords(2));
    let weight = 1.0 / (taps[0] * taps[1] * taps[2]) as f32;
    let mut out = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for zs in &cz {
        for ys in &cy {
            for xs in &cx {
                let mut sum = 0.0;
                for &z in zs {
                    for &y in ys {
                        for &x in xs {
                            sum += grid.trilinear(Vec3::new(x, y, z));
                        }
                    }
                }
                out.push(to(sum * weight));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::procedural::{Field, sample_field};

    #[test]
    fn same_dims_is_the_identity() {
        let v = voxcast_core::procedural::head_phantom([16, 12, 8]);
        assert_eq!(resample_trilinear(&v, [16, 12, 8]), v);
    }

    #[test]
    fn keeps_the_world_extent_and_reproduces_a_linear_field_inside() {
        let field = Field::Linear { coeffs: Vec3::new(1.0, -2.0, 0.5), offset: 3.0 };
        let v = sample_field(&field, [9, 9, 9]);
        let r = resample_trilinear(&v, [5, 17, 9]);
        for a in 0..3 {
            let extent = |v: &Volume| v.spacing()[a] * v.dims()[a] as f32;
            assert!((extent(&r) - extent(&v)).abs() < 1e-5);
        }
        // Away from the clamped outer half voxel the trilinear field is linear, so is its mean.
        let [nx, ny, nz] = r.dims();
        for k in 1..nz - 1 {
            for j in 1..ny - 1 {
                for i in 1..nx - 1 {
                    let p = Vec3::new(i as f32, j as f32, k as f32);
                    let w = r.world_from_voxel(p);
                    let expected = field.value(w);
                    assert!((r.voxel(i, j, k) - expected).abs() < 1e-4, "({i},{j},{k})");
                }
            }
        }
    }

    #[test]
    fn downsampling_averages_instead_of_aliasing() {
        // A 1-voxel checkerboard along z averages to its mean when halved.
        let dims = [2, 2, 8];
        let data = (0..32).map(|i| if (i / 4) % 2 == 0 { 0u8 } else { 200 }).collect();
        let v = Volume::new(dims, [1.0; 3], VoxelData::U8(data)).unwrap();
        let r = resample_trilinear(&v, [2, 2, 4]);
        let VoxelData::U8(d) = r.data() else { panic!("type kept") };
        assert!(d.iter().all(|&x| x == 100), "{d:?}");
    }
}
