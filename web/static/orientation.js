// Orientation labels at the 3D view's edges: which patient direction (L/R, A/P, S/I) each edge
// of the image shows. The whole project renders in LPS patient space (+x the patient's left,
// +y posterior, +z superior) and the camera orbits there, so the labels follow from the camera
// alone: this is the core's orbit camera (core/src/camera.rs, `OrbitCamera::view`) and letter rule
// (core/src/orientation.rs, `direction_letters`), written again in JavaScript. The server sends
// the same labels with every PNG (`X-Orientation-Labels`); the end-to-end test compares them.

/** Smallest component of a unit direction that gets a letter (the core's LABEL_MIN_COMPONENT). */
export const MIN_COMPONENT = 0.38;

const AXES = {
  x: [[1, 0, 0], [0, 1, 0]],
  '-x': [[-1, 0, 0], [0, 1, 0]],
  y: [[0, 1, 0], [0, 0, 1]],
  '-y': [[0, -1, 0], [0, 0, 1]],
  z: [[0, 0, 1], [1, 0, 0]],
  '-z': [[0, 0, -1], [1, 0, 0]],
};

const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const add = (a, b) => a.map((v, i) => v + b[i]);
const scale = (a, s) => a.map((v) => v * s);
const norm = (a) => Math.hypot(...a);
const unit = (a) => { const n = norm(a); return n > 0 ? scale(a, 1 / n) : a; };

/** The screen's right and up vectors (world = LPS) for view parameters `{ azimuth, elevation, up }`. */
export function screenFrame({ azimuth, elevation, up = 'z' }) {
  const [axis, a] = AXES[up] ?? AXES.z;
  const b = cross(axis, a);
  const az = (azimuth * Math.PI) / 180;
  const el = (elevation * Math.PI) / 180;
  const around = add(scale(a, Math.cos(az)), scale(b, Math.sin(az)));
  const offset = add(scale(around, Math.cos(el)), scale(axis, Math.sin(el)));
  const forward = scale(offset, -1);
  const c = cross(forward, axis);
  const worldUp = c[0] * c[0] + c[1] * c[1] + c[2] * c[2] < 1e-8 ? scale(around, -Math.sign(el)) : axis;
  const right = unit(cross(forward, worldUp));
  return { right, up: cross(right, forward), forward };
}

/** The anatomical letters of a world (LPS) direction, strongest first, e.g. `L`, `AL`. */
export function directionLetters(v) {
  const u = unit(v);
  const parts = [[u[0], 'L', 'R'], [u[1], 'P', 'A'], [u[2], 'S', 'I']];
  parts.sort((p, q) => Math.abs(q[0]) - Math.abs(p[0])); // stable: ties keep x, y, z order
  return parts.filter((p) => Math.abs(p[0]) >= MIN_COMPONENT).map(([c, pos, neg]) => (c > 0 ? pos : neg)).join('');
}

/** `{ left, right, top, bottom }`: the patient directions at the image's edges. */
export function edgeLabels(params) {
  const { right, up } = screenFrame(params);
  return {
    left: directionLetters(scale(right, -1)),
    right: directionLetters(right),
    top: directionLetters(up),
    bottom: directionLetters(scale(up, -1)),
  };
}

/** The server's `X-Orientation-Labels` header (`left=R right=L top=S bottom=I`) as an object. */
export function parseLabelsHeader(text) {
  return Object.fromEntries((text ?? '').split(/\s+/).filter(Boolean).map((kv) => kv.split('=')));
}

// Where each label sits on the canvas (fractions of its box), its offset in px and its anchor.
const PLACES = {
  left: { at: [0, 0.5], offset: [6, 0], transform: 'translateY(-50%)' },
  right: { at: [1, 0.5], offset: [-6, 0], transform: 'translate(-100%, -50%)' },
  top: { at: [0.5, 0], offset: [0, 6], transform: 'translateX(-50%)' },
  bottom: { at: [0.5, 1], offset: [0, -30], transform: 'translate(-50%, -100%)' },
};

/**
 * Four labels at the edges of `canvas` (the 3D view, also when slices share `container`, which
 * holds the canvas and is positioned); the top one moves below `avoid` (the toolbar) if they meet.
 */
export class OrientationLabels {
  constructor(container, canvas, avoid = null) {
    this.container = container;
    this.canvas = canvas;
    this.avoid = avoid;
    this.el = {};
    for (const [edge, place] of Object.entries(PLACES)) {
      const d = document.createElement('div');
      d.className = 'orientation-label';
      d.dataset.edge = edge;
      d.setAttribute('aria-label', `patient direction at the ${edge} edge`);
      d.style.cssText = `position: absolute; transform: ${place.transform}; pointer-events: none; font: bold 15px system-ui, sans-serif; `
        + 'color: #ffd966; text-shadow: 0 0 3px #000, 0 0 2px #000; letter-spacing: 1px;';
      container.append(d);
      this.el[edge] = d;
    }
    this.value = null;
  }

  /** Shows the labels of the frame drawn with view parameters `params`. */
  update(params) {
    const labels = edgeLabels(params);
    for (const [edge, text] of Object.entries(labels)) this.el[edge].textContent = text;
    this.place();
    this.value = labels;
    return labels;
  }

  /** Puts the labels at the canvas's edges. */
  place() {
    const v = this.container.getBoundingClientRect();
    const b = this.canvas.getBoundingClientRect();
    for (const [edge, { at, offset }] of Object.entries(PLACES)) {
      const s = this.el[edge].style;
      s.left = `${b.left - v.left + at[0] * b.width + offset[0]}px`;
      s.top = `${b.top - v.top + at[1] * b.height + offset[1]}px`;
    }
    const a = this.avoid?.getBoundingClientRect();
    const t = this.el.top.getBoundingClientRect();
    if (a && t.left < a.right && t.right > a.left && t.top < a.bottom && t.bottom > a.top) {
      this.el.top.style.top = `${a.bottom - v.top + 4}px`;
    }
  }
}
