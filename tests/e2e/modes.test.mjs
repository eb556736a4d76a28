// End-to-end test of the viewer's view tools (web/static/modes.js, refine.js): a MIP and a MinIP
// (which spans the body) against the server's PNGs, a crop box and a clip plane (the image
// changes and matches the server, Shift + drag moves the plane), idle refinement converging with
// its pass count shown and equal to the server's `passes=N`, and an interaction cancelling it.
// Set-up and helpers: harness.mjs.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import path from 'node:path';
import {
  ARTIFACTS, FRAME_MS, MAX_MEAN_DIFF, MAX_CHANNEL_DIFF,
  startViewer, nextFullFrame, snapshot, changedSinceSnapshot, compareWithServer,
} from './harness.mjs';

let viewer;
let page;
let base;
let consoleErrors;

before(async () => {
  // A smaller view keeps the passes quick on two shared cores.
  viewer = await startViewer({ viewport: { width: 900, height: 560 } });
  ({ page, base, consoleErrors } = viewer);
  await page.goto(`${base}/`);
  await nextFullFrame(page, 0);
});

after(async () => {
  await viewer?.stop();
});

const lastId = () => page.evaluate(() => window.voxcast.lastFull.id);

/** Sets a range or number input and fires `change`, as a released slider does. */
function setValue(id, value) {
  return page.$eval(`#${id}`, (el, v) => {
    el.value = v;
    el.dispatchEvent(new Event('input'));
    el.dispatchEvent(new Event('change'));
  }, value);
}

function assertMatchesServer(result, what) {
  console.log(`${what}: canvas vs server PNG ${result.size.join('x')}: mean |d| ${result.mean.toFixed(5)}, max ${result.max}`);
  assert.deepEqual(result.size, result.canvas);
  assert.ok(result.mean < MAX_MEAN_DIFF, `${what}: mean difference ${result.mean}, allowed ${MAX_MEAN_DIFF}`);
  assert.ok(result.max <= MAX_CHANNEL_DIFF, `${what}: largest difference ${result.max}, allowed ${MAX_CHANNEL_DIFF}`);
}

/** Whether every pixel of the canvas is grey (r = g = b). */
const allGrey = () => page.evaluate(() => {
  const c = document.getElementById('canvas');
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  for (let i = 0; i < d.length; i += 4) if (d[i] !== d[i + 1] || d[i] !== d[i + 2]) return false;
  return true;
});

test('a MIP in the viewer equals the server MIP PNG', async () => {
  let id = await lastId();
  await snapshot(page);
  await page.selectOption('#mode', 'mip');
  const mip = await nextFullFrame(page, id);
  assert.equal(await page.evaluate(() => window.voxcast.lastFull.params.mode), 'mip');
  assert.ok(await changedSinceSnapshot(page) > 1, 'the MIP differs from compositing');
  assert.ok(await allGrey(), 'a MIP is grey');
  assertMatchesServer(await compareWithServer(page), 'MIP');
  console.log(`MIP frame ${mip.width}x${mip.height} in ${mip.ms.toFixed(0)} ms, ${mip.samplesLeapt} samples leapt`);
  // Window/level narrows the grey range; the server agrees.
  id = mip.id;
  await page.fill('#level', '120');
  await page.fill('#window', '80');
  await page.$eval('#window', (el) => el.dispatchEvent(new Event('change')));
  await nextFullFrame(page, id);
  assert.deepEqual(await page.evaluate(() => window.voxcast.lastFull.params.window), [120, 80]);
  assertMatchesServer(await compareWithServer(page), 'MIP with window/level');
  await page.screenshot({ path: path.join(ARTIFACTS, 'modes-mip.png') });
});

test('a MinIP shows the body, not the air around it, and equals the server MinIP PNG', async () => {
  let id = await lastId();
  await page.selectOption('#mode', 'minip');
  id = (await nextFullFrame(page, id)).id;
  // The full range (the MIP test left a narrow window): the fields emptied.
  await page.fill('#level', '');
  await page.fill('#window', '');
  await page.$eval('#window', (el) => el.dispatchEvent(new Event('change')));
  const f = await nextFullFrame(page, id);
  assert.deepEqual(await page.evaluate(() => [window.voxcast.lastFull.params.mode, window.voxcast.lastFull.params.window]), ['minip', null]);
  assert.ok(await allGrey(), 'a MinIP is grey');
  // Over the whole ray every pixel would be the air's minimum, black at the full range; the
  // body's span shows its lowest tissue instead.
  const shown = await page.evaluate(() => {
    const c = document.getElementById('canvas');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i] > 8) n++;
    return n;
  });
  assert.ok(shown > 0.1 * f.width * f.height, `${shown} of ${f.width * f.height} pixels brighter than 8`);
  assertMatchesServer(await compareWithServer(page), 'MinIP');
  await page.screenshot({ path: path.join(ARTIFACTS, 'modes-minip.png') });
  id = f.id;
  await page.selectOption('#mode', 'composite');
  await nextFullFrame(page, id);
});

test('a crop box and a clip plane change the image and match the server', async () => {
  let id = await lastId();
  await page.selectOption('#mode', 'composite');
  id = (await nextFullFrame(page, id)).id;
  await snapshot(page);
  await setValue('crop_y1', 0.55);
  const cropped = await nextFullFrame(page, id);
  const crop = await page.evaluate(() => window.voxcast.lastFull.params.crop);
  assert.deepEqual(crop, [0, 1, 0, 0.55, 0, 1]);
  const d = await changedSinceSnapshot(page);
  assert.ok(d > 1, `the crop changed the image (mean difference ${d})`);
  assertMatchesServer(await compareWithServer(page), 'crop box');
  // A clip plane, then Shift + drag on the view moves it.
  id = cropped.id;
  await page.selectOption('#clip', 'L');
  const clipped = await nextFullFrame(page, id);
  assert.deepEqual(await page.evaluate(() => window.voxcast.lastFull.params.clip), [1, 0, 0, 0]);
  assertMatchesServer(await compareWithServer(page), 'clip plane');
  await snapshot(page);
  const az = await page.evaluate(() => window.voxcast.params.azimuth);
  const box = await page.locator('#canvas').boundingBox();
  const [x, y] = [box.x + box.width / 2, box.y + box.height / 2];
  await page.keyboard.down('Shift');
  await page.mouse.move(x, y);
  await page.mouse.down();
  for (let i = 1; i <= 8; i++) await page.mouse.move(x, y - i * 12);
  await page.mouse.up();
  await page.keyboard.up('Shift');
  await nextFullFrame(page, clipped.id);
  const plane = await page.evaluate(() => window.voxcast.lastFull.params.clip);
  assert.ok(plane[3] > 0.1, `the drag moved the plane out: offset ${plane[3]}`);
  assert.equal(await page.evaluate(() => window.voxcast.params.azimuth), az, 'a plane drag does not orbit');
  assert.ok(await changedSinceSnapshot(page) > 0.2, 'the moved plane shows');
  assertMatchesServer(await compareWithServer(page), 'dragged clip plane');
  await page.screenshot({ path: path.join(ARTIFACTS, 'modes-crop.png') });
  // Back to the whole volume.
  const last = await lastId();
  await page.selectOption('#clip', '');
  await page.click('#crop_reset');
  await nextFullFrame(page, last, 'true');
});

test('idle refinement converges (under half a level per pass) within its budget, shows the count, equals the server, and a drag cancels it', async () => {
  // The largest budget the viewer offers; on this scene (phantom, step 1.5, jittered) the passes
  // converge well before it, so reaching it is a failure.
  await page.selectOption('#pass_budget', '64');
  let id = await lastId();
  await setValue('step', 1.5);
  id = (await nextFullFrame(page, id)).id;
  const started = Date.now();
  await page.check('#jitter');
  const full = await nextFullFrame(page, id);
  await page.waitForFunction((fid) => window.voxcast.refine?.frame === fid && window.voxcast.refine.done, full.id, { timeout: 4 * FRAME_MS, polling: 100 });
  const r = await page.evaluate(() => window.voxcast.refine);
  console.log(`refinement: ${r.passes} passes in ${Date.now() - started} ms (frame ${full.ms.toFixed(0)} ms), last change ${r.change.toFixed(3)} / 255, converged ${r.converged}`);
  assert.ok(r.converged && r.change < 0.5, `converged under 0.5 / 255 per pass: ${JSON.stringify(r)}`);
  assert.ok(r.passes >= 2 && r.passes < 64, `${r.passes} passes, within the budget of 64`);
  assert.equal(await page.textContent('#passes'), `${r.passes} (converged), change ${r.change.toFixed(2)} / 255`);
  assert.match(await page.textContent('#status'), new RegExp(`· ${r.passes} passes$`));
  // The canvas is the server's `passes=N` of the same view.
  const cmp = await page.evaluate(async (n) => {
    const { serverRender } = await import('./api.js');
    const v = window.voxcast;
    const c = document.getElementById('canvas');
    const mine = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const volumeId = document.getElementById('volume').value.slice('server:'.length);
    const { bitmap, headers } = await serverRender(volumeId, { ...v.refine.params, passes: n });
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
    return { size: [bitmap.width, bitmap.height], canvas: [c.width, c.height], mean: sum / theirs.length, max, headers };
  }, r.passes);
  assertMatchesServer(cmp, `${r.passes} refined passes`);
  await page.screenshot({ path: path.join(ARTIFACTS, 'modes-refined.png') });
  // A new refinement, cancelled by a drag at once.
  await page.selectOption('#pass_budget', '64');
  id = await lastId();
  await setValue('step', 1.4);
  const next = await nextFullFrame(page, id);
  // Drag while the first passes are in flight (this scene converges within a few passes).
  await page.waitForFunction((fid) => window.voxcast.refinement.state?.frame === fid && !window.voxcast.refinement.state.done, next.id, { timeout: FRAME_MS, polling: 20 });
  const box = await page.locator('#canvas').boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width / 2 + 30, box.y + box.height / 2, { steps: 3 });
  const cancelled = await page.evaluate(() => window.voxcast.refine);
  const shown = await page.textContent('#passes');
  await page.mouse.up();
  assert.ok(cancelled.cancelled && cancelled.passes < 64, JSON.stringify(cancelled));
  assert.match(shown, /stopped by an interaction/);
  await nextFullFrame(page, next.id);
  assert.deepEqual(consoleErrors, []);
});
