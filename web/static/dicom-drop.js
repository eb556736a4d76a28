// Files of a drop, folders included: a dropped folder (a DICOM series) is walked with
// DataTransferItem.webkitGetAsEntry(), recursively, into File objects named by their path
// inside the drop. Plain file drops come back as they are. A folder picked with the folder
// button (<input webkitdirectory>) comes as a flat list whose files know their path inside it:
// the same names, in the same order, the same files skipped.

const MAX_FILES = 100000;

/** Reads every entry of a directory (readEntries returns batches until an empty one). */
function readAll(reader) {
  return new Promise((resolve, reject) => {
    const out = [];
    const next = () => reader.readEntries((batch) => {
      if (!batch.length) resolve(out);
      else { out.push(...batch); next(); }
    }, reject);
    next();
  });
}

/** Zarr version 2's metadata documents: dot files that a store needs. */
const ZARR_DOCUMENTS = ['.zarray', '.zattrs', '.zgroup'];

/** A hidden file or folder (.DS_Store, .git) anywhere on `path`: skipped, as the walk skips it. */
const hidden = (path) => path.split('/').some((part) => part.startsWith('.') && !ZARR_DOCUMENTS.includes(part));

const order = (a, b) => (a < b ? -1 : a > b ? 1 : 0);
const byName = (a, b) => order(a.name, b.name);

/** Paths compared part by part: the order of the walk, siblings by name, each folder whole. */
function byPath(a, b) {
  const [pa, pb] = [a.split('/'), b.split('/')];
  for (let i = 0; i < Math.min(pa.length, pb.length); i++) {
    const o = order(pa[i], pb[i]);
    if (o) return o;
  }
  return pa.length - pb.length;
}

const fileOf = (entry) => new Promise((resolve, reject) => entry.file(resolve, reject));

async function walk(entry, prefix, out) {
  if (out.length >= MAX_FILES) throw new Error(`the drop holds more than ${MAX_FILES} files`);
  if (entry.name.startsWith('.') && !ZARR_DOCUMENTS.includes(entry.name)) return; // .DS_Store, .git
  if (entry.isFile) {
    const f = await fileOf(entry);
    out.push(new File([f], prefix + entry.name, { type: f.type }));
  } else if (entry.isDirectory) {
    const children = await readAll(entry.createReader());
    children.sort(byName);
    for (const c of children) await walk(c, `${prefix}${entry.name}/`, out);
  }
}

/**
 * The files of `dataTransfer`. Call it synchronously in the drop handler: the entries are taken
 * before the first await, after which the browser empties the DataTransfer.
 */
export async function filesFromDrop(dataTransfer) {
  const items = [...(dataTransfer?.items ?? [])];
  const entries = items.map((i) => (i.kind === 'file' && i.webkitGetAsEntry ? i.webkitGetAsEntry() : null));
  if (!entries.some((e) => e?.isDirectory)) return [...(dataTransfer?.files ?? [])];
  const out = [];
  for (const e of entries) if (e) await walk(e, '', out);
  return out;
}

/**
 * The files of a folder picked with <input webkitdirectory>, named by their path inside the
 * picked folder's parent (`webkitRelativePath`, which starts with the folder's own name, as a
 * dropped folder's walk does), in the walk's order, hidden files and folders left out.
 */
export function filesFromFolder(fileList) {
  const files = [...(fileList ?? [])];
  if (files.length > MAX_FILES) throw new Error(`the folder holds more than ${MAX_FILES} files`);
  return files
    .map((f) => ({ path: f.webkitRelativePath || f.name, f }))
    .filter(({ path }) => !hidden(path))
    .sort((a, b) => byPath(a.path, b.path))
    .map(({ path, f }) => (path === f.name ? f : new File([f], path, { type: f.type })));
}
