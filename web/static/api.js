// The voxcast server's HTTP API, as the viewer uses it. Every call degrades to "no server" when
// the page is served by something else (a static file server): the viewer then runs on the
// embedded phantom and dropped files alone.

/** The server's volumes, or [] when there is no voxcast server behind the page. */
export async function listVolumes() {
  try {
    const res = await fetch('api/volumes', { headers: { accept: 'application/json' } });
    if (!res.ok) return [];
    const body = await res.json();
    return Array.isArray(body) ? body : (body.volumes ?? []);
  } catch {
    return [];
  }
}

async function errorText(res) {
  const text = await res.text();
  try {
    const j = JSON.parse(text);
    return j.error?.message ?? j.message ?? j.error ?? text;
  } catch {
    return text || res.statusText;
  }
}

/** The voxels of server volume `id`, in the server's binary form (decoded by `decodeVolume`). */
export async function fetchVolumeData(id) {
  const res = await fetch(`api/volumes/${encodeURIComponent(id)}/data`);
  if (!res.ok) throw new Error(`GET /api/volumes/${id}/data: ${res.status} ${await errorText(res)}`);
  return new Uint8Array(await res.arrayBuffer());
}

/** The world direction of the viewer's `fixed` light (`FIXED_LIGHT` in web/src/params.rs). */
export const FIXED_LIGHT = [0.5, -0.6, 0.8];

/**
 * The body of `POST /api/render` for the viewer's parameters: the server's names (docs/api.md).
 */
export function renderBody(volumeId, p) {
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
    threshold: p.skip_threshold,
    early_termination: p.early_termination,
    shading: p.shading ? 'on' : 'off',
    ambient: p.ambient,
    diffuse: p.diffuse,
    specular: p.specular,
    shininess: p.shininess,
    surface_gradient: p.surface_gradient,
    light: p.light === 'fixed' ? FIXED_LIGHT : 'headlight',
    rgbo: p.rgbo_precision,
    background: p.background,
    reconstruction: p.reconstruction,
    jitter: p.jitter ? 'on' : 'off',
    empty_space: p.empty_space_skipping ? 'on' : 'off',
    simd: p.simd ? 'on' : 'off',
    transfer_function: p.tf,
  };
  // View tools (modes.js): sent only where they apply, as the server wants them.
  if (p.mode && p.mode !== 'composite') body.mode = p.mode;
  if (p.mode === 'isosurface') body.iso = p.iso;
  if (['mip', 'minip', 'average'].includes(p.mode) && p.window) [body.level, body.window] = p.window;
  if (p.crop && p.crop.join() !== '0,1,0,1,0,1') body.crop = p.crop;
  if (p.clip) body.clip = p.clip;
  if (p.passes > 1) body.passes = p.passes;
  if (p.quality === 'auto') {
    // The server chooses these itself, from the same core and volume, and refuses them with auto.
    for (const k of ['pipeline', 'step', 'reconstruction']) delete body[k];
    body.quality = 'auto';
    body.budget_db = p.budget_db;
  }
  return body;
}

/** The server's PNG of the same frame, as an ImageBitmap, and the stats headers it sent. */
export async function serverRender(volumeId, params) {
  const res = await fetch('api/render', {
    method: 'POST',
    // X-Voxcast-Volume: a load balancer routes by it (scripts/cluster-lib.sh), as GETs by ?volume=.
    headers: { 'content-type': 'application/json', accept: 'image/png', 'x-voxcast-volume': volumeId },
    body: JSON.stringify(renderBody(volumeId, params)),
  });
  if (!res.ok) throw new Error(`POST /api/render: ${res.status} ${await errorText(res)}`);
  const headers = Object.fromEntries([...res.headers].filter(([k]) => k.startsWith('x-')));
  return { bitmap: await createImageBitmap(await res.blob(), { colorSpaceConversion: 'none', premultiplyAlpha: 'none' }), headers };
}
