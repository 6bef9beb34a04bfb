// Keeps long series drawable: at most `max` points per chart (Largest-Triangle-Three-Buckets
// picks the points that keep the shape; first and last points are always kept).

export const kMaxChartPoints = 2000;

/** Indices (ascending) of at most `max` points of the series (x[i], y[i]) chosen by LTTB. */
export function lttbIndices(x, y, max = kMaxChartPoints) {
  const n = Math.min(x.length, y.length);
  if (max >= n || n <= 2) return Array.from({ length: n }, (_, i) => i);
  if (max < 3) return max <= 1 ? [n - 1] : [0, n - 1];
  const out = [0];
  const bucket = (n - 2) / (max - 2);
  let a = 0;
  for (let i = 0; i < max - 2; ++i) {
    const start = Math.floor(i * bucket) + 1;
    const end = Math.min(Math.floor((i + 1) * bucket) + 1, n - 1);
    const nextStart = end;
    const nextEnd = Math.min(Math.floor((i + 2) * bucket) + 1, n);
    let ax = 0;
    let ay = 0;
    let cnt = 0;
    for (let j = nextStart; j < nextEnd; ++j) {
      const yj = y[j];
      if (yj === null || yj === undefined || Number.isNaN(yj)) continue;
      ax += x[j];
      ay += yj;
      ++cnt;
    }
    if (cnt === 0) {
      ax = x[n - 1];
      ay = y[n - 1] ?? 0;
    } else {
      ax /= cnt;
      ay /= cnt;
    }
    let best = start;
    let bestArea = -1;
    const pax = x[a];
    const pay = y[a] ?? 0;
    for (let j = start; j < end; ++j) {
      const yj = y[j] ?? pay;
      const area = Math.abs((pax - ax) * (yj - pay) - (pax - x[j]) * (ay - pay));
      if (area > bestArea) {
        bestArea = area;
        best = j;
      }
    }
    out.push(best);
    a = best;
  }
  out.push(n - 1);
  return out;
}

/**
 * Downsamples columns sharing one x axis: [x, y1, y2, ...] → same shape with ≤ max points.
 * The points are chosen on the mean of the y columns so every series keeps its turns.
 */
export function downsampleColumns(columns, max = kMaxChartPoints) {
  const [x, ...ys] = columns;
  if (x.length <= max) return columns.map((c) => c.slice());
  const mean = x.map((_, i) => {
    let s = 0;
    let c = 0;
    for (const y of ys) {
      if (y[i] !== null && y[i] !== undefined && !Number.isNaN(y[i])) {
        s += y[i];
        ++c;
      }
    }
    return c ? s / c : null;
  });
  const idx = lttbIndices(x, mean, max);
  return columns.map((col) => idx.map((i) => col[i]));
}

/** Evenly thins a list of points (scatter) to at most `max`, keeping the newest. */
export function thinPoints(points, max = kMaxChartPoints) {
  if (points.length <= max) return points.slice();
  const step = points.length / max;
  const out = [];
  for (let i = 0; i < max; ++i) out.push(points[Math.min(points.length - 1, Math.floor(points.length - 1 - (max - 1 - i) * step))]);
  return out;
}
