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

/** The server's PNG of the same frame, as an ImageBitmap, and the stats headers it sent. */
export async function serverRender(volumeId, params) {
  const body = {
    volume: volumeId,
    width: params.width,
    height: params.height,
    azimuth: params.azimuth,
    elevation: params.elevation,
    zoom: params.zoom,
    projection: params.projection,
    fov: params.fov,
    pipeline: params.pipeline,
    step: params.step,
    early_termination: params.early_termination,
    skip_threshold: params.skip_threshold,
    shading: params.shading,
    ambient: params.ambient,
    diffuse: params.diffuse,
    specular: params.specular,
    shininess: params.shininess,
    surface_gradient: params.surface_gradient,
    light: params.light,
    rgbo_precision: params.rgbo_precision,
    background: params.background,
    transfer_function: params.tf,
  };
  const res = await fetch('api/render', {
    method: 'POST',
    headers: { 'content-type': 'application/json', accept: 'image/png' },
    body: JSON.stringify(body),
  });
  if (!res.ok) throw new Error(`POST /api/render: ${res.status} ${await errorText(res)}`);
  const headers = Object.fromEntries([...res.headers].filter(([k]) => k.startsWith('x-')));
  return { bitmap: await createImageBitmap(await res.blob()), headers };
}
