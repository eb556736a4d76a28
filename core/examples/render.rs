//! Renders a procedural volume to a PNG with either pipeline.
//!
//! `cargo run --release -p voxcast-core --example render -- [levoy|fused] [phantom|ml|sphere] OUT.png [azimuth elevation]`

use voxcast_core::procedural::{self, Field};
use voxcast_core::{OrbitCamera, Pipeline, Preset, RenderSettings, render};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: render [levoy|fused] [phantom|ml|sphere] OUT.png [azimuth elevation]";
    let pipeline = Pipeline::from_name(args.first().map_or("fused", String::as_str)).ok_or(usage)?;
    let (volume, preset) = match args.get(1).map_or("phantom", String::as_str) {
        "phantom" => (procedural::head_phantom(procedural::HEAD_PHANTOM_DIMS), Preset::HeadPhantom),
        "ml" => (procedural::sample_field(&Field::MARSCHNER_LOBB, [41, 41, 41]), Preset::MlIso),
        "sphere" => {
            (procedural::sample_field(&Field::SphereDistance { centre: glam::Vec3::ZERO }, [64, 64, 64]), Preset::Ramp)
        }
        _ => return Err(usage.into()),
    };
    let out = args.get(2).map_or("render.png", String::as_str);
    let angle = |i: usize, default: f32| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(default);
    let camera = OrbitCamera { azimuth_deg: angle(3, 30.0), elevation_deg: angle(4, 20.0), ..OrbitCamera::default() };
    // RGBO precision of Levoy's pipeline from VOXCAST_RGBO (u8, the paper's; or f32).
    let rgbo = std::env::var("VOXCAST_RGBO").unwrap_or_else(|_| "u8".into());
    let rgbo_precision = voxcast_core::RgboPrecision::from_name(&rgbo).ok_or("VOXCAST_RGBO: u8 or f32")?;
    let mut settings = RenderSettings { pipeline, rgbo_precision, ..RenderSettings::default() };
    let recon = std::env::var("VOXCAST_RECON").unwrap_or_else(|_| "eq6".into());
    settings.reconstruction = voxcast_core::Reconstruction::from_name(&recon)
        .ok_or("VOXCAST_RECON: eq6, central, bspline, catmull-rom or bspline-prefiltered")?;
    settings.jitter = std::env::var("VOXCAST_JITTER").is_ok_and(|v| v == "1");
    settings.lighting.enabled = std::env::var("VOXCAST_SHADING").map_or(true, |v| v != "off");
    let camera =
        OrbitCamera { zoom: std::env::var("VOXCAST_ZOOM").ok().and_then(|z| z.parse().ok()).unwrap_or(1.0), ..camera };
    let frame = render(&volume, &preset.transfer_function(), &camera, &settings)?;
    let img = &frame.image;
    voxcast_figures::png::write(out.as_ref(), &img.rgba, img.width, img.height, voxcast_figures::png::ColorType::Rgba)?;
    let s = &frame.stats;
    println!(
        "{out}: {} {}x{} samples {} skipped {} shaded {} T1 {:.1} ms render {:.1} ms rgbo {} B",
        pipeline.name(),
        img.width,
        img.height,
        s.samples,
        s.samples_skipped,
        s.samples_shaded,
        s.rgbo_build_seconds * 1e3,
        s.render_seconds * 1e3,
        s.intermediate_bytes
    );
    Ok(())
}
