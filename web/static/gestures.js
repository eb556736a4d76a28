// Pointer gestures on the 3D view: one finger or the left button orbits; two fingers pinch to
// zoom and move together to pan; shift-drag, the middle or right button pan with a mouse; the
// wheel (and a trackpad's pinch, which arrives as a ctrl-wheel) zooms; a click (one pointer, the
// left button, moved less than CLICK_PX in all) picks the point under it. Distances are CSS pixels.

/** Most a pointer may move between down and up for the gesture to be a click. */
export const CLICK_PX = 4;

/**
 * @param {HTMLElement} el
 * @param {{orbit(dx: number, dy: number): void, zoom(factor: number): void, pan(dx: number, dy: number): void,
 *          end(): void, start?(): void, click?(x: number, y: number): void}} on
 */
export function attachGestures(el, on) {
  const pointers = new Map();
  let mode = null; // 'orbit' | 'pan' | 'pinch'
  let pinch = null;
  let travel = 0; // CSS pixels moved since the first pointer went down
  let clickable = false; // one pointer, the left button, no shift

  const centre = () => {
    const ps = [...pointers.values()];
    return { x: (ps[0].x + ps[1].x) / 2, y: (ps[0].y + ps[1].y) / 2, d: Math.hypot(ps[0].x - ps[1].x, ps[0].y - ps[1].y) };
  };

  el.addEventListener('pointerdown', (e) => {
    if (e.pointerType === 'mouse' && e.button !== 0 && e.button !== 1 && e.button !== 2) return;
    e.preventDefault();
    el.focus({ preventScroll: true });
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    try { el.setPointerCapture(e.pointerId); } catch { /* a synthetic pointer */ }
    if (pointers.size === 1) {
      mode = e.shiftKey || e.button === 1 || e.button === 2 ? 'pan' : 'orbit';
      travel = 0;
      clickable = mode === 'orbit';
      on.start?.();
    } else if (pointers.size === 2) {
      mode = 'pinch';
      pinch = centre();
      clickable = false;
    }
    el.classList.add('dragging');
  });

  el.addEventListener('pointermove', (e) => {
    const p = pointers.get(e.pointerId);
    if (!p) return;
    const dx = e.clientX - p.x;
    const dy = e.clientY - p.y;
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    travel += Math.hypot(dx, dy);
    if (mode === 'pinch' && pointers.size === 2) {
      const c = centre();
      if (pinch.d > 0 && c.d > 0) on.zoom(c.d / pinch.d);
      on.pan(c.x - pinch.x, c.y - pinch.y);
      pinch = c;
    } else if (mode === 'orbit') on.orbit(dx, dy);
    else if (mode === 'pan') on.pan(dx, dy);
  });

  const up = (e) => {
    if (!pointers.delete(e.pointerId)) return;
    try { if (el.hasPointerCapture(e.pointerId)) el.releasePointerCapture(e.pointerId); } catch { /* synthetic */ }
    if (pointers.size === 1) {
      // From a pinch back to one finger: keep still until it lifts (no jump into an orbit).
      mode = 'none';
      return;
    }
    if (pointers.size === 0) {
      mode = null;
      el.classList.remove('dragging');
      if (clickable && travel < CLICK_PX && on.click) {
        const r = el.getBoundingClientRect();
        on.click(e.clientX - r.left, e.clientY - r.top);
      }
      on.end();
    }
  };
  el.addEventListener('pointerup', up);
  el.addEventListener('pointercancel', up);
  el.addEventListener('contextmenu', (e) => e.preventDefault());

  el.addEventListener('wheel', (e) => {
    e.preventDefault();
    const scale = e.deltaMode === 1 ? 16 : 1; // lines to pixels
    on.zoom(Math.exp(-e.deltaY * scale * (e.ctrlKey ? 0.01 : 0.0015)));
  }, { passive: false });
}
