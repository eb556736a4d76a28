//! PNG files for the documents and the tests: 8-bit pictures written with the png crate's default
//! compression, and any PNG read back as 8-bit RGBA. (The service's own encoder, tuned for
//! speed, is `server/src/png.rs`.)

use std::path::Path;

pub use png::ColorType;

/// Errors of [`write`], [`read_rgba`] and [`decode_rgba`], naming the file where there is one.
#[derive(Debug)]
pub struct Error(pub String);

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

/// `pixels` (rows top to bottom, `color`'s channels a pixel, 8 bits each) as a PNG.
///
/// # Errors
/// If the length is not `width * height` pixels.
pub fn encode(pixels: &[u8], width: u32, height: u32, color: ColorType) -> Result<Vec<u8>, Error> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(color);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| Error(format!("png: {e}")))?;
    writer.write_image_data(pixels).map_err(|e| Error(format!("png: {e}")))?;
    writer.finish().map_err(|e| Error(format!("png: {e}")))?;
    Ok(out)
}

/// [`encode`] into the file at `path`.
///
/// # Errors
/// As [`encode`], or if the file cannot be written.
pub fn write(path: &Path, pixels: &[u8], width: u32, height: u32, color: ColorType) -> Result<(), Error> {
    let png = encode(pixels, width, height, color)?;
    std::fs::write(path, png).map_err(|e| Error(format!("{}: {e}", path.display())))
}

/// A PNG's width, height and pixels as 8-bit RGBA (grey, palette, 16-bit and alpha-less images
/// converted; an opaque alpha added where the file has none).
///
/// # Errors
/// If the bytes are not a PNG the png crate reads.
pub fn decode_rgba(bytes: &[u8]) -> Result<(u32, u32, Vec<u8>), Error> {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().map_err(|e| Error(format!("png: {e}")))?;
    let size = reader.output_buffer_size().ok_or_else(|| Error("png: image too large".into()))?;
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf).map_err(|e| Error(format!("png: {e}")))?;
    buf.truncate(info.buffer_size());
    let rgba = match info.color_type {
        ColorType::Rgba => buf,
        ColorType::Rgb => buf.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect(),
        ColorType::GrayscaleAlpha => buf.chunks_exact(2).flat_map(|p| [p[0], p[0], p[0], p[1]]).collect(),
        ColorType::Grayscale => buf.iter().flat_map(|&v| [v, v, v, 255]).collect(),
        ColorType::Indexed => return Err(Error("png: palette left unexpanded".into())),
    };
    Ok((info.width, info.height, rgba))
}

/// [`decode_rgba`] of the file at `path`.
///
/// # Errors
/// If the file cannot be read or is not a PNG.
pub fn read_rgba(path: &Path) -> Result<(u32, u32, Vec<u8>), Error> {
    let bytes = std::fs::read(path).map_err(|e| Error(format!("{}: {e}", path.display())))?;
    decode_rgba(&bytes).map_err(|e| Error(format!("{}: {}", path.display(), e.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_colour_type_reads_back_as_rgba() {
        let rgb = [10, 20, 30, 40, 50, 60];
        let (w, h, px) = decode_rgba(&encode(&rgb, 2, 1, ColorType::Rgb).unwrap()).unwrap();
        assert_eq!((w, h, px), (2, 1, vec![10, 20, 30, 255, 40, 50, 60, 255]));
        let grey = [7, 200];
        let (_, _, px) = decode_rgba(&encode(&grey, 1, 2, ColorType::Grayscale).unwrap()).unwrap();
        assert_eq!(px, vec![7, 7, 7, 255, 200, 200, 200, 255]);
        let rgba = [1, 2, 3, 4];
        assert_eq!(decode_rgba(&encode(&rgba, 1, 1, ColorType::Rgba).unwrap()).unwrap().2, rgba);
    }

    #[test]
    fn a_wrong_length_or_a_non_png_is_an_error() {
        assert!(encode(&[0; 5], 2, 1, ColorType::Rgb).is_err());
        assert!(decode_rgba(b"not a png").unwrap_err().0.starts_with("png: "));
    }
}
