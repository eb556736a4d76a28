// The 3D view's backing size: CSS pixels times devicePixelRatio (sharp on high-DPI screens),
// scaled down to at most `PIXEL_BUDGET` pixels (every pixel is ray-marched on the CPU).

/** Most pixels a full frame has. */
export const PIXEL_BUDGET = 2_400_000;

/** `{ width, height }` of the backing store for a `cssWidth x cssHeight` element at `dpr`. */
export function backingSize(cssWidth, cssHeight, dpr = 1, budget = PIXEL_BUDGET) {
  let w = Math.max(1, Math.round(cssWidth * dpr));
  let h = Math.max(1, Math.round(cssHeight * dpr));
  if (w * h > budget) {
    const s = Math.sqrt(budget / (w * h));
    w = Math.max(1, Math.floor(w * s));
    h = Math.max(1, Math.floor(h * s));
  }
  return { width: w, height: h };
}

/** Calls `onchange` when devicePixelRatio changes (a window moved to another screen, zoom). */
export function watchPixelRatio(onchange) {
  let query = null;
  const arm = () => {
    query?.removeEventListener('change', changed);
    query = matchMedia(`(resolution: ${window.devicePixelRatio}dppx)`);
    query.addEventListener('change', changed);
  };
  function changed() {
    arm();
    onchange();
  }
  arm();
}
