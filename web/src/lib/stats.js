// Small numeric helpers for the panels: histograms, means, ETA and percentage text.

/** Histogram of values into bins of `binWidth` from 0; the last bin collects everything ≥ max. */
export function histogram(values, binWidth, max) {
  const n = Math.max(1, Math.ceil(max / binWidth));
  const counts = new Array(n).fill(0);
  for (const v of values) {
    if (typeof v !== 'number' || Number.isNaN(v)) continue;
    const i = Math.min(n - 1, Math.max(0, Math.floor(v / binWidth)));
    counts[i] += 1;
  }
  return { edges: Array.from({ length: n + 1 }, (_, i) => i * binWidth), counts };
}

export function mean(values) {
  const v = values.filter((x) => typeof x === 'number' && !Number.isNaN(x));
  return v.length ? v.reduce((a, b) => a + b, 0) / v.length : null;
}

export function median(values) {
  const v = values.filter((x) => typeof x === 'number' && !Number.isNaN(x)).sort((a, b) => a - b);
  if (!v.length) return null;
  const m = Math.floor(v.length / 2);
  return v.length % 2 ? v[m] : (v[m - 1] + v[m]) / 2;
}

/** Fraction of values above a threshold (e.g. reaches that miss by more than 10 mm). */
export function fractionAbove(values, threshold) {
  const v = values.filter((x) => typeof x === 'number' && !Number.isNaN(x));
  return v.length ? v.filter((x) => x > threshold).length / v.length : null;
}

/** "42 %", "–" for unknown (null, NaN, or the server's −1), "< 1 %" for a small positive share. */
export function percent(x, digits = 0) {
  if (x === null || x === undefined || Number.isNaN(x) || x < 0) return '–';
  if (digits === 0 && x > 0 && x < 0.005) return '< 1 %';
  return `${(100 * x).toFixed(digits)} %`;
}

/** "2 min 05 s", "12 s", "–" for unknown. */
export function formatEta(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds) || seconds < 0) return '–';
  const s = Math.round(seconds);
  if (s < 60) return `${s} s`;
  const m = Math.floor(s / 60);
  if (m < 60) return `${m} min ${String(s % 60).padStart(2, '0')} s`;
  return `${Math.floor(m / 60)} h ${String(m % 60).padStart(2, '0')} min`;
}

/** Progress fraction in [0, 1] from {done, total}. */
export function progressFraction(p) {
  if (!p || !(p.total > 0)) return 0;
  return Math.min(1, Math.max(0, p.done / p.total));
}

/** An experiment's status line: "running: 3 / 12 · ETA 5 s", "running: starting…" before it counts. */
export function experimentStatusText(e) {
  const p = e.progress ?? {};
  const counted = Number.isInteger(p.total) && p.total > 0;
  if (e.status === 'running' || e.status === 'queued') {
    return counted ? `${e.status}: ${p.done ?? 0} / ${p.total} · ETA ${formatEta(e.eta_s)}` : `${e.status}: starting…`;
  }
  if (e.status === 'interrupted') return `interrupted${counted ? ` at ${p.done ?? 0}/${p.total}` : ''} (the server restarted) — run it again`;
  return `${e.status}${counted ? `: ${p.done ?? 0} / ${p.total}` : ''}`;
}
