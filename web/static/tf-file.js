// Saving and loading a transfer function as JSON, in the service's body format (docs/api.md):
// `{"transfer_function": {"colour": [{"x", "rgb"}], "opacity": [{"x", "alpha"}], "gradient_opacity"}}`,
// which `POST /api/render` accepts as part of its body. Loading accepts that, a whole render body
// (other fields are ignored) or a bare transfer function, and checks it before using it.

/** The file's text for `tf`. */
export function serialise(tf) {
  return `${JSON.stringify({ transfer_function: tf }, null, 2)}\n`;
}

/** The transfer function in `text`, checked; throws an Error naming what is wrong. */
export function parse(text) {
  let value;
  try {
    value = JSON.parse(text);
  } catch (err) {
    throw new Error(`not JSON: ${err.message}`);
  }
  const tf = value?.transfer_function ?? value;
  const where = value?.transfer_function ? 'transfer_function' : '';
  const at = (path) => (where ? `${where}.${path}` : path);
  if (typeof tf !== 'object' || tf === null) throw new Error('no transfer function in the file');
  const list = (name, fields) => {
    const pts = tf[name];
    if (!Array.isArray(pts) || pts.length === 0) throw new Error(`${at(name)}: expected a list of points`);
    let last = -Infinity;
    pts.forEach((p, i) => {
      if (!(typeof p?.x === 'number' && p.x >= 0 && p.x <= 1)) throw new Error(`${at(`${name}[${i}].x`)}: expected a number in [0, 1]`);
      if (p.x < last) throw new Error(`${at(`${name}[${i}].x`)}: points must be sorted by x`);
      last = p.x;
      fields(p, i);
    });
    return pts;
  };
  const colour = list('colour', (p, i) => {
    if (!(Array.isArray(p.rgb) && p.rgb.length === 3 && p.rgb.every((v) => typeof v === 'number' && v >= 0 && v <= 1))) {
      throw new Error(`${at(`colour[${i}].rgb`)}: expected three numbers in [0, 1]`);
    }
  });
  const opacity = list('opacity', (p, i) => {
    if (!(typeof p.alpha === 'number' && p.alpha >= 0 && p.alpha <= 1)) throw new Error(`${at(`opacity[${i}].alpha`)}: expected a number in [0, 1]`);
  });
  const g = tf.gradient_opacity ?? null;
  if (g !== null && !(typeof g === 'number' && g > 0 && Number.isFinite(g))) throw new Error(`${at('gradient_opacity')}: expected null or a positive number`);
  return {
    colour: colour.map((p) => ({ x: p.x, rgb: [...p.rgb] })),
    opacity: opacity.map((p) => ({ x: p.x, alpha: p.alpha })),
    gradient_opacity: g,
  };
}

/** Offers `text` as a download named `name`. */
export function download(name, blob) {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10_000);
}
