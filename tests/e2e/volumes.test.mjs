// End-to-end test of volume choice: every volume the viewer has had (server-listed or dropped)
// can be chosen again, and the menu, the info line and the image agree; each volume opens with
// its own default preset (a CT in HU with a HU preset, a label map with the label colours), and
// the pin keeps a transfer function across volumes. Set-up: harness.mjs.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { writeFileSync, mkdirSync } from 'node:fs';
import path from 'node:path';
import { ctHuNrrd } from './ct-data.mjs';
import { ARTIFACTS, MAX_MEAN_DIFF, MAX_CHANNEL_DIFF, startViewer, nextFullFrame, compareWithServer, litPixels } from './harness.mjs';

/** A 40x36x32 uint16 NRRD: a ball (4000) in a box (500), two values: a label map. */
function ballNrrd() {
  const [nx, ny, nz] = [40, 36, 32];
  const header = `NRRD0004\ntype: uint16\ndimension: 3\nsizes: ${nx} ${ny} ${nz}\nspacings: 1 1 1.25\nencoding: raw\nendian: little\ncontent: e2e ball\n\n`;
  const data = Buffer.alloc(nx * ny * nz * 2);
  let i = 0;
  for (let z = 0; z < nz; z++) for (let y = 0; y < ny; y++) for (let x = 0; x < nx; x++) {
    data.writeUInt16LE(Math.hypot(x - nx / 2, y - ny / 2, (z - nz / 2) * 1.25) < 12 ? 4000 : 500, 2 * i++);
  }
  return Buffer.concat([Buffer.from(header, 'latin1'), data]);
}

let viewer;
let page;
let ctId;
let ctTf;

before(async () => {
  mkdirSync(ARTIFACTS, { recursive: true });
  const ctPath = path.join(ARTIFACTS, 'volumes-ct-hu.nrrd');
  writeFileSync(ctPath, ctHuNrrd());
  viewer = await startViewer({ serverArgs: ['--volume', ctPath] });
  ({ page } = viewer);
  await page.goto(`${viewer.base}/`);
  await nextFullFrame(page, 0);
  ctId = await page.evaluate(() => window.voxcast.serverVolumes.find((v) => v.modality === 'ct').id);
});

after(async () => {
  await viewer?.stop();
});

const state = () => page.evaluate(() => ({
  menu: document.getElementById('volume').value,
  info: document.getElementById('volume-info').textContent,
  dims: window.voxcast.volume.dims,
  preset: document.getElementById('preset').value,
  tf: window.voxcast.editor.value(),
  defaults: window.voxcast.defaults,
  zoom: window.voxcast.params.zoom,
  lastFull: window.voxcast.lastFull.id,
  pipeline: [window.voxcast.params.pipeline, document.getElementById('pipeline').value, window.voxcast.lastFull.params.pipeline],
}));

async function choose(key) {
  const id = await page.evaluate(() => window.voxcast.lastFull.id);
  await page.selectOption('#volume', key);
  await nextFullFrame(page, id);
  await page.waitForFunction((k) => document.getElementById('volume').value === k && window.voxcast.lastFull, key);
  return state();
}

/** The canvas's pixels, kept in the page under `name`; returns how many channels differ from `other`. */
function keep(name, other) {
  return page.evaluate(([n, o]) => {
    const c = document.getElementById('canvas');
    const px = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    window[`__${n}`] = px;
    const ref = o && window[`__${o}`];
    if (!ref) return null;
    let d = 0;
    for (let i = 0; i < px.length; i++) if (px[i] !== ref[i]) d++;
    return d;
  }, [name, other]);
}

test('the CT in HU opens with its HU preset, zoom and window, as the server lists them, and matches the server PNG', async () => {
  const s = await choose(`server:${ctId}`);
  const listed = await page.evaluate((id) => window.voxcast.serverVolumes.find((v) => v.id === id), ctId);
  assert.equal(listed.default_preset, 'ct-hu-skin-bone');
  assert.equal(listed.defaults.hounsfield, true);
  assert.equal(s.preset, 'ct-hu-skin-bone', 'the viewer applies the listed default preset');
  assert.equal(s.defaults.hounsfield, true);
  assert.equal(s.zoom, listed.defaults.zoom);
  assert.deepEqual(s.dims, [48, 44, 36]);
  assert.match(s.info, /48×44×36/);
  assert.match(s.info, /HU/);
  const placed = s.defaults.presets.find((p) => p.name === 'ct-hu-skin-bone').tf;
  assert.deepEqual(s.tf, placed);
  ctTf = s.tf;
  assert.ok(s.defaults.presets.some((p) => p.name === 'ct-hu-lung'), 'HU presets are offered');
  const cmp = await compareWithServer(page);
  console.log(`CT (HU) canvas vs server PNG: mean ${cmp.mean.toFixed(5)}, max ${cmp.max}`);
  assert.ok(cmp.mean < MAX_MEAN_DIFF && cmp.max <= MAX_CHANNEL_DIFF, JSON.stringify(cmp));
  assert.ok((await litPixels(page)) > 500);
  await keep('ct');
});

test('a dropped file gets its own defaults (a label map), not the previous transfer function', async () => {
  const id = await page.evaluate(() => window.voxcast.lastFull.id);
  const bytes = ballNrrd();
  await page.evaluate(async (b64) => {
    const bin = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const dt = new DataTransfer();
    dt.items.add(new File([bin], 'ball.nrrd'));
    window.dispatchEvent(new DragEvent('drop', { dataTransfer: dt, cancelable: true }));
  }, bytes.toString('base64'));
  await nextFullFrame(page, id);
  await page.waitForFunction(() => window.voxcast.volume.dims[0] === 40);
  const s = await state();
  assert.match(s.menu, /^file:/);
  assert.deepEqual(s.dims, [40, 36, 32]);
  assert.match(s.info, /40×36×32/);
  assert.equal(s.defaults.modality, 'label');
  assert.equal(s.preset, 'labels');
  assert.notDeepEqual(s.tf, ctTf, 'the CT\'s transfer function is not kept');
  assert.deepEqual(s.tf, s.defaults.presets.find((p) => p.name === 'labels').tf);
  // Labels are classified voxel by voxel (no colours of labels in between): Levoy's pipeline.
  assert.equal(s.defaults.pipeline, 'levoy');
  assert.deepEqual(s.pipeline, ['levoy', 'levoy', 'levoy']);
  assert.ok((await litPixels(page)) > 500, 'the ball is visible in its label colour');
  assert.ok((await keep('dropped', 'ct')) > 0, 'not the CT image');
  await page.screenshot({ path: path.join(ARTIFACTS, 'volumes-dropped.png') });
});

test('every volume can be chosen again; menu, info line and image agree', async () => {
  const dropped = await page.evaluate(() => document.getElementById('volume').value);
  const options = await page.$$eval('#volume option', (os) => os.map((o) => o.value));
  assert.ok(options.includes(dropped) && options.includes(`server:${ctId}`), options.join(', '));
  let s = await choose(`server:${ctId}`);
  assert.deepEqual(s.dims, [48, 44, 36]);
  assert.match(s.info, /48×44×36/);
  assert.equal(s.preset, 'ct-hu-skin-bone');
  assert.deepEqual(s.pipeline, ['fused', 'fused', 'fused'], 'the CT renders resample-first again');
  assert.equal(await keep('ct2', 'ct'), 0, 'the CT image, as before');
  s = await choose(dropped);
  assert.equal(s.menu, dropped, 'the menu shows the dropped file');
  assert.deepEqual(s.dims, [40, 36, 32]);
  assert.match(s.info, /40×36×32/);
  assert.match(s.info, /e2e ball/);
  assert.equal(s.preset, 'labels');
  assert.equal(await keep('dropped2', 'dropped'), 0, 'the image is the dropped volume\'s, pixel for pixel');
  s = await choose('phantom');
  assert.equal(s.preset, 'head-phantom');
  assert.deepEqual(s.dims, [128, 128, 60]);
});

test('a pinned transfer function is kept when the volume changes', async () => {
  await choose(`server:${ctId}`);
  const before = await state();
  await page.check('#tf-pin');
  const dropped = await page.$$eval('#volume option', (os) => os.map((o) => o.value).find((v) => v.startsWith('file:')));
  const s = await choose(dropped);
  assert.deepEqual(s.dims, [40, 36, 32]);
  assert.deepEqual(s.tf, before.tf, 'the CT transfer function stays');
  await page.uncheck('#tf-pin');
  const back = await choose(`server:${ctId}`);
  assert.equal(back.preset, 'ct-hu-skin-bone');
  assert.deepEqual(viewer.consoleErrors, []);
});

/** A label map: 0 around, label 1 on the left half of a ball, label 7 on its right half. */
function twoLabelNrrd() {
  const [nx, ny, nz] = [40, 36, 32];
  const header = `NRRD0004\ntype: uint8\ndimension: 3\nsizes: ${nx} ${ny} ${nz}\nspace: left-posterior-superior\nspace directions: (1,0,0) (0,1,0) (0,0,1)\nencoding: raw\ncontent: e2e labels\n\n`;
  const data = Buffer.alloc(nx * ny * nz);
  let i = 0;
  for (let z = 0; z < nz; z++) for (let y = 0; y < ny; y++) for (let x = 0; x < nx; x++) {
    data[i++] = Math.hypot(x - nx / 2, y - ny / 2, z - nz / 2) < 12 ? (x < nx / 2 ? 1 : 7) : 0;
  }
  return Buffer.concat([Buffer.from(header, 'latin1'), data]);
}

const LABEL_LIST = '# ITK-SnAP Label Description File\n0 0 0 0 0 0 0 "Clear Label"\n1 255 0 0 1 1 1 "Right half"\n7 0 0 255 1 1 1 "Left half"\n';

/** Canvas pixels whose colour is mostly `channel` (0 red, 2 blue). */
function pixelsOf(channel) {
  return page.evaluate((c) => {
    const cv = document.getElementById('canvas');
    const d = cv.getContext('2d').getImageData(0, 0, cv.width, cv.height).data;
    let n = 0;
    for (let p = 0; p < d.length; p += 4) {
      const other = Math.max(...[0, 1, 2].filter((k) => k !== c).map((k) => d[p + k]));
      if (d[p + c] > 60 && d[p + c] > 2 * other) n++;
    }
    return n;
  }, channel);
}

test('a label map dropped with its label list names its labels, and each can be hidden', async () => {
  const id = await page.evaluate(() => window.voxcast.lastFull.id);
  await page.evaluate(async ([b64, list]) => {
    const bin = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const dt = new DataTransfer();
    dt.items.add(new File([bin], 'seg.nrrd'));
    dt.items.add(new File([list], 'seg.txt'));
    window.dispatchEvent(new DragEvent('drop', { dataTransfer: dt, cancelable: true }));
  }, [twoLabelNrrd().toString('base64'), LABEL_LIST]);
  await page.waitForFunction(() => window.voxcast.volume?.dims[0] === 40 && window.voxcast.defaults?.modality === 'label');
  let frame = await nextFullFrame(page, id);
  assert.equal(await page.isVisible('#labels-panel'), true);
  const rows = await page.$$eval('#labels-rows tr', (trs) => trs.map((tr) => [...tr.cells].slice(2).map((c) => c.textContent)));
  assert.deepEqual(rows.map((r) => r.slice(0, 2)), [['0', 'Clear Label'], ['1', 'Right half'], ['7', 'Left half']]);
  assert.match(await page.textContent('#volume-info'), /3 label names from seg\.txt/);
  // The list's colours: label 1 red, label 7 blue, both on the canvas.
  const [red, blue] = [await pixelsOf(0), await pixelsOf(2)];
  assert.ok(red > 300 && blue > 300, `red ${red}, blue ${blue}`);
  // Untick label 7: it is gone, label 1 stays.
  await page.click('#labels-rows tr[data-value="7"] input');
  frame = await nextFullFrame(page, frame.id);
  const [red2, blue2] = [await pixelsOf(0), await pixelsOf(2)];
  assert.ok(blue2 < blue / 20 && red2 > red / 2, `after hiding 7: red ${red2}, blue ${blue2}`);
  assert.equal(await page.$eval('#labels-rows tr[data-value="7"] input', (b) => b.checked), false);
  // The link carries the transfer function, so the hidden label stays hidden in it.
  const link = await page.evaluate(() => new URL(window.location.href).searchParams.get('transfer_function'));
  assert.ok(link, 'the edited transfer function is in the link');
  await page.screenshot({ path: path.join(ARTIFACTS, 'volumes-labels.png') });
  await page.click('#labels-rows tr[data-value="7"] input');
  await nextFullFrame(page, frame.id);
  assert.ok((await pixelsOf(2)) > blue / 2, 'shown again');
});

/** A 4-D NIfTI-1 of `frames` volumes of 24×20×16 uint16: a smooth blob peaking at 1000 × (frame + 1). */
function fmriNifti(frames) {
  const [nx, ny, nz] = [24, 20, 16];
  const h = Buffer.alloc(352);
  h.writeInt32LE(348, 0);
  [4, nx, ny, nz, frames, 1, 1, 1].forEach((d, k) => h.writeInt16LE(d, 40 + 2 * k));
  h.writeInt16LE(512, 70); // uint16
  h.writeInt16LE(16, 72);
  [1, 2, 2, 2].forEach((p, k) => h.writeFloatLE(p, 76 + 4 * k));
  h.writeFloatLE(352, 108);
  h.write('n+1\0', 344, 'latin1');
  const vols = [];
  for (let f = 0; f < frames; f++) {
    const v = Buffer.alloc(2 * nx * ny * nz);
    for (let z = 0; z < nz; z++) for (let y = 0; y < ny; y++) for (let x = 0; x < nx; x++) {
      const r = Math.hypot(x - 12, y - 10, z - 8);
      v.writeUInt16LE(Math.round(1000 * (f + 1) * Math.exp(-(r * r) / 40)), 2 * (x + nx * (y + ny * z)));
    }
    vols.push(v);
  }
  return Buffer.concat([h, ...vols]);
}

test('a dropped 4-D NIfTI shows its first volume and the volume picker loads another', async () => {
  assert.equal(await page.isVisible('#frame-row'), false, 'no picker for a volume of one frame');
  const id = await page.evaluate(() => window.voxcast.lastFull.id);
  await page.evaluate(async (b64) => {
    const bin = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const dt = new DataTransfer();
    dt.items.add(new File([bin], 'bold.nii'));
    window.dispatchEvent(new DragEvent('drop', { dataTransfer: dt, cancelable: true }));
  }, fmriNifti(4).toString('base64'));
  await nextFullFrame(page, id);
  await page.waitForFunction(() => window.voxcast.volume.dims.join() === '24,20,16');
  assert.equal(await page.isVisible('#frame-row'), true, 'a picker for the file\'s volumes');
  assert.equal(await page.textContent('#frame-label'), '1 of 4');
  assert.deepEqual(await page.evaluate(() => [window.voxcast.volume.frames, window.voxcast.volume.range[1]]), [4, 1000]);
  const before = await page.evaluate(() => window.voxcast.lastFull.id);
  await page.evaluate(() => {
    const f = document.getElementById('frame');
    f.value = '2';
    f.dispatchEvent(new Event('change'));
  });
  await page.waitForFunction(() => window.voxcast.volume.frame === 2);
  await nextFullFrame(page, before);
  assert.equal(await page.evaluate(() => window.voxcast.volume.range[1]), 3000, 'volume 2 peaks at 3000');
  assert.equal(await page.textContent('#frame-label'), '3 of 4');
  assert.ok((await page.evaluate(() => window.voxcast.volume.notes)).some((n) => n.includes('volume 2 loaded')));
  await page.screenshot({ path: path.join(ARTIFACTS, 'volumes-4d.png') });
  // A server volume has no volumes to pick.
  await page.selectOption('#volume', 'phantom');
  await page.waitForFunction(() => document.getElementById('frame-row').hidden);
  assert.equal(await page.isVisible('#frame-row'), false);
});
