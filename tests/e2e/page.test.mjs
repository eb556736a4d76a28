// End-to-end test of the viewer page itself: never freezing (a preview first, a slow frame
// cancelled by a drag, auto quality never blocking a drag, Levoy's orbit reusing its RGBO volume),
// the URL round trip (camera, transfer function, render mode, crop, clip plane, layout, slices), high-DPI rendering, the 600 px layout, keyboard and pointer gestures, the
// editor's accessibility and editing, transfer-function files, the screenshot button, and the
// message of a page served without cross-origin isolation.
// Prints the time to the first preview, drag fps and Levoy's orbit fps with and without reuse.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { createServer } from 'node:http';
import path from 'node:path';
import { WEB_DIR, startViewer, nextFullFrame, settledFullFrame, compareWithServer, dragUntilCoarse, FRAME_MS } from './harness.mjs';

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
  // No false alarm on opening: the slow-frame warning follows the full frame's measured time, not
  // a prediction from the preview (which pays the volume's set-up in the workers).
  const warning = await page.evaluate(() => ({
    shown: !document.getElementById('cost-warning').hidden,
    text: document.getElementById('cost-warning').textContent,
  }));
  assert.equal(warning.shown, full.ms > 2000, `warning ${JSON.stringify(warning)} after a full frame of ${full.ms.toFixed(0)} ms`);
  if (warning.shown) assert.match(warning.text, /^Slow: .* for the last frame/);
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
  // Let a few bands arrive, then hold the frame's bands in flight (each worker stops at its next
  // tile and waits: a seam that makes "a band in the middle when the drag starts" certain), and drag.
  await page.waitForFunction(() => window.voxcast.renderer.frame?.outstanding < window.voxcast.renderer.frame?.bands - 2, null, { timeout: FRAME_MS });
  assert.ok(await page.evaluate(() => window.voxcast.renderer.holdBands(true)), 'the page is cross-origin isolated');
  await page.waitForFunction(() => {
    const r = window.voxcast.renderer;
    return r.heldBands > 0 && r.heldBands === r.workers.filter((s) => s.busy).length;
  }, null, { timeout: FRAME_MS });
  const { cancelled, held } = await page.evaluate(() => ({ cancelled: window.voxcast.renderer.cancelledBands, held: window.voxcast.renderer.heldBands }));
  // Drag until the first coarse frame is shown: a drag that paused before it arrived would
  // rightly replace it with the full frame (on a loaded machine the coarse frame can take longer
  // than the pause), so the test keeps moving instead of depending on how fast it comes.
  const { start, frames: coarseFrames } = await dragUntilCoarse(page, startId, 1);
  if (coarseFrames.length === 0) {
    const state = await page.evaluate(() => {
      const r = window.voxcast.renderer;
      return {
        frame: r.frame && { id: r.frame.id, quality: r.frame.meta.quality, outstanding: r.frame.outstanding, queued: r.frame.queue.length },
        shared: r.wanted && [...r.wanted], busy: r.workers.map((s) => s.busy), cancelled: r.cancelledBands, dropped: r.droppedBands,
        recent: window.voxcast.history.slice(-4).map((f) => `${f.id} ${f.quality}`), errors: window.voxcast.errors,
      };
    });
    assert.fail(`no coarse frame during a long drag; renderer: ${JSON.stringify(state)}`);
  }
  const after = await historyAfter(startId);
  const firstCoarse = after.find((f) => f.quality === 'coarse');
  const state = await page.evaluate(() => ({
    isolated: window.voxcast.renderer.wanted !== null,
    cancelled: window.voxcast.renderer.cancelledBands,
    workers: window.voxcast.renderer.count,
    held: window.voxcast.renderer.heldBands,
  }));
  console.log(`a drag during the slow frame: first coarse frame after ${(firstCoarse.at - start).toFixed(0)} ms (${firstCoarse.width}x${firstCoarse.height}, step ${firstCoarse.step}); `
    + `${state.cancelled - cancelled} bands stopped mid-band (cross-origin isolated: ${state.isolated})`);
  assert.ok(!after.some((f) => f.id === during.id), 'the slow frame was cancelled, never finished');
  assert.ok(state.isolated, 'the page shares its frame id with the workers');
  assert.ok(state.cancelled - cancelled >= held, `every band in flight stopped in the middle (${state.cancelled - cancelled} of ${held})`);
  assert.equal(state.held, 0, 'no band waits any more');
  assert.ok(firstCoarse.id > during.id, 'the drag\'s coarse frame came after the cancelled one');
}

test('quality auto at 30 dB never blocks a drag: coarse frames keep coming and honour the coarse setting', async () => {
  const from = await lastId();
  await page.selectOption('#quality', 'auto');
  const pick = (await nextFullFrame(page, from, 'f.auto !== null')).auto;
  const id = await lastId();
  const { start, end, frames } = await dragUntilCoarse(page, id, 3);
  const times = [start, ...frames.map((f) => f.at)];
  const gaps = times.slice(1).map((t, i) => t - times[i]);
  const fps = (frames.length * 1000) / (end - start);
  console.log(`auto (${pick.reconstruction} at step ${pick.step}): drag ${fps.toFixed(1)} fps, ${frames.length} coarse frames, `
    + `worst interval ${Math.max(...gaps).toFixed(0)} ms, coarse step ${frames[0].step}, ${frames[0].width}x${frames[0].height}`);
  assert.ok(frames.length >= 3, `${frames.length} coarse frames while the drag went on`);
  for (const f of frames) {
    // A drag does not probe the view buckets it crosses: its coarse frames take the pick of the
    // full frame where it started, at its step x 2.
    assert.ok(f.auto, 'a coarse frame of quality auto says what auto chose');
    assert.equal(f.auto.probes, 'reused', 'a coarse frame reuses the last pick instead of probing');
    assert.deepEqual([f.auto.reconstruction, f.auto.step], [pick.reconstruction, pick.step], 'the pick of the view where the drag began');
    assert.equal(f.pipeline, 'fused');
    assert.equal(f.step, Math.min(4, f.auto.step * 2), 'coarse frames take the step x 2 of the coarse setting');
  }
  // At rest, the full frame probes its own view bucket again.
  const rest = await nextFullFrame(page, frames.at(-1).id, 'f.auto !== null');
  assert.ok(rest.auto && rest.auto.probes === undefined, `the full frame at rest is probed: ${JSON.stringify(rest.auto)}`);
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
    const { start, end, frames: coarse } = await dragUntilCoarse(page, from, 2);
    await nextFullFrame(page, from);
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
  await page.waitForFunction((fid) => window.voxcast.lastFull.id === fid && location.search.includes('transfer_function='), frame.id);
  const url = page.url();
  console.log(`link: ${url.length} characters`);
  for (const key of ['volume=', 'camera=', 'projection=orthographic', 'transfer_function=']) assert.ok(url.includes(key), `${key} in ${url}`);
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
  // A link of the names the viewer used before it took the request's (`tf`, `rgbo_precision`)
  // opens the same view, and the page rewrites it in the request's names.
  const former = `${url.replace('transfer_function=', 'tf=')}&rgbo_precision=f32`;
  const old = await browser.newPage({ viewport: { width: 900, height: 560 } });
  old.on('pageerror', (e) => consoleErrors.push(`former-names page: ${e.message}`));
  await old.goto(former);
  await nextFullFrame(old, 0);
  const read = await old.evaluate(() => ({ p: window.voxcast.params, tf: window.voxcast.editor.value(), errors: window.voxcast.urlErrors }));
  assert.deepEqual(read.errors, []);
  assert.deepEqual(read.tf, state.tf);
  assert.equal(read.p.rgbo, 'f32');
  assert.equal(read.p.pipeline, 'fused');
  assert.equal(await canvasHash(old), hash, 'the same pixels (the RGBO precision is Levoy\'s alone)');
  await old.waitForFunction(() => /[?&]rgbo=f32/.test(location.search) && /[?&]transfer_function=/.test(location.search)
    && !/[?&](tf|rgbo_precision)=/.test(location.search));
  await old.close();
  id = await lastId();
  await page.selectOption('#projection', 'perspective');
  await nextFullFrame(page, id);
});

/** Hashes of the three slice canvases' pixels, computed in the page. */
const sliceHashes = (p) => p.evaluate(() => Object.fromEntries([...document.querySelectorAll('#slices canvas')].map((c) => {
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let h = 2166136261;
  for (let i = 0; i < d.length; i++) h = Math.imul(h ^ d[i], 16777619);
  return [c.dataset.axis, `${c.width}x${c.height}:${(h >>> 0).toString(16)}`];
})));

/** What the link must bring back: the view tools' and the slices' state, controls included. */
const toolState = (p) => p.evaluate(() => {
  const v = window.voxcast;
  const val = (id) => document.getElementById(id).value;
  return {
    mode: v.params.mode, iso: v.params.mode === 'isosurface' ? v.params.iso : null, window: v.params.window, crop: v.params.crop, clip: v.params.clip,
    layout: v.slices.layout, index: v.slices.index, sliceWindow: v.slices.window,
    controls: {
      mode: val('mode'), window: val('window'), level: val('level'), crop: ['x', 'y', 'z'].flatMap((a) => [val(`crop_${a}0`), val(`crop_${a}1`)]),
      clip: val('clip'), layout: val('layout'), slicesShown: !document.getElementById('slices').hidden,
      windowPreset: val('window-preset'), windowWidth: val('window-width'), windowLevel: val('window-level'),
      captions: [...document.querySelectorAll('#slices figcaption')].map((c) => c.textContent),
    },
  };
});

/** The last frame is a full frame of `canvas`'s size (nothing newer on its way from a resize). */
const settled = (p) => p.waitForFunction(() => {
  const v = window.voxcast;
  const c = document.getElementById('canvas');
  return v?.lastFull && v.lastFrame.id === v.lastFull.id && v.lastFull.width === c.width && v.lastFull.height === c.height;
}, null, { timeout: FRAME_MS });

/** Opens `url` in a new page of the same size, waits for its full frame and drawn slices. */
async function reopen(url, index) {
  const other = await browser.newPage({ viewport: { width: 900, height: 560 } });
  other.on('pageerror', (e) => consoleErrors.push(`reopened page: ${e.message}`));
  await other.goto(url);
  await nextFullFrame(other, 0);
  await settled(other);
  await other.waitForFunction((ix) => ['i', 'j', 'k'].every((a) => window.voxcast.slices.last[a]?.index === ix[a]), index);
  await other.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  return other;
}

test('the URL carries the render mode, window/level, iso value, crop, clip plane, layout and slices', async () => {
  let id = await lastId();
  await page.selectOption('#layout', '3d+slices');
  await page.waitForFunction(() => ['i', 'j', 'k'].every((a) => window.voxcast.slices.last[a]));
  const middle = await page.evaluate(() => ({ ...window.voxcast.slices.index }));
  // Move every slice (keys on the focused slice views) and set a slice window.
  for (const [axis, keys] of [['i', ['ArrowUp', 'ArrowUp', 'ArrowUp']], ['j', ['PageDown']], ['k', ['ArrowDown', 'ArrowDown']]]) {
    await page.focus(`#slices canvas[data-axis="${axis}"]`);
    for (const k of keys) await page.keyboard.press(k);
  }
  const moved = { i: middle.i + 3, j: middle.j - 10, k: middle.k - 2 };
  await page.waitForFunction((ix) => ['i', 'j', 'k'].every((a) => window.voxcast.slices.last[a]?.index === ix[a]), moved);
  await page.fill('#window-width', '90.5');
  await page.fill('#window-level', '61.25');
  await page.$eval('#window-level', (el) => el.dispatchEvent(new Event('change')));
  // MIP with a window, a crop box and a clip plane.
  await page.selectOption('#mode', 'mip');
  await page.fill('#level', '120');
  await page.fill('#window', '80');
  await page.$eval('#window', (el) => el.dispatchEvent(new Event('change')));
  await setValue('crop_z1', 0.8);
  await setValue('crop_x0', 0.1);
  await page.selectOption('#clip', 'A'); // the phantom's voxel axes are LPS: the anterior is -y
  await setValue('clip_offset', 0.25);
  await nextFullFrame(page, id, 'true');
  await page.waitForFunction(() => {
    const f = window.voxcast.lastFull.params;
    return f.mode === 'mip' && f.window?.[1] === 80 && f.crop[0] === 0.1 && f.clip?.[3] === 0.25 && window.voxcast.slices.last.k.window === 90.5;
  }, null, { timeout: FRAME_MS });
  await settled(page);
  const state = await toolState(page);
  assert.deepEqual([state.mode, state.window, state.crop, state.clip, state.layout, state.index],
    ['mip', [120, 80], [0.1, 1, 0, 1, 0, 0.8], [0, -1, 0, 0.25], '3d+slices', moved], 'the state set');
  assert.deepEqual([state.sliceWindow.width, state.sliceWindow.level, state.sliceWindow.preset], [90.5, 61.25, 'custom']);
  const url = page.url();
  console.log(`link with view tools and slices: ${url.length} characters: ${url.slice(url.indexOf('?'))}`.slice(0, 400));
  for (const key of ['mode=mip', 'window=80', 'level=120', 'crop=', 'clip=', 'layout=3d%2Bslices', 'slices=', 'slice_window=']) {
    assert.ok(url.includes(key), `${key} in ${url}`);
  }
  const hash = await canvasHash(page);
  const slicesHash = await sliceHashes(page);
  const other = await reopen(url, moved);
  assert.deepEqual(await other.evaluate(() => window.voxcast.urlErrors), []);
  assert.deepEqual(await toolState(other), state, 'the same state and controls');
  assert.equal(await canvasHash(other), hash, 'the same 3D pixels');
  assert.deepEqual(await sliceHashes(other), slicesHash, 'the same slice pixels');
  await other.close();

  // An isosurface at a chosen value.
  id = await lastId();
  await page.selectOption('#mode', 'isosurface');
  const iso = await page.evaluate(() => { const el = document.getElementById('iso'); return +(Number(el.min) + 0.55 * (el.max - el.min)).toPrecision(6); });
  await setValue('iso', iso);
  await nextFullFrame(page, id, 'true');
  await page.waitForFunction(() => window.voxcast.lastFull.params.iso === Number(document.getElementById('iso').value) && window.voxcast.lastFull.params.mode === 'isosurface', null, { timeout: FRAME_MS });
  await settled(page);
  const isoState = await toolState(page);
  assert.equal(isoState.mode, 'isosurface');
  assert.ok(page.url().includes('iso='), page.url());
  const isoHash = await canvasHash(page);
  const third = await reopen(page.url(), moved);
  assert.deepEqual(await toolState(third), isoState, 'the isosurface state');
  assert.equal(await canvasHash(third), isoHash, 'the same isosurface pixels');
  await third.close();

  // Back to the defaults for the tests after this one.
  id = await lastId();
  await page.selectOption('#mode', 'composite');
  await page.selectOption('#clip', '');
  await page.click('#crop_reset');
  await page.selectOption('#layout', '3d');
  await nextFullFrame(page, id, 'true');
  await settledFullFrame(page);
  await page.waitForFunction(() => !location.search.includes('mode=') && !location.search.includes('crop=') && !location.search.includes('layout='));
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
  const [c, d, volumeZoom] = await page.evaluate(() => [window.voxcast.params, window.voxcast.paramDefaults, window.voxcast.defaults.zoom]);
  assert.deepEqual([c.azimuth, c.elevation, c.zoom, c.target], [d.azimuth, d.elevation, volumeZoom, d.target], 'the default view at the volume\'s zoom');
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

test('served without cross-origin isolation, the page names the headers its shared memory needs', async () => {
  // The viewer's files from a plain static server that sends no COOP/COEP headers.
  const types = { '.html': 'text/html', '.js': 'text/javascript', '.wasm': 'application/wasm', '.css': 'text/css' };
  const plain = createServer((req, res) => {
    const file = path.join(WEB_DIR, new URL(req.url, 'http://x').pathname.replace(/\/$/, '/index.html'));
    try {
      const body = readFileSync(file);
      res.writeHead(200, { 'Content-Type': types[path.extname(file)] ?? 'application/octet-stream' });
      res.end(body);
    } catch {
      res.writeHead(404);
      res.end();
    }
  });
  await new Promise((resolve) => plain.listen(0, '127.0.0.1', resolve));
  const other = await browser.newPage();
  try {
    await other.goto(`http://127.0.0.1:${plain.address().port}/`);
    await other.waitForFunction(() => document.getElementById('status').classList.contains('error'), null, { timeout: FRAME_MS });
    const text = await other.locator('#status').textContent();
    assert.match(text, /not cross-origin isolated/);
    assert.match(text, /Cross-Origin-Opener-Policy: same-origin/);
    assert.match(text, /Cross-Origin-Embedder-Policy: require-corp/);
    assert.equal(await other.evaluate(() => globalThis.crossOriginIsolated), false);
  } finally {
    await other.close();
    plain.close();
  }
});
