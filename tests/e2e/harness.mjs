// Shared set-up of the browser end-to-end tests: the real server binary on 127.0.0.1 serving
// web/dist, the real page in headless Chromium (playwright-core driving /usr/bin/chromium), and
// helpers that read the page's `window.voxcast` state. Each `*.test.mjs` file starts its own
// server and browser with `startViewer` (scripts/e2e.sh runs the files one after another).
//
// Environment: VOXCAST_SERVER_BIN (the `voxcast` binary; scripts/e2e.sh builds it), VOXCAST_WEB_DIR
// (default web/dist).
import { spawn } from 'node:child_process';
import { mkdirSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { freePort, waitForHealth } from './net.mjs';

export { freePort, waitForHealth };

export const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
export const SERVER_BIN = process.env.VOXCAST_SERVER_BIN ?? path.join(ROOT, 'target/release/voxcast');
export const WEB_DIR = process.env.VOXCAST_WEB_DIR ?? path.join(ROOT, 'web/dist');
export const ARTIFACTS = path.join(ROOT, 'tests/e2e/artifacts');

// Bounds, for a 2-core machine with both cores rendering.
export const FIRST_FRAME_MS = 30_000; // navigation to the first full-quality frame (wasm compile, volume fetch, render)
export const FRAME_MS = 30_000; // any later full-quality frame
// Canvas vs server PNG. Same core, same parameters, two builds (wasm32 in Chromium, native
// x86_64): the float code is the same IEEE single-precision arithmetic without fast-math or FMA
// contraction, but transcendental functions (sin, cos, tan, powf in opacity correction and
// shading) come from different libm implementations and may differ in the last bit, which can
// move a pixel by one level after quantisation. Allowed: mean |difference| below 0.05 of a
// level per channel, no channel off by more than 4 levels.
export const MAX_MEAN_DIFF = 0.05;
export const MAX_CHANNEL_DIFF = 4;

/**
 * Starts the server (extra `serverArgs` after `serve --addr --web-dir`) and Chromium with one page
 * (`viewport`, `deviceScaleFactor`). Returns `{ base, server, browser, page, consoleErrors, stop }`;
 * console errors and page errors of the page are collected in `consoleErrors`.
 */
export async function startViewer({ serverArgs = [], viewport = { width: 1100, height: 720 }, deviceScaleFactor = 1 } = {}) {
  const port = await freePort();
  const base = `http://127.0.0.1:${port}`;
  // In-memory volumes unless a test names a store: runs must not see each other's uploads.
  const store = serverArgs.includes('--store') ? [] : ['--store', 'none'];
  const server = spawn(SERVER_BIN, ['serve', '--addr', `127.0.0.1:${port}`, '--web-dir', WEB_DIR, ...store, ...serverArgs], {
    cwd: ROOT,
    stdio: ['ignore', 'inherit', 'inherit'],
  });
  server.on('exit', (code, signal) => {
    if (code !== null && code !== 0) console.error(`server exited with ${code ?? signal}`);
  });
  await waitForHealth(base, 30_000);
  const browser = await chromium.launch({
    executablePath: '/usr/bin/chromium',
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
      '--disable-component-update', '--disable-sync'],
  });
  const page = await browser.newPage({ viewport, deviceScaleFactor });
  const consoleErrors = [];
  page.on('console', (m) => { if (m.type() === 'error') consoleErrors.push(m.text()); });
  page.on('pageerror', (e) => consoleErrors.push(`page error: ${e.message}`));
  mkdirSync(ARTIFACTS, { recursive: true });
  const stop = async () => {
    await browser.close();
    if (server.exitCode === null) {
      server.kill('SIGTERM');
      await new Promise((r) => server.once('exit', r));
    }
  };
  return { base, server, browser, page, consoleErrors, stop };
}

/** Waits for a full-quality frame newer than `afterId` (optionally matching `pred`, an expression of `f`). */
export async function nextFullFrame(page, afterId, pred = 'true') {
  await waitFullFrame(page, afterId, pred).catch(async (err) => {
    const state = await page.evaluate(() => ({
      status: document.getElementById('status').textContent,
      lastFull: window.voxcast.lastFull?.id,
      recent: window.voxcast.history.slice(-5).map((f) => `${f.id} ${f.quality} ${f.width}x${f.height}`),
      errors: window.voxcast.errors,
    }));
    throw new Error(`${err.message}\nwaiting for a full frame after ${afterId} (${pred}); page: ${JSON.stringify(state)}`);
  });
  return page.evaluate(() => window.voxcast.lastFrame);
}

/**
 * Waits until the canvas has the size its layout asks for and the last frame is a full frame of
 * that size (after a layout change, whose resize reaches the canvas a moment later).
 */
export function settledFullFrame(page) {
  return page.waitForFunction(() => {
    const v = window.voxcast;
    const c = document.getElementById('canvas');
    return v.canvasSized() && v.lastFull && v.lastFrame.id === v.lastFull.id
      && v.lastFull.width === c.width && v.lastFull.height === c.height;
  }, null, { timeout: FRAME_MS, polling: 50 });
}

async function waitFullFrame(page, afterId, pred) {
  await page.waitForFunction(
    ([id, p]) => {
      const f = window.voxcast?.lastFull;
      const s = window.voxcast?.lastFrame;
      // eslint-disable-next-line no-new-func
      return f && f.id > id && s && s.id === f.id && new Function('f', `return ${p}`)(s);
    },
    [afterId, pred],
    { timeout: FRAME_MS, polling: 50 },
  );
}

// Pixels stay in the page (serialising a megapixel canvas to Node takes seconds).

/** Keeps the canvas's current pixels in the page, for `changedSinceSnapshot`. */
export function snapshot(page) {
  return page.evaluate(() => {
    const c = document.getElementById('canvas');
    window.__snapshot = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  });
}

/** Mean absolute difference per channel between the canvas and the snapshot. */
export function changedSinceSnapshot(page) {
  return page.evaluate(() => {
    const c = document.getElementById('canvas');
    const now = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const was = window.__snapshot;
    if (!was || was.length !== now.length) return 255;
    let sum = 0;
    for (let i = 0; i < now.length; i++) sum += Math.abs(now[i] - was[i]);
    return sum / now.length;
  });
}

/** Pixels of the canvas whose red channel is above 20 (not background). */
export function litPixels(page) {
  return page.evaluate(() => {
    const c = document.getElementById('canvas');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i] > 20) n++;
    return n;
  });
}

/**
 * Compares the canvas with the server's PNG of the last full frame's parameters (the same volume,
 * or the server's volume `id`): `{ size, canvas, mean, max, differing, headers }`, once the canvas
 * has settled at its layout size.
 */
export async function compareWithServer(page, id = null) {
  await settledFullFrame(page);
  return page.evaluate(async (id) => {
    const { serverRender } = await import('./api.js');
    const v = window.voxcast;
    const f = v.lastFull;
    const c = document.getElementById('canvas');
    const mine = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const volumeId = id ?? document.getElementById('volume').value.slice('server:'.length);
    const { bitmap, headers } = await serverRender(volumeId, f.params);
    const o = new OffscreenCanvas(bitmap.width, bitmap.height);
    const g = o.getContext('2d');
    g.drawImage(bitmap, 0, 0);
    const theirs = g.getImageData(0, 0, o.width, o.height).data;
    let sum = 0;
    let max = 0;
    let differing = 0;
    for (let i = 0; i < theirs.length; i++) {
      const d = Math.abs(theirs[i] - mine[i]);
      sum += d;
      max = Math.max(max, d);
      if (d) differing++;
    }
    return { size: [bitmap.width, bitmap.height], canvas: [c.width, c.height], mean: sum / theirs.length, max, differing, headers };
  }, id);
}

/**
 * Drags across the canvas, a move every 40 ms, until at least `count` coarse frames newer than
 * `afterId` have been shown while the button is down, and at least `minMoves` moves (a bounded
 * number of moves, so the test depends on frames arriving, never on how fast). Returns the drag's start and end (page clock)
 * and the coarse frames shown during it.
 */
export async function dragUntilCoarse(p, afterId, count, { minMoves = 1, maxMoves = 400 } = {}) {
  const box = await p.locator('#canvas').boundingBox();
  const [x, y] = [box.x + box.width / 4, box.y + box.height / 2];
  await p.mouse.move(x, y);
  const start = await p.evaluate(() => performance.now());
  await p.mouse.down();
  let frames = [];
  for (let i = 1; i <= maxMoves && (i <= minMoves || frames.length < count); i++) {
    // Back and forth over half the canvas, so the pointer never leaves it, and never back at
    // the start (the view has always moved).
    const dx = (1 + Math.abs(((i + 39) % 78) - 39)) * 6;
    await p.mouse.move(x + dx, y + (i % 2));
    await p.waitForTimeout(40);
    frames = await p.evaluate((n) => window.voxcast.history.filter((f) => f.id > n && f.quality === 'coarse'), afterId);
  }
  const end = await p.evaluate(() => performance.now());
  await p.mouse.up();
  return { start, end, frames };
}
