// End-to-end test of the viewer page itself: never freezing (a preview first, a slow frame
// cancelled by a drag, auto quality never blocking a drag, Levoy's orbit reusing its RGBO volume),
// the URL round trip, high-DPI rendering, the 600 px layout, keyboard and pointer gestures, the
// editor's accessibility and editing, transfer-function files and the screenshot button.
// Prints the time to the first preview, drag fps and Levoy's orbit fps with and without reuse.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { startViewer, nextFullFrame, compareWithServer, FRAME_MS } from './harness.mjs';

let viewer;
let page;
let base;
let browser;
let consoleErrors;

before(async () => {
  viewer = await startViewer({ viewport: { width: 900, height: 560 } });
  ({ page, base, browser, consoleErrors } = viewer);
});

after(async () => {
  await viewer?.stop();
});

const lastId = (p = page) => p.evaluate(() => window.voxcast.lastFrame?.id ?? 0);
const historyAfter = (id) => page.evaluate((n) => window.voxcast.history.filter((f) => f.id > n), id);

/** Sets a range or number input and fires its `change` (a discrete edit). */
function setValue(id, value) {
  return page.evaluate(([i, v]) => {
    const el = document.getElementById(i);
    el.value = v;
    el.dispatchEvent(new Event('change'));
  }, [id, String(value)]);
}

/** Drags across the canvas in `steps` moves `gap` ms apart; returns the drag's start and end (page clock). */
async function drag(p, steps, gap, dx = 6, dy = 1) {
  const box = await p.locator('#canvas').boundingBox();
  const [x, y] = [box.x + box.width / 2 - (steps * dx) / 2, box.y + box.height / 2];
  await p.mouse.move(x, y);
  const start = await p.evaluate(() => performance.now());
  await p.mouse.down();
  for (let i = 1; i <= steps; i++) {
    await p.mouse.move(x + i * dx, y + i * dy);
    await p.waitForTimeout(gap);
  }
  const end = await p.evaluate(() => performance.now());
  await p.mouse.up();
  return { start, end };
}

/** A hash of the canvas's pixels, computed in the page. */
const canvasHash = (p) => p.evaluate(() => {
  const c = document.getElementById('canvas');
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let h = 2166136261;
  for (let i = 0; i < d.length; i++) h = Math.imul(h ^ d[i], 16777619);
  return `${c.width}x${c.height}:${(h >>> 0).toString(16)}`;
});

test('opening shows a quick preview before the full frame', async () => {
  await page.goto(`${base}/`);
  const full = await nextFullFrame(page, 0);
  const t = await page.evaluate(() => ({ ...window.voxcast.timeline, first: window.voxcast.history[0] }));
  console.log(`time to first preview ${t.preview.toFixed(0)} ms (${t.first.width}x${t.first.height}, step ${t.first.step}), `
    + `to the full frame ${t.full.toFixed(0)} ms (${full.width}x${full.height})`);
  assert.equal(t.first.quality, 'preview', 'the first frame shown is the preview');
  assert.ok(t.first.width * t.first.height * 4 <= full.width * full.height, 'the preview has at most a quarter of the pixels');
  assert.ok(t.preview < t.full);
  assert.deepEqual(consoleErrors, []);
});

test('a slow frame shows its progress and predicted time, and a drag cancels it at once', async () => {
  try {
    await slowFrameCancelledByADrag();
  } finally {
    // Back to a quick method (the drag's full frame would be slow again).
    await page.selectOption('#reconstruction', 'eq6');
    await setValue('step', 0.5);
    await nextFullFrame(page, await lastId(), 'f.step === 0.5');
  }
});

async function slowFrameCancelledByADrag() {
  const startId = await lastId();
  await page.selectOption('#reconstruction', 'catmull-rom');
  await setValue('step', 0.05);
  // Preview first, then the full frame progressively, with the indicator and a prediction.
  await page.waitForFunction(() => !document.getElementById('progress').hidden
    && window.voxcast.renderer.frame?.meta.quality === 'full', null, { timeout: FRAME_MS });
  const during = await page.evaluate(() => ({
    status: document.getElementById('status').textContent,
    warning: document.getElementById('cost-warning').hidden ? null : document.getElementById('cost-warning').textContent,
    predicted: window.voxcast.renderer.frame.meta.predictedMs,
    bands: window.voxcast.renderer.frame.bands,
    id: window.voxcast.renderer.frame.id,
  }));
  console.log(`slow frame: predicted ${(during.predicted / 1000).toFixed(1)} s in ${during.bands} bands; status "${during.status}"`);
  assert.match(during.status, /^rendering full \d+×\d+: \d+ %, .* of predicted /, 'the status shows progress, not a stale timing');
  assert.ok(during.warning && /Slow: about/.test(during.warning), `a warning for the slow method: ${during.warning}`);
  const before = await historyAfter(startId);
  assert.ok(before.some((f) => f.quality === 'preview'), 'a preview came first');
  // Let a few bands arrive, then drag: the first coarse frame must come within a band or two.
  await page.waitForFunction(() => window.voxcast.renderer.frame?.outstanding < window.voxcast.renderer.frame?.bands - 2, null, { timeout: FRAME_MS });
  const cancelled = await page.evaluate(() => window.voxcast.renderer.cancelledBands);
  const { start } = await drag(page, 6, 40);
  await page.waitForFunction((n) => window.voxcast.history.some((f) => f.id > n && f.quality === 'coarse'), startId, { timeout: FRAME_MS });
  const after = await historyAfter(startId);
  const firstCoarse = after.find((f) => f.quality === 'coarse');
  const latency = firstCoarse.at - start;
  const state = await page.evaluate(() => ({ isolated: window.voxcast.renderer.wanted !== null, cancelled: window.voxcast.renderer.cancelledBands }));
  console.log(`a drag during the slow frame: first coarse frame after ${latency.toFixed(0)} ms (${firstCoarse.width}x${firstCoarse.height}, step ${firstCoarse.step}); `
    + `${state.cancelled - cancelled} bands stopped mid-band (cross-origin isolated: ${state.isolated})`);
  assert.ok(!after.some((f) => f.id === during.id), 'the slow frame was cancelled, never finished');
  assert.ok(state.isolated, 'the page shares its frame id with the workers');
  assert.ok(state.cancelled > cancelled, 'the bands in flight stopped in the middle');
  assert.ok(latency < 2000, `coarse frame after ${latency} ms`);
}

test('quality auto at 30 dB never blocks a drag: coarse frames keep coming and honour the coarse setting', async () => {
  await page.selectOption('#quality', 'auto');
  await page.waitForFunction(() => window.voxcast.lastFrame?.auto, null, { timeout: FRAME_MS });
  const pick = await page.evaluate(() => window.voxcast.lastFrame.auto);
  const id = await lastId();
  const { start, end } = await drag(page, 24, 40);
  const frames = (await historyAfter(id)).filter((f) => f.quality === 'coarse' && f.at <= end + 50);
  assert.ok(frames.length >= 3, `${frames.length} coarse frames`);
  const times = [start, ...frames.map((f) => f.at)];
  const gaps = times.slice(1).map((t, i) => t - times[i]);
  const worst = Math.max(...gaps);
  const fps = (frames.length * 1000) / (end - start);
  console.log(`auto (${pick.reconstruction} at step ${pick.step}): drag ${fps.toFixed(1)} fps, ${frames.length} coarse frames, `
    + `worst interval ${worst.toFixed(0)} ms, coarse step ${frames[0].step}, ${frames[0].width}x${frames[0].height}`);
  for (const f of frames) {
    assert.equal(f.auto.step, pick.step);
    assert.equal(f.step, Math.min(4, pick.step * 2), 'coarse frames take the step x 2 of the coarse setting');
  }
  assert.ok(worst < 3000, `coarse frames at most ${worst} ms apart`);
  await page.selectOption('#quality', 'manual');
  await nextFullFrame(page, await lastId(), 'f.auto === null');
});

test('Levoy orbits on one RGBO volume while the light is kept (orbit fps printed before and after)', async () => {
  let id = await lastId();
  await page.selectOption('#pipeline', 'levoy');
  await nextFullFrame(page, id, "f.pipeline === 'levoy'");
  const orbit = async (keep) => {
    await page.setChecked('#levoy_fixed_light', keep);
    const from = await lastId();
    const { start, end } = await drag(page, 20, 45);
    await nextFullFrame(page, from);
    const coarse = (await historyAfter(from)).filter((f) => f.quality === 'coarse' && f.at <= end + 50);
    return { fps: (coarse.length * 1000) / (end - start), coarse };
  };
  const rebuilt = await orbit(false);
  const kept = await orbit(true);
  const builds = (r) => r.coarse.filter((f) => f.rgboBuilds > 0).length;
  console.log(`Levoy orbit: ${rebuilt.fps.toFixed(1)} fps rebuilding the RGBO volume every frame (${builds(rebuilt)} of ${rebuilt.coarse.length} built), `
    + `${kept.fps.toFixed(1)} fps keeping the light (${builds(kept)} of ${kept.coarse.length} built); `
    + `coarse frames ${kept.coarse[0].width}x${kept.coarse[0].height} at step ${kept.coarse[0].step}`);
  assert.ok(rebuilt.coarse.length >= 2 && kept.coarse.length >= 2);
  assert.equal(builds(rebuilt), rebuilt.coarse.length, 'with a headlight every orbit step rebuilds');
  assert.ok(builds(kept) <= 1, 'keeping the light, the orbit builds at most once');
  assert.ok(kept.coarse.every((f) => f.shadeAs !== null));
  id = await lastId();
  await page.selectOption('#pipeline', 'fused');
  await nextFullFrame(page, id, "f.pipeline === 'fused'");
});

test('the URL carries the view state: a link reopens the same picture', async () => {
  let id = await lastId();
  await drag(page, 5, 30, 8, 3);
  await page.locator('#canvas').hover();
  await page.mouse.wheel(0, -200);
  await nextFullFrame(page, id);
  id = await lastId();
  // Edit the transfer function: raise point 3.
  await page.locator('#tf').scrollIntoViewIfNeeded();
  const p = await page.evaluate(() => window.voxcast.editor.pointClient(3));
  await page.mouse.move(p.x, p.y);
  await page.mouse.down();
  await page.mouse.move(p.x, p.y - 20, { steps: 4 });
  await page.mouse.up();
  assert.ok(await page.evaluate(() => window.voxcast.editor.value().opacity[3].alpha > 0.1), 'point 3 raised');
  await page.selectOption('#projection', 'orthographic');
  const frame = await nextFullFrame(page, id);
  await page.waitForFunction((fid) => window.voxcast.lastFull.id === fid && location.search.includes('tf='), frame.id);
  const url = page.url();
  console.log(`link: ${url.length} characters`);
  for (const key of ['volume=', 'camera=', 'projection=orthographic', 'tf=']) assert.ok(url.includes(key), `${key} in ${url}`);
  const state = await page.evaluate(() => ({ p: window.voxcast.params, tf: window.voxcast.editor.value() }));
  const hash = await canvasHash(page);
  const other = await browser.newPage({ viewport: { width: 900, height: 560 } });
  other.on('pageerror', (e) => consoleErrors.push(`second page: ${e.message}`));
  await other.goto(url);
  await nextFullFrame(other, 0);
  const again = await other.evaluate(() => ({ p: window.voxcast.params, tf: window.voxcast.editor.value(), errors: window.voxcast.urlErrors }));
  assert.deepEqual(again.errors, []);
  for (const k of ['azimuth', 'elevation', 'zoom', 'projection', 'pipeline', 'step', 'reconstruction']) assert.equal(again.p[k], state.p[k], k);
  assert.deepEqual(again.tf, state.tf);
  assert.equal(await canvasHash(other), hash, 'the same pixels');
  await other.close();
  id = await lastId();
  await page.selectOption('#projection', 'perspective');
  await nextFullFrame(page, id);
});

test('keyboard: the 3D view takes focus, arrows orbit, + zooms, 0 resets', async () => {
  await page.focus('#canvas');
  assert.equal(await page.evaluate(() => document.activeElement.id), 'canvas');
  const a = await page.evaluate(() => ({ az: window.voxcast.params.azimuth, zoom: window.voxcast.params.zoom }));
  let id = await lastId();
  await page.keyboard.press('ArrowRight');
  await page.keyboard.press('Shift+ArrowUp');
  await page.keyboard.press('+');
  await nextFullFrame(page, id);
  const b = await page.evaluate(() => window.voxcast.params);
  assert.equal(Math.round(((a.az - b.azimuth + 360) % 360) * 1000) / 1000, 5, 'ArrowRight orbits 5°');
  assert.ok(Math.abs(b.zoom / a.zoom - 1.15) < 1e-9, '+ zooms');
  id = await lastId();
  await page.keyboard.press('0');
  await nextFullFrame(page, id);
  const [c, d] = await page.evaluate(() => [window.voxcast.params, window.voxcast.defaults]);
  assert.deepEqual([c.azimuth, c.elevation, c.zoom, c.target], [d.azimuth, d.elevation, d.zoom, d.target]);
});

test('pinch zooms and two fingers pan (touch pointers)', async () => {
  const box = await page.locator('#canvas').boundingBox();
  const [cx, cy] = [box.x + box.width / 2, box.y + box.height / 2];
  const before = await page.evaluate(() => structuredClone(window.voxcast.params));
  const touch = (type, id, x, y) => page.evaluate(([t, i, px, py]) => {
    document.getElementById('canvas').dispatchEvent(new PointerEvent(t, {
      pointerId: i, pointerType: 'touch', clientX: px, clientY: py, bubbles: true, cancelable: true, isPrimary: i === 11, button: 0, buttons: 1,
    }));
  }, [type, id, x, y]);
  await touch('pointerdown', 11, cx - 40, cy);
  await touch('pointerdown', 12, cx + 40, cy);
  for (let i = 1; i <= 5; i++) {
    await touch('pointermove', 11, cx - 40 - i * 10, cy);
    await touch('pointermove', 12, cx + 40 + i * 10, cy);
  }
  const pinched = await page.evaluate(() => structuredClone(window.voxcast.params));
  for (let i = 1; i <= 5; i++) {
    await touch('pointermove', 11, cx - 90 + i * 8, cy + i * 6);
    await touch('pointermove', 12, cx + 90 + i * 8, cy + i * 6);
  }
  await touch('pointerup', 11, cx, cy);
  await touch('pointerup', 12, cx, cy);
  const panned = await page.evaluate(() => structuredClone(window.voxcast.params));
  assert.ok(Math.abs(pinched.zoom / before.zoom - 180 / 80) < 1e-6, `pinch 80 → 180 px zooms 2.25x: ${pinched.zoom / before.zoom}`);
  assert.equal(pinched.azimuth, before.azimuth, 'a pinch does not rotate');
  assert.equal(pinched.elevation, before.elevation);
  assert.notDeepEqual(panned.target, pinched.target, 'two fingers moving together pan');
  assert.equal(panned.azimuth, before.azimuth);
  const id = await lastId();
  await page.click('#reset');
  await nextFullFrame(page, id);
});

test('the editor and the 3D view are in the accessibility tree with names; points are added only deliberately', async () => {
  const tree = await page.locator('body').ariaSnapshot();
  assert.match(tree, /application "3D view"/);
  assert.match(tree, /application "transfer function editor"/);
  assert.match(tree, /slider "edge emphasis/);
  const n = await page.evaluate(() => window.voxcast.editor.value().opacity.length);
  await page.locator('#tf').scrollIntoViewIfNeeded();
  const box = await page.locator('#tf').boundingBox();
  // A stray click on empty space adds nothing.
  await page.mouse.click(box.x + box.width * 0.62, box.y + 20);
  assert.equal(await page.evaluate(() => window.voxcast.editor.value().opacity.length), n);
  // A double-click adds an opacity point; keys select and remove it.
  await page.mouse.dblclick(box.x + box.width * 0.62, box.y + 20);
  assert.equal(await page.evaluate(() => window.voxcast.editor.value().opacity.length), n + 1);
  assert.match(await page.textContent('#tf-selected'), /^opacity point \d+ of \d+: value /);
  await page.keyboard.press('Delete');
  assert.equal(await page.evaluate(() => window.voxcast.editor.value().opacity.length), n);
  // A double-click on the colour bar adds a colour point; the colour control recolours it.
  const c = await page.evaluate(() => window.voxcast.editor.value().colour.length);
  const r = await page.evaluate(() => window.voxcast.editor.rampClient(0.55));
  await page.mouse.dblclick(r.x, r.y);
  const tf = await page.evaluate(() => window.voxcast.editor.value());
  assert.equal(tf.colour.length, c + 1);
  await page.locator('#tf-colour').fill('#ff0000');
  const i = tf.colour.findIndex((p) => Math.abs(p.x - 0.55) < 0.01);
  assert.deepEqual(await page.evaluate((k) => window.voxcast.editor.value().colour[k].rgb, i), [1, 0, 0]);
  // The value axis is in the volume's units (the phantom: 0 .. 255).
  const id = await lastId();
  await page.click('#tf-delete');
  assert.equal(await page.evaluate(() => window.voxcast.editor.value().colour.length), c);
  await nextFullFrame(page, id);
});

test('a transfer function saves and loads as JSON in the service body format', async () => {
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#tf-save')]);
  const body = JSON.parse(readFileSync(await download.path(), 'utf8'));
  const tf = await page.evaluate(() => window.voxcast.editor.value());
  assert.deepEqual(body, { transfer_function: tf });
  // The server renders that body.
  const res = await fetch(`${base}/api/render`, { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ ...body, width: 32, height: 32 }) });
  assert.equal(res.status, 200);
  const changed = { ...tf, opacity: tf.opacity.map((p, k) => (k === 2 ? { ...p, alpha: 0.5 } : p)) };
  const id = await lastId();
  await page.setInputFiles('#tf-file', { name: 'tf.json', mimeType: 'application/json', buffer: Buffer.from(JSON.stringify({ transfer_function: changed })) });
  await nextFullFrame(page, id);
  assert.deepEqual(await page.evaluate(() => window.voxcast.editor.value()), changed);
  await page.setInputFiles('#tf-file', { name: 'bad.json', mimeType: 'application/json', buffer: Buffer.from('{"opacity": [{"x": 2, "alpha": 0}]}') });
  await page.waitForFunction(() => /could not load bad.json/.test(document.getElementById('status').textContent));
  assert.deepEqual(await page.evaluate(() => window.voxcast.editor.value()), changed, 'a bad file changes nothing');
});

test('the screenshot button saves the canvas as a PNG', async () => {
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#screenshot')]);
  const png = readFileSync(await download.path());
  assert.deepEqual([...png.subarray(1, 4)].map((b) => String.fromCharCode(b)).join(''), 'PNG');
  const size = await page.evaluate(() => [document.getElementById('canvas').width, document.getElementById('canvas').height]);
  assert.deepEqual([png.readUInt32BE(16), png.readUInt32BE(20)], size);
  assert.deepEqual(consoleErrors, []);
});

test('high-DPI: at devicePixelRatio 2 the canvas has twice the CSS pixels (within the cap) and equals the server PNG', async () => {
  const hi = await browser.newPage({ viewport: { width: 800, height: 420 }, deviceScaleFactor: 2 });
  await hi.goto(`${base}/`);
  await nextFullFrame(hi, 0);
  const s = await hi.evaluate(async () => {
    const c = document.getElementById('canvas');
    const { backingSize, PIXEL_BUDGET } = await import('./canvas-size.js');
    return { w: c.width, h: c.height, cw: c.clientWidth, ch: c.clientHeight, dpr: devicePixelRatio, budget: PIXEL_BUDGET, big: backingSize(2000, 1500, 3) };
  });
  console.log(`dpr ${s.dpr}: canvas ${s.cw}x${s.ch} CSS px, backing ${s.w}x${s.h}; 2000x1500 at dpr 3 → ${s.big.width}x${s.big.height} (budget ${s.budget})`);
  assert.equal(s.dpr, 2);
  assert.deepEqual([s.w, s.h], [s.cw * 2, s.ch * 2]);
  assert.ok(s.big.width * s.big.height <= s.budget && Math.abs(s.big.width / s.big.height - 4 / 3) < 0.01);
  const cmp = await compareWithServer(hi);
  assert.deepEqual(cmp.size, cmp.canvas);
  assert.equal(cmp.max, 0, `the server's PNG of the same size, exactly (max difference ${cmp.max})`);
  await hi.close();
});

test('at 600 px wide the whole head is visible and the panel collapses', async () => {
  const narrow = await browser.newPage({ viewport: { width: 600, height: 800 } });
  await narrow.goto(`${base}/`);
  await nextFullFrame(narrow, 0);
  const lit = await narrow.evaluate(() => {
    const c = document.getElementById('canvas');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let [x0, y0, x1, y1] = [c.width, c.height, -1, -1];
    for (let y = 0; y < c.height; y++) for (let x = 0; x < c.width; x++) {
      if (d[4 * (y * c.width + x)] > 20) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); }
    }
    const r = c.getBoundingClientRect();
    return { x0, y0, x1, y1, w: c.width, h: c.height, right: r.right, bottom: r.bottom };
  });
  console.log(`600 px: canvas ${lit.w}x${lit.h}, head within x ${lit.x0}..${lit.x1}, y ${lit.y0}..${lit.y1}`);
  assert.ok(lit.right <= 600 && lit.w >= 590, 'the view spans the width');
  assert.ok(lit.x0 > 0 && lit.y0 > 0 && lit.x1 < lit.w - 1 && lit.y1 < lit.h - 1, 'no lit pixel touches the border: the head is whole');
  assert.ok(await narrow.isVisible('#panel'));
  assert.ok(await narrow.isVisible('#reset') && await narrow.isVisible('#compare'), 'reset and compare are at the top');
  await narrow.click('#panel-toggle');
  assert.ok(await narrow.isHidden('#panel'));
  assert.equal(await narrow.getAttribute('#panel-toggle', 'aria-expanded'), 'false');
  await narrow.click('#panel-toggle');
  assert.ok(await narrow.isVisible('#panel'));
  await narrow.close();
  assert.deepEqual(consoleErrors, []);
});
