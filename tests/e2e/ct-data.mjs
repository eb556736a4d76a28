// Synthetic volumes the e2e tests write and load (a CT in HU).
/** A 48x44x36 CT in HU (int16): air around a ball of soft tissue with a bone core, +-10 HU ripple. */
export function ctHuNrrd(name = 'e2e ct head') {
  const [nx, ny, nz] = [48, 44, 36];
  const header = `NRRD0004\ntype: short\ndimension: 3\nsizes: ${nx} ${ny} ${nz}\nspacings: 1 1 1.5\nencoding: raw\nendian: little\ncontent: ${name}\n\n`;
  const data = Buffer.alloc(nx * ny * nz * 2);
  let n = 0;
  for (let k = 0; k < nz; k++) for (let j = 0; j < ny; j++) for (let i = 0; i < nx; i++) {
    const r = Math.hypot(i - 23.5, j - 21.5, (k - 17.5) * 1.5);
    const base = r < 6 ? 1000 : r < 15 ? 40 : -1000;
    data.writeInt16LE(base + ((i * 7 + j * 3 + k) % 21) - 10, 2 * n++);
  }
  return Buffer.concat([Buffer.from(header, 'latin1'), data]);
}
