//! The PNG picture grid: the reference and each method in the top row, error heat maps against
//! the reference below, each tile labelled (a built-in 3x5 pixel font, so no font files).

use crate::measure::Picture;
use glam::Vec3;
use std::path::Path;
use voxcast_figures::png;

/// Per-pixel RMS error over R, G, B that maps to the top of the heat map's scale.
pub const HEAT_FULL_SCALE: f32 = 0.25;

/// One tile of the grid: a picture and its label.
#[derive(Debug)]
pub struct Tile<'a> {
    pub label: String,
    pub picture: &'a Picture,
}

/// Writes the grid: `top` pictures in the first row; below each column, the heat map of the
/// matching `heat` picture against `reference`, with its own label.
///
/// # Errors
/// If the PNG cannot be written.
///
/// # Panics
/// If `top` and `heat` differ in length.
pub fn grid(path: &Path, top: &[Tile<'_>], heat: &[Tile<'_>], reference: &Picture) -> Result<(), png::Error> {
    let refs: Vec<&Picture> = vec![reference; top.len()];
    grid_per_column(path, top, heat, &refs)
}

/// [`grid`] with a reference per column (columns from different scenes or views).
///
/// # Errors
/// If the PNG cannot be written.
///
/// # Panics
/// If the slices differ in length or are empty.
pub fn grid_per_column(
    path: &Path,
    top: &[Tile<'_>],
    heat: &[Tile<'_>],
    references: &[&Picture],
) -> Result<(), png::Error> {
    assert_eq!(top.len(), heat.len(), "one heat map per column");
    assert_eq!(top.len(), references.len(), "one reference per column");
    let reference = references[0];
    let (w, h) = (reference.width, reference.height);
    let scale = if w >= 192 { 2 } else { 1 };
    let strip = 7 * scale;
    let (cols, gap) = (top.len() as u32, 4);
    let mut out = Canvas::filled(cols * (w + gap) - gap, 2 * (h + strip) + gap, [255, 255, 255]);
    // Labels are cut to the tile's width.
    let fit = |s: &str| s.chars().take((w / (4 * scale)) as usize).collect::<String>();
    for (c, ((t, hm), reference)) in top.iter().zip(heat).zip(references).enumerate() {
        let x0 = c as u32 * (w + gap);
        text(&mut out, x0 + scale, scale, scale, &fit(&t.label));
        blit(&mut out, x0, strip, t.picture, |v| v);
        let y1 = h + strip + gap;
        text(&mut out, x0 + scale, y1 + scale, scale, &fit(&hm.label));
        let diff = Picture {
            width: w,
            height: h,
            rgb: hm
                .picture
                .rgb
                .iter()
                .zip(&reference.rgb)
                .map(|(a, b)| heat_colour(((*a - *b).length_squared() / 3.0).sqrt() / HEAT_FULL_SCALE))
                .collect(),
            covered: Vec::new(),
        };
        blit(&mut out, x0, y1 + strip, &diff, |v| v);
    }
    png::write(path, &out.rgb, out.width, out.height, png::ColorType::Rgb)
}

/// An 8-bit RGB picture being drawn, rows top to bottom.
struct Canvas {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

impl Canvas {
    fn filled(width: u32, height: u32, colour: [u8; 3]) -> Self {
        Self { width, height, rgb: colour.repeat((width * height) as usize) }
    }

    /// # Panics
    /// Outside the picture.
    fn put(&mut self, x: u32, y: u32, colour: [u8; 3]) {
        assert!(x < self.width && y < self.height, "({x}, {y}) outside {}x{}", self.width, self.height);
        let at = 3 * (y * self.width + x) as usize;
        self.rgb[at..at + 3].copy_from_slice(&colour);
    }
}

fn blit(out: &mut Canvas, x0: u32, y0: u32, p: &Picture, map: impl Fn(Vec3) -> Vec3) {
    for y in 0..p.height {
        for x in 0..p.width {
            let c = map(p.rgb[(y * p.width + x) as usize]).clamp(Vec3::ZERO, Vec3::ONE) * 255.0 + 0.5;
            out.put(x0 + x, y0 + y, [c.x as u8, c.y as u8, c.z as u8]);
        }
    }
}

/// Black, purple, orange, pale yellow for `t` in `[0, 1]` (clamped).
#[must_use]
pub fn heat_colour(t: f32) -> Vec3 {
    const STOPS: [Vec3; 4] =
        [Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.45, 0.05, 0.55), Vec3::new(0.95, 0.45, 0.05), Vec3::new(1.0, 1.0, 0.7)];
    let s = t.clamp(0.0, 1.0) * 3.0;
    let i = (s as usize).min(2);
    STOPS[i].lerp(STOPS[i + 1], s - i as f32)
}

/// 3x5 glyphs, one row of 3 bits per entry, most significant bit on the left.
fn glyph(c: char) -> [u8; 5] {
    match c.to_ascii_lowercase() {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        'a' => [2, 5, 7, 5, 5],
        'b' => [6, 5, 6, 5, 6],
        'c' => [3, 4, 4, 4, 3],
        'd' => [6, 5, 5, 5, 6],
        'e' => [7, 4, 6, 4, 7],
        'f' => [7, 4, 6, 4, 4],
        'g' => [3, 4, 5, 5, 3],
        'h' => [5, 5, 7, 5, 5],
        'i' => [7, 2, 2, 2, 7],
        'j' => [1, 1, 1, 5, 2],
        'k' => [5, 5, 6, 5, 5],
        'l' => [4, 4, 4, 4, 7],
        'm' => [5, 7, 7, 5, 5],
        'n' => [6, 5, 5, 5, 5],
        'o' => [2, 5, 5, 5, 2],
        'p' => [6, 5, 6, 4, 4],
        'q' => [2, 5, 5, 6, 3],
        'r' => [6, 5, 6, 5, 5],
        's' => [3, 4, 2, 1, 6],
        't' => [7, 2, 2, 2, 2],
        'u' => [5, 5, 5, 5, 7],
        'v' => [5, 5, 5, 5, 2],
        'w' => [5, 5, 7, 7, 5],
        'x' => [5, 5, 2, 5, 5],
        'y' => [5, 5, 2, 2, 2],
        'z' => [7, 1, 2, 4, 7],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        ':' => [0, 2, 0, 2, 0],
        '=' => [0, 7, 0, 7, 0],
        '/' => [1, 1, 2, 4, 4],
        '(' => [2, 4, 4, 4, 2],
        ')' => [2, 1, 1, 1, 2],
        '^' => [2, 5, 0, 0, 0],
        _ => [0; 5],
    }
}

/// Draws `s` in black at `(x0, y0)`, each font pixel `scale` pixels; clipped to the image.
fn text(out: &mut Canvas, x0: u32, y0: u32, scale: u32, s: &str) {
    for (n, c) in s.chars().enumerate() {
        let g = glyph(c);
        let cx = x0 + n as u32 * 4 * scale;
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits >> (2 - col) & 1 == 0 {
                    continue;
                }
                for dy in 0..scale {
                    for dx in 0..scale {
                        let (x, y) = (cx + col * scale + dx, y0 + row as u32 * scale + dy);
                        if x < out.width && y < out.height {
                            out.put(x, y, [0, 0, 0]);
                        }
                    }
                }
            }
        }
    }
}
