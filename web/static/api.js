// The voxcast server's HTTP API, as the viewer uses it. Every call degrades to "no server" when
// the page is served by something else (a static file server): the viewer then runs on the
// embedded phantom and dropped files alone.

import { requestBody } from './request.js';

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

/**
 * The server's PNG of the page state `params` (the request the workers render), as an
 * ImageBitmap, and the stats headers it sent.
 */
export async function serverRender(volumeId, params) {
  const res = await fetch('api/render', {
    method: 'POST',
    // X-Voxcast-Volume: a load balancer routes by it (scripts/cluster-lib.sh), as GETs by ?volume=.
    headers: { 'content-type': 'application/json', accept: 'image/png', 'x-voxcast-volume': volumeId },
    body: JSON.stringify(requestBody(params, volumeId)),
  });
  if (!res.ok) throw new Error(`POST /api/render: ${res.status} ${await errorText(res)}`);
  const headers = Object.fromEntries([...res.headers].filter(([k]) => k.startsWith('x-')));
  return { bitmap: await createImageBitmap(await res.blob(), { colorSpaceConversion: 'none', premultiplyAlpha: 'none' }), headers };
}

/** The DICOMweb archives the server may search (`--dicomweb`), or [] (none, or no server). */
export async function dicomwebServers() {
  try {
    const res = await fetch('api/dicomweb', { headers: { accept: 'application/json' } });
    if (!res.ok) return [];
    return (await res.json()).servers ?? [];
  } catch {
    return [];
  }
}

async function dicomwebJson(res, what) {
  if (!res.ok) throw new Error(`${what}: ${res.status} ${await errorText(res)}`);
  return res.json();
}

/** Studies of archive `server` matching `query` ({PatientName, PatientID, StudyDate, ...}). */
export async function searchStudies(server, query) {
  const q = new URLSearchParams(Object.entries(query).filter(([, v]) => v));
  const res = await fetch(`api/dicomweb/${encodeURIComponent(server)}/studies?${q}`);
  return (await dicomwebJson(res, 'the study search')).studies;
}

/** The series of study `study` in archive `server`. */
export async function studySeries(server, study) {
  const res = await fetch(`api/dicomweb/${encodeURIComponent(server)}/studies/${encodeURIComponent(study)}/series`);
  return (await dicomwebJson(res, 'the series search')).series;
}

/** Retrieves a series into the server (kept like an upload); the server's Volume. */
export async function retrieveSeries(server, study, series) {
  const res = await fetch(
    `api/dicomweb/${encodeURIComponent(server)}/studies/${encodeURIComponent(study)}/series/${encodeURIComponent(series)}`,
    { method: 'POST' },
  );
  return dicomwebJson(res, 'the retrieval');
}
