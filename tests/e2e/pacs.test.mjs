// End-to-end: a PACS as a source. Orthanc with its DICOMweb plugin is started as the user on
// 127.0.0.1 with a temporary configuration and storage, loaded with a synthetic CT series through
// its REST API, and the server is started with `--dicomweb` to it (and to a port with nothing on
// it). In the viewer's archive browser a search by patient name lists the study (patient, date,
// description, modality, series count), its series (description, image count), and "open" has
// the server retrieve the series: it renders, is listed as a server volume, matches the server's
// PNG, and is the same volume as the same files uploaded as a zip. A search of the dead archive
// says so. Without Orthanc the test fails under CI and announces a skip otherwise.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { existsSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { ARTIFACTS, MAX_MEAN_DIFF, MAX_CHANNEL_DIFF, startViewer, nextFullFrame, compareWithServer, litPixels, freePort } from './harness.mjs';
import { BALL, SLICES, slice, zip } from './dicom-writer.mjs';

const ORTHANC = '/usr/sbin/Orthanc';
const PLUGIN = '/usr/share/orthanc/plugins/libOrthancDicomWeb.so';
const STUDY = { uid: '1.2.826.0.1.3680043.2.1125.77.1', date: '20240131', description: 'CT head e2e', patientName: 'Doe^Jane', patientId: 'E2E-7' };
const SERIES = { ...BALL, description: 'e2e ball, soft tissue', number: 2 };
const FILES = [...Array(SLICES).keys()].map((k) => [`IM${String(k).padStart(4, '0')}.dcm`, slice(k, SERIES, STUDY)]);

const have = existsSync(ORTHANC) && existsSync(PLUGIN);
if (!have && process.env.CI) throw new Error(`Orthanc (${ORTHANC}, ${PLUGIN}) is missing and CI is set: scripts/setup.sh installs it`);
if (!have) console.log(`SKIPPED pacs.test.mjs: Orthanc is not installed (scripts/setup.sh installs it)`);

let orthanc;
let dir;
let viewer;
let page;
let archive;

async function startOrthanc() {
  dir = mkdtempSync(path.join(os.tmpdir(), 'voxcast-e2e-orthanc-'));
  const [http, dicom] = [await freePort(), await freePort()];
  writeFileSync(path.join(dir, 'config.json'), JSON.stringify({
    Name: 'voxcast-e2e', StorageDirectory: path.join(dir, 'storage'), IndexDirectory: path.join(dir, 'index'),
    HttpPort: http, DicomPort: dicom, RemoteAccessAllowed: false, AuthenticationEnabled: false,
    Plugins: [PLUGIN], DicomWeb: { Enable: true, Root: '/dicom-web/' },
  }));
  orthanc = spawn(ORTHANC, [path.join(dir, 'config.json')], { stdio: 'ignore' });
  const base = `http://127.0.0.1:${http}`;
  // Readiness (a generous bound on a loaded machine; no timing is asserted).
  for (let i = 0; i < 600; i++) {
    try {
      if ((await fetch(`${base}/system`)).ok) return base;
    } catch { /* not yet */ }
    await new Promise((r) => setTimeout(r, 100));
  }
  throw new Error('Orthanc did not answer within 60 s');
}

before(async () => {
  if (!have) return;
  const base = await startOrthanc();
  for (const [name, bytes] of FILES) {
    const res = await fetch(`${base}/instances`, { method: 'POST', body: bytes, headers: { 'content-type': 'application/dicom' } });
    assert.ok(res.ok, `Orthanc refused ${name}: ${res.status} ${await res.text()}`);
  }
  archive = `${base}/dicom-web`;
  const dead = `http://127.0.0.1:${await freePort()}/dicom-web`;
  viewer = await startViewer({ serverArgs: ['--dicomweb', archive, '--dicomweb', dead] });
  ({ page } = viewer);
  await page.goto(`${viewer.base}/`);
  await nextFullFrame(page, 0);
});

after(async () => {
  await viewer?.stop();
  if (orthanc && orthanc.exitCode === null) {
    orthanc.kill('SIGTERM');
    await new Promise((r) => orthanc.once('exit', r));
  }
  if (dir) rmSync(dir, { recursive: true, force: true });
});

const rows = (id) => page.evaluate((i) => [...document.querySelectorAll(`#${i} tr`)].map((tr) => [...tr.cells].map((c) => c.textContent)), id);

test('a study found in the archive browser opens as a server volume, the same as its zip', { skip: !have }, async () => {
  assert.equal(await page.isVisible('#pacs'), true, 'the browser shows with an archive');
  await page.click('#pacs summary');
  const archives = await page.evaluate(() => [...document.getElementById('pacs-server').options].map((o) => o.textContent));
  assert.equal(archives.length, 2);
  assert.equal(archives[0], archive);
  await page.fill('#pacs-name', 'Doe*');
  await page.fill('#pacs-date', '2024-01-01-2024-12-31');
  await page.click('#pacs-search');
  await page.waitForFunction(() => document.querySelectorAll('#pacs-studies tr').length > 0
    || document.getElementById('pacs-status').classList.contains('error'));
  const studies = await rows('pacs-studies');
  assert.deepEqual(studies, [['Doe Jane (E2E-7)', '2024-01-31', 'CT head e2e', '1 CT', 'list']],
    await page.textContent('#pacs-status'));

  await page.click('#pacs-studies button');
  await page.waitForFunction(() => document.querySelectorAll('#pacs-series tr').length > 0);
  assert.deepEqual(await rows('pacs-series'), [['#2', 'CT', 'e2e ball, soft tissue', `${SLICES} images`, 'open']]);

  const before = await page.evaluate(() => window.voxcast.lastFull.id);
  await page.click('#pacs-series button');
  await page.waitForFunction(() => document.getElementById('volume').value.startsWith('server:')
    && window.voxcast.volume?.dims?.[2] === 24, null, { timeout: 30_000 });
  await nextFullFrame(page, before);
  const id = await page.evaluate(() => document.getElementById('volume').value.slice('server:'.length));
  const listed = await page.evaluate((i) => window.voxcast.serverVolumes.find((v) => String(v.id) === i), id);
  assert.equal(listed.modality, 'ct');
  assert.ok(listed.notes.some((n) => n.includes('retrieved from the DICOMweb server')), JSON.stringify(listed.notes));
  assert.match(await page.textContent('#pacs-status'), /retrieved e2e ball, soft tissue: 36×30×24/);
  assert.ok((await litPixels(page)) > 200, 'the ball renders');
  const cmp = await compareWithServer(page);
  assert.ok(cmp.mean < MAX_MEAN_DIFF && cmp.max <= MAX_CHANNEL_DIFF, JSON.stringify(cmp));

  await page.screenshot({ path: path.join(ARTIFACTS, 'pacs.png') });
  const upload = await fetch(`${viewer.base}/api/volumes?name=ball.zip`, { method: 'POST', body: zip(FILES) });
  assert.equal(upload.status, 200, 'the same files zipped are the volume already held');
  assert.equal((await upload.json()).id, id);
  assert.deepEqual(viewer.consoleErrors, []);
});

test('a search of an archive that is down says so', { skip: !have }, async () => {
  await page.selectOption('#pacs-server', '1');
  await page.click('#pacs-search');
  await page.waitForFunction(() => document.getElementById('pacs-status').classList.contains('error'));
  assert.match(await page.textContent('#pacs-status'), /could not be reached/);
  assert.deepEqual(await rows('pacs-studies'), []);
});
