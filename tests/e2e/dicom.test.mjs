// End-to-end: a synthetic DICOM series (written here: explicit VR little endian, signed 16-bit
// CT with a -1024 intercept, files shuffled; rows run to the patient's right and the slice normal
// points down, so the file order is not LPS) dropped on the viewer as many files parses in wasm
// and renders with the CT preset the server lists for it, upright: a knot on the ball's left
// superior side shows at the view's L and S edges. The same series uploaded to the server as a
// zip renders the same image there.
// The folder walk of dicom-drop.js is checked on a mock directory tree (a synthetic
// DataTransfer cannot carry a real directory); the folder button is given a real folder. VOXCAST_UPDATE_DOCS=1 also writes
// docs/viewer-dicom.png for the README.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { copyFileSync, mkdirSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import {
  ROOT, ARTIFACTS, MAX_MEAN_DIFF, MAX_CHANNEL_DIFF, startViewer, nextFullFrame, litPixels,
} from './harness.mjs';

import { COLS, ROWS, SLICES, UID, slice, zip } from './dicom-writer.mjs';

// Shuffled file order (odd slices descending, then even ascending) and a stray non-DICOM file.
const order = [...Array(SLICES).keys()];
const shuffled = [...order.filter((k) => k % 2).reverse(), ...order.filter((k) => k % 2 === 0)];
const FILES = [...shuffled.map((k) => [`IM${String(k).padStart(4, '0')}.dcm`, slice(k)]), ['README.txt', Buffer.from('a synthetic ball')]];

/** Extent of the lit pixels (red > 40) from the canvas centre: up, down, left, right. */
function litExtent(page) {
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
function labelPlaces(page) {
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

/** Drops `files` ([name, bytes] pairs) on the page, as a drag from the desktop does. */
function dropFiles(page, files) {
  return page.evaluate(async (named) => {
    const dt = new DataTransfer();
    for (const [name, b64] of named) dt.items.add(new File([Uint8Array.from(atob(b64), (c) => c.charCodeAt(0))], name));
    window.dispatchEvent(new DragEvent('dragover', { dataTransfer: dt, cancelable: true }));
    window.dispatchEvent(new DragEvent('drop', { dataTransfer: dt, cancelable: true }));
  }, files.map(([n, b]) => [n, b.toString('base64')]));
}

let viewer;
before(async () => { viewer = await startViewer(); });
after(async () => { await viewer?.stop(); });

test('a dropped DICOM series renders in wasm and matches the server PNG of the uploaded zip', async () => {
  const { page, base, consoleErrors } = viewer;
  await page.goto(`${base}/`);
  const first = await nextFullFrame(page, 0);
  await dropFiles(page, FILES);
  const frame = await nextFullFrame(page, first.id);
  const volume = await page.evaluate(() => window.voxcast.volume);
  assert.deepEqual(volume.dims, [COLS, ROWS, SLICES]);
  assert.deepEqual(volume.spacing, [0.8, 0.9, 2.5]);
  assert.equal(volume.voxel_type, 'f32');
  assert.deepEqual(volume.range, [-1000, 1000]);
  assert.ok(volume.notes.some((n) => n.includes('README.txt')), JSON.stringify(volume.notes));
  assert.ok(frame.samplesComposited > 0);
  const lit = await litPixels(page);
  assert.ok(lit > 500, `the ball is visible (${lit} lit pixels)`);
  console.log(`dropped series: axes ${volume.axes}, preset ${await page.inputValue('#preset')}`);
  assert.equal(volume.axes, 'RPI', 'rows to the right, columns posterior, slices downwards');

  // Upright, the right way round, and labelled so: at the default view the knot (patient's left,
  // superior) reaches further to the L edge (right) and the S edge (top) than the ball does the other way.
  const params = await page.evaluate(() => window.voxcast.lastFull.params);
  assert.deepEqual([params.azimuth, params.elevation, params.up], [-90, 20, 'z'], 'the default view, up untouched');
  const labels = await page.evaluate(() => window.voxcast.labels);
  assert.deepEqual(labels, { left: 'R', right: 'L', top: 'S', bottom: 'I' });
  const places = await labelPlaces(page);
  for (const [edge, text] of Object.entries(labels)) assert.equal(places[edge].text, text, edge);
  assert.ok(places.left.x < 0.1 && Math.abs(places.left.y - 0.5) < 0.1, JSON.stringify(places.left));
  assert.ok(places.right.x > 0.9 && Math.abs(places.right.y - 0.5) < 0.1, JSON.stringify(places.right));
  assert.ok(places.top.y < 0.15 && Math.abs(places.top.x - 0.5) < 0.1, JSON.stringify(places.top));
  assert.ok(places.bottom.y > 0.85 && Math.abs(places.bottom.x - 0.5) < 0.1, JSON.stringify(places.bottom));
  const e = await litExtent(page);
  console.log(`lit extent from the centre: ${JSON.stringify(e)}`);
  assert.ok(e.right > e.left * 1.1, `the knot on the patient's left is at the L edge (right): ${JSON.stringify(e)}`);
  assert.ok(e.up > e.down * 1.1, `the knot above the ball is at the S edge (top): ${JSON.stringify(e)}`);
  await page.screenshot({ path: path.join(ARTIFACTS, 'viewer-dropped-dicom.png') });
  if (process.env.VOXCAST_UPDATE_DOCS === '1') {
    copyFileSync(path.join(ARTIFACTS, 'viewer-dropped-dicom.png'), path.join(ROOT, 'docs/viewer-dicom.png'));
  }

  // The same series as a zip upload: the server's PNG of the same view.
  const res = await fetch(`${base}/api/volumes?name=ball.zip`, { method: 'POST', body: zip(FILES) });
  const info = await res.json();
  assert.equal(res.status, 201, JSON.stringify(info));
  assert.equal(info.format, 'DICOM');
  assert.equal(info.modality, 'ct');
  assert.deepEqual(info.dims, [COLS, ROWS, SLICES]);
  assert.equal(info.axes, 'RPI');
  // The viewer opened the dropped series with the preset the server lists for it: a CT preset in HU.
  assert.match(info.default_preset, /^ct-hu-/, JSON.stringify(info));
  assert.equal(await page.inputValue('#preset'), info.default_preset);
  const tfs = await page.evaluate(() => ({ shown: window.voxcast.editor.value(), preset: window.voxcast.defaults.presets.find((p) => p.name === document.getElementById('preset').value).tf }));
  assert.deepEqual(tfs.shown.opacity, tfs.preset.opacity, 'the preset\'s transfer function, unedited');
  const cmp = await page.evaluate(async (id) => {
    const { serverRender } = await import('./api.js');
    const f = window.voxcast.lastFull;
    const c = document.getElementById('canvas');
    const mine = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const { bitmap } = await serverRender(id, f.params);
    const o = new OffscreenCanvas(bitmap.width, bitmap.height);
    const g = o.getContext('2d');
    g.drawImage(bitmap, 0, 0);
    const theirs = g.getImageData(0, 0, o.width, o.height).data;
    let sum = 0; let max = 0;
    for (let i = 0; i < theirs.length; i++) { const d = Math.abs(theirs[i] - mine[i]); sum += d; max = Math.max(max, d); }
    return { size: [bitmap.width, bitmap.height], canvas: [c.width, c.height], mean: sum / theirs.length, max };
  }, info.id);
  console.log(`dropped DICOM vs server PNG ${cmp.size.join('x')}: mean |d| ${cmp.mean.toFixed(5)}, max ${cmp.max}`);
  assert.deepEqual(cmp.size, cmp.canvas);
  assert.ok(cmp.mean < MAX_MEAN_DIFF, `mean difference ${cmp.mean}, allowed ${MAX_MEAN_DIFF}`);
  assert.ok(cmp.max <= MAX_CHANNEL_DIFF, `largest difference ${cmp.max}, allowed ${MAX_CHANNEL_DIFF}`);
  assert.deepEqual(consoleErrors, []);
});

test('dicom-drop.js walks a dropped folder tree into files named by their paths', async () => {
  const { page } = viewer;
  const names = await page.evaluate(async () => {
    const { filesFromDrop } = await import('./dicom-drop.js');
    const file = (name) => ({ name, isFile: true, isDirectory: false, file: (ok) => ok(new File(['x'], name)) });
    const dir = (name, children) => ({
      name, isFile: false, isDirectory: true,
      // readEntries hands out batches until an empty one, like Chromium's (100 at a time).
      createReader: () => {
        let done = false;
        return { readEntries: (ok) => { const batch = done ? [] : children; done = true; setTimeout(() => ok(batch)); } };
      },
    });
    const tree = dir('study', [file('b.dcm'), dir('series2', [file('c.dcm')]), file('.DS_Store'), file('a.dcm')]);
    const dt = { items: [{ kind: 'file', webkitGetAsEntry: () => tree }], files: [] };
    return (await filesFromDrop(dt)).map((f) => f.name);
  });
  assert.deepEqual(names, ['study/a.dcm', 'study/b.dcm', 'study/series2/c.dcm']);
});

test('a DICOM folder opened with the folder button renders as the dropped series does, hidden files skipped', async () => {
  const { page, base, consoleErrors } = viewer;
  // The series in a CD-like tree, with what a copied folder carries besides: a hidden folder
  // holding a broken DICOM file (which would fail the series if it were read) and a .DS_Store.
  const dir = mkdtempSync(path.join(os.tmpdir(), 'voxcast-folder-'));
  try {
    const series = path.join(dir, 'CD', 'DICOM', 'S1');
    mkdirSync(series, { recursive: true });
    mkdirSync(path.join(dir, 'CD', '.trash'));
    for (const [name, bytes] of FILES) writeFileSync(path.join(series, name), bytes);
    writeFileSync(path.join(dir, 'CD', '.trash', 'IM9999.dcm'), Buffer.concat([Buffer.alloc(128), Buffer.from('DICM'), Buffer.from([2, 0, 0x10, 0])]));
    writeFileSync(path.join(dir, 'CD', '.DS_Store'), Buffer.from('not a volume'));

    await page.goto(`${base}/`);
    const first = await nextFullFrame(page, 0);
    await dropFiles(page, FILES);
    const dropped = await nextFullFrame(page, first.id);
    const droppedVolume = await page.evaluate(() => window.voxcast.volume);
    const droppedPreset = await page.inputValue('#preset');

    await page.setInputFiles('#folder', path.join(dir, 'CD'));
    const picked = await nextFullFrame(page, dropped.id);
    const volume = await page.evaluate(() => window.voxcast.volume);
    const names = (await page.evaluate(() => window.voxcast.droppedFile)).split(' + ');
    assert.equal(names.length, FILES.length, `every file of the series and no hidden one: ${names.join(', ')}`);
    assert.ok(names.every((n) => n.startsWith('CD/DICOM/S1/')), names.join(', '));
    assert.deepEqual(names, [...names].sort(), 'in the order of a dropped folder\'s walk');
    for (const key of ['dims', 'spacing', 'voxel_type', 'range', 'axes']) assert.deepEqual(volume[key], droppedVolume[key], key);
    assert.equal(await page.inputValue('#preset'), droppedPreset);
    assert.equal(picked.samplesComposited, dropped.samplesComposited, 'the same view of the same series');
    assert.deepEqual(consoleErrors, []);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

test('a dropped set of two series offers a picker naming each, and loads the one chosen', async () => {
  const { page, base, consoleErrors } = viewer;
  const scout = { uid: `${UID}.2`, description: 'e2e scout', modality: 'MR', number: 9 };
  const both = [...FILES, ...[0, 1, 2, 3].map((k) => [`S2/IM${k}.dcm`, slice(k, scout)])];
  await page.goto(`${base}/`);
  const before = (await nextFullFrame(page, 0)).id;
  assert.equal(await page.isVisible('#series'), false, 'no picker for a listed volume');
  await dropFiles(page, both);
  const first = await nextFullFrame(page, before);
  assert.deepEqual((await page.evaluate(() => window.voxcast.volume)).dims, [COLS, ROWS, SLICES], 'the larger series first');
  assert.equal(await page.isVisible('#series'), true);
  const options = () => page.$$eval('#series option', (os) => os.map((o) => ({ uid: o.value, label: o.textContent, selected: o.selected })));
  let listed = await options();
  assert.equal(listed.length, 2, JSON.stringify(listed));
  assert.deepEqual(listed.map((o) => [o.uid, o.selected]), [[UID, true], [scout.uid, false]]);
  assert.equal(listed[0].label, `"e2e ball" (CT, ${SLICES} images; UID ${UID})`);
  assert.equal(listed[1].label, `#9 "e2e scout" (MR, 4 images; UID ${scout.uid})`);
  await page.screenshot({ path: path.join(ARTIFACTS, 'viewer-series-picker.png') });

  await page.selectOption('#series', scout.uid);
  const second = await nextFullFrame(page, first.id);
  const volume = await page.evaluate(() => window.voxcast.volume);
  assert.deepEqual(volume.dims, [COLS, ROWS, 4], 'the scout series');
  listed = await options();
  assert.deepEqual(listed.map((o) => o.selected), [false, true]);
  assert.ok(volume.notes.some((n) => n.includes('loaded #9 "e2e scout"')), JSON.stringify(volume.notes));

  await page.selectOption('#series', UID);
  await nextFullFrame(page, second.id);
  assert.deepEqual((await page.evaluate(() => window.voxcast.volume)).dims, [COLS, ROWS, SLICES], 'back to the ball');
  // A single series has nothing to choose: the picker goes away.
  const last = await page.evaluate(() => window.voxcast.lastFull.id);
  await dropFiles(page, FILES);
  await nextFullFrame(page, last);
  assert.equal(await page.isVisible('#series'), false);
  assert.deepEqual(consoleErrors, []);
});
