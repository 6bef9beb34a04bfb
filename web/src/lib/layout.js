// The keyboard layout (the server's Layout JSON, in the keyboard frame K: metres, origin at the
// lower-left corner, x along the keys, y across) and its transform to screen pixels (y down).

/** The label drawn on a key: "C 0.5". */
export function keyLabel(key) {
  return `${key.note} ${formatSeconds(key.duration_s)}`;
}

function formatSeconds(s) {
  return String(Math.round(s * 1000) / 1000);
}

/** Index of the key containing p = [x, y] (half-open rectangles, as sim::Oracle), or -1. */
export function keyAt(layout, p) {
  if (!layout || !p) return -1;
  const [x, y] = p;
  return layout.keys.findIndex((k) => x >= k.x0_m && x < k.x1_m && y >= k.y0_m && y < k.y1_m);
}

/** Indices of the keys that sound `note` for `duration_s` (durations compared to 1 ms). */
export function keysForSound(layout, note, durationS) {
  if (!layout) return [];
  const out = [];
  layout.keys.forEach((k, i) => {
    if (k.note === note && (durationS === undefined || durationS === null || Math.abs(k.duration_s - durationS) < 1e-3)) out.push(i);
  });
  return out;
}

/** Centre of a key in K. */
export function keyCenter(key) {
  return [(key.x0_m + key.x1_m) / 2, (key.y0_m + key.y1_m) / 2];
}

/**
 * A transform that fits the region `bounds` = {xmin, xmax, ymin, ymax} (K, metres) into a
 * width × height pixel box with `margin` pixels, keeping the aspect ratio (drawn to scale) and
 * flipping y so that K's y points up on the screen.
 */
export function makeTransform(bounds, width, height, margin = 8) {
  const w = bounds.xmax - bounds.xmin;
  const h = bounds.ymax - bounds.ymin;
  if (!(w > 0) || !(h > 0) || !(width > 2 * margin) || !(height > 2 * margin)) {
    throw new RangeError('makeTransform: empty bounds or box');
  }
  const scale = Math.min((width - 2 * margin) / w, (height - 2 * margin) / h);
  const ox = margin + ((width - 2 * margin) - w * scale) / 2;
  const oy = margin + ((height - 2 * margin) - h * scale) / 2;
  return {
    scale,
    toScreen([x, y]) {
      return [ox + (x - bounds.xmin) * scale, oy + (bounds.ymax - y) * scale];
    },
    toK([px, py]) {
      return [bounds.xmin + (px - ox) / scale, bounds.ymax - (py - oy) / scale];
    },
    rect(x0, y0, x1, y1) {
      const [sx0, sy1] = this.toScreen([x0, y1]);
      return { x: sx0, y: sy1, w: (x1 - x0) * scale, h: (y1 - y0) * scale };
    },
  };
}

/** Bounds of the keyboard with a relative margin, extended to include extra points (arm base). */
export function layoutBounds(layout, extraPoints = [], pad = 0.05) {
  let xmin = 0;
  let ymin = 0;
  let xmax = layout.width_m;
  let ymax = layout.height_m;
  for (const p of extraPoints) {
    if (!p) continue;
    xmin = Math.min(xmin, p[0]);
    xmax = Math.max(xmax, p[0]);
    ymin = Math.min(ymin, p[1]);
    ymax = Math.max(ymax, p[1]);
  }
  const padM = pad * Math.max(xmax - xmin, ymax - ymin);
  return { xmin: xmin - padM, xmax: xmax + padM, ymin: ymin - padM, ymax: ymax + padM };
}

/**
 * Where the arm's links run, as a polyline in K. The stream's `links` (joint positions, proposed
 * in docs/api.md) when given; otherwise a straight line from an assumed base in front of the
 * keyboard's middle to the fingertip (the contract's joints are angles without link lengths).
 */
export function armPolyline(layout, state) {
  if (!state) return null;
  if (Array.isArray(state.links) && state.links.length >= 2) return state.links;
  if (!state.fingertip) return null;
  return [assumedArmBase(layout), state.fingertip];
}

/** The base position used when the stream gives no `links`: centred, 15 cm below the keyboard. */
export function assumedArmBase(layout) {
  return [layout.width_m / 2, -0.15];
}
