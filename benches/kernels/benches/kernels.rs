//! Per-sample kernels of both pipelines, the parts T2 and T3 of the paper's model are made of:
//! trilinear value, fused value + gradient (eq. 6), RGBA trilinear (Levoy's resampling),
//! classification, shading, compositing and the RGBO build per voxel; and whole samples of each
//! pipeline on their cheap (transparent) and full (visible) paths.
//!
//! Inputs are seeded (SplitMix64) positions along straight walks through the 128x128x60 head
//! phantom, half a voxel apart as along a ray (random gathers would measure cache misses, not the
//! kernels), `black_box`ed; each iteration runs a batch of [`BATCH`] samples and criterion reports
//! elements per second.
//!
//! The group "frames per reconstruction" renders whole fused frames (the phantom, 256x256, step
//! 0.5, shaded, one thread) with every reconstruction on the scalar loop, the four-lane path and
//! the four-lane path with empty-space skipping, in ray positions per second (samples taken plus
//! leapt), so the methods' throughputs compare on the same sample path.
//! `cargo bench -p voxcast-kernels` (about three minutes).

use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main, measurement::WallTime};
use glam::Vec3;
use std::hint::black_box;
use std::time::Duration;
use voxcast_core::sampling::{Grid, Lattice, trilerp};
use voxcast_core::{
    Accum, Lighting, Lut, OrbitCamera, Pipeline, Prepared, Preset, Reconstruction, RenderSettings, Shader, VoxelData,
    procedural, system_clock,
};

/// Samples per iteration.
const BATCH: usize = 4096;

/// SplitMix64: a tiny seeded generator, so every run measures the same inputs.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    fn vec3(&mut self, hi: Vec3) -> Vec3 {
        Vec3::new(self.unit() * hi.x, self.unit() * hi.y, self.unit() * hi.z)
    }

    /// `count` positions along straight walks between random points of `[0, hi]`, `step` voxels
    /// apart: the access pattern of ray casting (coherent, cache-friendly), not random gathers.
    fn ray_walk(&mut self, hi: Vec3, count: usize, step: f32) -> Vec<Vec3> {
        let mut out = Vec::with_capacity(count);
        while out.len() < count {
            let (a, b) = (self.vec3(hi), self.vec3(hi));
            let n = ((b - a).length() / step) as usize;
            let d = (b - a).normalize_or_zero() * step;
            out.extend((0..n).map(|k| a + d * k as f32).take(count - out.len()));
        }
        out
    }
}

fn configure(g: &mut BenchmarkGroup<'_, WallTime>) {
    g.measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(500)).sample_size(20);
}

fn kernels(c: &mut Criterion) {
    let volume = procedural::head_phantom(procedural::HEAD_PHANTOM_DIMS);
    let VoxelData::U8(data) = volume.data() else { unreachable!("the phantom is u8") };
    let grid = Grid::new(&volume, data);
    let dims = volume.dims();
    let hi = Vec3::new(dims[0] as f32 - 1.0, dims[1] as f32 - 1.0, dims[2] as f32 - 1.0);
    let mut rng = Rng(0x5EED_0F00);
    let positions = rng.ray_walk(hi, BATCH, 0.5);

    let tf = Preset::HeadPhantom.transfer_function();
    let range = volume.value_range();
    let lut = Lut::bake(&tf, range, 0.5, volume.min_spacing());
    let forward = Vec3::new(-1.0, -0.5, -0.3).normalize();
    let shader = Shader::new(&Lighting::default(), forward, range.1 - range.0, volume.min_spacing());

    // Positions along walks whose sample is transparent (skipped) or visible (shaded) in the
    // fused pipeline.
    let (mut clear, mut visible) = (Vec::new(), Vec::new());
    while clear.len() < BATCH || visible.len() < BATCH {
        for p in rng.ray_walk(hi, BATCH, 0.5) {
            let alpha = lut.lookup(grid.trilinear(p)).alpha;
            if alpha <= 0.0 && clear.len() < BATCH {
                clear.push(p);
            } else if alpha > 0.0 && visible.len() < BATCH {
                visible.push(p);
            }
        }
    }

    // An RGBO volume of the same dims with seeded voxels, laid out as Levoy's kernel reads it.
    let lattice = Lattice::new(dims);
    let rgbo: Vec<[u8; 4]> = (0..volume.voxel_count())
        .map(|_| {
            let v = rng.next_u64().to_le_bytes();
            [v[0], v[1], v[2], v[3] >> 2]
        })
        .collect();
    let rgba_trilinear = |p: Vec3| -> [f32; 4] {
        let at = lattice.locate(p);
        let corners = at.corners().map(|i| rgbo[i]);
        let channel = |ch: usize| trilerp(&corners.map(|c| f32::from(c[ch])), at.f) * (1.0 / 255.0);
        [channel(0), channel(1), channel(2), channel(3)]
    };

    let values: Vec<f32> = positions.iter().map(|&p| grid.trilinear(p)).collect();
    let colours: Vec<Vec3> = (0..BATCH).map(|_| rng.vec3(Vec3::ONE)).collect();
    let grads: Vec<Vec3> = (0..BATCH).map(|_| (rng.vec3(Vec3::splat(2.0)) - Vec3::ONE) * 4000.0).collect();
    let alphas: Vec<f32> = (0..BATCH).map(|_| 0.001 + 0.01 * rng.unit()).collect();

    let mut g = c.benchmark_group("sample kernels");
    configure(&mut g);
    g.throughput(Throughput::Elements(BATCH as u64));
    g.bench_function("trilinear value (7 lerps)", |b| {
        b.iter(|| black_box(&positions).iter().map(|&p| grid.trilinear(p)).sum::<f32>())
    });
    g.bench_function("fused value + gradient (eq. 6, 12 lerps)", |b| {
        b.iter(|| {
            black_box(&positions).iter().fold(Vec3::ZERO, |acc, &p| {
                let vg = grid.value_grad(p);
                acc + vg.grad + Vec3::splat(vg.value)
            })
        })
    });
    g.bench_function("RGBA trilinear (Levoy, 28 lerps)", |b| {
        b.iter(|| black_box(&positions).iter().map(|&p| rgba_trilinear(p).iter().sum::<f32>()).sum::<f32>())
    });
    g.bench_function("classification (LUT lookup)", |b| {
        b.iter(|| black_box(&values).iter().map(|&v| lut.lookup(v).alpha).sum::<f32>())
    });
    g.bench_function("shading (Blinn-Phong)", |b| {
        b.iter(|| {
            black_box(&colours).iter().zip(black_box(&grads)).fold(Vec3::ZERO, |acc, (&c, &n)| acc + shader.shade(c, n))
        })
    });
    g.bench_function("compositing (front to back)", |b| {
        b.iter(|| {
            let mut acc = Accum::default();
            for (&c, &a) in black_box(&colours).iter().zip(black_box(&alphas)) {
                acc.add(c * a, a);
            }
            acc
        })
    });
    // Whole samples as the pipelines run them (see core/src/pipeline/*.rs).
    g.bench_function("fused sample, transparent (resample + classify, skipped)", |b| {
        b.iter(|| {
            black_box(&clear).iter().filter(|&&p| lut.lookup(grid.cell(p).interpolate().value).alpha <= 0.0).count()
        })
    });
    g.bench_function("fused sample, visible (+ gradient, shade, composite)", |b| {
        b.iter(|| {
            let mut acc = Accum::default();
            for &p in black_box(&visible) {
                let cell = grid.cell(p);
                let it = cell.interpolate();
                let entry = lut.lookup(it.value);
                let grad = grid.grad_to_world(cell.grad_from(&it));
                let rgb = shader.shade(entry.rgb, grad);
                acc.add(rgb * entry.alpha, entry.alpha);
                acc.alpha *= 0.5; // keep the ray from saturating
            }
            acc
        })
    });
    g.bench_function("Levoy sample, transparent (opacity only, 7 lerps)", |b| {
        b.iter(|| {
            black_box(&positions)
                .iter()
                .map(|&p| {
                    let at = lattice.locate(p);
                    let corners = at.corners().map(|i| rgbo[i]);
                    trilerp(&corners.map(|c| f32::from(c[3])), at.f)
                })
                .sum::<f32>()
        })
    });
    g.bench_function("Levoy sample, visible (28 lerps + composite)", |b| {
        b.iter(|| {
            let mut acc = Accum::default();
            for &p in black_box(&positions) {
                let [r, gg, bb, a] = rgba_trilinear(p);
                acc.add(Vec3::new(r, gg, bb), a);
                acc.alpha *= 0.5;
            }
            acc
        })
    });
    g.finish();

    // T1 per voxel: classify, central-difference gradient, shade, store (single thread).
    let mut g = c.benchmark_group("RGBO build");
    configure(&mut g);
    g.sample_size(10);
    g.throughput(Throughput::Elements(volume.voxel_count() as u64));
    let settings = RenderSettings {
        pipeline: Pipeline::Levoy,
        parallel: false,
        reconstruction: Reconstruction::TrilinearEq6,
        ..RenderSettings::default()
    };
    let prepared = Prepared::new(&volume, &tf, &OrbitCamera::default(), &settings).expect("valid frame");
    g.bench_function("RGBO build per voxel (128x128x60, 1 thread)", |b| {
        b.iter(|| black_box(prepared.build_rgbo(system_clock)).byte_size())
    });
    g.finish();

    // Whole fused frames per reconstruction: scalar loop, four lanes, four lanes and leaping.
    let mut g = c.benchmark_group("frames per reconstruction");
    configure(&mut g);
    g.sample_size(10);
    let camera = OrbitCamera { azimuth_deg: 30.0, elevation_deg: 20.0, ..OrbitCamera::default() };
    for reconstruction in Reconstruction::ALL {
        for (path, simd, empty_space_skipping) in
            [("scalar", false, false), ("four-lane", true, false), ("four-lane + leaping", true, true)]
        {
            let settings = RenderSettings {
                width: 256,
                height: 256,
                step: 0.5,
                reconstruction,
                simd,
                empty_space_skipping,
                parallel: false,
                ..RenderSettings::default()
            };
            let prepared = Prepared::new(&volume, &tf, &camera, &settings).expect("valid frame");
            let stats = prepared.render(None, system_clock).expect("renders").stats;
            g.throughput(Throughput::Elements(stats.samples + stats.samples_leapt));
            g.bench_function(format!("{} {path}", reconstruction.name()), |b| {
                b.iter(|| black_box(prepared.render(None, system_clock).expect("renders")).stats.samples)
            });
        }
    }
    g.finish();
}

criterion_group!(benches, kernels);
criterion_main!(benches);
