// Small view helpers of the teaching page (and the replay): the robot's own playing as audio
// (GET …/trials.wav, rendered by the server off its I/O threads: 202 until ready), the robot's
// sentences without the number the table already shows, and the curves' text alternative.
import { api } from './api.js';
import { playWav } from './audio.js';
import { percent, median, fractionAbove } from '../lib/stats.js';
import { drawErrorHistogram } from './charts.js';
import { thinPoints } from '../lib/downsample.js';

const kWavPolls = 40;

/** Plays the trials from `from` (0: the latest repetition), `count` (0: that repetition's); → seconds. */
export async function playPlayed(session, from, count) {
  const q = `from=${from}${count ? `&count=${count}` : ''}`;
  for (let i = 0; i < kWavPolls; ++i) {
    const res = await api('GET', `/api/v1/sessions/${encodeURIComponent(session.id)}/trials.wav?${q}`, { token: session.token, raw: true });
    if (res.status === 200) return playWav(await res.arrayBuffer());
    const after = Number(res.headers.get('retry-after') ?? 1);
    await new Promise((r) => setTimeout(r, Math.min(1000, Math.max(150, after * 1000))));
  }
  throw new Error('the server is still rendering what the robot played; try again in a moment');
}

/** "likely (0.54): needs …" → "likely: needs …" (the table shows the number already). */
export function textWithoutNumber(text) {
  return String(text ?? '').replace(/^(likely|unlikely) \([0-9.]+\)/, '$1');
}

/** One sentence for the curves chart's aria-label. */
export function curvesSummary(points, plateauAt) {
  const last = points.at(-1);
  if (!last) return 'learning curves: no samples yet';
  return `learning curves over ${last.sample} samples: real precision ${percent(last.real)}, estimated ${percent(last.estimated)}${plateauAt !== null && plateauAt !== undefined ? `, plateau at ${plateauAt} samples` : ''}`;
}

/** The visually hidden table beside the chart: at most 25 rows (the last point always). */
export function fillCurvesTable(tbody, points) {
  const rows = thinPoints(points, 25).map((p) => {
    const tr = document.createElement('tr');
    for (const v of [String(p.sample), percent(p.real), percent(p.estimated)]) {
      const td = document.createElement('td');
      td.textContent = v;
      tr.append(td);
    }
    return tr;
  });
  tbody.replaceChildren(...rows);
}

const $ = (id) => document.getElementById(id);

/** A table row of text cells. */
export function row(cells, cls) {
  const tr = document.createElement('tr');
  if (cls) tr.className = cls;
  for (const c of cells) {
    const td = document.createElement('td');
    td.textContent = c;
    tr.append(td);
  }
  return tr;
}

/** The body model panel: errors without/with corrections (Fig. 9) and success with/without it. */
export function renderBody(s) {
  const withCorr = s.trials.filter((t) => t.use_body_model && typeof t.error_mm === 'number').map((t) => t.error_mm);
  const without = s.bodyErrors.concat(s.trials.filter((t) => t.use_body_model === false && typeof t.error_mm === 'number').map((t) => t.error_mm));
  drawErrorHistogram($('body-hist'), without, withCorr);
  const withTr = s.trials.filter((t) => t.use_body_model);
  const noTr = s.trials.filter((t) => t.use_body_model === false);
  const rate = (l) => (l.length ? l.filter((t) => t.success).length / l.length : null);
  const imitation = s.trials.length
    ? ` Imitation success with the body model ${withTr.length ? `${percent(rate(withTr))} of ${withTr.length} trials` : 'not tried'}, without ${noTr.length ? `${percent(rate(noTr))} of ${noTr.length}` : 'not tried'}.`
    : ' No imitation trials yet.';
  $('body-info').textContent = s.bodyErrors.length
    ? `${s.bodyErrors.length} reaches: median error ${median(s.bodyErrors).toFixed(1)} mm, ${percent(fractionAbove(s.bodyErrors, 10))} miss by more than 1 cm.${imitation}`
    : 'no reaches yet: learn the body model';
}

/** The self-evaluation table: each pair's estimate (once: the sentence without its number). */
export function renderEvaluation(e) {
  const tb = $('eval').tBodies[0];
  const observed = (p) => (p.observed_success === null || p.observed_success === undefined ? 'no attempts yet' : `${percent(p.observed_success)} of ${p.attempts}`);
  tb.replaceChildren(...e.pairs.map((p) => row([`${p.from + 1} → ${p.to + 1}`, percent(p.estimated_success), observed(p), textWithoutNumber(p.text)], p.estimated_success >= 0.5 ? 'likely' : 'unlikely')));
  if (!e.pairs.length) tb.replaceChildren(row(['–', '–', '–', 'demonstrate a sequence first']));
  const seqObserved = e.sequence?.observed_success !== null && e.sequence?.observed_success !== undefined ? ` · observed ${percent(e.sequence.observed_success)}` : '';
  $('eval-seq').textContent = e.sequence ? `Whole sequence: ${e.sequence.text}${seqObserved} · after ${e.samples} samples${e.plateau_at !== null && e.plateau_at !== undefined ? `, plateau at ${e.plateau_at}` : ''}` : '';
}
