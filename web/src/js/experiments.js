// The experiments page: start any experiment of the CLI, follow its progress (1 Hz polling, ETA),
// show its report and downloads, and list past runs with their seeds and settings.
import { api, ApiError } from './api.js';
import { parseSequence } from '../lib/sequence.js';
import { formatEta, progressFraction } from '../lib/stats.js';

const $ = (id) => document.getElementById(id);
let current = null;
let pollTimer = null;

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

function checkGoals() {
  try {
    const n = parseSequence($('goals').value).length;
    $('goals-msg').textContent = `${n} goals`;
    $('goals-msg').classList.remove('bad');
    return true;
  } catch (e) {
    $('goals-msg').textContent = e.message;
    $('goals-msg').classList.add('bad');
    return false;
  }
}

function options() {
  const num = (id) => Number($(id).value);
  return {
    name: $('name').value, runs: num('runs'), samples: num('samples'), seed: num('seed'), layout: $('layout').value,
    timbre: $('timbre').value, goals: $('goals').value.trim(), budget: num('budget'), jobs: num('jobs'),
  };
}

async function start(ev) {
  ev.preventDefault();
  if (!checkGoals()) return;
  try {
    const e = await api('POST', '/api/v1/experiments', { body: options() });
    select(e);
    await refreshList();
  } catch (e) {
    showError(e);
  }
}

function settingsText(o = {}) {
  return ['runs', 'samples', 'layout', 'timbre', 'budget', 'jobs'].filter((k) => o[k] !== undefined).map((k) => `${k} ${o[k]}`).join(', ') + (o.goals ? `, goals ${o.goals}` : '');
}

function show(e) {
  current = e;
  $('cur-name').textContent = `${e.name} · ${e.id}`;
  $('exp-progress').value = progressFraction(e.progress);
  const p = e.progress ?? {};
  $('exp-text').textContent = `${e.status}: ${p.done ?? 0} / ${p.total ?? '?'}${e.status === 'running' ? ` · ETA ${formatEta(e.eta_s)}` : ''}`;
  $('cancel').disabled = !(e.status === 'running' || e.status === 'queued');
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
    }
    $('report').hidden = false;
  } else {
    $('report').hidden = true;
    $('report').dataset.id = '';
  }
  $('exp-error').hidden = !e.error;
  $('exp-error').textContent = e.error ?? '';
}

function select(e) {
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
    showError(err);
    pollTimer = setTimeout(poll, 3000);
  }
}

async function refreshList() {
  try {
    const r = await api('GET', '/api/v1/experiments');
    const tb = $('runs-table').tBodies[0];
    tb.replaceChildren(...(r.experiments ?? []).map((e) => {
      const tr = document.createElement('tr');
      const cells = [new Date(e.created_at).toLocaleString(), e.name, e.status, String(e.options?.seed ?? '–'), settingsText(e.options)];
      for (const c of cells) {
        const td = document.createElement('td');
        td.textContent = c;
        tr.append(td);
      }
      const td = document.createElement('td');
      const b = document.createElement('button');
      b.type = 'button';
      b.textContent = 'show';
      b.setAttribute('aria-label', `show ${e.name} run ${e.id}`);
      b.addEventListener('click', () => select(e));
      td.append(b);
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

$('exp-form').addEventListener('submit', start);
$('goals').addEventListener('input', checkGoals);
$('cancel').addEventListener('click', cancel);
checkGoals();
refreshList();
api('GET', '/api/v1/health').then((h) => { $('server').textContent = `server ${h.version}`; }).catch(showError);
