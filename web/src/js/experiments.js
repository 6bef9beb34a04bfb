// The experiments page: start any experiment of the CLI (fields checked against the server's
// published limits, goals against the chosen layout's keys, in the server's words), follow its
// progress (1 Hz polling, ETA), show its report, downloads and out-dir files, and list past runs.
// Each run has its own URL (experiments.html#experiment=ID).
import { api, ApiError } from './api.js';
import { checkGoals, checkInteger, checkNumber, inputNumber, playableOf } from '../lib/limits.js';
import { progressFraction, experimentStatusText as statusText } from '../lib/stats.js';
import { hashParams, formatCompareHash } from '../lib/url.js';

const $ = (id) => document.getElementById(id);
let current = null;
let pollTimer = null;
let limits = null;
const playable = {}; // layout name → [{note, duration}] (limits.layouts, else GET /layouts)

function showError(e) {
  const div = document.createElement('div');
  div.className = 'error';
  div.textContent = e instanceof ApiError ? e.message : String(e?.message ?? e);
  const close = document.createElement('button');
  close.type = 'button';
  close.textContent = '×';
  close.setAttribute('aria-label', 'dismiss error');
  close.addEventListener('click', () => div.remove());
  div.append(close);
  $('errors').append(div);
}

function checkGoalsField() {
  const layout = $('layout').value;
  const r = checkGoals($('goals').value.trim(), { layoutName: layout, playable: playable[layout], maxChars: limits?.experiments?.max_goals_chars });
  $('goals-msg').textContent = r.error ?? `${r.notes.length} goals`;
  $('goals-msg').classList.toggle('bad', Boolean(r.error));
  return !r.error;
}

function options() {
  const num = (id) => inputNumber($(id).value);
  const name = $('name').value;
  const o = { name, runs: num('runs'), seed: num('seed'), layout: $('layout').value, timbre: $('timbre').value, goals: $('goals').value.trim(), jobs: num('jobs') };
  if (name !== 'snapshots') o.samples = num('samples'); // snapshots: the last stage sets the length
  const decide = $('decide').value;
  if (decide === 'auto') o.budget_ms = 'auto';
  else if (decide === 'ms') o.budget_ms = num('budget');
  else o.budget = num('budget');
  if (imitationLike(name)) {
    o.attempts = num('attempts');
    o.body_reaches = num('body_reaches');
    // An ablation left at "default" is not sent: the server runs its default.
    for (const sel of $('ablations').querySelectorAll('select')) {
      if (sel.value === '') continue;
      o[sel.name] = sel.value === 'true' ? true : sel.value === 'false' ? false : sel.value;
    }
  }
  return o;
}

const imitationLike = (name) => name === 'imitation' || name === 'calibration';

// One select per ablation the server publishes (GET /limits: experiments.ablations, its values
// and default), first "default"; an older server publishes none and the fields stay out.
function buildAblations(ablations = {}) {
  const shown = (v) => (v === true ? 'on' : v === false ? 'off' : String(v));
  $('ablations').replaceChildren(...Object.entries(ablations).map(([field, a]) => {
    const label = document.createElement('label');
    label.append(`${field.replaceAll('_', ' ')} `);
    const sel = document.createElement('select');
    sel.id = `ab-${field}`;
    sel.name = field;
    const def = document.createElement('option');
    def.value = '';
    def.textContent = `default (${shown(a.default)})`;
    sel.append(def, ...(a.values ?? []).map((v) => {
      const opt = document.createElement('option');
      opt.value = String(v);
      opt.textContent = shown(v);
      return opt;
    }));
    label.append(sel);
    return label;
  }));
}

// The fields as the server checks them (server/src/jobs/experiment_request.cc), first error shown.
function checkFields() {
  const x = limits?.experiments ?? {};
  const hi = (v) => (Number.isFinite(v) ? v : Number.MAX_SAFE_INTEGER);
  const o = options();
  const checks = [
    () => checkInteger('runs', o.runs, 1, hi(x.max_runs)),
    () => ('samples' in o ? checkInteger('samples', o.samples, 1, hi(x.max_samples)) : null),
    () => checkInteger('seed', o.seed, 0, 2 ** 53),
    () => ('budget' in o ? checkInteger('budget', o.budget, 1, hi(x.max_budget)) : null),
    () => (typeof o.budget_ms === 'number' || o.budget_ms === null ? checkNumber('budget_ms', o.budget_ms, 0, hi(x.max_budget_ms), true) : null),
    () => checkInteger('jobs', o.jobs, 1, hi(x.max_jobs)),
    () => ('attempts' in o ? checkInteger('attempts', o.attempts, 1, hi(x.max_attempts)) : null),
    () => ('body_reaches' in o ? checkInteger('body_reaches', o.body_reaches, 0, hi(x.max_reaches)) : null),
  ];
  let err = null;
  for (const c of checks) if (!err) err = c();
  $('form-msg').textContent = err ?? '';
  $('form-msg').classList.toggle('bad', Boolean(err));
  $('samples').disabled = o.name === 'snapshots';
  $('budget').disabled = $('decide').value === 'auto';
  $('imitation-fields').hidden = !imitationLike(o.name);
  return !err;
}

async function start(ev) {
  ev.preventDefault();
  const ok = checkGoalsField();
  if (!checkFields() || !ok) return;
  await post(options());
}

async function post(body) {
  try {
    const e = await api('POST', '/api/v1/experiments', { body });
    select(e);
    await refreshList();
  } catch (e) {
    showError(e);
  }
}

function settingsText(o = {}) {
  const keys = ['runs', 'samples', 'layout', 'timbre', 'budget', 'budget_ms', 'jobs', 'attempts', 'body_reaches', ...Object.keys(limits?.experiments?.ablations ?? {})];
  return keys.filter((k) => o[k] !== undefined).map((k) => `${k} ${o[k]}`).join(', ') + (o.goals ? `, goals ${o.goals}` : '');
}

function show(e) {
  current = e;
  $('cur-name').textContent = `${e.name} · ${e.id}`;
  $('exp-progress').value = progressFraction(e.progress);
  $('exp-text').textContent = statusText(e);
  $('cancel').disabled = !(e.status === 'running' || e.status === 'queued');
  $('rerun').hidden = !(e.status === 'interrupted' || e.status === 'failed' || e.status === 'cancelled');
  $('run-link').hidden = false;
  $('run-link').href = `experiments.html#experiment=${encodeURIComponent(e.id)}`;
  const done = e.status === 'done';
  $('downloads').hidden = !done;
  const base = `/api/v1/experiments/${encodeURIComponent(e.id)}`;
  if (done) {
    $('dl-csv').href = `${base}/results.csv`;
    $('dl-json').href = `${base}/summary.json`;
    $('dl-report').href = `${base}/report.html`;
    if ($('report').dataset.id !== e.id) {
      $('report').dataset.id = e.id;
      $('report').src = `${base}/report.html`;
      showFiles(e);
    }
    $('report').hidden = false;
  } else {
    $('report').hidden = true;
    $('report').dataset.id = '';
    $('files').hidden = true;
    $('compare-run').hidden = true;
  }
  $('exp-error').hidden = !e.error;
  $('exp-error').textContent = e.error ?? '';
}

// The out-dir's files (GET …/files; a server without the route: the section stays hidden).
async function showFiles(e) {
  let r;
  try {
    r = await api('GET', `/api/v1/experiments/${encodeURIComponent(e.id)}/files`);
  } catch (err) {
    if (err instanceof ApiError && err.status === 404) $('files').hidden = true; // a server without the route
    else showError(err);
    return;
  }
  if (current?.id !== e.id) return;
  const files = r.files ?? [];
  $('files-list').replaceChildren(...files.map((f) => {
    const li = document.createElement('li');
    const a = document.createElement('a');
    a.href = f.href ?? `/api/v1/experiments/${encodeURIComponent(e.id)}/files/${encodeURIComponent(f.name)}`;
    a.download = `${e.id}-${f.name}`;
    a.textContent = f.name;
    li.append(a, ` (${f.bytes} bytes)`);
    return li;
  }));
  $('files').hidden = !files.length;
  const curves = files.some((f) => f.name === 'curves.csv');
  $('compare-run').hidden = !curves;
  $('compare-run').href = `compare.html${formatCompareHash({ experiments: [e.id] })}`;
}

function select(e) {
  if (hashParams(location.hash).get('experiment') !== e.id) history.replaceState(null, '', `#experiment=${encodeURIComponent(e.id)}`);
  show(e);
  clearTimeout(pollTimer);
  poll();
}

async function poll() {
  if (!current) return;
  try {
    const e = await api('GET', `/api/v1/experiments/${encodeURIComponent(current.id)}`);
    const was = current.status;
    show(e);
    if (was !== e.status) refreshList();
    if (e.status === 'running' || e.status === 'queued') pollTimer = setTimeout(poll, 1000);
  } catch (err) {
    if (err instanceof ApiError && err.status === 404) {
      showError(`Experiment ${current.id} is not on this server (${err.message}).`);
      current = null;
      history.replaceState(null, '', location.pathname);
      return;
    }
    showError(err);
    pollTimer = setTimeout(poll, 3000);
  }
}

async function openFromHash() {
  const id = hashParams(location.hash).get('experiment');
  if (!id || id === current?.id) return;
  current = { id };
  poll();
}

async function refreshList() {
  try {
    const r = await api('GET', '/api/v1/experiments');
    const tb = $('runs-table').tBodies[0];
    tb.replaceChildren(...(r.experiments ?? []).map((e) => {
      const tr = document.createElement('tr');
      const cells = [new Date(e.created_at).toLocaleString(), e.name, statusText(e), String(e.options?.seed ?? '–'), settingsText(e.options)];
      for (const c of cells) {
        const td = document.createElement('td');
        td.textContent = c;
        tr.append(td);
      }
      const td = document.createElement('td');
      const a = document.createElement('a');
      a.href = `#experiment=${encodeURIComponent(e.id)}`;
      a.textContent = 'show';
      a.setAttribute('aria-label', `show ${e.name} run ${e.id}`);
      td.append(a);
      tr.append(td);
      return tr;
    }));
  } catch (e) {
    showError(e);
  }
}

async function cancel() {
  if (!current) return;
  try {
    show(await api('POST', `/api/v1/experiments/${encodeURIComponent(current.id)}/cancel`));
    refreshList();
  } catch (e) {
    showError(e);
  }
}

async function loadLimits() {
  try {
    limits = await api('GET', '/api/v1/limits');
    for (const [name, l] of Object.entries(limits.layouts ?? {})) playable[name] = playableOf(l.playable);
    const x = limits.experiments ?? {};
    for (const [id, v] of [['runs', x.max_runs], ['samples', x.max_samples], ['jobs', x.max_jobs], ['attempts', x.max_attempts], ['body_reaches', x.max_reaches]]) if (Number.isFinite(v)) $(id).max = String(v);
    buildAblations(x.ablations);
  } catch (e) {
    if (!(e instanceof ApiError && e.status === 404)) throw e;
    // an older server: the layouts' keys from GET /layouts, no upper bounds
    const ls = await api('GET', '/api/v1/layouts');
    for (const [name, l] of Object.entries(ls)) playable[name] = playableOf(l);
  }
  checkGoalsField();
  checkFields();
}

$('exp-form').addEventListener('submit', start);
$('goals').addEventListener('input', checkGoalsField);
$('layout').addEventListener('change', checkGoalsField);
for (const id of ['name', 'runs', 'samples', 'seed', 'budget', 'decide', 'jobs', 'attempts', 'body_reaches']) $(id).addEventListener('input', checkFields);
$('cancel').addEventListener('click', cancel);
$('rerun').addEventListener('click', () => {
  if (!current?.options) return;
  post({ ...current.options, name: current.name ?? current.options.name }); // the same options again
});
window.addEventListener('hashchange', openFromHash);
checkGoalsField();
loadLimits().catch(showError);
refreshList();
openFromHash();
api('GET', '/api/v1/health').then((h) => { $('server').textContent = `server ${h.version}`; }).catch(showError);
