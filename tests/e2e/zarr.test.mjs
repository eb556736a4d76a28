// End-to-end: an OME-Zarr store over HTTP. A NRRD ball is written as an OME-Zarr pyramid by
// `voxcast convert`, served by a plain static server on another port (with CORS, as an object
// store would be), and opened in the viewer by its URL: it renders the pixels the server renders
// of the same NRRD uploaded, the link names the store, and a URL with no store says so.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync, writeFileSync, existsSync, statSync } from 'node:fs';
import http from 'node:http';
import os from 'node:os';
import path from 'node:path';
import { ARTIFACTS, MAX_MEAN_DIFF, MAX_CHANNEL_DIFF, SERVER_BIN, startViewer, nextFullFrame, compareWithServer, litPixels, freePort } from './harness.mjs';

const DIMS = [40, 36, 28];

/** A uint16 NRRD: a smooth ball (a Gaussian of 2000 at the centre) in a faint ramp, spacing 1 1 1.5. */
function ball() {
  const [nx, ny, nz] = DIMS;
  const head = `NRRD0004\ntype: uint16\ndimension: 3\nsizes: ${nx} ${ny} ${nz}\nspacings: 1 1 1.5\nendian: little\nencoding: raw\n\n`;
  const data = Buffer.alloc(nx * ny * nz * 2);
  for (let z = 0; z < nz; z++) for (let y = 0; y < ny; y++) for (let x = 0; x < nx; x++) {
    const r = Math.hypot(x - 20, y - 17, (z - 13) * 1.5);
    const v = Math.round(2000 * Math.exp(-(r * r) / 120) + x * 2.5 + y * 1.5);
    data.writeUInt16LE(v, 2 * (x + nx * (y + ny * z)));
  }
  return Buffer.concat([Buffer.from(head, 'latin1'), data]);
}

let dir;
let store;
let viewer;
let page;
let requests = 0;

before(async () => {
  dir = mkdtempSync(path.join(os.tmpdir(), 'voxcast-e2e-zarr-'));
  writeFileSync(path.join(dir, 'ball.nrrd'), ball());
  const run = spawnSync(SERVER_BIN, ['convert', path.join(dir, 'ball.nrrd'), path.join(dir, 'ball.ome.zarr'), '--chunk', '16']);
  assert.equal(run.status, 0, String(run.stderr));
  const port = await freePort();
  store = http.createServer((req, res) => {
    requests++;
    const file = path.join(dir, decodeURIComponent(new URL(req.url, 'http://x').pathname));
    const cors = { 'access-control-allow-origin': '*' };
    if (!file.startsWith(dir) || !existsSync(file) || statSync(file).isDirectory()) {
      res.writeHead(404, cors).end();
      return;
    }
    res.writeHead(200, { ...cors, 'content-type': 'application/octet-stream' }).end(readFileSync(file));
  });
  await new Promise((r) => store.listen(port, '127.0.0.1', r));
  store.base = `http://127.0.0.1:${port}`;
  viewer = await startViewer();
  ({ page } = viewer);
  await page.goto(`${viewer.base}/`);
  await nextFullFrame(page, 0);
});

after(async () => {
  await viewer?.stop();
  await new Promise((r) => (store ? store.close(r) : r()));
  if (dir) rmSync(dir, { recursive: true, force: true });
});

test('an OME-Zarr URL opens in the viewer with the pixels the server renders of its source', async () => {
  const upload = await fetch(`${viewer.base}/api/volumes?name=ball.nrrd`, { method: 'POST', body: readFileSync(path.join(dir, 'ball.nrrd')) });
  assert.equal(upload.status, 201);
  const { id } = await upload.json();
  const before = await page.evaluate(() => window.voxcast.lastFull.id);
  await page.fill('#zarr-url', `${store.base}/ball.ome.zarr`);
  await page.click('#zarr-open');
  await page.waitForFunction(() => document.getElementById('volume').value.startsWith('zarr:')
    && window.voxcast.volume?.dims?.join() === '40,36,28', null, { timeout: 30_000 });
  await nextFullFrame(page, before);
  assert.ok(requests > 3, `the store was read over HTTP (${requests} requests)`);
  const info = await page.evaluate(() => window.voxcast.volume);
  assert.deepEqual(info.spacing, [1, 1, 1.5]);
  assert.ok(info.notes.some((n) => n.includes('OME-Zarr ball')), JSON.stringify(info.notes));
  assert.ok((await litPixels(page)) > 200, 'the ball renders');
  const cmp = await compareWithServer(page, id);
  assert.ok(cmp.mean < MAX_MEAN_DIFF && cmp.max <= MAX_CHANNEL_DIFF, JSON.stringify(cmp));
  await page.screenshot({ path: path.join(ARTIFACTS, 'zarr.png') });
  // The link reopens the store.
  const link = await page.evaluate(() => new URL(location.href).searchParams.get('volume'));
  assert.equal(link, `zarr:${store.base}/ball.ome.zarr`);
  assert.deepEqual(viewer.consoleErrors, []);
});

test('a URL that holds no store says so and keeps the volume shown', async () => {
  const shown = await page.evaluate(() => document.getElementById('volume').value);
  await page.fill('#zarr-url', `${store.base}/nothing.zarr`);
  await page.click('#zarr-open');
  await page.waitForFunction(() => document.getElementById('status').classList.contains('error'), null, { timeout: 30_000 });
  assert.match(await page.textContent('#status'), /holds no Zarr metadata/);
  assert.equal(await page.evaluate(() => document.getElementById('volume').value), shown);
});
