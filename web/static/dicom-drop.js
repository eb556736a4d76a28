// Files of a drop, folders included: a dropped folder (a DICOM series) is walked with
// DataTransferItem.webkitGetAsEntry(), recursively, into File objects named by their path
// inside the drop. Plain file drops come back as they are.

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

const fileOf = (entry) => new Promise((resolve, reject) => entry.file(resolve, reject));

async function walk(entry, prefix, out) {
  if (out.length >= MAX_FILES) throw new Error(`the drop holds more than ${MAX_FILES} files`);
  if (entry.name.startsWith('.')) return; // .DS_Store, .git
  if (entry.isFile) {
    const f = await fileOf(entry);
    out.push(new File([f], prefix + entry.name, { type: f.type }));
  } else if (entry.isDirectory) {
    const children = await readAll(entry.createReader());
    children.sort((a, b) => (a.name < b.name ? -1 : a.name > b.name ? 1 : 0));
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
