// Parts of the mock server (tests/web/mock-server.mjs) added for issue 15: the published limits,
// field checks in the server's words, and the experiments' out-dir files (made up).

const distinct = (L) => [...new Map(L.keys.map((k) => [`${k.note}:${k.duration_s}`, { note: k.note, duration_s: k.duration_s }])).values()];
// GET /api/v1/limits, as the server publishes them (server/src/app/service_routes.cc).
export function limitsOf(layouts) {
  return {
  sequence: { max_notes: 1000, max_duration_s: 10 },
  sessions: { max_sessions: 64, demonstration: { max_notes: 32, max_seconds: 30 }, explore: { max_samples: 5000, max_candidates: 100000, max_budget_ms: 10000 }, body: { max_reaches: 2000 }, imitate: { max_repetitions: 200 } },
  experiments: { max_runs: 1000, max_samples: 5000, max_jobs: 8, max_budget: 1000000, max_budget_ms: 10000, max_reaches: 10000, max_attempts: 10000, max_goals_chars: 4096,
    // as server/src/jobs/experiment_request.cc publishes them
    ablations: {
      time_filter: { values: ['off', 'product', 'rest'], default: 'off' },
      recalibrate_on: { values: ['all', 'rehearsals', 'from-previous', 'by-start', 'by-regime'], default: 'by-regime' },
      variants: { values: [true, false], default: true },
    } },
  layouts: { unimodal: { playable: distinct(layouts.unimodal) }, multimodal: { playable: distinct(layouts.multimodal) } },
  };
}
// The server's words for a field out of range (server/src/codec/json_fields.cc).
export const shownJson = (v) => { const t = JSON.stringify(v ?? null); return t.length > 40 ? `${t.slice(0, 40)}...` : t; };
export function intField(body, key, fallback, lo, hi) {
  if (!(key in body)) return fallback;
  const v = body[key];
  if (typeof v !== 'number' || !Number.isInteger(v) || v < lo || v > hi) throw Object.assign(new Error(`${key}: must be an integer in [${lo}, ${hi}], got ${shownJson(v)}`), { status: 400 });
  return v;
}
export function numField(body, key, fallback, lo, hi, loOpen = false) {
  if (!(key in body)) return fallback;
  const v = body[key];
  if (typeof v !== 'number' || !Number.isFinite(v) || v > hi || v < lo || (loOpen && v === lo)) throw Object.assign(new Error(`${key}: must be a number in ${loOpen ? '(' : '['}${lo}, ${hi}], got ${shownJson(v)}`), { status: 400 });
  return v;
}
export function checkPlayable(L, notes) {
  for (const n of notes) {
    if (!L.keys.some((k) => k.note === n.note && k.duration_s === n.duration)) throw Object.assign(new Error(`no key of layout '${L.name}' plays ${n.note}:${n.duration}`), { status: 400 });
  }
}

export function experimentFiles(e, rng) {
  const o = e.options;
  const r = rng(o.seed * 131 + 7);
  const n = o.samples ?? 200;
  const out = { 'summary.json': JSON.stringify(e.summary) };
  const curve = (k) => Array.from({ length: n }, (_, i) => Math.min(1, (1 - Math.exp(-(i + 1) / k)) * (0.9 + 0.05 * r())));
  if (e.name === 'strategies') {
    let text = 'strategy,run,sample,real_precision\n';
    for (const st of o.strategies ?? ['random', 'prior', 'posterior']) {
      for (let run = 0; run < o.runs; ++run) curve(st === 'random' ? 30 : 15).forEach((v, i) => { text += `${st},${run},${i + 1},${v.toFixed(4)}\n`; });
    }
    out['curves.csv'] = text;
  }
  if (e.name === 'progress') {
    let text = 'run,sample,real_precision,estimated_precision,real_derivative,estimated_derivative\n';
    for (let run = 0; run < o.runs; ++run) curve(12).forEach((v, i) => { text += `${run},${i + 1},${v.toFixed(5)},${(v * 0.95).toFixed(5)},0,0\n`; });
    out['curves.csv'] = text;
  }
  out['runs.csv'] = `run,seed\n${Array.from({ length: o.runs }, (_, i) => `${i},${o.seed + i}`).join('\n')}\n`;
  return out;
}

