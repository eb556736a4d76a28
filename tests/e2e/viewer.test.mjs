// End-to-end test of the browser viewer: the page loads, matches the server's PNG, orbits,
// edits, switches pipelines, picks auto quality, renders a dropped file, runs its benchmark.
// Set-up and helpers: harness.mjs. VOXCAST_UPDATE_DOCS=1 also writes docs/viewer.png for the README.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { writeFileSync, copyFileSync } from 'node:fs';
import path from 'node:path';
import {
  ROOT, ARTIFACTS, FRAME_MS, dragUntilCoarse, MAX_MEAN_DIFF, MAX_CHANNEL_DIFF,
  startViewer, nextFullFrame, settledFullFrame, snapshot, changedSinceSnapshot, litPixels, compareWithServer,
} from './harness.mjs';

let viewer;
let page;
let base;
let browser;
let consoleErrors;

before(async () => {
  viewer = await startViewer();
  ({ page, base, browser, consoleErrors } = viewer);
});

after(async () => {
  await viewer?.stop();
});

test('the page loads without console errors and shows a full-quality frame in time', async () => {
  const started = Date.now();
  await page.goto(`${base}/`);
  const frame = await nextFullFrame(page, 0);
  const elapsed = Date.now() - started;
  console.log(`first full-quality frame ${frame.width}x${frame.height} after ${elapsed} ms (render ${frame.ms.toFixed(0)} ms, ${frame.workers} workers)`);
  const volume = await page.evaluate(() => window.voxcast.volume);
  assert.deepEqual(volume.dims, [128, 128, 60], 'the server default (head phantom) is loaded through its data endpoint');
  assert.match(await page.$eval('#volume', (el) => el.value), /^server:/);
  assert.ok(frame.samples > 0 && frame.samplesShaded > 0);
  const lit = await litPixels(page);
  assert.ok(lit > 1000, `the phantom is visible (${lit} lit pixels)`);
  // The README's screenshot: the 3D view with the three slices (and the orientation labels).
  await page.selectOption('#layout', '3d+slices');
  await page.waitForFunction(() => !document.getElementById('slices').hidden
    && ['i', 'j', 'k'].every((a) => window.voxcast.slices.last[a]), null, { timeout: FRAME_MS });
  await settledFullFrame(page);
  // Orientation labels at the 3D view's edges (not the slices'), clear of the toolbar.
  const labels = await page.evaluate(() => {
    const c = document.getElementById('canvas').getBoundingClientRect();
    const t = document.getElementById('toolbar').getBoundingClientRect();
    return [...document.querySelectorAll('.orientation-label')].map((el) => {
      const r = el.getBoundingClientRect();
      const clear = r.left >= t.right || r.right <= t.left || r.top >= t.bottom || r.bottom <= t.top;
      return [el.textContent, +((r.left + r.width / 2 - c.left) / c.width).toFixed(2), +((r.top + r.height / 2 - c.top) / c.height).toFixed(2), clear];
    });
  });
  console.log(`labels (text, x, y on the 3D canvas, clear of the toolbar): ${JSON.stringify(labels)}`);
  assert.deepEqual(labels.map((l) => l[0]), ['R', 'L', 'S', 'I'], 'orientation labels at the left, right, top and bottom edges');
  const [left, right, top, bottom] = labels;
  assert.ok(left[1] < 0.1 && right[1] > 0.9 && top[2] < 0.15 && bottom[2] > 0.85, 'at the 3D canvas\'s edges');
  assert.ok(Math.abs(top[1] - 0.5) < 0.1 && Math.abs(bottom[1] - 0.5) < 0.1 && labels.every((l) => l[3]), 'centred, clear of the toolbar');
  await page.screenshot({ path: path.join(ARTIFACTS, 'viewer.png') });
  if (process.env.VOXCAST_UPDATE_DOCS === '1') copyFileSync(path.join(ARTIFACTS, 'viewer.png'), path.join(ROOT, 'docs/viewer.png'));
  await page.selectOption('#layout', '3d');
  await settledFullFrame(page);
  assert.deepEqual(consoleErrors, []);
});

test('the canvas equals the server PNG of the same view within tolerance', async () => {
  const result = await compareWithServer(page);
  console.log(`canvas vs server PNG ${result.size.join('x')}: mean |d| ${result.mean.toFixed(5)}, max ${result.max}, ${result.differing} channels differ`);
  assert.deepEqual(result.size, result.canvas);
  assert.ok(result.mean < MAX_MEAN_DIFF, `mean difference ${result.mean}, allowed ${MAX_MEAN_DIFF}`);
  assert.ok(result.max <= MAX_CHANNEL_DIFF, `largest difference ${result.max}, allowed ${MAX_CHANNEL_DIFF}`);
  // The page's own switch shows the same comparison.
  const id = await page.evaluate(() => window.voxcast.lastFull.id);
  await page.check('#compare');
  await page.waitForFunction((fid) => window.voxcast.compare && (window.voxcast.compare.frame === fid || window.voxcast.compare.error), id, { timeout: FRAME_MS });
  const cmp = await page.evaluate(() => window.voxcast.compare);
  assert.equal(cmp.error, undefined, cmp.error);
  assert.ok(cmp.mean < MAX_MEAN_DIFF && cmp.max <= MAX_CHANNEL_DIFF, JSON.stringify(cmp));
  assert.ok(await page.isVisible('#diff-canvas'));
  await page.uncheck('#compare');
});

test('a drag orbits the view: coarse frames while dragging, then a full-quality frame', async () => {
  const before = await page.evaluate(() => ({ id: window.voxcast.lastFull.id, az: window.voxcast.params.azimuth, n: window.voxcast.history.length }));
  await snapshot(page);
  // Drags until a coarse frame has been shown (not for a fixed time: how fast one comes depends
  // on the machine's load).
  await dragUntilCoarse(page, await page.evaluate(() => window.voxcast.lastFrame.id), 1, { minMoves: 20 });
  const frame = await nextFullFrame(page, before.id);
  const after = await page.evaluate(() => window.voxcast.params.azimuth);
  assert.notEqual(after, before.az);
  const d = await changedSinceSnapshot(page);
  assert.ok(d > 1, `the image changed (mean difference ${d})`);
  const coarse = await page.evaluate((n) => window.voxcast.history.slice(n).filter((f) => f.quality === 'coarse'), before.n);
  assert.ok(coarse.length > 0, 'coarse frames were shown while dragging');
  const ms = coarse.map((f) => f.ms).sort((a, b) => a - b);
  console.log(`while dragging: ${coarse.length} coarse frames ${coarse[0].width}x${coarse[0].height} step ${coarse[0].step}, median ${ms[ms.length >> 1].toFixed(1)} ms; at rest: ${frame.width}x${frame.height} ${frame.ms.toFixed(1)} ms`);
});

test('a transfer-function edit changes the image', async () => {
  const id = await page.evaluate(() => window.voxcast.lastFull.id);
  await snapshot(page);
  // Drag the head preset's 0.3 point (features) up: more opaque. (Ticking the compare switch
  // scrolled the panel, so bring the editor back into view first.)
  await page.locator('#tf').scrollIntoViewIfNeeded();
  const p = await page.evaluate(() => window.voxcast.editor.pointClient(3));
  await page.mouse.move(p.x, p.y);
  await page.mouse.down();
  await page.mouse.move(p.x, p.y - 25, { steps: 5 });
  await page.mouse.up();
  await nextFullFrame(page, id);
  const tf = await page.evaluate(() => window.voxcast.editor.value());
  assert.ok(tf.opacity[3].alpha > 0.1, `point 3 raised: ${JSON.stringify(tf.opacity[3])}`);
  const d = await changedSinceSnapshot(page);
  assert.ok(d > 0.5, `the image changed (mean difference ${d})`);
});

test('switching the pipeline changes the reported intermediate bytes', async () => {
  let id = await page.evaluate(() => window.voxcast.lastFull.id);
  const fused = await page.evaluate(() => window.voxcast.lastFrame);
  assert.equal(fused.pipeline, 'fused');
  assert.equal(fused.intermediateBytes, 0);
  await page.selectOption('#pipeline', 'levoy');
  const levoy = await nextFullFrame(page, id, "f.pipeline === 'levoy'");
  assert.equal(levoy.intermediateBytes, 128 * 128 * 60 * 4, 'RGBO volume of 4 bytes a voxel');
  // Each frame's RGBO volume is built by one worker for all (a frame with the key of an earlier
  // one, such as a preview's, reuses it and builds none).
  const builds = await page.evaluate((n) => window.voxcast.history.filter((f) => f.id > n && f.pipeline === 'levoy')
    .map((f) => f.rgboBuilds), id);
  assert.ok(builds.every((b) => b <= 1) && builds.includes(1), `RGBO builds per Levoy frame: ${builds}`);
  assert.match(await page.textContent('tr[data-figure="intermediate data"]'), /MiB, shared by the workers/);
  id = levoy.id;
  await page.selectOption('#pipeline', 'fused');
  const back = await nextFullFrame(page, id, "f.pipeline === 'fused'");
  assert.equal(back.intermediateBytes, 0);
  assert.match(await page.textContent('tr[data-figure="intermediate data"]'), /none/);
});

test('quality auto picks a fused reconstruction and step for the budget and says so', async () => {
  let id = await page.evaluate(() => window.voxcast.lastFull.id);
  await page.selectOption('#quality', 'auto');
  const auto = await nextFullFrame(page, id, 'f.auto !== null');
  assert.equal(auto.pipeline, 'fused');
  assert.ok(auto.auto.step >= 0.05 && auto.auto.step <= 4, `step ${auto.auto.step}`);
  assert.equal(auto.step, auto.auto.step);
  assert.match(await page.textContent('tr[data-figure="quality"]'), /auto: (eq6|central|bspline|catmull-rom) at step /);
  assert.ok(await page.isDisabled('#step'), 'auto chooses the step');
  id = auto.id;
  await page.selectOption('#quality', 'manual');
  const manual = await nextFullFrame(page, id, 'f.auto === null');
  assert.equal(manual.step, await page.evaluate(() => window.voxcast.params.step));
  assert.ok(!(await page.isDisabled('#step')));
});

/** A 40x36x32 NRRD (uint16, gzip-free raw): a bright ball in a dim box. */
function ballNrrd([nx, ny, nz] = [40, 36, 32]) {
  const header = `NRRD0004\ntype: uint16\ndimension: 3\nsizes: ${nx} ${ny} ${nz}\nspacings: 1 1 1.25\nencoding: raw\nendian: little\ncontent: e2e ball\n\n`;
  const data = Buffer.alloc(nx * ny * nz * 2);
  let i = 0;
  for (let z = 0; z < nz; z++) for (let y = 0; y < ny; y++) for (let x = 0; x < nx; x++) {
    const r = Math.hypot(x - nx / 2, y - ny / 2, (z - nz / 2) * 1.25);
    data.writeUInt16LE(r < 12 ? 4000 : 500, 2 * i++);
  }
  return Buffer.concat([Buffer.from(header, 'latin1'), data]);
}

test('a dropped NRRD file renders', async () => {
  const id = await page.evaluate(() => window.voxcast.lastFull.id);
  const bytes = ballNrrd();
  writeFileSync(path.join(ARTIFACTS, 'ball.nrrd'), bytes);
  await page.evaluate(async (b64) => {
    const bin = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const dt = new DataTransfer();
    dt.items.add(new File([bin], 'ball.nrrd'));
    window.dispatchEvent(new DragEvent('dragover', { dataTransfer: dt, cancelable: true }));
    window.dispatchEvent(new DragEvent('drop', { dataTransfer: dt, cancelable: true }));
  }, bytes.toString('base64'));
  const frame = await nextFullFrame(page, id);
  const volume = await page.evaluate(() => window.voxcast.volume);
  assert.deepEqual(volume.dims, [40, 36, 32]);
  assert.equal(volume.voxel_type, 'u16');
  assert.deepEqual(volume.range, [500, 4000]);
  assert.ok(frame.samplesComposited > 0);
  const lit = await litPixels(page);
  assert.ok(lit > 1000, `the ball is visible (${lit} lit pixels)`);
  await page.screenshot({ path: path.join(ARTIFACTS, 'viewer-dropped-nrrd.png') });
  assert.deepEqual(consoleErrors, []);
});

test('a file parses off the page: while its load waits in the loading worker, the page orbits', async () => {
  const before = await page.evaluate(() => window.voxcast.volume.dims);
  const dims = [24, 28, 20];
  await page.evaluate(() => window.voxcast.loader.hold(true));
  try {
    await page.evaluate(async (b64) => {
      const bin = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
      const dt = new DataTransfer();
      dt.items.add(new File([bin], 'small-ball.nrrd'));
      window.dispatchEvent(new DragEvent('drop', { dataTransfer: dt, cancelable: true }));
    }, ballNrrd(dims).toString('base64'));
    // The load is in the worker, waiting; the page's thread is free: a drag orbits the volume shown.
    await page.waitForFunction(() => window.voxcast.loader.heldLoads === 1, null, { timeout: FRAME_MS });
    const id = await page.evaluate(() => window.voxcast.lastFrame.id);
    const { frames } = await dragUntilCoarse(page, id, 3);
    assert.ok(frames.length >= 3, `coarse frames while the load waits: ${frames.length}`);
    assert.deepEqual(await page.evaluate(() => window.voxcast.volume.dims), before, 'still the volume shown before');
  } finally {
    await page.evaluate(() => window.voxcast.loader.hold(false));
  }
  // Let go, the load ends: the new volume is the one shown and rendered.
  await page.waitForFunction((d) => JSON.stringify(window.voxcast.volume?.dims) === JSON.stringify(d), dims, { timeout: FRAME_MS });
  const shown = await page.evaluate(() => window.voxcast.history.length);
  await page.waitForFunction((n) => window.voxcast.history.slice(n).some((f) => f.quality !== 'coarse'), shown, { timeout: FRAME_MS });
  assert.ok(await litPixels(page) > 100, 'the small ball is drawn');
  assert.equal(await page.evaluate(() => window.voxcast.loader.heldLoads), 0);
  assert.deepEqual(consoleErrors, []);
});

test('the benchmark page reports wasm samples per second', async () => {
  // The viewer tab's own workers would share the two cores with the benchmark's.
  await page.goto('about:blank');
  const bench = await browser.newPage();
  bench.on('pageerror', (e) => consoleErrors.push(`bench page error: ${e.message}`));
  await bench.goto(`${base}/bench.html?repeats=2`);
  await bench.waitForFunction(() => window.benchResults, null, { timeout: 180_000, polling: 250 });
  const text = await bench.textContent('#results');
  console.log(text);
  const results = await bench.evaluate(() => window.benchResults);
  assert.ok(results.length >= 2 && results.every((r) => r.samplesPerSecond > 0 && r.samples > 0));
  writeFileSync(path.join(ARTIFACTS, 'bench.json'), JSON.stringify(results, null, 2));
  await bench.close();
  assert.deepEqual(consoleErrors, []);
});
