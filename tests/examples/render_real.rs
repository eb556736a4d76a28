//! Renders every real volume of `../shared/data` with both pipelines to `OUT_DIR/<folder>-<pipeline>.png`.
//!
//! `cargo run --release -p voxcast-tests --example render_real -- docs/images/real`

use voxcast_core::{OrbitCamera, Pipeline, Preset, RenderSettings, UpAxis, render};
use voxcast_figures::png;
use voxcast_tests::{REAL_VOLUMES, load, shared_data};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "out".into()));
    std::fs::create_dir_all(&out)?;
    let dir = shared_data().ok_or("../shared/data not found")?;
    let cam = OrbitCamera { zoom: 1.4, azimuth_deg: -60.0, elevation_deg: 15.0, ..OrbitCamera::default() };
    for (folder, file) in REAL_VOLUMES {
        let loaded = load(&dir.join(folder).join(file))?;
        let preset = if folder.starts_with("ct-") { Preset::CtSkinBone } else { Preset::CtSkin };
        // The CT head's slices run from the crown down and its header carries no orientation:
        // `-z` up shows it upright, and the orbit about `-z` turns the other way.
        let cam = if folder == "ct-head" { OrbitCamera { up: UpAxis::MinusZ, azimuth_deg: 60.0, ..cam } } else { cam };
        for pipeline in Pipeline::ALL {
            let s = RenderSettings { width: 384, height: 384, pipeline, ..RenderSettings::default() };
            let frame = render(&loaded.volume, &preset.transfer_function(), &cam, &s)?;
            let path = out.join(format!("{folder}-{}.png", pipeline.name()));
            let image = &frame.image;
            png::write(&path, &image.rgba, image.width, image.height, png::ColorType::Rgba)?;
            println!(
                "{}: {:?} {} samples, {:.0} ms",
                path.display(),
                loaded.volume.dims(),
                frame.stats.samples,
                frame.stats.total_seconds() * 1e3
            );
        }
    }
    Ok(())
}
