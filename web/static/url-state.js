// The view state in the page's URL, so a link reopens the same picture. Every piece of state is a
// field with a name, a getter and a setter (strings), registered in one line:
//
//   urlState.field('pipeline', () => params.pipeline, (v) => setControl('pipeline', v));
//
// A field renamed keeps reading links of its former names: `{ formerly: ['old_name'] }` (read when
// the query lacks the name; the next `write()` puts the current name instead).
//
// `freezeDefaults()` notes every field's value at start-up; `write()` puts only the fields that
// differ from it into the query (a field registered with `{ always: true }`, whose value the
// volume's own defaults decide, whenever it is not null) (history.replaceState, no new history entry); `apply()` calls the
// setters of the fields the query names, in registration order. Numbers are written in full
// (JavaScript's shortest round-trip form), so a link reproduces the view exactly.

const fields = [];
let defaults = new Map();

/**
 * Registers a field: `get()` returns a string (or null: absent), `set(string)` applies one.
 * `always`: written even when equal to its start-up value (for values a volume's defaults set).
 * `formerly`: names the field had in older links, still read.
 */
export function field(name, get, set, { always = false, formerly = [] } = {}) {
  const names = [name, ...formerly];
  if (fields.some((f) => f.names.some((n) => names.includes(n)))) throw new Error(`url state: field ${name} registered twice`);
  fields.push({ name, names, get, set, always });
}

/** Notes the current values as the defaults (left out of the URL). */
export function freezeDefaults() {
  defaults = new Map(fields.map((f) => [f.name, f.get()]));
}

/** The query string of the current state. */
export function query() {
  const q = new URLSearchParams();
  for (const f of fields) {
    const v = f.get();
    if (v !== null && v !== undefined && (f.always || v !== defaults.get(f.name))) q.set(f.name, v);
  }
  return q.toString();
}

/** A link to the current state. */
export function link() {
  const q = query();
  return `${location.origin}${location.pathname}${q ? `?${q}` : ''}`;
}

/** Replaces the URL by the current state's (keeps page options such as `workers`). */
export function write() {
  const keep = new URLSearchParams(location.search);
  for (const f of fields) f.names.forEach((n) => keep.delete(n));
  const q = new URLSearchParams(query());
  for (const [k, v] of keep) q.set(k, v);
  const s = q.toString();
  const url = `${location.pathname}${s ? `?${s}` : ''}${location.hash}`;
  if (url !== `${location.pathname}${location.search}${location.hash}`) history.replaceState(history.state, '', url);
}

/**
 * Applies the fields `search` names; a value its setter rejects (throws) is skipped and reported
 * in the returned list of `"name: message"`.
 */
export function apply(search = location.search) {
  const q = new URLSearchParams(search);
  const errors = [];
  for (const f of fields) {
    const given = f.names.find((n) => q.has(n));
    if (given === undefined) continue;
    try {
      f.set(q.get(given));
    } catch (err) {
      errors.push(`${given}: ${err.message ?? err}`);
    }
  }
  return errors;
}
