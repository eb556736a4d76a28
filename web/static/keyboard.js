// Keys on the focused 3D view: arrows orbit (5°, shift 15°), alt or ctrl with arrows pan, + and −
// zoom, 0 or Home resets the view. A held key keeps moving with coarse frames; releasing it
// renders the full frame.

export const ORBIT_DEG = 5;
export const ORBIT_FAST_DEG = 15;
export const ZOOM_STEP = 1.15;
const PAN_PX = 24;

/**
 * @param {HTMLElement} el
 * @param {{orbit(dAzimuth: number, dElevation: number): void, zoom(factor: number): void,
 *          pan(dx: number, dy: number): void, reset(): void, end(): void}} on
 */
export function attachKeyboard(el, on) {
  let moving = false;
  el.addEventListener('keydown', (e) => {
    const d = e.shiftKey ? ORBIT_FAST_DEG : ORBIT_DEG;
    const pan = e.altKey || e.ctrlKey || e.metaKey;
    const arrows = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] };
    if (e.key in arrows) {
      const [x, y] = arrows[e.key];
      if (pan) on.pan(x * PAN_PX, y * PAN_PX);
      else on.orbit(x * d, y * d);
    } else if (e.key === '+' || e.key === '=') on.zoom(ZOOM_STEP);
    else if (e.key === '-' || e.key === '_') on.zoom(1 / ZOOM_STEP);
    else if (e.key === '0' || e.key === 'Home') {
      e.preventDefault();
      on.reset();
      return;
    } else return;
    e.preventDefault();
    moving = true;
  });
  el.addEventListener('keyup', () => {
    if (!moving) return;
    moving = false;
    on.end();
  });
  el.addEventListener('blur', () => {
    if (moving) { moving = false; on.end(); }
  });
}
