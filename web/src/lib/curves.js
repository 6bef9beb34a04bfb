// Learning curves from the server, put side by side: a session's GET …/curves and an experiment's
// curves.csv (the CLI's columns: strategies "strategy,run,sample,real_precision"; progress
// "run,sample,real_precision,estimated_precision,..."), aligned on one x axis for one chart.
import { parseCsv, csvNumber } from './csv.js';

/** A session's curves → one series {label, x, real, estimated}. */
export function sessionSeries(label, curves) {
  const pts = curves?.points ?? [];
  return { label, x: pts.map((p) => p.sample), real: pts.map((p) => p.real ?? null), estimated: pts.map((p) => p.estimated ?? null) };
}

/** An experiment's curves.csv → one series per (strategy, run), in file order. */
export function experimentSeries(prefix, csvText) {
  const { header, rows } = parseCsv(csvText);
  if (!header.includes('sample') || !header.includes('real_precision')) return [];
  const byKey = new Map();
  for (const r of rows) {
    const label = `${prefix}${r.strategy ? ` ${r.strategy}` : ''}${r.run !== undefined && r.run !== '' ? ` run ${r.run}` : ''}`;
    const s = byKey.get(label) ?? { label, x: [], real: [], estimated: [] };
    s.x.push(csvNumber(r.sample));
    s.real.push(csvNumber(r.real_precision));
    s.estimated.push(header.includes('estimated_precision') ? csvNumber(r.estimated_precision) : null);
    byKey.set(label, s);
  }
  return [...byKey.values()];
}

/** Whether a series has any estimated value. */
export function hasEstimated(s) {
  return s.estimated.some((v) => v !== null && v !== undefined);
}

/**
 * uPlot's columns for several series on one x axis: [xs, s0.real, s0.estimated?, s1.real, ...];
 * a series has null where it has no point at that x. → {data, columns: [{label, series, kind}]}.
 */
export function alignSeries(series) {
  const xs = [...new Set(series.flatMap((s) => s.x.filter((x) => x !== null)))].sort((a, b) => a - b);
  const at = new Map(xs.map((x, i) => [x, i]));
  const data = [xs];
  const columns = [];
  for (const s of series) {
    for (const kind of hasEstimated(s) ? ['real', 'estimated'] : ['real']) {
      const col = new Array(xs.length).fill(null);
      s.x.forEach((x, i) => { if (at.has(x)) col[at.get(x)] = s[kind][i]; });
      data.push(col);
      columns.push({ label: `${s.label} ${kind}`, series: s.label, kind });
    }
  }
  return { data, columns };
}
