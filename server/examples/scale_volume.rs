//! Writes a synthetic N³ u16 volume into a volume store, for `scripts/scale-bench.sh` (never
//! committed: 1024³ is 2 GiB).
//!
//! `cargo run --release -p voxcast-server --example scale_volume -- N STORE_DIR`
//!
//! The field is a head-like phantom in `[-1, 1]³`: air, a skull shell, a brain, three inner
//! ellipsoids, values 0..4000 (the `head-phantom` preset's range fractions), so a render shows
//! surfaces and empty-space leaping has air to leap. Voxels are computed in parallel (rayon).

use rayon::prelude::*;
use voxcast_core::{Preset, Volume, VoxelData};
use voxcast_server::entry::{Source, VolumeEntry};
use voxcast_server::store::Store;

/// `(centre, semi-axes, value)`; a point's value is that of the last ellipsoid holding it.
const PARTS: [([f32; 3], [f32; 3], f32); 6] = [
    ([0.0, 0.0, 0.0], [0.69, 0.92, 0.81], 1.0),
    ([0.0, -0.018, 0.0], [0.66, 0.87, 0.78], 0.2),
    ([0.22, 0.0, 0.0], [0.11, 0.31, 0.22], 0.3),
    ([-0.22, 0.0, 0.0], [0.16, 0.41, 0.28], 0.3),
    ([0.0, 0.35, -0.15], [0.21, 0.25, 0.41], 0.4),
    ([0.0, -0.6, 0.2], [0.05, 0.05, 0.05], 0.9),
];

fn value(p: [f32; 3]) -> f32 {
    let mut v = 0.0;
    for (c, a, val) in PARTS {
        let d: f32 = (0..3).map(|i| ((p[i] - c[i]) / a[i]).powi(2)).sum();
        if d <= 1.0 {
            v = val;
        }
    }
    v
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(n), Some(dir)) = (args.first().and_then(|s| s.parse::<usize>().ok()), args.get(1)) else {
        eprintln!("usage: scale_volume N STORE_DIR");
        std::process::exit(2);
    };
    let started = std::time::Instant::now();
    let coord = |i: usize| -1.0 + (i as f32 + 0.5) * 2.0 / n as f32;
    let mut data = vec![0u16; n * n * n];
    data.par_chunks_mut(n * n).enumerate().for_each(|(k, slice)| {
        for (j, row) in slice.chunks_mut(n).enumerate() {
            for (i, x) in row.iter_mut().enumerate() {
                *x = (value([coord(i), coord(j), coord(k)]) * 4000.0) as u16;
            }
        }
    });
    let spacing = 200.0 / n as f32;
    let volume = Volume::new([n, n, n], [spacing; 3], VoxelData::U16(data)).expect("valid dims");
    let mut entry = VolumeEntry::new(
        format!("synthetic-{n}"),
        Source::File,
        "synthetic".into(),
        volume,
        vec![format!("synthetic head-like phantom, {n}^3 u16 (server/examples/scale_volume.rs)")],
    );
    entry.default_preset = voxcast_core::presets::NamedPreset::Range(Preset::HeadPhantom);
    let generated = started.elapsed().as_secs_f64();
    let store = Store::open(dir, u64::MAX).expect("open the store");
    let put = store.put(&entry, &format!("synthetic-{n}"), |_| false).expect("store the volume");
    eprintln!(
        "scale_volume: {n}^3 u16 ({} bytes) generated in {generated:.1} s, stored as `{}` in {:.1} s",
        entry.volume.byte_size(),
        put.id,
        started.elapsed().as_secs_f64() - generated
    );
    println!("{}", put.id);
}
