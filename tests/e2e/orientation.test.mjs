// End-to-end test of patient space in the viewer: a NIfTI whose sform stores a synthetic head
// obliquely (rotated, permuted and flipped voxel axes) is dropped on the page and must render
// upright and facing the viewer at the default view, with the orientation labels at the image's
// edges (R and L left and right, S on top), the same as the server's PNG of the same view of the
// same file (uploaded through POST /api/volumes) and the same as the server's PNG of the same
// head stored axis-aligned. Then the view is orbited by a drag and the labels follow (they equal
// the server's X-Orientation-Labels for that view). Set-up: harness.mjs.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { writeFileSync } from 'node:fs';
import path from 'node:path';
import { ARTIFACTS, MAX_MEAN_DIFF, MAX_CHANNEL_DIFF, startViewer, nextFullFrame } from './harness.mjs';

let viewer;
let page;
let base;
let consoleErrors;
/** The oblique head as uploaded to the server (the first test). */
let obliqueId;

before(async () => {
  viewer = await startViewer();
  ({ page, base, consoleErrors } = viewer);
});

after(async () => {
  await viewer?.stop();
});

// --- A synthetic head in LPS millimetres about its centre ----------------------------------

/** Signed distance (mm, approximate) to a head: an ellipsoid, a knot on the crown (superior,
 * +z), an ear on the patient's left (+x) and a nose in front (anterior, -y). */
function headDistance([x, y, z]) {
  const ellipsoid = (Math.hypot(x / 9, y / 10, z / 12) - 1) * 9;
  const sphere = (c, r) => Math.hypot(x - c[0], y - c[1], z - c[2]) - r;
  return Math.min(ellipsoid, sphere([0, 0, 14], 4), sphere([10, 0, 0], 3), sphere([0, -10, 0], 2.5));
}

/** 0 outside, 200 inside, a 2 mm ramp at the surface: every grid that covers the head has the
 * value range [0, 200] exactly, so the transfer function (relative to it) is the same. */
const value = (p) => Math.round(200 * Math.min(1, Math.max(0, 0.5 - headDistance(p) / 2)));

const matMul = (a, b) => a.map((row) => [0, 1, 2].map((j) => row.reduce((s, v, k) => s + v * b[k][j], 0)));
const apply = (m, v) => m.map((row) => row[0] * v[0] + row[1] * v[1] + row[2] * v[2]);

/** Rotation by `deg` about `axis` (Rodrigues), rows. */
function rotation(axis, deg) {
  const n = Math.hypot(...axis);
  const [x, y, z] = axis.map((v) => v / n);
  const t = (deg * Math.PI) / 180;
  const c = Math.cos(t);
  const s = Math.sin(t);
  const C = 1 - c;
  return [
    [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
    [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
    [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
  ];
}

/**
 * A NIfTI-1 file (uint8) of the head sampled on an n^3 grid of 1 mm voxels whose axes point
 * along the columns of `m` (LPS, orthonormal), centred on the head; the sform says so in NIfTI's
 * RAS (x and y negated), sform_code 2, qform_code 0.
 */
function headNifti(m, n = 44) {
  const c = (n - 1) / 2;
  const data = Buffer.alloc(n * n * n);
  let i = 0;
  for (let k = 0; k < n; k++) {
    for (let j = 0; j < n; j++) {
      for (let ii = 0; ii < n; ii++) data[i++] = value(apply(m, [ii - c, j - c, k - c]));
    }
  }
  const h = Buffer.alloc(352);
  h.writeInt32LE(348, 0);
  [3, n, n, n, 1, 1, 1, 1].forEach((d, k) => h.writeInt16LE(d, 40 + 2 * k));
  h.writeInt16LE(2, 70); // uint8
  h.writeInt16LE(8, 72);
  [1, 1, 1, 1, 0, 0, 0, 0].forEach((p, k) => h.writeFloatLE(p, 76 + 4 * k));
  h.writeFloatLE(352, 108);
  h.write('oblique synthetic head', 148, 'latin1');
  h.writeInt16LE(0, 252); // qform_code
  h.writeInt16LE(2, 254); // sform_code: aligned to an anatomical frame
  const origin = apply(m, [-c, -c, -c]);
  const ras = [-1, -1, 1];
  for (let r = 0; r < 3; r++) {
    const row = [m[r][0] * ras[r], m[r][1] * ras[r], m[r][2] * ras[r], origin[r] * ras[r]];
    row.forEach((v, k) => h.writeFloatLE(v, 280 + 16 * r + 4 * k));
  }
  h.write('n+1\0', 344, 'latin1');
  return Buffer.concat([h, data]);
}

// Oblique: 35 degrees about a skew axis after a permutation with flips (i towards inferior, j
// towards the left, k towards anterior: axes ILA).
const PERMUTE = [[0, 1, 0], [0, 0, -1], [-1, 0, 0]];
const OBLIQUE = matMul(rotation([1, 0.5, -0.4], 35), PERMUTE);
const ALIGNED = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];

async function upload(name, bytes) {
  const res = await fetch(`${base}/api/volumes?name=${name}`, { method: 'POST', body: bytes });
  const text = await res.text();
  assert.ok(res.status === 201 || res.status === 200, `upload ${name}: ${res.status} ${text}`);
  return JSON.parse(text);
}

/** The canvas against the server's PNG of volume `id` for the last full frame's parameters. */
function compareCanvasWith(id) {
  return page.evaluate(async (volumeId) => {
    const { serverRender } = await import('./api.js');
    const { parseLabelsHeader } = await import('./orientation.js');
    const f = window.voxcast.lastFull;
    const c = document.getElementById('canvas');
    const mine = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const { bitmap, headers } = await serverRender(volumeId, f.params);
    const o = new OffscreenCanvas(bitmap.width, bitmap.height);
    const g = o.getContext('2d');
    g.drawImage(bitmap, 0, 0);
    const theirs = g.getImageData(0, 0, o.width, o.height).data;
    let sum = 0;
    let max = 0;
    for (let i = 0; i < theirs.length; i++) {
      const d = Math.abs(theirs[i] - mine[i]);
      sum += d;
      max = Math.max(max, d);
    }
    return { mean: sum / theirs.length, max, labels: parseLabelsHeader(headers['x-orientation-labels']), size: [o.width, o.height] };
  }, id);
}

/** Two server PNGs of the same view (volume ids `a`, `b`): mean and max channel difference. */
function compareServerRenders(a, b) {
  return page.evaluate(async ([ida, idb]) => {
    const { serverRender } = await import('./api.js');
    const f = window.voxcast.lastFull;
    const pixels = async (id) => {
      const { bitmap } = await serverRender(id, f.params);
      const o = new OffscreenCanvas(bitmap.width, bitmap.height);
      o.getContext('2d').drawImage(bitmap, 0, 0);
      return o.getContext('2d').getImageData(0, 0, o.width, o.height).data;
    };
    const [pa, pb] = [await pixels(ida), await pixels(idb)];
    let sum = 0;
    let max = 0;
    let over16 = 0;
    for (let i = 0; i < pa.length; i += 4) {
      let worst = 0;
      for (let c = 0; c < 4; c++) {
        const d = Math.abs(pa[i + c] - pb[i + c]);
        sum += d;
        worst = Math.max(worst, d);
      }
      max = Math.max(max, worst);
      if (worst > 16) over16++;
    }
    return { mean: sum / pa.length, max, over16: over16 / (pa.length / 4) };
  }, [a, b]);
}

/** Extent of the lit pixels (red > 40) from the canvas centre: up, down, left, right. */
function litExtent() {
  return page.evaluate(() => {
    const c = document.getElementById('canvas');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let [top, bottom, left, right] = [Infinity, -Infinity, Infinity, -Infinity];
    for (let y = 0; y < c.height; y++) {
      for (let x = 0; x < c.width; x++) {
        if (d[4 * (y * c.width + x)] > 40) {
          top = Math.min(top, y);
          bottom = Math.max(bottom, y);
          left = Math.min(left, x);
          right = Math.max(right, x);
        }
      }
    }
    const [cx, cy] = [c.width / 2, c.height / 2];
    return { up: cy - top, down: bottom - cy, left: cx - left, right: right - cx, width: c.width, height: c.height };
  });
}

/** The labels' text and where their centres are, relative to the canvas (0..1). */
function labelPlaces() {
  return page.evaluate(() => {
    const canvas = document.getElementById('canvas').getBoundingClientRect();
    return Object.fromEntries([...document.querySelectorAll('.orientation-label')].map((el) => {
      const r = el.getBoundingClientRect();
      return [el.dataset.edge, {
        text: el.textContent,
        x: (r.left + r.width / 2 - canvas.left) / canvas.width,
        y: (r.top + r.height / 2 - canvas.top) / canvas.height,
      }];
    }));
  });
}

test('a dropped NIfTI with an oblique sform renders upright, facing the viewer, with the right labels', async () => {
  await page.goto(`${base}/`);
  let frame = await nextFullFrame(page, 0);
  const oblique = headNifti(OBLIQUE);
  const aligned = headNifti(ALIGNED);
  writeFileSync(path.join(ARTIFACTS, 'oblique-head.nii'), oblique);
  const up = await upload('oblique-head.nii', oblique);
  obliqueId = up.id;
  const upAligned = await upload('aligned-head.nii', aligned);
  assert.equal(up.axes, 'ILA', `the server read the sform's axes: ${JSON.stringify(up)}`);
  assert.equal(up.oblique, true);
  assert.equal(upAligned.axes, 'LPS');
  assert.ok(up.notes.some((n) => n.includes('sform')), up.notes.join('; '));

  // Skin preset (opaque surface from a fifth of the range), then drop the file.
  await page.selectOption('#preset', 'ct-skin');
  frame = await nextFullFrame(page, frame.id);
  await page.evaluate(async (b64) => {
    const bin = Uint8Array.from(atob(b64), (ch) => ch.charCodeAt(0));
    const dt = new DataTransfer();
    dt.items.add(new File([bin], 'oblique-head.nii'));
    window.dispatchEvent(new DragEvent('dragover', { dataTransfer: dt, cancelable: true }));
    window.dispatchEvent(new DragEvent('drop', { dataTransfer: dt, cancelable: true }));
  }, oblique.toString('base64'));
  frame = await nextFullFrame(page, frame.id);
  const volume = await page.evaluate(() => window.voxcast.volume);
  assert.equal(volume.axes, 'ILA');
  assert.match(await page.$eval('#volume-info', (el) => el.textContent), /axes ILA \(LPS\)/);
  const params = await page.evaluate(() => window.voxcast.lastFull.params);
  assert.deepEqual([params.azimuth, params.elevation, params.up], [-90, 20, 'z'], 'the default view, up untouched');
  await page.screenshot({ path: path.join(ARTIFACTS, 'orientation-oblique-nifti.png') });

  // Upright and facing: the crown's knot makes the head reach further up than down, the ear on
  // the patient's left reaches further to the viewer's right than the left.
  const e = await litExtent();
  console.log(`lit extent from the centre: ${JSON.stringify(e)}`);
  assert.ok(e.up > e.down + 0.03 * e.height, `the crown is on top: ${JSON.stringify(e)}`);
  assert.ok(e.right > e.left + 0.03 * e.width, `the patient's left ear is on the viewer's right: ${JSON.stringify(e)}`);

  // The labels: text, placement, and the server's for the same view.
  const labels = await page.evaluate(() => window.voxcast.labels);
  assert.deepEqual(labels, { left: 'R', right: 'L', top: 'S', bottom: 'I' });
  const places = await labelPlaces();
  assert.equal(places.left.text, 'R');
  assert.equal(places.right.text, 'L');
  assert.equal(places.top.text, 'S');
  assert.equal(places.bottom.text, 'I');
  assert.ok(places.left.x < 0.1 && Math.abs(places.left.y - 0.5) < 0.1, JSON.stringify(places.left));
  assert.ok(places.right.x > 0.9 && Math.abs(places.right.y - 0.5) < 0.1, JSON.stringify(places.right));
  assert.ok(places.top.y < 0.1 && Math.abs(places.top.x - 0.5) < 0.1, JSON.stringify(places.top));
  assert.ok(places.bottom.y > 0.85 && Math.abs(places.bottom.x - 0.5) < 0.1, JSON.stringify(places.bottom));

  // The canvas equals the server's PNG of the uploaded file (same core, two builds).
  const cmp = await compareCanvasWith(up.id);
  console.log(`canvas vs server PNG (oblique): mean ${cmp.mean.toFixed(4)}, max ${cmp.max}`);
  assert.ok(cmp.mean <= MAX_MEAN_DIFF && cmp.max <= MAX_CHANNEL_DIFF, JSON.stringify(cmp));
  assert.deepEqual(cmp.labels, labels, 'the server labels its PNG the same way');
  // And the oblique file renders what the axis-aligned one does, up to sampling the head (8-bit
  // values) on a rotated grid: mean under half a level, at most 0.5 % of the pixels off by more
  // than 16 levels (silhouette pixels, where a sub-voxel shift of the surface shows).
  const same = await compareServerRenders(up.id, upAligned.id);
  console.log(`server PNG oblique vs axis-aligned: ${JSON.stringify(same)}`);
  assert.ok(same.mean < 0.5 && same.over16 < 0.005, JSON.stringify(same));

  // Orbit by dragging 225 px to the right: azimuth -90 - 90 = -180, the camera on the patient's
  // right, looking left: anterior on the viewer's right.
  const box = await page.$eval('#canvas', (el) => { const r = el.getBoundingClientRect(); return { x: r.left, y: r.top, w: r.width, h: r.height }; });
  await page.mouse.move(box.x + box.w / 2 - 112, box.y + box.h / 2);
  await page.mouse.down();
  for (let k = 1; k <= 9; k++) await page.mouse.move(box.x + box.w / 2 - 112 + 25 * k, box.y + box.h / 2);
  await page.mouse.up();
  frame = await nextFullFrame(page, frame.id, 'true');
  const orbited = await page.evaluate(() => ({ labels: window.voxcast.labels, params: window.voxcast.lastFull.params }));
  assert.ok(Math.abs(orbited.params.azimuth - 180) < 1e-6, `azimuth ${orbited.params.azimuth}`);
  assert.deepEqual(orbited.labels, { left: 'P', right: 'A', top: 'S', bottom: 'I' });
  const cmp2 = await compareCanvasWith(up.id);
  assert.deepEqual(cmp2.labels, orbited.labels, 'server and viewer label the orbited view alike');
  assert.ok(cmp2.mean <= MAX_MEAN_DIFF && cmp2.max <= MAX_CHANNEL_DIFF, JSON.stringify(cmp2));
  await page.screenshot({ path: path.join(ARTIFACTS, 'orientation-orbited.png') });
  assert.deepEqual(consoleErrors, []);
});

test('the clip plane removes the patient direction it names, on the oblique head too, as the server does', async () => {
  let frame = await page.evaluate(() => window.voxcast.lastFull);
  await page.click('#reset');
  frame = await nextFullFrame(page, frame.id);
  const whole = await litExtent();
  const clipNames = await page.$$eval('#clip option', (os) => os.filter((o) => !o.hidden).map((o) => o.value));
  assert.deepEqual(clipNames, ['', 'L', 'R', 'P', 'A', 'S', 'I']);
  await page.selectOption('#clip', 'L');
  frame = await nextFullFrame(page, frame.id);
  // The normal is the patient's left (LPS +x) along the oblique file's voxel axes.
  const { clip, orientation } = await page.evaluate(() => ({
    clip: window.voxcast.lastFull.params.clip,
    orientation: window.voxcast.volume.orientation,
  }));
  const want = [0, 1, 2].map((a) => orientation[3 * a]);
  assert.ok(clip.slice(0, 3).every((c, i) => Math.abs(c - want[i]) < 1e-5) && clip[3] === 0, JSON.stringify({ clip, want }));
  // Facing the patient, the patient's left is the image's right: that half is gone.
  const cut = await litExtent();
  console.log(`lit extent, whole ${JSON.stringify(whole)}, the left removed ${JSON.stringify(cut)}`);
  assert.ok(cut.right < 0.02 * cut.width && whole.right > 0.1 * whole.width, JSON.stringify({ whole, cut }));
  assert.ok(Math.abs(cut.left - whole.left) < 0.02 * cut.width, 'the right side stays');
  const cmp = await compareCanvasWith(obliqueId);
  assert.ok(cmp.mean <= MAX_MEAN_DIFF && cmp.max <= MAX_CHANNEL_DIFF, JSON.stringify(cmp));
  // The crop rows are named by the patient directions at their ends (axes ILA).
  const rows = await page.$$eval('label.crop .crop-name', (els) => els.map((e) => e.textContent.trim()));
  assert.deepEqual(rows, ['crop S–I', 'crop R–L', 'crop P–A']);
  await page.selectOption('#clip', '');
  await nextFullFrame(page, frame.id);
});
