// The teaching page: wires the session forms, the WebSocket stream, the REST calls and the views.
// All state lives in one store (lib/store.js); views redraw from it once per animation frame.
import { api, fetchAll, ApiError } from './api.js';
import { Stream } from './stream.js';
import { KeyboardView, ScatterView } from './keyboard.js';
import { CurvesChart } from './charts.js';
import { ThreeView } from './three-view.js';
import { playWav, pluck } from './audio.js';
import { initialState, reduce, canControl, successByPair } from '../lib/store.js';
import { formatSequence, SequenceError } from '../lib/sequence.js';
import { formChecks } from './forms.js';
import { parseHash, formatHash, observerLink, streamUrl, replayLink, formatCompareHash } from '../lib/url.js';
import { armPolyline } from '../lib/layout.js';
import { percent, progressFraction } from '../lib/stats.js';
import { createThrottles } from '../lib/throttle.js';
import { checkDemonstration, inputNumber, playableOf } from '../lib/limits.js';
import { settingsRows, rememberJob, recallJob, forgetJob, interruptedJob, resumeLabel, exportCsv, remember, recall, forgetSession, lastSession } from './session-extras.js';
import { playPlayed, curvesSummary, fillCurvesTable, renderBody, renderEvaluation, row } from './teach-views.js';

const $ = (id) => document.getElementById(id);
const kScatterEverySamples = 5;
const kScatterN = 300;
const kScatterPollMs = 200;   // draws being computed: ask again this soon (they take milliseconds)
const kScatterPolls = 25;
const kDemonstrationPollMs = 250; // while the server hears a demonstration (202)
const kDemonstrationPolls = 480;  // 2 min: the longest demonstration takes ≈ 10 s
const kEvaluationPollMs = 1000;   // the server's Retry-After for an evaluation being computed
const kEvaluationPolls = 30;

let state = initialState();
let session = null; // {id, token, observer_token?}
let limits = null; // GET /api/v1/limits (null: not published by this server)
let stream = null;
let frame = 0;
let drawn = {};
const scatterData = new Map();

const keyboard = new KeyboardView($('kbd'), { onKey: addKey });
const scatter = new ScatterView($('scatter'));
const curves = new CurvesChart($('curves'));
const three = new ThreeView($('three'));

function dispatch(msg) {
  const next = reduce(state, msg);
  if (next === state) return;
  state = next;
  if (!frame) frame = requestAnimationFrame(render);
}

// ---------- errors ----------
function showError(err) {
  const text = err instanceof ApiError || err instanceof SequenceError ? err.message : String(err?.message ?? err);
  const div = document.createElement('div');
  div.className = 'error';
  div.textContent = text;
  if (err instanceof ApiError && err.status === 0) div.dataset.network = '1';
  const close = document.createElement('button');
  close.type = 'button';
  close.textContent = '×';
  close.setAttribute('aria-label', 'dismiss error');
  close.addEventListener('click', () => div.remove());
  div.append(close);
  $('errors').append(div);
  while ($('errors').children.length > 4) $('errors').firstChild.remove();
}
async function guarded(fn) {
  try {
    return await fn();
  } catch (e) {
    showError(e);
    return undefined;
  }
}

// ---------- sessions ----------

async function createSession(ev) {
  ev.preventDefault();
  await guarded(async () => {
    const seed = Number($('seed').value);
    const body = { layout: $('layout').value, timbre: $('timbre').value, seed: Number.isInteger(seed) ? seed : 1, realtime: !$('fast').checked };
    const r = await api('POST', '/api/v1/sessions', { body });
    remember(r.id, { token: r.token, observer_token: r.observer_token });
    openSession(r.id, r.token);
  });
}

function openSession(id, token) {
  if (stream) stream.close();
  const known = recall(id);
  session = { id, token, observer_token: known && known.token === token ? known.observer_token : null };
  if (!known) remember(id, { token });
  history.replaceState(null, '', formatHash({ session: id, token }));
  state = reduce(initialState(), { type: 'connection', status: 'connecting' });
  scatterData.clear();
  drawn = {};
  $('session-info').hidden = false;
  $('session-id').textContent = id;
  $('open-id').value = id;
  $('open-token').value = token;
  stream = new Stream({
    url: () => streamUrl(location, id),
    token: () => token,
    onMessage: onStreamMessage,
    onStatus: (status, attempts, why) => {
      dispatch({ type: 'connection', status, attempts });
      if (why) showError(why);
      // Still failing: is the session gone (deleted, or another database)? Then stop retrying.
      if (status === 'reconnecting' && attempts >= 3 && attempts % 3 === 0) {
        api('GET', `/api/v1/sessions/${id}`, { token }).catch((e) => {
          if (e instanceof ApiError && (e.status === 404 || e.status === 401) && session?.id === id) closeUnknown(id, e);
        });
      }
    },
  });
  // The stream opens once the session is known to exist (an unknown id is said once, never retried);
  // if the server does not answer, the stream's reconnect loop takes over (its hello resyncs).
  resync().catch((e) => {
    showError(e);
    if (stream && !stream.started) {
      stream.started = true;
      stream.connect();
    }
  });
}

// Everything the page shows, fetched again from the server (after connect and every reconnect).
async function resync() {
  if (!session) return;
  const { id, token } = session;
  let s;
  try {
    s = await api('GET', `/api/v1/sessions/${id}`, { token });
  } catch (e) {
    // An unknown session (or a token that does not open it): say so once, stop, forget the link.
    if (e instanceof ApiError && (e.status === 404 || e.status === 401)) return closeUnknown(id, e);
    throw e;
  }
  dispatch({ type: 'session', session: s });
  if (stream && !stream.started) {
    stream.started = true;
    stream.connect();
  }
  if (s.sequence && document.activeElement !== $('sequence')) {
    $('sequence').value = s.sequence;
  }
  validateSequence();
  const tasks = [
    api('GET', `/api/v1/sessions/${id}/curves`, { token }).then((c) => dispatch({ type: 'curves', curves: c })),
    fetchAll(`/api/v1/sessions/${id}/body-samples`, 'samples', token).then((b) => dispatch({ type: 'body-samples', samples: b, reset: true })),
    fetchAll(`/api/v1/sessions/${id}/trials`, 'trials', token).then((t) => dispatch({ type: 'trials', trials: t, reset: true })),
  ];
  if (s.phase !== 'created') {
    tasks.push(api('GET', `/api/v1/sessions/${id}/demonstration`, { token }).then((d) => {
      dispatch({ type: 'demonstration', demonstration: d });
      return Promise.all([refreshScatter(true), refreshEvaluation(true)]);
    }).catch((e) => { if (!(e instanceof ApiError && (e.status === 404 || e.status === 409))) throw e; }));
  }
  await Promise.all(tasks);
}

function closeUnknown(id, err) {
  if (stream) stream.close();
  stream = null;
  session = null;
  state = initialState();
  drawn = {};
  forgetSession(id);
  history.replaceState(null, '', location.pathname + location.search);
  $('session-info').hidden = true;
  $('session-more').hidden = true;
  $('open-id').value = '';
  $('open-token').value = '';
  $('conn').textContent = 'not connected';
  $('conn').dataset.status = 'idle';
  showError(`Session ${id} cannot be opened: this server has no such session, or the token does not open it (${err.message}). Create a session or open another.`);
}

function onStreamMessage(msg) {
  dispatch(msg);
  switch (msg.type) {
    case 'hello':
      if (state.reconnected || state.serverRestarted) {
        for (const el of document.querySelectorAll('#errors [data-network]')) el.remove(); // stale: the server is back
        guarded(resync);
      }
      break;
    case 'metrics':
      throttle('curves', 1000, refreshCurves);
      throttle('evaluation', 2000, () => refreshEvaluation());
      if (state.samplesSinceScatter >= kScatterEverySamples) throttle('scatter', 1000, () => refreshScatter());
      break;
    case 'sample':
      if (msg.kind === 'instrument' && state.samplesSinceScatter >= kScatterEverySamples) throttle('scatter', 1000, () => refreshScatter());
      if (msg.kind === 'trial') throttle('evaluation', 2000, () => refreshEvaluation());
      break;
    case 'progress':
      if (session && !msg.finished && msg.job !== 'demonstrate') rememberJob(session.id, { kind: msg.job, done: msg.done, total: msg.total });
      if (msg.finished) {
        if (session) forgetJob(session.id);
        guarded(async () => {
          await refreshCurves();
          await refreshEvaluation(true);
          await refreshScatter(true);
          const s = await api('GET', `/api/v1/sessions/${session.id}`, { token: session.token });
          dispatch({ type: 'session', session: s });
        });
      }
      break;
    case 'error':
      showError(`${msg.title}: ${msg.detail}`);
      break;
    default:
  }
}

const throttle = createThrottles(guarded);

async function refreshCurves() {
  const c = await api('GET', `/api/v1/sessions/${session.id}/curves`, { token: session.token });
  dispatch({ type: 'curves', curves: c });
}
async function refreshEvaluation(force) {
  if (!state.demonstration && !force) return;
  // The server computes evaluations off its I/O threads: 202 until the first one is ready.
  for (let i = 0; i < kEvaluationPolls; ++i) {
    const e = await api('GET', `/api/v1/sessions/${session.id}/evaluation`, { token: session.token });
    if (e && e.status !== 'computing') {
      dispatch({ type: 'evaluation', evaluation: e });
      return;
    }
    await new Promise((r) => setTimeout(r, kEvaluationPollMs));
  }
}
let scatterBusy = false;
let scatterVersion = 0;
async function refreshScatter(force) {
  const d = state.demonstration;
  if (!d || scatterBusy || state.instrumentSamples === 0) return; // no model to sample yet
  scatterBusy = true;
  try {
    dispatch({ type: 'scatter-refreshed' });
    // The server draws off its I/O threads: 202 until the first draws of a goal are ready (then
    // the last ones while newer are drawn).
    const draws = async (goal) => {
      for (let k = 0; k < kScatterPolls; ++k) {
        const r = await api('GET', `/api/v1/sessions/${session.id}/model/instrument/samples?goal=${goal}&n=${kScatterN}`, { token: session.token });
        if (r && r.status !== 'computing') return r;
        await new Promise((resolve) => setTimeout(resolve, kScatterPollMs));
      }
      return {};
    };
    const replies = await Promise.all(d.goals.map((g, i) => draws(g.index ?? i)));
    replies.forEach((r, i) => scatterData.set(i, r.positions ?? []));
    scatterVersion += 1;
    if (!frame) frame = requestAnimationFrame(render);
  } finally {
    scatterBusy = false;
  }
}

// ---------- controls ----------
function addKey(i) {
  const k = state.layout?.keys[i];
  if (!k) return;
  const input = $('sequence');
  const cur = input.value.trim();
  input.value = `${cur ? `${cur} ` : ''}${formatSequence([{ note: k.note, duration: k.duration_s }])}`;
  validateSequence();
  try {
    pluck(k.note, k.duration_s);
  } catch {
    /* no audio: fine */
  }
}
// The demonstration checked as the server will check it (lib/limits.js: same order, same words).
function validateSequence() {
  const msg = $('seq-msg');
  const layout = state.layout;
  const r = checkDemonstration($('sequence').value, {
    layoutName: layout?.name, playable: playableOf(layout), demo: limits?.sessions?.demonstration ?? null,
  });
  msg.textContent = r.error ?? `${r.notes.length} notes, ${String(Math.round(r.total * 1000) / 1000)} s`;
  msg.classList.toggle('bad', Boolean(r.error));
  return r.notes;
}

const { exploreBody, checkExplore, checkBody, checkImitate } = formChecks(() => limits);

// A job posted by this page; remembered (what was asked) so that it can be resumed after a restart.
async function startJob(path, body, total) {
  const r = await post(path, body);
  if (r !== undefined && session) rememberJob(session.id, { kind: path, body, done: 0, total });
  return r;
}

// Polls the session until the demonstrate job has finished; its demonstration, or its error.
async function demonstrationWhenHeard() {
  const { id, token } = session;
  for (let i = 0; i < kDemonstrationPolls; ++i) {
    const s = await api('GET', `/api/v1/sessions/${id}`, { token });
    if (!s.job || s.job.kind !== 'demonstrate') {
      dispatch({ type: 'session', session: s });
      if (s.last_job && s.last_job.kind === 'demonstrate' && s.last_job.error) throw new Error(s.last_job.error);
      return api('GET', `/api/v1/sessions/${id}/demonstration`, { token });
    }
    await new Promise((r) => setTimeout(r, kDemonstrationPollMs));
  }
  throw new Error('the demonstration is taking too long; reload the page to see it when it is heard');
}

async function demonstrate(ev) {
  ev.preventDefault();
  const notes = validateSequence();
  if (!notes) return;
  await guarded(async () => {
    // 202: the server's worker renders and perceives the notes (seconds for long ones); the
    // demonstration is there once the job has finished.
    await api('POST', `/api/v1/sessions/${session.id}/demonstration`, { token: session.token, body: { sequence: formatSequence(notes) } });
    const d = await demonstrationWhenHeard();
    dispatch({ type: 'demonstration', demonstration: d });
    scatterData.clear();
    const s = await api('GET', `/api/v1/sessions/${session.id}`, { token: session.token });
    dispatch({ type: 'session', session: s });
    await refreshEvaluation(true);
  });
}

async function play() {
  await guarded(async () => {
    const res = await api('GET', `/api/v1/sessions/${session.id}/demonstration.wav`, { token: session.token, raw: true });
    const secs = await playWav(await res.arrayBuffer());
    $('play').dataset.played = secs.toFixed(2);
  });
}

async function post(path, body) {
  return guarded(() => api('POST', `/api/v1/sessions/${session.id}/${path}`, { token: session.token, body }));
}

function wire() {
  $('create-form').addEventListener('submit', createSession);
  $('open-form').addEventListener('submit', (ev) => {
    ev.preventDefault();
    const id = $('open-id').value.trim();
    const token = $('open-token').value.trim();
    if (id && token) openSession(id, token);
    else showError('give a session id and its token');
  });
  $('copy-link').addEventListener('click', async () => {
    $('observer-link').select();
    try {
      await navigator.clipboard.writeText($('observer-link').value);
    } catch {
      document.execCommand?.('copy');
    }
  });
  $('demo-form').addEventListener('submit', demonstrate);
  $('sequence').addEventListener('input', validateSequence);
  $('clear-seq').addEventListener('click', () => {
    $('sequence').value = '';
    validateSequence();
  });
  $('play').addEventListener('click', play);
  $('explore-form').addEventListener('submit', (ev) => {
    ev.preventDefault();
    // Candidates per decision (the experiments' default: reproducible), an anytime budget in ms,
    // or anytime for the time left in the note (Algorithm 1).
    if (checkExplore()) return;
    const b = exploreBody();
    startJob('explore', b, b.samples);
  });
  for (const id of ['samples', 'budget', 'decide']) $(id).addEventListener('input', checkExplore);
  $('reaches').addEventListener('input', checkBody);
  $('repetitions').addEventListener('input', checkImitate);
  $('stop').addEventListener('click', () => post('stop'));
  $('body-form').addEventListener('submit', (ev) => {
    ev.preventDefault();
    if (checkBody()) return;
    const reaches = inputNumber($('reaches').value);
    startJob('body', { reaches }, reaches);
  });
  $('imitate-form').addEventListener('submit', (ev) => {
    ev.preventDefault();
    if (checkImitate()) return;
    startJob('imitate', { repetitions: inputNumber($('repetitions').value), use_body_model: $('use-body').checked });
  });
  $('resume').addEventListener('click', () => {
    const j = interruptedJob(state.session, recallJob(session.id));
    if (j?.path === 'demonstration') {
      // heard again from the start: the same notes through the demonstrate form
      $('sequence').value = j.body.sequence ?? formatSequence(j.body.notes ?? []);
      demonstrate({ preventDefault() {} });
    }
    else if (j?.path) startJob(j.path, j.body, j.body.samples ?? j.body.reaches);
  });
  $('play-played').addEventListener('click', () => guarded(async () => {
    const secs = await playPlayed(session, 0, 0);
    $('play-played').dataset.played = secs.toFixed(2);
  }));
  for (const b of document.querySelectorAll('[data-csv]')) {
    b.addEventListener('click', () => guarded(async () => {
      const text = await exportCsv(b.dataset.csv, session.id, session.token);
      b.dataset.rows = String(text.trim().split('\n').length - 1);
    }));
  }
  $('scatter-reset').addEventListener('click', () => scatter.resetZoom());
  $('three-reset').addEventListener('click', () => three.resetView());
  window.addEventListener('hashchange', () => {
    const h = parseHash(location.hash);
    if (h.session && h.token && (h.session !== session?.id || h.token !== session?.token)) openSession(h.session, h.token);
  });
}

// ---------- render (once per animation frame) ----------
function render() {
  frame = 0;
  const s = state;
  // connection badge and banner
  const conn = $('conn');
  conn.textContent = { idle: 'not connected', connecting: 'connecting…', open: 'live', reconnecting: `reconnecting… (try ${s.attempts})`, closed: 'disconnected' }[s.connection] ?? s.connection;
  conn.dataset.status = s.connection;
  const banner = $('banner');
  if (s.connection === 'reconnecting') {
    banner.hidden = false;
    banner.className = 'banner warn';
    banner.textContent = 'Connection to the server lost — reconnecting…';
  } else if (s.reconnected) {
    banner.hidden = false;
    banner.className = 'banner ok';
    banner.textContent = s.serverRestarted ? 'Reconnected — the server restarted; the page resynchronised from its state.' : 'Reconnected — the page resynchronised from the server.';
    clearTimeout(render.bannerTimer);
    render.bannerTimer = setTimeout(() => dispatch({ type: 'dismiss-reconnected' }), 8000);
  } else {
    banner.hidden = true;
  }
  if (!s.session) return;
  // session info and role
  const ctl = canControl(s);
  if (drawn.role !== s.role) {
    drawn.role = s.role;
    $('role').textContent = s.role === 'observer' ? 'observer (read only)' : s.role ?? '';
    $('role').dataset.role = s.role ?? '';
    document.body.classList.toggle('observer', s.role === 'observer');
    for (const el of document.querySelectorAll('.ctl')) el.disabled = !ctl;
    keyboard.setEnabled(ctl);
    const link = s.role === 'observer' ? location.href : session.observer_token ? observerLink(location.href, session.id, session.observer_token) : '';
    $('observer-link').value = link || '(the observer token is known only to the page that created the session)';
    $('copy-link').disabled = !link;
  }
  if (drawn.settings !== s.session) {
    drawn.settings = s.session;
    $('session-more').hidden = false;
    $('settings').replaceChildren(...settingsRows(s.session).flatMap(([k, v]) => {
      const dt = document.createElement('dt');
      dt.textContent = k;
      const dd = document.createElement('dd');
      dd.textContent = v;
      dd.dataset.setting = k;
      return [dt, dd];
    }));
    $('replay-link').href = replayLink(location.href, session.id, session.token);
    $('compare-link').href = `compare.html${formatCompareHash({ sessions: [{ id: session.id, token: session.token }] })}`;
  }
  const busy = Boolean(s.job);
  $('phase').textContent = s.phase ?? '–';
  const c = s.session.counts ?? {};
  $('counts').textContent = `${s.instrumentSamples} instrument samples · ${Math.max(c.body_samples ?? 0, s.bodyErrors.length)} reaches · ${Math.max(c.trials ?? 0, s.trials.length)} trials`;
  if (ctl) {
    $('explore').disabled = busy || !s.demonstration;
    $('imitate').disabled = busy || !s.demonstration;
    $('learn-body').disabled = busy;
    $('demonstrate').disabled = busy;
    $('stop').disabled = !busy;
  }
  $('play').disabled = !s.demonstration;
  $('play-played').disabled = !s.trials.length;
  $('kbd-empty').hidden = Boolean(s.layout);
  $('three-empty').hidden = Boolean(s.layout);
  // job progress
  const prog = $('job-progress');
  prog.value = progressFraction(s.job);
  const cut = interruptedJob(s.session, recallJob(session.id));
  $('job-text').textContent = s.job ? (s.job.total ? `${s.job.kind}: ${s.job.done} / ${s.job.total}` : `${s.job.kind}: starting…`) : cut ? `${cut.text}${cut.path ? ' —' : ''}` : 'idle';
  $('job-text').classList.toggle('bad', !s.job && Boolean(cut));
  $('resume').hidden = Boolean(s.job) || !cut?.path;
  if (cut?.path) $('resume').textContent = resumeLabel(cut);
  // keyboard + arm
  if (s.layout && drawn.layout !== s.layout) {
    drawn.layout = s.layout;
    validateSequence(); // the keys the sequence is checked against are this session's
  }
  if (s.layout) {
    keyboard.setLayout(s.layout, s.arm?.links?.[0]);
    keyboard.draw({ arm: s.arm, candidates: s.candidates, lit: s.lit });
    three.setLayout(s.layout);
    three.update({ arm: s.arm, lit: s.lit, poly: armPolyline(s.layout, s.arm) });
  }
  const cand = s.candidates;
  $('cand-info').textContent = cand
    ? `${cand.scored} candidates scored in the time left (${(cand.time_left_s ?? 0).toFixed(2)} s to the next note); ${cand.positions.length} shown`
    : s.job ? `${s.job.kind}…` : 'no candidates (not exploring)';
  // demonstration and goals
  if (drawn.demo !== s.demonstration) {
    drawn.demo = s.demonstration;
    const ol = $('goals');
    ol.replaceChildren();
    if (s.demonstration) {
      if (document.activeElement !== $('sequence')) $('sequence').value = s.demonstration.sequence;
      validateSequence(); // the message under the field is the one for what the field now holds
      s.demonstration.goals.forEach((g) => {
        const li = document.createElement('li');
        li.textContent = `goal ${g.index + 1}: IOI ${Number(g.ioi_s).toFixed(3)} s — heard as ${g.heard_as ?? '?'}`;
        ol.append(li);
      });
    } else {
      ol.innerHTML = '<li class="muted">no demonstration yet</li>';
    }
  }
  scatter.setGoals(s.layout, s.demonstration?.goals ?? null, s.demonstration?.notes ?? []);
  if (drawn.scatterVersion !== scatterVersion || drawn.scatterGoals !== s.demonstration) {
    drawn.scatterGoals = s.demonstration;
    drawn.scatterVersion = scatterVersion;
    for (const [g, pts] of scatterData) scatter.setSamples(g, pts);
  }
  // curves
  if (drawn.curves !== s.curves) {
    drawn.curves = s.curves;
    curves.setData(s.curves.points, s.curves.plateau_at);
    $('curves').setAttribute('aria-label', curvesSummary(s.curves.points, s.curves.plateau_at));
    fillCurvesTable($('curves-table').tBodies[0], s.curves.points);
    const last = s.curves.points.at(-1);
    $('curve-info').textContent = last
      ? `after ${last.sample} samples: real ${percent(last.real)}, estimated ${percent(last.estimated)}${s.curves.plateau_at !== null ? ` · plateau at ${s.curves.plateau_at} samples` : ''}`
      : 'no samples yet';
  }
  // per goal: the live metrics, or after a reload the evaluation's goals (both the server's)
  const perGoal = s.metrics?.goals ?? s.evaluation?.goals ?? null;
  if (drawn.perGoal !== perGoal && perGoal) {
    drawn.perGoal = perGoal;
    const tb = $('goal-precision').tBodies[0];
    const name = (g) => `goal ${g.index + 1}${g.note ? ` (${g.note})` : s.demonstration?.goals?.[g.index]?.heard_as ? ` (${s.demonstration.goals[g.index].heard_as})` : ''}`;
    tb.replaceChildren(...perGoal.map((g) => row([name(g), percent(g.estimated_precision), percent(g.real_precision)])));
  }
  // body model
  if (drawn.body !== s.bodyErrors || drawn.trials !== s.trials) {
    drawn.body = s.bodyErrors;
    renderBody(s);
  }
  // evaluation
  if (drawn.evaluation !== s.evaluation && s.evaluation) {
    drawn.evaluation = s.evaluation;
    renderEvaluation(s.evaluation);
  }
  // imitation: heard notes and success per pair
  if (drawn.lastEvent !== s.lastEvent && s.lastEvent) {
    drawn.lastEvent = s.lastEvent;
    const ev = s.lastEvent;
    const where = ev.phase === 'imitating' ? `imitating goal ${ev.index + 1}` : ev.phase === 'exploring' ? `exploring (${s.instrumentSamples} samples so far)` : ev.phase ?? '';
    $('heard').textContent = `♪ ${ev.note ?? 'silence'} (${ev.duration_s} s) — ${where}`;
  }
  if (drawn.trials !== s.trials) {
    drawn.trials = s.trials;
    const tb = $('pairs').tBodies[0];
    tb.replaceChildren(...successByPair(s.trials).map((p) => row([`${p.from + 1} → ${p.to + 1}`, p.use_body_model ? 'with' : 'without', percent(p.rate), String(p.attempts)])));
  }
}

// ---------- start ----------
wire();
validateSequence();
// The server's limits (absent on an older server: then only what the page knows is checked).
api('GET', '/api/v1/limits').then((l) => {
  limits = l;
  const x = l?.sessions ?? {};
  const max = { samples: x.explore?.max_samples, reaches: x.body?.max_reaches, repetitions: x.imitate?.max_repetitions };
  for (const [id, v] of Object.entries(max)) if (Number.isFinite(v)) $(id).max = String(v);
  validateSequence();
}).catch((e) => { if (!(e instanceof ApiError && e.status === 404)) showError(e); });
for (const el of document.querySelectorAll('.ctl')) el.disabled = true;
const h = parseHash(location.hash);
if (h.session && h.token) {
  openSession(h.session, h.token);
} else {
  const last = lastSession();
  const known = last ? recall(last) : null;
  if (known?.token) {
    $('open-id').value = last;
    $('open-token').value = known.token;
  }
}
window.notereach = { get state() { return state; }, camera: () => three.cameraPosition() }; // for the end-to-end test and the curious
