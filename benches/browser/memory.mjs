// Browser memory benchmark: the whole headless Chromium's memory once the voxcast viewer has
// opened a large CT (512x512x300 int16, 150 MiB of voxels), at several render-worker counts, side
// by side with NiiVue 0.69.0 opening the same file in the same Chromium. Run by
// scripts/browser-memory.sh, which installs this folder's pinned packages first.
//
//   node benches/browser/memory.mjs [--workers 1,2,4,8] [--rounds 3] [--out FILE.md] [--json FILE]
//                                   [--screenshots DIR]
//
// The volume: a NIfTI-1 file generated afresh on every run (in a temporary folder, deleted at the
// end) by trilinear upsampling of the real CT head in ../shared/data (256x256x113 uint16) to
// 512x512x300, stored as int16 `value - 1024`. The same bytes on every run (its SHA-256 is in the
// JSON).
//
// One measurement: a fresh Chromium (playwright-core driving /usr/bin/chromium, launched as
// tests/e2e/harness.mjs does, plus --js-flags=--expose-gc), the page opens the file and draws it,
// settles 3 s, `gc()`, 2 s more; then the PSS and RSS of every process in the browser's process
// tree (/proc/PID/smaps_rollup; the renderer, the GPU process, the utilities, the zygotes) and the
// page's own `performance.measureUserAgentSpecificMemory()`; and the peak total PSS sampled from
// launch on. Every round measures NiiVue once and voxcast at each worker count, in alternating
// order. NiiVue draws with WebGL2 in software (SwiftShader, in the GPU process, which is counted).
//
// Environment: VOXCAST_SERVER_BIN (the `voxcast` binary, default target/debug/voxcast),
// VOXCAST_WEB_DIR (the viewer, default web/dist).
import { execFileSync, spawn } from 'node:child_process';
import { createHash } from 'node:crypto';
import { createReadStream, existsSync, mkdirSync, mkdtempSync, readdirSync, readFileSync, rmSync, statSync, writeFileSync } from 'node:fs';
import http from 'node:http';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { parseArgs } from 'node:util';
import { chromium } from 'playwright-core';
import { freePort } from '../../tests/e2e/net.mjs';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const ROOT = path.resolve(HERE, '../..');
const SHARED = path.resolve(ROOT, '../shared/data');
const CT_RAW = path.join(SHARED, 'ct-head/CThead_256x256x113_uint16_be.raw');
const SERVER_BIN = path.resolve(process.env.VOXCAST_SERVER_BIN ?? path.join(ROOT, 'target/debug/voxcast'));
const WEB_DIR = path.resolve(process.env.VOXCAST_WEB_DIR ?? path.join(ROOT, 'web/dist'));
const NIIVUE_JS = path.join(HERE, 'node_modules/@niivue/niivue/dist/index.js');
const NIIVUE_VERSION = '0.69.0';

const SOURCE_DIMS = [256, 256, 113];
const DIMS = [512, 512, 300];
const SPACING = [0.5, 0.5, 0.75]; // mm: the source's 1:1:2 aspect, 256 x 256 x 225 mm
const VIEWPORT = { width: 950, height: 800 };

// Bounds, for a 2-core machine shared with builds: one worker renders the big CT in tens of
// seconds, eight workers on two cores take longer still.
const LOAD_MS = 15 * 60_000; // page start, file open, first full frame of the file: each
const SETTLE_MS = 3_000; // after the volume is drawn, before gc()
const AFTER_GC_MS = 2_000; // after gc(), before measuring
const UA_MEMORY_MS = 60_000; // measureUserAgentSpecificMemory() may take a while to resolve
const PEAK_EVERY_MS = 500; // the peak's sampling interval

// tests/e2e/harness.mjs's launch arguments, and gc() in the page.
const CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
  '--disable-component-update', '--disable-sync', '--js-flags=--expose-gc'];
// NiiVue draws with WebGL2: SwiftShader (ANGLE's software Vulkan) in the GPU process.
const WEBGL_ARGS = ['--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'];

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const log = (msg) => console.error(`[${new Date().toISOString().slice(11, 19)}] ${msg}`);
const loadavg1 = () => Number(readFileSync('/proc/loadavg', 'utf8').split(' ')[0]);

function cli() {
  const { values } = parseArgs({
    options: {
      workers: { type: 'string', default: '1,2,4,8' },
      rounds: { type: 'string', default: '3' },
      out: { type: 'string' },
      json: { type: 'string' },
      screenshots: { type: 'string' },
      help: { type: 'boolean', short: 'h' },
    },
  });
  if (values.help) {
    console.log('usage: scripts/browser-memory.sh [--workers 1,2,4,8] [--rounds 3] [--out FILE.md] [--json FILE] [--screenshots DIR]');
    process.exit(0);
  }
  const workers = values.workers.split(',').map(Number);
  if (!workers.length || workers.some((n) => !Number.isInteger(n) || n < 1)) throw new Error(`--workers: not a list of counts: ${values.workers}`);
  const rounds = Number(values.rounds);
  if (!Number.isInteger(rounds) || rounds < 1) throw new Error(`--rounds: not a count: ${values.rounds}`);
  return { workers, rounds, out: values.out, json: values.json, screenshots: values.screenshots };
}

// --- The volume --------------------------------------------------------------------------------

/**
 * Source index pairs and weights of each output index along one axis (voxel centres aligned), in
 * reverse order. The CT head is stored as DICOM slices are (columns to the patient's left, rows to
 * the back, slices from the crown down) and the NIfTI's plain affine is RAS: reversing all three
 * axes puts the crown up and the face to the front.
 */
function axisTaps(n, m) {
  const i0 = new Int32Array(m);
  const i1 = new Int32Array(m);
  const w = new Float32Array(m);
  for (let i = 0; i < m; i++) {
    const x = Math.min(Math.max((i + 0.5) * (n / m) - 0.5, 0), n - 1);
    i0[i] = Math.floor(x);
    i1[i] = Math.min(i0[i] + 1, n - 1);
    w[i] = x - i0[i];
  }
  return { i0: i0.reverse(), i1: i1.reverse(), w: w.reverse() };
}

/** The 348-byte NIfTI-1 header and the 4-byte extension flag (none): vox_offset 352. */
function niftiHeader(dims, spacing) {
  const b = Buffer.alloc(352);
  b.writeInt32LE(348, 0); // sizeof_hdr
  b.write('r', 38, 'latin1'); // regular
  [3, ...dims, 1, 1, 1, 1].forEach((d, i) => b.writeInt16LE(d, 40 + 2 * i)); // dim
  b.writeInt16LE(4, 70); // datatype DT_INT16
  b.writeInt16LE(16, 72); // bitpix
  [1, ...spacing, 0, 0, 0, 0].forEach((p, i) => b.writeFloatLE(p, 76 + 4 * i)); // pixdim, qfac 1
  b.writeFloatLE(352, 108); // vox_offset
  b.writeFloatLE(1, 112); // scl_slope
  b.writeFloatLE(0, 116); // scl_inter
  b.writeUInt8(2, 123); // xyzt_units: mm
  b.write('CThead upsampled to 512x512x300, value-1024', 148, 'latin1'); // descrip (80)
  b.writeInt16LE(1, 252); // qform_code: scanner
  b.writeInt16LE(1, 254); // sform_code: scanner
  // Axis-aligned: quatern b, c, d zero; the volume centred on the origin.
  const offset = dims.map((d, a) => -((d - 1) * spacing[a]) / 2);
  offset.forEach((o, a) => b.writeFloatLE(o, 268 + 4 * a)); // qoffset_x, _y, _z
  for (let r = 0; r < 3; r++) { // srow_x, srow_y, srow_z
    for (let c = 0; c < 3; c++) b.writeFloatLE(r === c ? spacing[r] : 0, 280 + 16 * r + 4 * c);
    b.writeFloatLE(offset[r], 280 + 16 * r + 12);
  }
  b.write('n+1\0', 344, 'latin1'); // magic; bytes 348..351 (extension) stay zero
  return b;
}

/** Writes the benchmark's NIfTI into `dir`: `{ file, bytes, sha256, seconds }`. */
function makeVolume(dir) {
  const t0 = performance.now();
  const [sx, sy, sz] = SOURCE_DIMS;
  const raw = readFileSync(CT_RAW);
  if (raw.length !== sx * sy * sz * 2) throw new Error(`${CT_RAW}: ${raw.length} bytes, expected ${sx * sy * sz * 2}`);
  const src = new Float32Array(sx * sy * sz);
  for (let i = 0; i < src.length; i++) src[i] = raw.readUInt16BE(2 * i);

  const [nx, ny, nz] = DIMS;
  const [tx, ty, tz] = [axisTaps(sx, nx), axisTaps(sy, ny), axisTaps(sz, nz)];
  const header = niftiHeader(DIMS, SPACING);
  const out = Buffer.alloc(header.length + nx * ny * nz * 2);
  header.copy(out);
  const voxels = new Int16Array(out.buffer, out.byteOffset + header.length, nx * ny * nz); // little-endian host
  if (new Uint8Array(new Uint16Array([1]).buffer)[0] !== 1) throw new Error('a big-endian host: the volume would be written big-endian');
  const row = new Float32Array(sx); // the source row at (y, z), interpolated in y and z
  let o = 0;
  for (let z = 0; z < nz; z++) {
    const [z0, z1, wz] = [tz.i0[z] * sx * sy, tz.i1[z] * sx * sy, tz.w[z]];
    for (let y = 0; y < ny; y++) {
      const [y0, y1, wy] = [ty.i0[y] * sx, ty.i1[y] * sx, ty.w[y]];
      for (let x = 0; x < sx; x++) {
        const a = src[z0 + y0 + x] + wy * (src[z0 + y1 + x] - src[z0 + y0 + x]);
        const b = src[z1 + y0 + x] + wy * (src[z1 + y1 + x] - src[z1 + y0 + x]);
        row[x] = a + wz * (b - a);
      }
      for (let x = 0; x < nx; x++) {
        const a = row[tx.i0[x]];
        voxels[o++] = Math.round(a + tx.w[x] * (row[tx.i1[x]] - a)) - 1024;
      }
    }
  }
  const file = path.join(dir, 'ct-head-512x512x300-int16.nii');
  writeFileSync(file, out);
  const sha256 = createHash('sha256').update(out).digest('hex');
  return { file, bytes: out.length, sha256, seconds: (performance.now() - t0) / 1000 };
}

// --- Servers -----------------------------------------------------------------------------------

/** The voxcast server as tests/e2e/harness.mjs starts it (in-memory store): `{ base, stop }`. */
async function startVoxcast() {
  const port = await freePort();
  const base = `http://127.0.0.1:${port}`;
  const server = spawn(SERVER_BIN, ['serve', '--addr', `127.0.0.1:${port}`, '--web-dir', WEB_DIR, '--store', 'none'], {
    cwd: ROOT,
    stdio: ['ignore', 'ignore', 'inherit'],
  });
  const exited = new Promise((r) => server.once('exit', r));
  const deadline = Date.now() + 30_000;
  for (;;) {
    if (server.exitCode !== null) throw new Error(`${SERVER_BIN} exited with ${server.exitCode}`);
    try {
      if ((await fetch(`${base}/healthz`)).ok) break;
    } catch { /* not up yet */ }
    if (Date.now() > deadline) throw new Error(`the server did not answer ${base}/healthz within 30 s`);
    await sleep(100);
  }
  const stop = async () => {
    if (server.exitCode === null && server.signalCode === null) {
      server.kill('SIGTERM');
      await exited;
    }
  };
  return { base, stop };
}

const MIME = { '.html': 'text/html; charset=utf-8', '.js': 'text/javascript; charset=utf-8', '.nii': 'application/octet-stream' };

/**
 * NiiVue's page: a static server on 127.0.0.1 for `routes` (URL path to file), cross-origin
 * isolated as voxcast's server is (so both pages can measure their own memory). `{ base, stop }`.
 */
async function startStatic(routes) {
  const server = http.createServer((req, res) => {
    const file = routes[new URL(req.url, 'http://x').pathname];
    const headers = { 'Cross-Origin-Opener-Policy': 'same-origin', 'Cross-Origin-Embedder-Policy': 'require-corp', 'Cache-Control': 'no-store' };
    if (!file || req.method !== 'GET') {
      res.writeHead(404, { ...headers, 'Content-Type': 'text/plain' }).end('not found');
      return;
    }
    res.writeHead(200, { ...headers, 'Content-Type': MIME[path.extname(file)] ?? 'application/octet-stream', 'Content-Length': statSync(file).size });
    createReadStream(file).pipe(res);
  });
  await new Promise((r) => server.listen(0, '127.0.0.1', r));
  const base = `http://127.0.0.1:${server.address().port}`;
  const stop = () => new Promise((r) => { server.closeAllConnections(); server.close(r); });
  return { base, stop };
}

// --- Memory ------------------------------------------------------------------------------------

/** The process and its descendants (from every /proc/PID/stat's ppid), `pid` first. */
function processTree(pid) {
  const children = new Map();
  for (const name of readdirSync('/proc')) {
    if (!/^\d+$/.test(name)) continue;
    let stat;
    try { stat = readFileSync(`/proc/${name}/stat`, 'utf8'); } catch { continue; } // gone meanwhile
    // "pid (comm) state ppid ...": comm may hold spaces and parentheses.
    const ppid = Number(stat.slice(stat.lastIndexOf(')') + 2).split(' ')[1]);
    if (!children.has(ppid)) children.set(ppid, []);
    children.get(ppid).push(Number(name));
  }
  const tree = [pid];
  for (let i = 0; i < tree.length; i++) tree.push(...(children.get(tree[i]) ?? []));
  return tree;
}

/** Chromium's name for a process: its `--type` (and utility sub-type), `browser` without one. */
function processKind(pid) {
  // Chromium rewrites its child processes' titles: arguments then part with spaces, not NULs.
  const args = readFileSync(`/proc/${pid}/cmdline`, 'utf8').split(/[\0 ]/);
  const arg = (k) => args.find((a) => a.startsWith(`--${k}=`))?.slice(k.length + 3);
  const type = arg('type');
  if (!type) return path.basename(args[0]) === 'chromium' ? 'browser' : path.basename(args[0]);
  const sub = arg('utility-sub-type');
  return sub ? `${type}:${sub.replace(/\.mojom\..*/, '')}` : type;
}

/** PSS and RSS (KiB) of every process in the browser's tree, from smaps_rollup. */
function treeMemory(rootPid, { kinds = true } = {}) {
  const processes = [];
  for (const pid of processTree(rootPid)) {
    try {
      const rollup = readFileSync(`/proc/${pid}/smaps_rollup`, 'utf8');
      const kib = (field) => Number(rollup.match(new RegExp(`^${field}:\\s+(\\d+) kB`, 'm'))?.[1] ?? NaN);
      processes.push({ pid, kind: kinds ? processKind(pid) : null, pssKiB: kib('Pss'), rssKiB: kib('Rss') });
    } catch { /* exited meanwhile */ }
  }
  const sum = (k) => processes.reduce((n, p) => n + p[k], 0);
  const largest = processes.reduce((a, p) => (p.pssKiB > a.pssKiB ? p : a), { pid: null, kind: null, pssKiB: 0 });
  const gpu = processes.filter((p) => p.kind === 'gpu-process');
  return {
    pssKiB: sum('pssKiB'),
    rssKiB: sum('rssKiB'),
    largest: { pid: largest.pid, kind: largest.kind, pssKiB: largest.pssKiB },
    gpuPssKiB: gpu.length ? gpu.reduce((n, p) => n + p.pssKiB, 0) : null,
    processes,
  };
}

/** The page's `measureUserAgentSpecificMemory()`: bytes and a breakdown by scope, or null. */
async function uaMemory(page) {
  return page.evaluate(async (ms) => {
    if (!self.crossOriginIsolated || !performance.measureUserAgentSpecificMemory) return null;
    const timeout = new Promise((r) => setTimeout(() => r(null), ms));
    const m = await Promise.race([performance.measureUserAgentSpecificMemory(), timeout]);
    if (!m) return null;
    const byScope = {};
    for (const e of m.breakdown) {
      const scope = e.attribution.map((a) => a.scope).join('+') || (e.types.join('+') || 'other');
      byScope[scope] = (byScope[scope] ?? 0) + e.bytes;
    }
    return { bytes: m.bytes, byScope };
  }, UA_MEMORY_MS);
}

/**
 * The largest total PSS and RSS of the tree seen from launch on, sampled every `PEAK_EVERY_MS`
 * (a transient shorter than that can be missed).
 */
class PeakSampler {
  constructor(pid) {
    this.pssKiB = 0;
    this.rssKiB = 0;
    this.timer = setInterval(() => {
      const m = treeMemory(pid, { kinds: false }); // an empty tree once the browser is gone
      this.pssKiB = Math.max(this.pssKiB, m.pssKiB);
      this.rssKiB = Math.max(this.rssKiB, m.rssKiB);
    }, PEAK_EVERY_MS);
  }

  stop() {
    clearInterval(this.timer);
    return { pssKiB: this.pssKiB, rssKiB: this.rssKiB };
  }
}

/** Settles, collects garbage, settles, then measures the tree and the page. */
async function measure({ pid, page, peak }) {
  await sleep(SETTLE_MS);
  const gc = await page.evaluate(() => { if (typeof gc !== 'function') return false; gc(); return true; });
  await sleep(AFTER_GC_MS);
  const tree = treeMemory(pid);
  const peakMemory = peak.stop();
  const t0 = Date.now();
  const ua = await uaMemory(page);
  return { ...tree, peak: peakMemory, gc, uaMemory: ua, uaMemorySeconds: (Date.now() - t0) / 1000, loadavg1: loadavg1() };
}

// --- The two viewers ---------------------------------------------------------------------------

/**
 * A fresh Chromium with one page: `{ browser, page, errors, pid, peak, close }`. Launched as a server
 * and connected to, because a BrowserServer knows its process (`pid`: the browser process, the
 * root of the tree measured) and a launched Browser does not.
 */
async function launch(extraArgs = []) {
  const server = await chromium.launchServer({ executablePath: '/usr/bin/chromium', args: [...CHROMIUM_ARGS, ...extraArgs] });
  const browser = await chromium.connect(server.wsEndpoint());
  const page = await browser.newPage({ viewport: VIEWPORT, deviceScaleFactor: 1 });
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(`page error: ${e.message}`));
  page.on('response', (r) => { if (r.status() >= 400) errors.push(`${r.status()} ${r.url()}`); });
  const pid = server.process().pid;
  const peak = new PeakSampler(pid);
  const close = async () => {
    peak.stop();
    await browser.close().catch(() => {});
    await server.close();
  };
  return { browser, page, errors, pid, peak, close };
}

/** voxcast with `workers` render workers: start page, first frame, open the file, its full frame. */
async function runVoxcast(base, workers, volume, shot) {
  const session = await launch();
  const { page, errors, close } = session;
  try {
    await page.goto(`${base}/?workers=${workers}`);
    await page.waitForFunction(() => window.voxcast?.ready && window.voxcast.fullFrames > 0, null, { timeout: LOAD_MS, polling: 250 });
    const t0 = Date.now();
    await page.setInputFiles('#file', volume.file);
    // The first full frame after the file's volume is in every worker (`droppedFile` is set then).
    await page.waitForFunction(() => {
      const v = window.voxcast;
      if (v.droppedFile && window.__fullBefore === undefined) window.__fullBefore = v.fullFrames;
      return window.__fullBefore !== undefined && v.fullFrames > window.__fullBefore;
    }, null, { timeout: LOAD_MS, polling: 100 }).catch(async (err) => {
      const state = await page.evaluate(() => ({ status: document.getElementById('status').textContent, errors: window.voxcast.errors }));
      throw new Error(`${err.message}\nvoxcast, ${workers} workers: ${JSON.stringify(state)} ${errors.join('; ')}`);
    });
    const loadSeconds = (Date.now() - t0) / 1000;
    const state = await page.evaluate(() => ({
      dims: window.voxcast.volume?.dims,
      workers: window.voxcast.renderer.count,
      frame: { width: window.voxcast.lastFull.width, height: window.voxcast.lastFull.height, ms: window.voxcast.lastFull.seconds * 1000 },
    }));
    if (String(state.dims) !== String(DIMS)) throw new Error(`voxcast shows a ${state.dims} volume, not the file's ${DIMS}`);
    if (state.workers !== workers) throw new Error(`voxcast runs ${state.workers} workers, asked for ${workers}`);
    const memory = await measure(session);
    if (shot) await page.screenshot({ path: shot }); // after measuring: it costs memory itself
    return { viewer: 'voxcast', workers, loadSeconds, ...state, ...memory, consoleErrors: errors };
  } finally {
    await close();
  }
}

/** NiiVue: its page loads the file and draws the 3D render. */
async function runNiivue(base, shot) {
  const session = await launch(WEBGL_ARGS);
  const { page, errors, close } = session;
  try {
    const t0 = Date.now();
    await page.goto(`${base}/niivue.html`);
    await page.waitForFunction(() => window.niivueReady || window.niivueError, null, { timeout: LOAD_MS, polling: 250 });
    const loadSeconds = (Date.now() - t0) / 1000;
    const state = await page.evaluate(() => {
      if (window.niivueError) return { error: window.niivueError };
      const { instance, ...rest } = window.niivue;
      return rest;
    });
    if (state.error) throw new Error(`NiiVue failed: ${state.error}\n${errors.join('\n')}`);
    // WebGL2 must really draw: the 3D render lights a good part of the canvas, the empty scene not.
    if (!/swiftshader|angle/i.test(state.renderer)) throw new Error(`NiiVue's WebGL2 renderer is ${state.renderer}`);
    if (state.after.lit < 0.05 * state.after.width * state.after.height || state.after.lit <= 2 * state.before.lit) {
      throw new Error(`NiiVue drew nothing of the volume: ${JSON.stringify(state)}`);
    }
    if (String(state.dims) !== String(DIMS)) throw new Error(`NiiVue shows a ${state.dims} volume, not the file's ${DIMS}`);
    const memory = await measure(session);
    if (shot) await page.screenshot({ path: shot });
    return { viewer: 'niivue', workers: null, loadSeconds, ...state, ...memory, consoleErrors: errors };
  } finally {
    await close();
  }
}

// --- Report ------------------------------------------------------------------------------------

const median = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length % 2 ? s[(s.length - 1) / 2] : (s[s.length / 2 - 1] + s[s.length / 2]) / 2;
};
const gib = (kib) => kib / 1024 ** 2;
const f2 = (x) => x.toFixed(2);

/** "median (min–max)" of `xs` through `fmt`; one value alone. */
function spread(xs, fmt) {
  const ok = xs.filter((x) => x !== null && x !== undefined && Number.isFinite(x));
  if (!ok.length) return 'n/a';
  if (ok.length === 1) return fmt(ok[0]);
  return `${fmt(median(ok))} (${fmt(Math.min(...ok))}–${fmt(Math.max(...ok))})${ok.length < xs.length ? ` [${ok.length}/${xs.length}]` : ''}`;
}

/** The command's arguments without those naming side outputs (the JSON, the screenshots), which
 * do not change what is measured. */
function measuredArgs(args) {
  const out = [];
  for (let i = 0; i < args.length; i++) {
    const [name] = args[i].split('=');
    if (name === '--json' || name === '--screenshots') {
      if (!args[i].includes('=')) i++;
      continue;
    }
    out.push(args[i]);
  }
  return out;
}

/** The repository's commit (7 hex digits), `+changes` when the work tree differs from it. */
function commitMeasured() {
  const git = (...args) => execFileSync('git', ['-C', ROOT, ...args], { encoding: 'utf8' }).trim();
  try {
    const dirty = git('status', '--porcelain', '--untracked-files=no') !== '';
    return `${git('rev-parse', '--short=7', 'HEAD')}${dirty ? '+changes' : ''}`;
  } catch {
    return 'unknown';
  }
}

function markdown(run) {
  const rows = [{ label: `NiiVue ${NIIVUE_VERSION} (WebGL2, SwiftShader)`, key: 'niivue' }, ...run.workers.map((n) => ({ label: `voxcast, ${n} worker${n > 1 ? 's' : ''}`, key: `voxcast-${n}` }))];
  const niivuePss = median(run.results.filter((r) => r.key === 'niivue').map((r) => r.pssKiB));
  const lines = [
    `Generated by \`scripts/browser-memory.sh\`: \`${run.command}\``,
    '',
    `Commit ${run.commit}, ${run.date}; ${run.chromium}; ${run.rounds} round${run.rounds > 1 ? 's' : ''}; 1-min load average ${run.loadavg1.before} before, ${run.loadavg1.after} after; ${run.cpus} CPUs, ${f2(run.memGiB)} GiB.`,
    `Volume: ${DIMS.join('x')} int16 NIfTI-1 (${f2(run.volume.bytes / 1024 ** 2)} MiB, sha256 ${run.volume.sha256.slice(0, 16)}…), the CT head upsampled. Viewport ${VIEWPORT.width}x${VIEWPORT.height}.`,
    '',
    'Memory in GiB once the volume is drawn (3 s settle, gc(), 2 s): median (min–max) over rounds. Total PSS and RSS are sums over the whole Chromium process tree;',
    `"peak" is the largest total PSS sampled every ${PEAK_EVERY_MS} ms from launch to the measurement (loading included);`,
    '"largest" is the largest single process (the renderer, whose threads are the page and its workers); "GPU" is the GPU process; "UA" is the page\'s',
    '`performance.measureUserAgentSpecificMemory()` (the JS heaps of the page and its workers, ArrayBuffers included; an unshared WebAssembly memory is not counted, a shared one once for every context that holds it: voxcast\'s page, its loading worker and each render worker, so it overstates one memory by that count; n/a: no answer in 60 s). Load: file opened to first full frame (voxcast), page open to drawn (NiiVue).',
    '',
    '| viewer | total PSS | peak total PSS | total RSS | largest process PSS | GPU process PSS | UA memory | load s | PSS / NiiVue |',
    '|---|---|---|---|---|---|---|---|---|',
  ];
  for (const row of rows) {
    const rs = run.results.filter((r) => r.key === row.key);
    const failed = run.failures.filter((f) => f.key === row.key);
    if (!rs.length) {
      lines.push(`| ${row.label} | failed: ${failed.map((f) => f.error.split('\n')[0]).join('; ') || 'not run'} | | | | | | | |`);
      continue;
    }
    const pss = rs.map((r) => gib(r.pssKiB));
    const ratio = row.key === 'niivue' || !Number.isFinite(niivuePss) ? '' : `${f2(median(rs.map((r) => r.pssKiB)) / niivuePss)}x`;
    lines.push(`| ${row.label}${failed.length ? ` (${failed.length} failed)` : ''} | ${spread(pss, f2)} | ${spread(rs.map((r) => gib(r.peak.pssKiB)), f2)} | ${spread(rs.map((r) => gib(r.rssKiB)), f2)} | ${spread(rs.map((r) => gib(r.largest.pssKiB)), f2)} `
      + `| ${spread(rs.map((r) => (r.gpuPssKiB === null ? null : gib(r.gpuPssKiB))), f2)} | ${spread(rs.map((r) => (r.uaMemory ? r.uaMemory.bytes / 1024 ** 3 : null)), f2)} `
      + `| ${spread(rs.map((r) => r.loadSeconds), (x) => x.toFixed(0))} | ${ratio} |`);
  }
  lines.push('', 'PSS / NiiVue: the median total PSS of the row over NiiVue\'s median, both from this run.');
  return `${lines.join('\n')}\n`;
}

// --- Main --------------------------------------------------------------------------------------

async function main() {
  const opts = cli();
  if (!existsSync(CT_RAW)) throw new Error(`the CT head is missing: ${CT_RAW} (../shared/data, see its MANIFEST.md, is needed)`);
  if (!existsSync(SERVER_BIN)) throw new Error(`no server binary at ${SERVER_BIN} (set VOXCAST_SERVER_BIN, or cargo build -p voxcast-server --bin voxcast)`);
  if (!existsSync(path.join(WEB_DIR, 'index.html'))) throw new Error(`no viewer at ${WEB_DIR} (set VOXCAST_WEB_DIR, or run web/build.sh)`);
  if (!existsSync(NIIVUE_JS)) throw new Error(`no NiiVue at ${NIIVUE_JS} (npm ci in benches/browser)`);
  if (opts.screenshots) mkdirSync(opts.screenshots, { recursive: true });

  const env = ['VOXCAST_SERVER_BIN', 'VOXCAST_WEB_DIR'].filter((k) => process.env[k]).map((k) => `${k}=${process.env[k]} `).join('');
  const run = {
    command: `${env}scripts/browser-memory.sh ${measuredArgs(process.argv.slice(2)).join(' ')}`.trim(),
    date: new Date().toISOString(),
    commit: commitMeasured(),
    cpus: os.cpus().length,
    memGiB: os.totalmem() / 1024 ** 3,
    serverBin: SERVER_BIN,
    webDir: WEB_DIR,
    niivue: NIIVUE_VERSION,
    viewport: VIEWPORT,
    workers: opts.workers,
    rounds: opts.rounds,
    loadavg1: { before: loadavg1(), after: null },
    results: [],
    failures: [],
  };

  const tmp = mkdtempSync(path.join(os.tmpdir(), 'voxcast-browser-memory-'));
  const stops = [];
  const cleanUp = async () => {
    for (const stop of stops.reverse()) await stop().catch(() => {});
    rmSync(tmp, { recursive: true, force: true });
  };
  process.once('SIGINT', () => { cleanUp().finally(() => process.exit(130)); });
  try {
    log(`generating the volume in ${tmp}`);
    const volume = makeVolume(tmp);
    run.volume = { dims: DIMS, spacing: SPACING, bytes: volume.bytes, sha256: volume.sha256 };
    log(`${volume.file}: ${volume.bytes} bytes in ${volume.seconds.toFixed(1)} s, sha256 ${volume.sha256}`);

    const voxcast = await startVoxcast();
    stops.push(voxcast.stop);
    const statics = await startStatic({ '/niivue.html': path.join(HERE, 'niivue.html'), '/niivue.js': NIIVUE_JS, '/volume.nii': volume.file });
    stops.push(statics.stop);
    const probe = await chromium.launch({ executablePath: '/usr/bin/chromium', args: CHROMIUM_ARGS });
    run.chromium = `Chromium ${probe.version()}`;
    await probe.close();

    const jobs = [{ key: 'niivue' }, ...opts.workers.map((n) => ({ key: `voxcast-${n}`, workers: n }))];
    for (let round = 1; round <= opts.rounds; round++) {
      // Alternate the order, so that no viewer always runs first on a fresh (or tired) machine.
      for (const job of round % 2 ? jobs : [...jobs].reverse()) {
        const shot = opts.screenshots && round === 1 ? path.join(opts.screenshots, `${job.key}.png`) : null;
        log(`round ${round}: ${job.key} (load average ${loadavg1()})`);
        try {
          const r = job.workers ? await runVoxcast(voxcast.base, job.workers, volume, shot) : await runNiivue(statics.base, shot);
          run.results.push({ key: job.key, round, ...r });
          log(`  total PSS ${f2(gib(r.pssKiB))} GiB, RSS ${f2(gib(r.rssKiB))} GiB, largest ${r.largest.kind} ${f2(gib(r.largest.pssKiB))} GiB, `
            + `UA ${r.uaMemory ? f2(r.uaMemory.bytes / 1024 ** 3) : 'n/a'} GiB, load ${r.loadSeconds.toFixed(1)} s`);
        } catch (err) {
          run.failures.push({ key: job.key, round, error: String(err?.message ?? err) });
          log(`  failed: ${err?.message ?? err}`);
        }
      }
    }
  } finally {
    run.loadavg1.after = loadavg1();
    await cleanUp();
  }

  const md = markdown(run);
  process.stdout.write(md);
  if (opts.out) writeFileSync(opts.out, md);
  if (opts.json) writeFileSync(opts.json, `${JSON.stringify(run, null, 2)}\n`);
  if (run.failures.length) process.exitCode = 1;
}

await main().catch((err) => {
  console.error(`browser-memory: ${err?.message ?? err}`);
  process.exit(1);
});
