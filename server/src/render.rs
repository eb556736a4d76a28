//! One render, synchronously: validated parameters in, PNG bytes and the core's counters out.
//! The server calls this on a blocking thread; the `render` command calls it directly.

use crate::entry::VolumeEntry;
use crate::error::AppError;
use crate::hash::{Hasher128, hex};
use voxcast_core::{Frame, Image, Interrupt, RenderError, system_clock};
use voxcast_request::{FrameError, FrameOptions, RenderRequest, RgboCache, Scene};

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

/// Renders `params` (transfer function resolved) of `entry`: the frame set up as the viewer's
/// workers set theirs up ([`voxcast_request::render_frame`]). Levoy's RGBO volume comes from
/// `cache` when given (built and stored on a miss); the stats say whether T1 was paid here.
/// `interrupt` is asked before every tile (the service's fair scheduler and cancellation); a
/// stopped frame is a 503 `cancelled`.
/// With `passes > 1` the frame is the mean of that many refinement passes
/// (`voxcast_core::passes`), each asking `interrupt` as a frame does.
pub fn render_frame(
    entry: &VolumeEntry,
    params: &RenderRequest,
    cache: Option<&RgboCache>,
    interrupt: Option<Interrupt<'_>>,
) -> Result<Frame, AppError> {
    let scene = Scene { volume: &entry.volume, classified: &entry.classified, rgbo: cache.map(|c| (c, entry.hash)) };
    let pass = |pass| {
        voxcast_request::render_frame(
            &scene,
            params,
            &FrameOptions { pass, ..FrameOptions::default() },
            None,
            interrupt,
            system_clock,
        )
        .map_err(AppError::from)
    };
    if params.passes <= 1 {
        return pass(0);
    }
    let s = &params.settings;
    voxcast_core::passes::accumulate(params.passes, s.width, s.height, pass)
}

impl From<RenderError> for AppError {
    fn from(e: RenderError) -> Self {
        render_error(e)
    }
}

impl From<FrameError> for AppError {
    fn from(e: FrameError) -> Self {
        match e {
            FrameError::Invalid(r) => r.into(),
            FrameError::Cancelled => AppError::unavailable("cancelled", "the render was cancelled", 1),
            FrameError::Failed(why) => AppError::internal(why),
        }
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

/// The frame as an RGBA PNG.
///
/// # Errors
/// 500 if the image's buffer does not match its size.
pub fn encode_png(image: &Image) -> Result<Vec<u8>, AppError> {
    crate::png::encode(&image.rgba, image.width, image.height, png::ColorType::Rgba)
}

/// The core's validation errors as 400s with this API's field names.
pub fn render_error(e: RenderError) -> AppError {
    FrameError::from(e).into()
}
