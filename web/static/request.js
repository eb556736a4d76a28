// The render request of a view, in the server's names (docs/api.md): one body for
// `POST /api/render` and for the page's own wasm instances, so the canvas and the server's PNG
// of a view come from the same request (parsed and checked by `voxcast_request` in both).
//
// The page's state (`params` in main.js) uses the request's names; it differs from a request
// body only where a control needs another shape: `light` is the select's `headlight` or `fixed`,
// `window` is `[level, width]` or null, `iso` and `budget_db` are kept while they do not apply,
// and `pass`, `step_factor` and `shade_as` are how the viewer renders a frame (`viewFrame`).

/** The world direction (towards the light) of the viewer's `fixed` light. */
export const FIXED_LIGHT = [0.5, -0.6, 0.8];

/** The request body of the page state `p` (of volume `volumeId` when given). */
export function requestBody(p, volumeId) {
  const body = {
    volume: volumeId,
    width: p.width,
    height: p.height,
    azimuth: p.azimuth,
    elevation: p.elevation,
    up: p.up,
    zoom: p.zoom,
    target: p.target,
    projection: p.projection,
    fov: p.fov,
    pipeline: p.pipeline,
    step: p.step,
    threshold: p.threshold,
    early_termination: p.early_termination,
    shading: p.shading ? 'on' : 'off',
    ambient: p.ambient,
    diffuse: p.diffuse,
    specular: p.specular,
    shininess: p.shininess,
    surface_gradient: p.surface_gradient,
    light: p.light === 'fixed' ? FIXED_LIGHT : p.light,
    rgbo: p.rgbo,
    background: p.background,
    reconstruction: p.reconstruction,
    jitter: p.jitter ? 'on' : 'off',
    empty_space: p.empty_space ? 'on' : 'off',
    simd: p.simd ? 'on' : 'off',
    transfer_function: p.transfer_function,
  };
  // View tools (modes.js): sent only where they apply, as the request wants them.
  if (p.mode && p.mode !== 'composite') body.mode = p.mode;
  if (p.mode === 'isosurface') body.iso = p.iso;
  if (['mip', 'minip', 'average'].includes(p.mode) && Array.isArray(p.window)) [body.level, body.window] = p.window;
  if (p.crop && p.crop.join() !== '0,1,0,1,0,1') body.crop = p.crop;
  if (p.clip) body.clip = p.clip;
  if (p.passes > 1) body.passes = p.passes;
  if (p.quality === 'auto') {
    // The core chooses these, and the request refuses them with auto.
    for (const k of ['pipeline', 'step', 'reconstruction']) delete body[k];
    body.quality = 'auto';
    body.budget_db = p.budget_db;
  }
  return body;
}

/**
 * What the page's wasm instances render (`voxcast_web::params::ViewFrame`): the request of `p`
 * and how this frame of it is rendered (`voxcast_request::FrameOptions`).
 */
export function viewFrame(p) {
  return { request: requestBody(p), pass: p.pass ?? 0, step_factor: p.step_factor ?? 1, shade_as: p.shade_as ?? null };
}
