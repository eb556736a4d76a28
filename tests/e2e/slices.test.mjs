// End-to-end test of the slice views: three slices beside the 3D view, byte for byte the server's
// GET /api/slice PNGs at the same window/level (presets and drags), the wheel and keys move
// through slices, the value (HU) under the cursor is shown, the planes are drawn in 3D, a
// double-click (or Enter) enlarges one slice to the whole column and back, and the neurological
// convention mirrors the axial and coronal slices as the server's do.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { writeFileSync, mkdirSync } from 'node:fs';
import path from 'node:path';
import { ARTIFACTS, startViewer, nextFullFrame } from './harness.mjs';
import { ctHuNrrd } from './ct-data.mjs';

let viewer;
let page;
let ctId;

before(async () => {
  mkdirSync(ARTIFACTS, { recursive: true });
  const ctPath = path.join(ARTIFACTS, 'slices-ct-hu.nrrd');
  writeFileSync(ctPath, ctHuNrrd('e2e ct slices'));
  viewer = await startViewer({ serverArgs: ['--volume', ctPath] });
  ({ page } = viewer);
  const list = await (await fetch(`${viewer.base}/api/volumes`)).json();
  ctId = list.volumes.find((v) => v.modality === 'ct').id;
  await page.goto(`${viewer.base}/?volume=${ctId}&layout=3d%2Bslices`);
  await nextFullFrame(page, 0);
  await page.waitForFunction(() => ['i', 'j', 'k'].every((a) => window.voxcast.slices?.last[a]));
});

after(async () => {
  await viewer?.stop();
});

/** Compares the page's last wasm slice across `axis` with the server's PNG of it: differing bytes. */
function compareSlice(axis, extra = '') {
  return page.evaluate(async ([a, volume, q]) => {
    const s = window.voxcast.slices.last[a];
    const url = `api/slice?volume=${volume}&axis=${a}&index=${s.index}&convention=${s.convention}${q || `&window=${s.window}&level=${s.level}`}`;
    const res = await fetch(url);
    if (!res.ok) return { error: `${res.status} ${await res.text()}` };
    const bitmap = await createImageBitmap(await res.blob(), { colorSpaceConversion: 'none', premultiplyAlpha: 'none' });
    const o = new OffscreenCanvas(bitmap.width, bitmap.height);
    const g = o.getContext('2d');
    g.drawImage(bitmap, 0, 0);
    const px = g.getImageData(0, 0, o.width, o.height).data;
    let differing = 0;
    for (let p = 0; p < s.grey.length; p++) if (px[4 * p] !== s.grey[p]) differing++;
    return { size: [bitmap.width, bitmap.height], mine: [s.width, s.height], differing, index: s.index, window: s.window, level: s.level, tag: res.headers.get('etag') };
  }, [axis, ctId, extra]);
}

async function allMatch(label, extra) {
  for (const axis of ['i', 'j', 'k']) {
    const r = await compareSlice(axis, extra);
    assert.equal(r.error, undefined, r.error);
    assert.deepEqual(r.size, r.mine, `${label} ${axis}: size`);
    assert.equal(r.differing, 0, `${label} ${axis}: ${r.differing} pixels differ from the server's slice`);
  }
}

test('the three slices are the server\'s slice PNGs at the default window, and named anatomically', async () => {
  const d = await page.evaluate(() => ({ visible: !document.getElementById('slices').hidden, index: window.voxcast.slices.index, win: window.voxcast.slices.window, planes: window.voxcast.defaults.slice_planes }));
  assert.ok(d.visible);
  assert.deepEqual(d.index, { i: 24, j: 22, k: 18 }, 'the middle slices');
  assert.deepEqual([d.win.width, d.win.level, d.win.preset], [400, 40, 'ct-soft-tissue']);
  assert.deepEqual(d.planes, ['sagittal', 'coronal', 'axial']);
  assert.match(await page.textContent('#slices figure:nth-child(3) figcaption'), /axial 19\/36/);
  await allMatch('default');
  await page.screenshot({ path: path.join(ARTIFACTS, 'slices.png') });
});

/** Where each slice's crosshair is, against the pixel whose voxel lies on the other slices. */
const crosshairs = () => page.evaluate(() => {
  const s = window.voxcast.slices;
  const AX = ['i', 'j', 'k'];
  const out = {};
  for (const axis of AX) {
    const sh = s.shape[axis];
    const f = s.figures[axis];
    // The column (row) whose voxel has the index of the slice across the columns' (rows') axis.
    const find = (n, along, probe) => {
      for (let p = 0; p < n; p++) if (probe(p)[along] === s.index[AX[along]]) return p;
      return -1;
    };
    const col = find(sh.width, sh.columns, (c) => s.engine.value_at(axis, s.convention, s.index[axis], c, 0));
    const row = find(sh.height, sh.rows, (r) => s.engine.value_at(axis, s.convention, s.index[axis], 0, r));
    const want = s.clientOf(axis, col, row);
    const v = f.cross.column.getBoundingClientRect();
    const h = f.cross.row.getBoundingClientRect();
    out[axis] = { dx: Math.abs(v.left - want.x), dy: Math.abs(h.top - want.y), col, row, shown: !f.cross.column.hidden && !f.cross.row.hidden,
      colours: [f.cross.column.style.background, f.cross.row.style.background] };
  }
  return out;
});

test('each slice shows a crosshair where the other two cut it, in their colours, and it follows them', async () => {
  let c = await crosshairs();
  for (const a of ['i', 'j', 'k']) {
    assert.ok(c[a].shown && c[a].col >= 0 && c[a].row >= 0, JSON.stringify(c[a]));
    assert.ok(c[a].dx < 1 && c[a].dy < 1, `${a}: ${JSON.stringify(c[a])}`);
    assert.equal(new Set(c[a].colours).size, 2, 'the two other slices\' colours');
  }
  const before = c;
  await page.evaluate(() => window.voxcast.slices.setIndex('i', window.voxcast.slices.index.i + 6));
  c = await crosshairs();
  for (const a of ['j', 'k']) {
    assert.ok(c[a].dx < 1 && c[a].dy < 1, `${a} after moving i: ${JSON.stringify(c[a])}`);
  }
  assert.notDeepEqual([c.j.col, c.j.row, c.k.col, c.k.row], [before.j.col, before.j.row, before.k.col, before.k.row], 'the lines moved');
  await page.evaluate(() => window.voxcast.slices.setIndex('i', window.voxcast.slices.index.i - 6));
  await page.uncheck('#show-crosshair');
  assert.ok(!(await crosshairs()).k.shown, 'hidden when turned off');
  await page.check('#show-crosshair');
});

test('window presets and a window/level drag match the server', async () => {
  await page.selectOption('#window-preset', 'ct-bone');
  await page.waitForFunction(() => window.voxcast.slices.last.k.window === 1800);
  await allMatch('ct-bone');
  await allMatch('ct-bone by name', '&window_preset=ct-bone');
  const canvas = page.locator('#slices canvas[data-axis="k"]');
  const box = await canvas.boundingBox();
  const [x, y] = [box.x + box.width / 2, box.y + box.height / 2];
  await page.mouse.move(x, y);
  await page.mouse.down();
  await page.mouse.move(x - 60, y + 20, { steps: 6 });
  await page.mouse.up();
  await page.waitForFunction(() => window.voxcast.slices.window.preset === 'custom' && window.voxcast.slices.last.k.window < 1800);
  const w = await page.evaluate(() => window.voxcast.slices.window);
  console.log(`after the drag: window ${w.width.toFixed(1)}, level ${w.level.toFixed(1)}`);
  assert.ok(w.width < 1800 && w.level > 400, JSON.stringify(w));
  assert.equal(await page.inputValue('#window-preset'), 'custom');
  await allMatch('dragged');
});

test('the wheel and the arrow keys move through slices, and the 3D view shows the planes', async () => {
  const canvas = page.locator('#slices canvas[data-axis="k"]');
  const box = await canvas.boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.wheel(0, 100);
  await page.waitForFunction(() => window.voxcast.slices.last.k.index === 19);
  await canvas.focus();
  await page.keyboard.press('ArrowDown');
  await page.keyboard.press('ArrowDown');
  await page.waitForFunction(() => window.voxcast.slices.last.k.index === 17);
  await page.keyboard.press('End');
  await page.waitForFunction(() => window.voxcast.slices.last.k.index === 35);
  const r = await compareSlice('k');
  assert.equal(r.differing, 0);
  assert.equal(r.index, 35);
  const planes = await page.evaluate(() => window.voxcast.slices.planes);
  for (const a of ['i', 'j', 'k']) {
    assert.equal(planes[a]?.length, 8, `plane ${a} drawn`);
    assert.ok(planes[a].every(Number.isFinite));
  }
});

test('the value under the cursor is shown in HU', async () => {
  await page.evaluate(() => window.voxcast.slices.setIndex('k', 18));
  await page.waitForFunction(() => window.voxcast.slices.last.k.index === 18);
  // Voxel (i 23, j 21, k 18) lies in the bone core: 1000 + ((23 * 7 + 21 * 3 + 18) % 21) - 10 HU.
  const [i, j, k] = [23, 21, 18];
  const want = 1000 + ((i * 7 + j * 3 + k) % 21) - 10;
  const p = await page.evaluate(([c, r]) => window.voxcast.slices.clientOf('k', c, r), [i, j]);
  await page.mouse.move(p.x, p.y);
  await page.waitForFunction(() => window.voxcast.slices.hover);
  const text = await page.textContent('#slice-readout');
  assert.match(text, new RegExp(`voxel \\(${i}, ${j}, ${k}\\) = ${want} HU`), text);
  // Soft tissue and air too.
  for (const [ci, cj] of [[23, 9], [2, 2]]) {
    const q = await page.evaluate(([c, r]) => window.voxcast.slices.clientOf('k', c, r), [ci, cj]);
    await page.mouse.move(q.x, q.y);
    const r = Math.hypot(ci - 23.5, cj - 21.5, 0.5 * 1.5);
    const v = (r < 6 ? 1000 : r < 15 ? 40 : -1000) + ((ci * 7 + cj * 3 + k) % 21) - 10;
    await page.waitForFunction((s) => document.getElementById('slice-readout').textContent.includes(s), `= ${v} HU`);
  }
  assert.deepEqual(viewer.consoleErrors, []);
});

test('a double-click enlarges a slice to the whole column, still the server\'s slice, and Enter restores the three', async () => {
  const box = (a) => page.$eval(`#slices canvas[data-axis="${a}"]`, (c) => {
    const r = c.getBoundingClientRect();
    return { height: r.height, backing: c.height };
  });
  const was = Object.fromEntries(await Promise.all(['i', 'j', 'k'].map(async (a) => [a, await box(a)])));
  assert.ok(['i', 'j', 'k'].every((a) => was[a].height > 0), JSON.stringify(was));
  await page.dblclick('#slices canvas[data-axis="k"]');
  // The enlarged slice is drawn again at its new size (its backing store follows its box).
  await page.waitForFunction((h) => {
    const c = document.querySelector('#slices canvas[data-axis="k"]');
    return document.getElementById('slices').classList.contains('enlarged') && c.height > 2.5 * h;
  }, was.k.backing);
  const big = await box('k');
  assert.ok(big.height > 2.5 * was.k.height, `enlarged from ${was.k.height} to ${big.height} px`);
  for (const a of ['i', 'j']) assert.equal((await box(a)).height, 0, `slice ${a} hidden while k is enlarged`);
  await allMatch('enlarged');
  await page.screenshot({ path: path.join(ARTIFACTS, 'viewer-slice-enlarged.png') });
  await page.focus('#slices canvas[data-axis="k"]');
  await page.keyboard.press('Enter');
  await page.waitForFunction(() => !document.getElementById('slices').classList.contains('enlarged'));
  for (const a of ['i', 'j', 'k']) {
    const b = await box(a);
    assert.ok(Math.abs(b.height - was[a].height) < 1, `slice ${a} back to ${was[a].height} px: ${b.height}`);
  }
});

test('the slices-only layout shows the three slices 2 x 2, renders no 3D frame, and comes back; the link keeps it', async () => {
  await page.goto(`${viewer.base}/?volume=${ctId}&layout=3d%2Bslices`);
  await nextFullFrame(page, 0);
  // Idle refinement may be running: the layout cancels it, and the pass in flight (if any) ends
  // without a successor.
  await page.selectOption('#layout', 'slices');
  assert.equal(await page.evaluate(() => window.voxcast.refinement.state), null, 'refinement cancelled');
  await page.waitForFunction(() => !window.voxcast.renderer.busy);
  const before = await page.evaluate(() => window.voxcast.frames);
  const shown = await page.evaluate(() => {
    const r = (el) => el.getBoundingClientRect();
    const v = r(document.getElementById('view'));
    const cells = ['i', 'j', 'k'].map((a) => r(document.querySelector(`#slices canvas[data-axis="${a}"]`)));
    return { canvas: r(document.getElementById('canvas')).width, view: [v.width, v.height], cells: cells.map((c) => [c.left - v.left, c.top - v.top, c.width, c.height]) };
  });
  assert.equal(shown.canvas, 0, 'the 3D view is hidden');
  // Two columns and two rows, each about half of the view.
  const [w, h] = shown.view;
  for (const [, , cw, ch] of shown.cells) {
    assert.ok(cw > 0.45 * w && cw < 0.55 * w && ch > 0.4 * h && ch < 0.55 * h, `a quarter of the view: ${JSON.stringify(shown)}`);
  }
  assert.ok(shown.cells[1][0] > shown.cells[0][0] && shown.cells[2][1] > shown.cells[0][1], `2 x 2: ${JSON.stringify(shown.cells)}`);
  // The captions are below the toolbar, which keeps only the panel's toggle.
  const toolbar = await page.evaluate(() => {
    const t = document.getElementById('toolbar').getBoundingClientRect();
    const c = document.querySelector('#slices figcaption').getBoundingClientRect();
    const shownButtons = [...document.querySelectorAll('#toolbar button, #toolbar label')].filter((b) => b.getBoundingClientRect().width > 0).map((b) => b.id || b.className);
    return { bottom: t.bottom, caption: c.top, shownButtons, status: document.getElementById('status').textContent };
  });
  assert.ok(toolbar.caption >= toolbar.bottom, `caption at ${toolbar.caption}, toolbar to ${toolbar.bottom}`);
  assert.deepEqual(toolbar.shownButtons, ['panel-toggle']);
  assert.match(toolbar.status, /3D view is paused/);
  await page.waitForFunction(() => ['i', 'j', 'k'].every((a) => {
    const c = document.querySelector(`#slices canvas[data-axis="${a}"]`);
    return window.voxcast.slices.last[a] && c.width > 1;
  }));
  await allMatch('slices only');
  // A change that renders a full frame in the other layouts starts none here (request() is
  // synchronous: a frame would be in flight at once), and the slices still follow the keys.
  await page.selectOption('#preset', { index: 1 });
  const after = await page.evaluate(() => ({ frames: window.voxcast.frames, busy: window.voxcast.renderer.busy }));
  assert.deepEqual(after, { frames: before, busy: false }, 'no 3D frame in the slices-only layout');
  const k = await page.evaluate(() => window.voxcast.slices.index.k);
  await page.focus('#slices canvas[data-axis="k"]');
  await page.keyboard.press('ArrowUp');
  await page.waitForFunction((n) => window.voxcast.slices.last.k?.index === n, k + 1);
  await allMatch('slices only, moved');
  await page.screenshot({ path: path.join(ARTIFACTS, 'viewer-slices-only.png') });
  // The link keeps the layout: reopened, the page renders no 3D frame at all.
  const link = await page.evaluate(() => window.voxcast.urlState.link());
  assert.match(link, /layout=slices(&|$)/, link);
  await page.goto(link);
  await page.waitForFunction(() => window.voxcast.ready && ['i', 'j', 'k'].every((a) => window.voxcast.slices?.last[a]));
  assert.deepEqual(await page.evaluate(() => ({ frames: window.voxcast.frames, busy: window.voxcast.renderer.busy, layout: document.getElementById('layout').value })),
    { frames: 0, busy: false, layout: 'slices' });
  // Back to the 3D view: a full frame comes (none was rendered since the link was opened).
  await page.selectOption('#layout', '3d+slices');
  await nextFullFrame(page, 0);
  assert.deepEqual(viewer.consoleErrors, []);
});

test('each slice has the patient direction at its edges, as the server\'s X-Orientation-Labels say', async () => {
  await page.goto(`${viewer.base}/?volume=${ctId}&layout=3d%2Bslices`);
  await page.waitForFunction(() => window.voxcast.ready && ['i', 'j', 'k'].every((a) => window.voxcast.slices?.last[a]));
  for (const axis of ['i', 'j', 'k']) {
    const shown = await page.$$eval(`#slices canvas[data-axis="${axis}"] ~ .edge-label`, (els) => Object.fromEntries(els.map((e) => [e.classList[1], e.textContent])));
    const header = await page.evaluate(async ([a, v]) => (await fetch(`api/slice?volume=${v}&axis=${a}&index=0`)).headers.get('x-orientation-labels'), [axis, ctId]);
    const server = Object.fromEntries(header.split(' ').map((p) => p.split('=')));
    assert.deepEqual(shown, server, `${axis}: the page's letters and the server's`);
  }
  // The CT is stored in LPS voxel order: the axial slice is the radiological display.
  const axial = await page.$$eval('#slices canvas[data-axis="k"] ~ .edge-label', (els) => els.map((e) => e.textContent));
  assert.deepEqual(axial, ['R', 'L', 'A', 'P']);
});

test('the neurological convention mirrors the axial and coronal slices, as the server\'s do, and the link keeps it', async () => {
  await page.goto(`${viewer.base}/?volume=${ctId}&layout=3d%2Bslices`);
  await page.waitForFunction(() => window.voxcast.ready && ['i', 'j', 'k'].every((a) => window.voxcast.slices?.last[a]));
  const before = await page.evaluate(() => Object.fromEntries(['i', 'j', 'k'].map((a) => [a, { ...window.voxcast.slices.last[a], grey: Array.from(window.voxcast.slices.last[a].grey) }])));
  await page.selectOption('#slice-convention', 'neurological');
  await page.waitForFunction(() => ['i', 'j', 'k'].every((a) => window.voxcast.slices.last[a]?.convention === 'neurological'));
  await allMatch('neurological');
  const after = await page.evaluate(() => Object.fromEntries(['i', 'j', 'k'].map((a) => [a, Array.from(window.voxcast.slices.last[a].grey)])));
  for (const axis of ['i', 'j', 'k']) {
    const { width, grey } = before[axis];
    const mirrored = [];
    for (let r = 0; r < grey.length / width; r++) mirrored.push(...grey.slice(r * width, (r + 1) * width).reverse());
    // Sagittal (across i here) is the same in both conventions; axial and coronal are mirrored.
    assert.deepEqual(after[axis], axis === 'i' ? grey : mirrored, `${axis}`);
  }
  const axial = await page.$$eval('#slices canvas[data-axis="k"] ~ .edge-label', (els) => els.map((e) => e.textContent));
  assert.deepEqual(axial, ['L', 'R', 'A', 'P']);
  const link = await page.evaluate(() => window.voxcast.urlState.link());
  assert.match(link, /slice_convention=neurological/);
  await page.goto(link);
  await page.waitForFunction(() => window.voxcast.ready && ['i', 'j', 'k'].every((a) => window.voxcast.slices?.last[a]));
  assert.equal(await page.evaluate(() => window.voxcast.slices.convention), 'neurological');
  assert.equal(await page.inputValue('#slice-convention'), 'neurological');
  await allMatch('neurological, from the link');
});

/** Drags on slice `axis` from the centre of pixel `from` to that of pixel `to` (`[column, row]`). */
async function dragOnSlice(axis, from, to) {
  const a = await page.evaluate(([x, p]) => window.voxcast.slices.clientOf(x, ...p), [axis, from]);
  const b = await page.evaluate(([x, p]) => window.voxcast.slices.clientOf(x, ...p), [axis, to]);
  await page.mouse.move(a.x, a.y);
  await page.mouse.down();
  for (let s = 1; s <= 8; s++) await page.mouse.move(a.x + ((b.x - a.x) * s) / 8, a.y + ((b.y - a.y) * s) / 8);
  await page.mouse.up();
  return page.evaluate(() => window.voxcast.slices.measurement);
}

test('a drag measures a distance in mm and a circle\'s values in HU on a slice; the link keeps it', async () => {
  await page.goto(`${viewer.base}/?volume=${ctId}&layout=3d%2Bslices`);
  await page.waitForFunction(() => window.voxcast.ready && ['i', 'j', 'k'].every((a) => window.voxcast.slices?.last[a]));
  const windowBefore = await page.evaluate(() => ({ ...window.voxcast.slices.window }));
  await page.selectOption('#slice-tool', 'distance');
  // The axial slice of this CT (LPS voxel order, 1 x 1 mm pixels): 20 pixels along i.
  const d = await dragOnSlice('k', [10, 20], [30, 20]);
  assert.equal(d.kind, 'distance');
  const [c0, r0, c1, r1] = d.points;
  assert.ok(Math.abs(d.result[0] - Math.hypot(c1 - c0, r1 - r0)) < 1e-4, `mm from the points: ${d.result[0]}`);
  assert.ok(Math.abs(d.result[0] - 20) < 0.5, `about 20 mm: ${d.result[0]}`);
  assert.match(await page.textContent('#slice-measure'), /^distance \d+\.\d mm \(axial \d+\)$/);
  assert.deepEqual(await page.evaluate(() => ({ ...window.voxcast.slices.window })), windowBefore, 'a measuring drag leaves the window');

  await page.selectOption('#slice-tool', 'circle');
  const c = await dragOnSlice('k', [23, 21], [27, 23]);
  assert.equal(c.kind, 'circle');
  // Independently: the voxels of this slice whose centres lie in the circle, by the CT's formula.
  const k = c.index;
  const [cx, cy, ex, ey] = c.points;
  const radius = Math.hypot(ex - cx, ey - cy);
  const values = [];
  for (let j = 0; j < 44; j++) for (let i = 0; i < 48; i++) {
    if (Math.hypot(i + 0.5 - cx, j + 0.5 - cy) > radius) continue;
    const r = Math.hypot(i - 23.5, j - 21.5, (k - 17.5) * 1.5);
    values.push((r < 6 ? 1000 : r < 15 ? 40 : -1000) + ((i * 7 + j * 3 + k) % 21) - 10);
  }
  const mean = values.reduce((s, v) => s + v, 0) / values.length;
  const sd = Math.sqrt(values.reduce((s, v) => s + (v - mean) ** 2, 0) / (values.length - 1));
  const [count, gotMean, gotSd, min, max] = c.result;
  assert.ok(values.length > 20, `a circle of ${values.length} voxels`);
  assert.equal(count, values.length);
  assert.ok(Math.abs(gotMean - mean) < 1e-6 && Math.abs(gotSd - sd) < 1e-6, `mean ${gotMean} sd ${gotSd} against ${mean} ${sd}`);
  assert.deepEqual([min, max], [Math.min(...values), Math.max(...values)]);
  const text = await page.textContent('#slice-measure');
  assert.match(text, new RegExp(`^circle r \\d+\\.\\d mm \\(axial ${k + 1}\\): ${values.length} voxels, mean .* HU, min .*, max .* HU$`));

  await page.screenshot({ path: path.join(ARTIFACTS, 'slices-measure.png') });
  const link = await page.evaluate(() => window.voxcast.urlState.link());
  assert.match(link, /measure=circle%2Ck%2C/);
  await page.goto(link);
  await page.waitForFunction(() => window.voxcast.ready && window.voxcast.slices?.measurement);
  assert.equal(await page.textContent('#slice-measure'), text, 'the link reopens the same measurement');
  await page.selectOption('#slice-tool', 'window');
});

test('a click on the 3D view places the slices at the point it shows; a click beside the volume says so', async () => {
  await page.selectOption('#layout', '3d+slices');
  const before = await page.evaluate(() => ({ ...window.voxcast.slices.index }));
  const box = await page.locator('#canvas').boundingBox();
  await page.mouse.click(box.x + box.width / 2, box.y + box.height / 2);
  await page.waitForFunction(() => window.voxcast.pick);
  const pick = await page.evaluate(() => window.voxcast.pick);
  const index = await page.evaluate(() => ({ ...window.voxcast.slices.index }));
  assert.deepEqual(index, { i: Math.round(pick.voxel[0]), j: Math.round(pick.voxel[1]), k: Math.round(pick.voxel[2]) },
    JSON.stringify({ pick, before }));
  // The centre pixel's ray passes through the ball's centre (the view's target): the hit is on
  // the ball (soft tissue 15 mm, bone 6 mm around voxel (23.5, 21.5, 17.5), spacing 1, 1, 1.5),
  // in front of its centre, where the picture shows something.
  const [di, dj, dk] = [pick.voxel[0] - 23.5, pick.voxel[1] - 21.5, (pick.voxel[2] - 17.5) * 1.5];
  const r = Math.hypot(di, dj, dk);
  assert.ok(r > 0.5 && r < 15.5, `${r} mm from the ball's centre: ${JSON.stringify(pick)}`);
  assert.ok(pick.value > -500, `the hit shows tissue, not air: ${pick.value} HU`);
  assert.match(await page.textContent('#pick-readout'), /picked \(.+\) mm LPS, voxel \(\d+, \d+, \d+\), value .+ HU/);
  await page.screenshot({ path: path.join(ARTIFACTS, 'slices-picked.png') });
  // The link keeps the slices there.
  const link = await page.evaluate(() => new URL(window.location.href).searchParams.get('slices'));
  assert.equal(link, [index.i, index.j, index.k].join(','));
  // A second point on the ball: the distance between the two, in mm of patient space, and the
  // link keeps both points.
  await page.mouse.click(box.x + box.width / 2 + 25, box.y + box.height / 2 - 15);
  await page.waitForFunction((first) => window.voxcast.pick && window.voxcast.pick.voxel.join() !== first, pick.voxel.join());
  const two = await page.evaluate(() => window.voxcast.picked);
  assert.equal(two.length, 2);
  const mm = Math.hypot(...two[0].map((c, n) => c - two[1][n]));
  assert.ok(mm > 1, `${mm} mm between the picks`);
  assert.match(await page.textContent('#pick-readout'), new RegExp(`; ${mm.toFixed(1).replace('.', '\\.')} mm from the previous point`));
  const picked = await page.evaluate(() => new URL(window.location.href).searchParams.get('picked'));
  assert.equal(picked.split(';').length, 2, picked);
  const at = await page.evaluate(() => ({ ...window.voxcast.slices.index }));
  const twoPoints = page.url();
  // Beside the volume: nothing is picked and the slices stay.
  await page.mouse.click(box.x + 3, box.y + 3);
  await page.waitForFunction(() => window.voxcast.pick === null);
  assert.deepEqual(await page.evaluate(() => ({ ...window.voxcast.slices.index })), at);
  assert.equal(await page.evaluate(() => new URL(window.location.href).searchParams.get('picked')), null);
  assert.match(await page.textContent('#pick-readout'), /nothing shows there/);
  // The link with two points reopens the slices there and the distance between them.
  await page.goto(twoPoints);
  await nextFullFrame(page, 0);
  await page.waitForFunction(() => ['i', 'j', 'k'].every((a) => window.voxcast.slices?.last[a]));
  assert.deepEqual(await page.evaluate(() => ({ ...window.voxcast.slices.index })), at);
  assert.match(await page.textContent('#pick-readout'), new RegExp(`; ${mm.toFixed(1).replace('.', '\\.')} mm from the previous point`));
});
