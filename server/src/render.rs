//! One render, synchronously: validated parameters in, PNG bytes and the core's counters out.
//! The server calls this on a blocking thread; the `render` command calls it directly.

use crate::entry::VolumeEntry;
use crate::error::AppError;
use crate::hash::{Hasher128, hex};
use voxcast_core::{Frame, Image, Interrupt, Pipeline, Prepared, RenderError, system_clock};
use voxcast_request::RenderRequest;
use voxcast_request::RgboCache;

/// A rendered frame as PNG.
#[derive(Debug)]
pub struct Rendered {
    pub png: Vec<u8>,
    pub frame: Frame,
}

/// The ETag of a render: the renderer's version, the volume's content hash and the canonical
/// parameters. Quoted, as HTTP wants it.
#[must_use]
pub fn etag(entry: &VolumeEntry, params: &RenderRequest) -> String {
    let mut h = Hasher128::default();
    h.write(concat!("voxcast-render/", env!("CARGO_PKG_VERSION"), "\n").as_bytes());
    h.write(&entry.hash.to_le_bytes());
    h.write(params.canonical().as_bytes());
    format!("\"r-{}\"", hex(h.finish()))
}

/// Renders `params` (transfer function resolved) of `entry`. Levoy's RGBO volume comes from
/// `cache` when given (built and stored on a miss); the stats say whether T1 was paid here.
/// `interrupt` is asked before every tile (the service's fair scheduler and cancellation); a
/// stopped frame is [`RenderError::Cancelled`].
/// With `passes > 1` the frame is the mean of that many refinement passes
/// (`voxcast_core::passes`), each asking `interrupt` as a frame does.
pub fn render_frame(
    entry: &VolumeEntry,
    params: &RenderRequest,
    cache: Option<&RgboCache>,
    interrupt: Option<Interrupt<'_>>,
) -> Result<Frame, AppError> {
    if params.passes <= 1 {
        return render_pass(entry, params, &params.settings, cache, interrupt);
    }
    let s = &params.settings;
    voxcast_core::passes::accumulate(params.passes, s.width, s.height, |pass| {
        render_pass(entry, params, &voxcast_core::RenderSettings { pass, ..*s }, cache, interrupt)
    })
}

impl From<RenderError> for AppError {
    fn from(e: RenderError) -> Self {
        render_error(e)
    }
}

fn render_pass(
    entry: &VolumeEntry,
    params: &RenderRequest,
    settings: &voxcast_core::RenderSettings,
    cache: Option<&RgboCache>,
    interrupt: Option<Interrupt<'_>>,
) -> Result<Frame, AppError> {
    let tf = params.transfer_function().ok_or_else(|| AppError::internal("transfer function not resolved"))?;
    let mut prepared = Prepared::new(&entry.volume, tf, &params.camera, settings).map_err(render_error)?;
    if let Some(i) = interrupt {
        prepared = prepared.with_interrupt(i);
        // Stopped or cancelled before the first tile (the check also waits for a fair turn).
        let go = i.0.go_on();
        i.0.band_done();
        if !go {
            return Err(render_error(RenderError::Cancelled));
        }
    }
    // After the fair turn: the classification is the frame's first work.
    prepared = entry.classified.apply(prepared);
    match (settings.pipeline, cache) {
        (Pipeline::Levoy, Some(cache)) if settings.mode == voxcast_core::RenderMode::Composite => {
            let key = prepared.rgbo_key();
            let (rgbo, built) = cache.get_or_build(entry.hash, &key, || prepared.build_rgbo(system_clock));
            let mut frame = prepared.render(Some(&rgbo), system_clock).map_err(render_error)?;
            if built {
                let s = &mut frame.stats;
                s.rgbo_built = true;
                s.rgbo_build_seconds = rgbo.build_seconds;
                s.voxels_classified = rgbo.voxels_classified;
                s.voxels_shaded = rgbo.voxels_shaded;
            }
            Ok(frame)
        }
        _ => prepared.render(None, system_clock).map_err(render_error),
    }
}

/// [`render_frame`] and PNG encoding.
pub fn render_png(
    entry: &VolumeEntry,
    params: &RenderRequest,
    cache: Option<&RgboCache>,
    interrupt: Option<Interrupt<'_>>,
) -> Result<Rendered, AppError> {
    let frame = render_frame(entry, params, cache, interrupt)?;
    let png = encode_png(&frame.image)?;
    Ok(Rendered { png, frame })
}

/// RGBA8 PNG, fast compression (renders are small and requested often).
pub fn encode_png(image: &Image) -> Result<Vec<u8>, AppError> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let mut out = Vec::with_capacity(image.rgba.len() / 2);
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(&image.rgba, image.width, image.height, image::ExtendedColorType::Rgba8)
        .map_err(AppError::internal)?;
    Ok(out)
}

/// The core's validation errors as 400s with this API's field names.
pub fn render_error(e: RenderError) -> AppError {
    match voxcast_request::RequestError::from_render(&e) {
        Some(r) => r.into(),
        None if e == RenderError::Cancelled => AppError::unavailable("cancelled", "the render was cancelled", 1),
        None => AppError::internal(e),
    }
}
