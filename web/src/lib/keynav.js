// Arrow-key moves over the keys of a layout (roving focus: one Tab stop for the whole keyboard).
// Keys are rectangles in K (y up): Left/Right move to the nearest key along x in the same row,
// Up/Down to the row above/below (the key overlapping most in x), Home/End to the row's ends.

function rowOf(layout, i) {
  const k = layout.keys[i];
  return layout.keys.map((o, j) => ({ o, j })).filter(({ o }) => o.y0_m === k.y0_m).sort((a, b) => a.o.x0_m - b.o.x0_m).map(({ j }) => j);
}

/** The key index to focus after pressing `key` on key `i` (i itself when there is none). */
export function nextKeyIndex(layout, i, key) {
  if (!layout?.keys?.length) return i;
  if (!(i >= 0 && i < layout.keys.length)) return 0;
  const row = rowOf(layout, i);
  const at = row.indexOf(i);
  if (key === 'ArrowLeft') return row[Math.max(0, at - 1)];
  if (key === 'ArrowRight') return row[Math.min(row.length - 1, at + 1)];
  if (key === 'Home') return row[0];
  if (key === 'End') return row[row.length - 1];
  if (key !== 'ArrowUp' && key !== 'ArrowDown') return i;
  const k = layout.keys[i];
  const ys = [...new Set(layout.keys.map((o) => o.y0_m))].sort((a, b) => a - b);
  const y = ys[ys.indexOf(k.y0_m) + (key === 'ArrowUp' ? 1 : -1)];
  if (y === undefined) return i;
  let best = i;
  let bestOverlap = -Infinity;
  layout.keys.forEach((o, j) => {
    if (o.y0_m !== y) return;
    const overlap = Math.min(o.x1_m, k.x1_m) - Math.max(o.x0_m, k.x0_m);
    if (overlap > bestOverlap) { bestOverlap = overlap; best = j; }
  });
  return best;
}
