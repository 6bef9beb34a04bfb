// The compare page: learning curves of several sessions (GET …/curves) and experiment runs
// (curves.csv through GET /experiments/{id}/files/curves.csv) on one chart. What is shown is in
// the URL hash (#s=ID:TOKEN&e=EXPERIMENT), so a comparison has a link that reopens it.
import uPlot from '../vendor/uplot/uPlot.esm.js';
import { api, ApiError } from './api.js';
import { themedAxes } from './charts.js';
import { sessionSeries, experimentSeries, alignSeries } from '../lib/curves.js';
import { formatCompareHash, parseCompareHash } from '../lib/url.js';
import { percent } from '../lib/stats.js';
import { downsampleColumns, kMaxChartPoints } from '../lib/downsample.js';

const $ = (id) => document.getElementById(id);
const kPalette = ['#2563eb', '#dc2626', '#059669', '#d97706', '#7c3aed', '#db2777', '#0891b2', '#65a30d', '#9333ea', '#ea580c'];
const chosen = parseCompareHash(location.hash);
const cache = new Map(); // key → [series]
let plot = null;

function showError(e) {
  const div = document.createElement('div');
  div.className = 'error';
  div.textContent = String(e?.message ?? e);
  $('errors').append(div);
}

function knownSessions() {
  const all = JSON.parse(localStorage.getItem('notereach.sessions') ?? '{}');
  const list = Object.entries(all).filter(([, v]) => v?.token).map(([id, v]) => ({ id, token: v.token, at: v.at ?? 0 }));
  for (const s of chosen.sessions) if (!list.some((x) => x.id === s.id)) list.push({ ...s, at: Date.now() });
  return list.sort((a, b) => b.at - a.at);
}

function setHash() {
  history.replaceState(null, '', formatCompareHash(chosen));
}

function checkbox(label, checked, onChange, data) {
  const li = document.createElement('li');
  const l = document.createElement('label');
  l.className = 'check';
  const c = document.createElement('input');
  c.type = 'checkbox';
  c.checked = checked;
  Object.assign(c.dataset, data);
  c.addEventListener('change', () => onChange(c.checked));
  l.append(c, ` ${label}`);
  li.append(l);
  return li;
}

function listSessions() {
  const list = knownSessions();
  if (!list.length) return;
  $('cmp-sessions').replaceChildren(...list.map((s) => checkbox(`session ${s.id}`, chosen.sessions.some((x) => x.id === s.id), (on) => {
    chosen.sessions = chosen.sessions.filter((x) => x.id !== s.id);
    if (on) chosen.sessions.push({ id: s.id, token: s.token });
    setHash();
    draw();
  }, { session: s.id })));
}

async function listExperiments() {
  let r;
  try {
    r = await api('GET', '/api/v1/experiments');
  } catch (e) {
    showError(e);
    return;
  }
  const done = (r.experiments ?? []).filter((e) => e.status === 'done' && (e.name === 'strategies' || e.name === 'progress'));
  if (!done.length) return;
  $('cmp-experiments').replaceChildren(...done.map((e) => checkbox(`${e.name} · ${e.id} · ${e.options?.runs ?? '?'} runs × ${e.options?.samples ?? '?'} samples · seed ${e.options?.seed ?? '?'}`, chosen.experiments.includes(e.id), (on) => {
    chosen.experiments = chosen.experiments.filter((x) => x !== e.id);
    if (on) chosen.experiments.push(e.id);
    setHash();
    draw();
  }, { experiment: e.id })));
}

async function seriesOf(kind, id, token) {
  const key = `${kind}:${id}`;
  if (cache.has(key)) return cache.get(key);
  let out = [];
  if (kind === 's') {
    const c = await api('GET', `/api/v1/sessions/${encodeURIComponent(id)}/curves`, { token });
    out = [sessionSeries(`session ${id}`, c)];
  } else {
    try {
      const text = await api('GET', `/api/v1/experiments/${encodeURIComponent(id)}/files/curves.csv`);
      out = experimentSeries(`experiment ${id}`, text);
    } catch (e) {
      if (e instanceof ApiError && e.status === 404) showError(`experiment ${id}: no per-sample curves on this server (${e.message})`);
      else throw e;
    }
  }
  cache.set(key, out);
  return out;
}

async function draw() {
  const parts = await Promise.all([
    ...chosen.sessions.map((s) => seriesOf('s', s.id, s.token).catch((e) => { showError(`session ${s.id}: ${e.message}`); return []; })),
    ...chosen.experiments.map((id) => seriesOf('e', id).catch((e) => { showError(`experiment ${id}: ${e.message}`); return []; })),
  ]);
  let series = parts.flat();
  const withEstimated = $('cmp-estimated').checked;
  if (!withEstimated) series = series.map((s) => ({ ...s, estimated: s.estimated.map(() => null) }));
  const { data, columns } = alignSeries(series);
  const colour = new Map([...new Set(columns.map((c) => c.series))].map((name, i) => [name, kPalette[i % kPalette.length]]));
  const opts = {
    width: Math.max(300, $('cmp-chart').clientWidth || 600),
    height: 320,
    scales: { x: { time: false }, y: { range: [0, 1] } },
    axes: themedAxes('samples', 'precision'),
    series: [{ label: 'samples' }, ...columns.map((c) => ({ label: c.label, stroke: colour.get(c.series), width: c.kind === 'real' ? 2 : 1.5, dash: c.kind === 'estimated' ? [5, 3] : undefined, spanGaps: true }))],
  };
  if (plot) plot.destroy();
  plot = new uPlot(opts, downsampleColumns(data, kMaxChartPoints), $('cmp-chart'));
  $('cmp-chart').dataset.series = String(columns.length);
  $('cmp-chart').setAttribute('aria-label', columns.length ? `${series.length} learning curves: ${series.map((s) => s.label).join('; ')}` : 'no curves chosen');
  $('cmp-table').tBodies[0].replaceChildren(...series.map((s) => {
    const tr = document.createElement('tr');
    const i = s.x.length - 1;
    for (const v of [s.label, i >= 0 ? String(s.x[i]) : '–', percent(s.real[i]), percent(s.estimated[i])]) {
      const td = document.createElement('td');
      td.textContent = v;
      tr.append(td);
    }
    return tr;
  }));
  $('cmp-status').textContent = `${series.length} curves`;
}

$('cmp-add').addEventListener('submit', (ev) => {
  ev.preventDefault();
  const id = $('cmp-id').value.trim();
  const token = $('cmp-token').value.trim();
  if (!id || !token) return showError('give a session id and its token');
  if (!chosen.sessions.some((s) => s.id === id)) chosen.sessions.push({ id, token });
  setHash();
  listSessions();
  draw();
});
$('cmp-estimated').addEventListener('change', draw);
window.addEventListener('hashchange', () => {
  const h = parseCompareHash(location.hash);
  chosen.sessions = h.sessions;
  chosen.experiments = h.experiments;
  listSessions();
  listExperiments();
  draw();
});
listSessions();
listExperiments();
draw().catch(showError);
