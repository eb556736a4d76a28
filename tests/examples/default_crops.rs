//! The default render's reconstruction, decided from pictures and timings (issue 11, item 11):
//! renders the MRI head (`chris_t1`, `ct-skin`) and the CT head (`CThead`, up `-z`, `ct-skin` and
//! `ct-skin-bone`) at 512x512, step 0.5, shaded, with eq. 6 (the paper's) and every other
//! reconstruction on the four-lane path, writes side-by-side crops of the skin to
//! `OUT/default-<scene>.png` (eq. 6 left, interpolated central differences right, each crop
//! enlarged 2x), and prints the frame-time table (one thread): median and min–max over `REPEATS` frames per
//! method, methods alternating within each repeat so a change of load falls on all alike.
//!
//! `cargo run --release -p voxcast-tests --example default_crops -- docs/accuracy [repeats]`
//! (`VOXCAST_METHODS=eq6` times only the methods named, for A/B runs of two builds; the crops
//! need eq6 and central.)

use std::time::Instant;
use voxcast_core::{OrbitCamera, Preset, Reconstruction, RenderSettings, UpAxis, Volume, render};
use voxcast_figures::png;
use voxcast_tests::{load, shared_data};

/// A scene of the study: a real volume, a preset, a view, and the crop of its skin (pixels of the
/// 512x512 frame: x, y, width, height).
struct Scene {
    name: &'static str,
    volume: Volume,
    preset: Preset,
    camera: OrbitCamera,
    crop: [u32; 4],
}

const SIZE: u32 = 512;
const METHODS: [Reconstruction; 4] = [
    Reconstruction::TrilinearEq6,
    Reconstruction::TrilinearCentral,
    Reconstruction::CubicBSpline,
    Reconstruction::CatmullRom,
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = std::path::PathBuf::from(args.next().unwrap_or_else(|| "docs/accuracy".into()));
    let repeats: usize = args.next().map_or(Ok(7), |r| r.parse())?;
    std::fs::create_dir_all(&out)?;
    let dir = shared_data().ok_or("../shared/data not found (see its MANIFEST.md)")?;
    let mri = load(&dir.join("mri-head-t1/chris_t1.nii.gz"))?.volume;
    let ct = load(&dir.join("ct-head/CThead.nhdr"))?.volume;
    let view = OrbitCamera { zoom: 1.4, azimuth_deg: -60.0, elevation_deg: 15.0, ..OrbitCamera::default() };
    let ct_view = OrbitCamera { up: UpAxis::MinusZ, azimuth_deg: 60.0, ..view };
    let scenes = [
        Scene { name: "mri-skin", volume: mri, preset: Preset::CtSkin, camera: view, crop: [150, 120, 200, 200] },
        Scene {
            name: "ct-skin",
            volume: ct.clone(),
            preset: Preset::CtSkin,
            camera: ct_view,
            crop: [230, 110, 200, 200],
        },
        Scene {
            name: "ct-skin-bone",
            volume: ct,
            preset: Preset::CtSkinBone,
            camera: ct_view,
            crop: [230, 110, 200, 200],
        },
    ];
    let methods: Vec<Reconstruction> = match std::env::var("VOXCAST_METHODS") {
        Ok(names) => names
            .split(',')
            .map(|n| Reconstruction::from_name(n).ok_or(format!("VOXCAST_METHODS: unknown method {n}")))
            .collect::<Result<_, _>>()?,
        Err(_) => METHODS.to_vec(),
    };
    let base = RenderSettings { width: SIZE, height: SIZE, step: 0.5, parallel: false, ..RenderSettings::default() };
    println!("| scene | method | frame ms, median (min–max) | vs eq. 6 | samples | shaded |");
    println!("|---|---|---|---|---|---|");
    for scene in &scenes {
        let tf = scene.preset.transfer_function();
        let settings = |reconstruction| RenderSettings { reconstruction, ..base };
        // One warm-up frame per method (and the images), then alternating timed repeats.
        let frames: Vec<_> = methods
            .iter()
            .map(|&m| render(&scene.volume, &tf, &scene.camera, &settings(m)))
            .collect::<Result<_, _>>()?;
        let mut times = vec![Vec::with_capacity(repeats); methods.len()];
        for _ in 0..repeats {
            for (slot, &m) in methods.iter().enumerate() {
                let started = Instant::now();
                let frame = render(&scene.volume, &tf, &scene.camera, &settings(m))?;
                times[slot].push(started.elapsed().as_secs_f64() * 1e3);
                assert_eq!(frame.image, frames[slot].image, "frames are reproducible");
            }
        }
        let medians: Vec<f64> = times.iter_mut().map(|t| median(t)).collect();
        for (slot, m) in methods.iter().enumerate() {
            let t = &times[slot];
            let stats = &frames[slot].stats;
            println!(
                "| {} | {} | {:.0} ({:.0}–{:.0}) | {:.2}x | {:.2} M | {:.2} M |",
                scene.name,
                m.name(),
                medians[slot],
                t[0],
                t[t.len() - 1],
                medians[slot] / medians[0],
                stats.samples as f64 / 1e6,
                stats.samples_shaded as f64 / 1e6
            );
        }
        // Eq. 6 | central differences, side by side, each crop enlarged 2x.
        if methods[..] != METHODS[..] {
            continue;
        }
        let [x0, y0, w, h] = scene.crop;
        let pair = [&frames[0].image, &frames[1].image];
        let (gap, scale) = (8, 2);
        let (pw, ph) = (scale * (2 * w) + gap, scale * h);
        let mut rgba = vec![0u8; 4 * (pw * ph) as usize];
        for (side, image) in pair.into_iter().enumerate() {
            for y in 0..ph {
                for x in 0..scale * w {
                    let px = image.pixel(x0 + x / scale, y0 + y / scale);
                    let ox = side as u32 * (scale * w + gap) + x;
                    let i = 4 * (y * pw + ox) as usize;
                    rgba[i..i + 4].copy_from_slice(&px);
                }
            }
        }
        let path = out.join(format!("default-{}.png", scene.name));
        png::write(&path, &rgba, pw, ph, png::ColorType::Rgba)?;
        eprintln!("wrote {}", path.display());
        if std::env::var_os("VOXCAST_FULL_FRAMES").is_some() {
            for (slot, m) in methods.iter().enumerate() {
                let f = &frames[slot].image;
                let path = out.join(format!("full-{}-{}.png", scene.name, m.name()));
                png::write(&path, &f.rgba, f.width, f.height, png::ColorType::Rgba)?;
            }
        }
    }
    println!(
        "\n{SIZE}x{SIZE}, step 0.5, shaded, four-lane path, empty-space skipping on, one thread (`parallel: false`, steadier on a shared machine); {repeats} \
         timed frames per method after one warm-up, methods alternating."
    );
    Ok(())
}

/// Sorts `t` and returns its median.
fn median(t: &mut [f64]) -> f64 {
    t.sort_by(f64::total_cmp);
    let n = t.len();
    if n % 2 == 1 { t[n / 2] } else { 0.5 * (t[n / 2 - 1] + t[n / 2]) }
}
