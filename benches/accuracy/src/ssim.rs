//! SSIM (Wang, Bovik, Sheikh and Simoncelli, "Image quality assessment: from error visibility to
//! structural similarity", IEEE TIP 2004): an 11x11 Gaussian window with sigma 1.5, `C1 = (0.01
//! L)^2`, `C2 = (0.03 L)^2` with `L = 1` (channels in `[0, 1]`), population (not sample)
//! moments, per R, G, B channel and averaged.
//!
//! The mean is taken over the pixels whose window lies inside the image (5 pixels in from each
//! edge), as scikit-image's `structural_similarity(..., gaussian_weights=True, sigma=1.5,
//! use_sample_covariance=False, data_range=1, channel_axis=-1)` does: its result does not depend
//! on how the filter pads the border, and neither does this one. Written here because no SSIM
//! crate could be vetted (the registry mirror of this workspace answers no searches); the tests
//! check it against scikit-image's numbers.

use crate::measure::Picture;

/// Window radius: scikit-image's Gaussian filter truncates at 3.5 sigma, `int(3.5 * 1.5 + 0.5)`.
const RADIUS: usize = 5;
const SIGMA: f64 = 1.5;
const C1: f64 = 0.01 * 0.01;
const C2: f64 = 0.03 * 0.03;

/// The normalised 1D Gaussian weights of the window.
fn weights() -> [f64; 2 * RADIUS + 1] {
    let mut w: [f64; 2 * RADIUS + 1] =
        std::array::from_fn(|i| (-((i as f64 - RADIUS as f64).powi(2)) / (2.0 * SIGMA * SIGMA)).exp());
    let sum: f64 = w.iter().sum();
    for v in &mut w {
        *v /= sum;
    }
    w
}

/// Mean SSIM of two single-channel images of `width x height` (row-major, values in `[0, 1]`).
///
/// # Panics
/// If the sizes differ or a side is shorter than the 11-pixel window.
#[must_use]
pub fn ssim_channel(a: &[f64], b: &[f64], width: usize, height: usize) -> f64 {
    ssim_channel_masked(a, b, width, height, None)
}

/// [`ssim_channel`] averaged over the inner pixels where `mask` is true (all when `None`); 1
/// when no inner pixel is masked.
///
/// # Panics
/// As [`ssim_channel`], or if the mask has the wrong size.
#[must_use]
pub fn ssim_channel_masked(a: &[f64], b: &[f64], width: usize, height: usize, mask: Option<&[bool]>) -> f64 {
    assert_eq!(a.len(), width * height, "image a has the wrong size");
    assert_eq!(b.len(), width * height, "image b has the wrong size");
    assert!(width > 2 * RADIUS && height > 2 * RADIUS, "images smaller than the SSIM window");
    if let Some(m) = mask {
        assert_eq!(m.len(), width * height, "mask has the wrong size");
    }
    let w = weights();
    // Filter the five moments along x (rows), then along y at the inner pixels.
    let moments = |f: &dyn Fn(usize) -> f64| -> Vec<f64> {
        let mut rows = vec![0.0; width * height];
        for y in 0..height {
            for x in RADIUS..width - RADIUS {
                rows[y * width + x] = (0..=2 * RADIUS).map(|d| w[d] * f(y * width + x + d - RADIUS)).sum();
            }
        }
        let mut out = vec![0.0; width * height];
        for y in RADIUS..height - RADIUS {
            for x in RADIUS..width - RADIUS {
                out[y * width + x] = (0..=2 * RADIUS).map(|d| w[d] * rows[(y + d - RADIUS) * width + x]).sum();
            }
        }
        out
    };
    let mu_a = moments(&|i| a[i]);
    let mu_b = moments(&|i| b[i]);
    let aa = moments(&|i| a[i] * a[i]);
    let bb = moments(&|i| b[i] * b[i]);
    let ab = moments(&|i| a[i] * b[i]);
    let (mut sum, mut n) = (0.0, 0usize);
    for y in RADIUS..height - RADIUS {
        for x in RADIUS..width - RADIUS {
            let i = y * width + x;
            if mask.is_some_and(|m| !m[i]) {
                continue;
            }
            let (ma, mb) = (mu_a[i], mu_b[i]);
            let (va, vb, cov) = (aa[i] - ma * ma, bb[i] - mb * mb, ab[i] - ma * mb);
            sum += ((2.0 * ma * mb + C1) * (2.0 * cov + C2)) / ((ma * ma + mb * mb + C1) * (va + vb + C2));
            n += 1;
        }
    }
    if n == 0 { 1.0 } else { sum / n as f64 }
}

/// Mean SSIM over R, G, B of two pictures.
///
/// # Panics
/// If the sizes differ or a side is shorter than 11 pixels.
#[must_use]
pub fn ssim(a: &Picture, b: &Picture) -> f64 {
    ssim_masked(a, b, None)
}

/// [`ssim`] averaged over the pixels of `mask` only (the foreground).
///
/// # Panics
/// As [`ssim`].
#[must_use]
pub fn ssim_masked(a: &Picture, b: &Picture, mask: Option<&[bool]>) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height), "picture sizes differ");
    let (w, h) = (a.width as usize, a.height as usize);
    let channel = |p: &Picture, c: usize| p.rgb.iter().map(|v| f64::from(v[c])).collect::<Vec<_>>();
    (0..3).map(|c| ssim_channel_masked(&channel(a, c), &channel(b, c), w, h, mask)).sum::<f64>() / 3.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test images, computed identically here and in the Python that produced the reference
    /// numbers below.
    fn pattern(width: usize, height: usize, phase: f64) -> Vec<f64> {
        (0..width * height)
            .map(|i| {
                let (x, y) = ((i % width) as f64, (i / width) as f64);
                0.5 + 0.4 * (0.31 * x + phase).sin() * (0.17 * y).cos()
            })
            .collect()
    }

    #[test]
    fn identical_images_give_one() {
        let a = pattern(40, 30, 0.0);
        assert!((ssim_channel(&a, &a, 40, 30) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_constant_offset_on_flat_images_matches_the_closed_form() {
        // Flat images: every variance and covariance is 0, so SSIM = (2 a b + C1) / (a^2 + b^2 + C1).
        let (a, b) = (vec![0.3; 20 * 20], vec![0.5; 20 * 20]);
        let expected = (2.0 * 0.3 * 0.5 + C1) / (0.3 * 0.3 + 0.5 * 0.5 + C1);
        assert!((ssim_channel(&a, &b, 20, 20) - expected).abs() < 1e-12);
    }

    #[test]
    fn matches_scikit_image() {
        // Reference values from scikit-image 0.26.0 (Python 3.11, numpy float64):
        //   x, y = np.meshgrid(np.arange(W), np.arange(H))
        //   img = lambda ph: 0.5 + 0.4 * np.sin(0.31 * x + ph) * np.cos(0.17 * y)
        //   structural_similarity(img(0), img(ph), gaussian_weights=True, sigma=1.5,
        //                         use_sample_covariance=False, data_range=1)
        //   structural_similarity(img(0), np.clip(img(0) + 0.1, 0, 1), ...same...)
        let (w, h) = (40, 30);
        let a = pattern(w, h, 0.0);
        for (phase, expected) in SKIMAGE_PHASE {
            let got = ssim_channel(&a, &pattern(w, h, phase), w, h);
            assert!((got - expected).abs() < 1e-9, "phase {phase}: {got} against scikit-image's {expected}");
        }
        let offset: Vec<f64> = a.iter().map(|v| (v + 0.1).clamp(0.0, 1.0)).collect();
        let got = ssim_channel(&a, &offset, w, h);
        assert!((got - SKIMAGE_OFFSET).abs() < 1e-9, "offset: {got} against scikit-image's {SKIMAGE_OFFSET}");
    }

    const SKIMAGE_PHASE: [(f64, f64); 2] = [(0.5, 0.831_856_917_041_225_7), (2.0, -0.284_255_566_003_389_36)];
    const SKIMAGE_OFFSET: f64 = 0.975_338_294_236_236;
}
