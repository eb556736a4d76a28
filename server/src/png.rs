//! The service's PNG encoder: renders (RGBA) and slices (grey), with fast compression and
//! adaptive filtering, since frames are small and asked for often.

use crate::error::AppError;

/// `pixels` (rows top to bottom, 8 bits a channel) as a PNG of `color`.
///
/// # Errors
/// 500 if the buffer is not `width * height` pixels of `color` (a bug, never the request's).
pub fn encode(pixels: &[u8], width: u32, height: u32, color: png::ColorType) -> Result<Vec<u8>, AppError> {
    let mut out = Vec::with_capacity(pixels.len() / 2);
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(color);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Fast);
    encoder.set_filter(png::Filter::Adaptive);
    let mut writer = encoder.write_header().map_err(AppError::internal)?;
    writer.write_image_data(pixels).map_err(AppError::internal)?;
    writer.finish().map_err(AppError::internal)?;
    Ok(out)
}
