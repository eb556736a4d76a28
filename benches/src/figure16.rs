//! Figure 16 as a comparison: both pipelines' images at timed settings (the paper's run, the
//! 400 x 400 rows of both tables), their difference, PSNR and SSIM against each other, and each
//! against the same pipeline at a finer step (SR 0.05; Levoy's with f32 RGBO storage, since 8-bit
//! storage quantises the faint per-step opacities of a small step), which isolates the step's
//! artefacts (wood-grain rings, and for Levoy the 8-bit storage) from the difference between the
//! pipelines.

use crate::config::{Run, Threads};
use crate::workload::Workload;
use voxcast_core::{Image, Pipeline, Prepared, system_clock};

/// The SR of the references.
pub const REFERENCE_SR: f32 = 0.05;

/// One timed setting compared.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison16 {
    pub sr: f32,
    pub width: u32,
    pub height: u32,
    /// Fused against Levoy.
    pub psnr_db: f64,
    pub ssim: f64,
    /// Each pipeline against itself at [`REFERENCE_SR`]: `[fused, Levoy]`.
    pub psnr_vs_fine_db: [f64; 2],
    pub ssim_vs_fine: [f64; 2],
    /// Largest channel difference between the pipelines, of 255, and the share of pixels that
    /// differ by more than 8 levels in some channel.
    pub max_diff: u8,
    pub share_over_8: f64,
}

/// Straight RGB channels in `[0, 1]`, one plane each.
fn planes(img: &Image) -> [Vec<f64>; 3] {
    std::array::from_fn(|c| img.rgba.chunks_exact(4).map(|p| f64::from(p[c]) / 255.0).collect())
}

/// PSNR in dB of RGB of `a` against `b` (peak 1), infinite when equal.
#[must_use]
pub fn psnr(a: &Image, b: &Image) -> f64 {
    let (pa, pb) = (planes(a), planes(b));
    let n = pa[0].len() * 3;
    let se: f64 = pa.iter().zip(&pb).flat_map(|(x, y)| x.iter().zip(y).map(|(u, v)| (u - v).powi(2))).sum();
    if se == 0.0 { f64::INFINITY } else { -10.0 * (se / n as f64).log10() }
}

/// Mean SSIM of the RGB channels (`voxcast_accuracy::ssim::ssim_channel`: Wang et al. 2004,
/// 11x11 Gaussian window).
#[must_use]
pub fn ssim(a: &Image, b: &Image) -> f64 {
    let (pa, pb) = (planes(a), planes(b));
    let (w, h) = (a.width as usize, a.height as usize);
    pa.iter().zip(&pb).map(|(x, y)| voxcast_accuracy::ssim::ssim_channel(x, y, w, h)).sum::<f64>() / 3.0
}

/// `|a - b|` per channel, times `gain`, opaque.
#[must_use]
pub fn difference(a: &Image, b: &Image, gain: u16) -> Image {
    let rgba = a
        .rgba
        .chunks_exact(4)
        .zip(b.rgba.chunks_exact(4))
        .flat_map(|(p, q)| {
            let d = |c: usize| (u16::from(p[c].abs_diff(q[c])) * gain).min(255) as u8;
            [d(0), d(1), d(2), 255]
        })
        .collect();
    Image { width: a.width, height: a.height, rgba }
}

fn render(
    workload: &Workload,
    pipeline: Pipeline,
    sr: f32,
    (w, h): (u32, u32),
    f32_rgbo: bool,
) -> anyhow::Result<Image> {
    let run = Run::Paper;
    // Run A's settings on every thread and the SIMD lanes: the same pixels as its scalar, 1-thread
    // frames (the core asserts both), in a fraction of the time.
    let mut s =
        voxcast_core::RenderSettings { parallel: true, simd: true, ..run.settings(pipeline, Threads::All, sr, w, h) };
    if f32_rgbo {
        s.rgbo_precision = voxcast_core::RgboPrecision::F32;
    }
    let tf = workload.transfer_for(run);
    Ok(Prepared::new(&workload.volume, &tf, &workload.camera, &s)?.render(None, system_clock)?.image)
}

/// Renders the comparison at each `(sr, size)`; returns the numbers and a PNG with one row per
/// setting: fused, Levoy, and their difference times 4.
pub fn figure_16(workload: &Workload, settings: &[(f32, (u32, u32))]) -> anyhow::Result<(Vec<Comparison16>, Vec<u8>)> {
    let mut rows = Vec::new();
    let mut out = Vec::new();
    for &(sr, size) in settings {
        let fused = render(workload, Pipeline::Fused, sr, size, false)?;
        let levoy = render(workload, Pipeline::Levoy, sr, size, false)?;
        let fine_f = render(workload, Pipeline::Fused, REFERENCE_SR, size, false)?;
        // At a small step the per-step opacities are faint and 8-bit RGBO storage quantises them:
        // Levoy's reference stores f32.
        let fine_l = render(workload, Pipeline::Levoy, REFERENCE_SR, size, true)?;
        let diff = difference(&fused, &levoy, 4);
        let over: usize = fused
            .rgba
            .chunks_exact(4)
            .zip(levoy.rgba.chunks_exact(4))
            .filter(|(p, q)| (0..3).any(|c| p[c].abs_diff(q[c]) > 8))
            .count();
        let max_diff = fused.rgba.iter().zip(&levoy.rgba).map(|(a, b)| a.abs_diff(*b)).max().unwrap_or(0);
        out.push(Comparison16 {
            sr,
            width: size.0,
            height: size.1,
            psnr_db: psnr(&fused, &levoy),
            ssim: ssim(&fused, &levoy),
            psnr_vs_fine_db: [psnr(&fused, &fine_f), psnr(&levoy, &fine_l)],
            ssim_vs_fine: [ssim(&fused, &fine_f), ssim(&levoy, &fine_l)],
            max_diff,
            share_over_8: over as f64 / (size.0 * size.1).max(1) as f64,
        });
        rows.push([fused, levoy, diff]);
    }
    let (w, h) = rows.first().map_or((1, 1), |r| (r[0].width, r[0].height));
    let (cw, ch) = (3 * w, h * rows.len() as u32);
    let mut canvas = vec![0u8; (cw * ch * 4) as usize];
    for (ri, row) in rows.iter().enumerate() {
        for (ci, img) in row.iter().enumerate() {
            for (y, line) in img.rgba.chunks_exact((img.width * 4) as usize).enumerate() {
                let at = (((ri as u32 * h + y as u32) * cw + ci as u32 * w) * 4) as usize;
                canvas[at..at + line.len()].copy_from_slice(line);
            }
        }
    }
    let png = voxcast_figures::png::encode(&canvas, cw, ch, voxcast_figures::png::ColorType::Rgba)?;
    Ok((out, png))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(w: u32, h: u32, f: impl Fn(u32, u32) -> u8) -> Image {
        let mut rgba = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let v = f(x, y);
                rgba.extend([v, v, v, 255]);
            }
        }
        Image { width: w, height: h, rgba }
    }

    #[test]
    fn psnr_and_ssim_of_equal_and_offset_images() {
        let a = img(32, 32, |x, y| ((x * 7 + y * 3) % 200) as u8);
        assert_eq!(psnr(&a, &a), f64::INFINITY);
        assert!((ssim(&a, &a) - 1.0).abs() < 1e-12);
        // Every channel off by 1/255: MSE (1/255)^2, PSNR 20 log10(255) = 48.13 dB.
        let b = img(32, 32, |x, y| ((x * 7 + y * 3) % 200) as u8 + 1);
        assert!((psnr(&a, &b) - 48.1308).abs() < 1e-3, "{}", psnr(&a, &b));
        assert!(ssim(&a, &b) < 1.0 && ssim(&a, &b) > 0.99);
        let d = difference(&a, &b, 4);
        assert!(d.rgba.chunks_exact(4).all(|p| p == [4, 4, 4, 255]));
    }
}
