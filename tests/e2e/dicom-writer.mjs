// A DICOM writer for the end-to-end tests: slices of a synthetic CT series (explicit VR little
// endian, signed 16-bit with a -1024 intercept; rows run to the patient's right and the slice
// normal points down, so the file order is not LPS) and a zip of stored entries.

export const [COLS, ROWS, SLICES] = [36, 30, 24];
export const UID = '1.2.826.0.1.3680043.2.1125.77';

export function element(group, elem, vr, value) {
  const long = ['OB', 'OW', 'SQ', 'UN', 'UT'].includes(vr);
  const head = Buffer.alloc(long ? 12 : 8);
  head.writeUInt16LE(group, 0);
  head.writeUInt16LE(elem, 2);
  head.write(vr, 4, 'latin1');
  if (long) head.writeUInt32LE(value.length, 8);
  else head.writeUInt16LE(value.length, 6);
  return Buffer.concat([head, value]);
}
export const str = (s, pad = ' ') => Buffer.from(s.length % 2 ? s + pad : s, 'latin1');
export const us = (v) => { const b = Buffer.alloc(2); b.writeUInt16LE(v); return b; };

// Image Orientation (Patient): rows along -x (to the patient's right), columns along +y
// (posterior); the normal, row x column, is -z. Image Position (Patient) of pixel (0, 0).
const [X0, Y0] = [14, -13.5];
const IOP = '-1\\0\\0\\0\\1\\0';
/** The ball's centre (mm, LPS), and a knot on its left (+x) superior (+z) side. */
export const CENTRE = [X0 - ((COLS - 1) / 2) * 0.8, Y0 + ((ROWS - 1) / 2) * 0.9, ((SLICES - 1) / 2) * 2.5];
export const KNOT = [CENTRE[0] + 8, CENTRE[1], CENTRE[2] + 8];

/** The series the slices belong to by default: the ball. */
export const BALL = { uid: UID, description: 'e2e ball', modality: 'CT', number: null };

/**
 * One slice: a ball of 1000 HU (radius 9 mm) with a knot (radius 4 mm) in -1000 HU air, at
 * height k * 2.5 mm. With `study` ({uid, date, description, patientName, patientId}) it also
 * carries the study and patient attributes an archive needs, and a SOP Instance UID of its own.
 */
export function slice(k, series = BALL, study = null) {
  const px = Buffer.alloc(COLS * ROWS * 2);
  for (let j = 0; j < ROWS; j++) for (let i = 0; i < COLS; i++) {
    const p = [X0 - i * 0.8, Y0 + j * 0.9, k * 2.5];
    const inside = Math.hypot(...p.map((c, n) => c - CENTRE[n])) < 9 || Math.hypot(...p.map((c, n) => c - KNOT[n])) < 4;
    px.writeInt16LE((inside ? 1000 : -1000) + 1024, 2 * (j * COLS + i));
  }
  const sop = `${series.uid}.${k + 1}`;
  const ds = Buffer.concat([
    ...(study ? [
      element(0x0008, 0x0016, 'UI', str('1.2.840.10008.5.1.4.1.1.2', '\0')),
      element(0x0008, 0x0018, 'UI', str(sop, '\0')),
      element(0x0008, 0x0020, 'DA', str(study.date)),
    ] : []),
    element(0x0008, 0x0060, 'CS', str(series.modality)),
    ...(study ? [element(0x0008, 0x1030, 'LO', str(study.description))] : []),
    element(0x0008, 0x103e, 'LO', str(series.description)),
    ...(study ? [
      element(0x0010, 0x0010, 'PN', str(study.patientName)),
      element(0x0010, 0x0020, 'LO', str(study.patientId)),
      element(0x0020, 0x000d, 'UI', str(study.uid, '\0')),
    ] : []),
    element(0x0020, 0x000e, 'UI', str(series.uid, '\0')),
    ...(series.number === null ? [] : [element(0x0020, 0x0011, 'IS', str(String(series.number)))]),
    element(0x0020, 0x0013, 'IS', str(String(k + 1))),
    element(0x0020, 0x0032, 'DS', str(`${X0}\\${Y0}\\${(k * 2.5).toFixed(1)}`)),
    element(0x0020, 0x0037, 'DS', str(IOP)),
    element(0x0028, 0x0002, 'US', us(1)),
    element(0x0028, 0x0004, 'CS', str('MONOCHROME2')),
    element(0x0028, 0x0010, 'US', us(ROWS)),
    element(0x0028, 0x0011, 'US', us(COLS)),
    element(0x0028, 0x0030, 'DS', str('0.9\\0.8')),
    element(0x0028, 0x0100, 'US', us(16)),
    element(0x0028, 0x0101, 'US', us(16)),
    element(0x0028, 0x0102, 'US', us(15)),
    element(0x0028, 0x0103, 'US', us(1)),
    element(0x0028, 0x1052, 'DS', str('-1024')),
    element(0x0028, 0x1053, 'DS', str('1')),
    element(0x7fe0, 0x0010, 'OW', px),
  ]);
  const meta = Buffer.concat([
    ...(study ? [
      element(0x0002, 0x0001, 'OB', Buffer.from([0, 1])),
      element(0x0002, 0x0002, 'UI', str('1.2.840.10008.5.1.4.1.1.2', '\0')),
      element(0x0002, 0x0003, 'UI', str(sop, '\0')),
    ] : []),
    element(0x0002, 0x0010, 'UI', str('1.2.840.10008.1.2.1', '\0')),
  ]);
  const len = Buffer.alloc(4); len.writeUInt32LE(meta.length);
  return Buffer.concat([Buffer.alloc(128), Buffer.from('DICM'), element(0x0002, 0x0000, 'UL', len), meta, ds]);
}

const CRC = Array.from({ length: 256 }, (_, n) => { let c = n; for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1; return c >>> 0; });
const crc32 = (b) => { let c = 0xffffffff; for (const x of b) c = CRC[(c ^ x) & 0xff] ^ (c >>> 8); return (c ^ 0xffffffff) >>> 0; };

/** A zip of stored (uncompressed) entries. */
export function zip(files) {
  const locals = [];
  const centrals = [];
  let offset = 0;
  for (const [name, data] of files) {
    const n = Buffer.from(name);
    const h = Buffer.alloc(30);
    h.writeUInt32LE(0x04034b50, 0); h.writeUInt16LE(20, 4); h.writeUInt32LE(crc32(data), 14);
    h.writeUInt32LE(data.length, 18); h.writeUInt32LE(data.length, 22); h.writeUInt16LE(n.length, 26);
    const c = Buffer.alloc(46);
    c.writeUInt32LE(0x02014b50, 0); c.writeUInt16LE(20, 4); c.writeUInt16LE(20, 6); c.writeUInt32LE(crc32(data), 16);
    c.writeUInt32LE(data.length, 20); c.writeUInt32LE(data.length, 24); c.writeUInt16LE(n.length, 28); c.writeUInt32LE(offset, 42);
    locals.push(h, n, data);
    centrals.push(c, n);
    offset += 30 + n.length + data.length;
  }
  const cd = Buffer.concat(centrals);
  const end = Buffer.alloc(22);
  end.writeUInt32LE(0x06054b50, 0); end.writeUInt16LE(files.length, 8); end.writeUInt16LE(files.length, 10);
  end.writeUInt32LE(cd.length, 12); end.writeUInt32LE(offset, 16);
  return Buffer.concat([...locals, cd, end]);
}

