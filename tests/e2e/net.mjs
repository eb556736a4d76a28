// Small network helpers of the browser tests and benchmarks, without dependencies (so that
// benches/browser can use them without the end-to-end test's packages).
import net from 'node:net';

/** A TCP port free on 127.0.0.1 now. */
export function freePort() {
  return new Promise((resolve, reject) => {
    const s = net.createServer();
    s.once('error', reject);
    s.listen(0, '127.0.0.1', () => {
      const { port } = s.address();
      s.close(() => resolve(port));
    });
  });
}

/** Resolves once `url`/healthz answers 200, or throws after `ms`. */
export async function waitForHealth(url, ms) {
  const deadline = Date.now() + ms;
  for (;;) {
    try {
      const res = await fetch(`${url}/healthz`);
      if (res.ok) return;
    } catch { /* not up yet */ }
    if (Date.now() > deadline) throw new Error(`server did not answer ${url}/healthz within ${ms} ms`);
    await new Promise((r) => setTimeout(r, 100));
  }
}
