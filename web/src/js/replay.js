// The replay page: a session's stored samples and trials on a timeline (scrub, play, step). At
// position k the keyboard shows the samples up to k, the candidates of sample k (when the server
// stored them), the fingertip, a trial's target; the curves are drawn up to k; a trial's
// repetition can be heard as the robot played it (GET …/trials.wav). URL: #session=ID&token=T&at=K.
import { api, fetchAll, ApiError } from './api.js';
import { CurvesChart } from './charts.js';
import { playPlayed, curvesSummary } from './teach-views.js';
import { buildTimeline, frameAt, clampPosition, repetitionSpan, describeEntry } from '../lib/replay.js';
import { makeTransform, keyLabel, keyAt, armPolyline } from '../lib/layout.js';
import { hashParams } from '../lib/url.js';
import { percent } from '../lib/stats.js';

const $ = (id) => document.getElementById(id);
const SVG = 'http://www.w3.org/2000/svg';
const p = hashParams(location.hash);
const session = { id: p.get('session'), token: p.get('token') };
let timeline = [];
let curvesData = { points: [], plateau_at: null };
let info = null; // GET /sessions/{id}
let pos = 0;
let timer = null;
const chart = new CurvesChart($('rp-curves'));

function el(name, attrs) {
  const e = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  return e;
}

function showError(e) {
  const div = document.createElement('div');
  div.className = 'error';
  div.textContent = String(e?.message ?? e);
  $('errors').append(div);
}

let t = null;
function drawKeys(layout) {
  const w = 600;
  const h = Math.max(120, Math.round((w * layout.height_m) / layout.width_m));
  t = makeTransform({ xmin: 0, xmax: layout.width_m, ymin: 0, ymax: layout.height_m }, w, h, 6);
  const svg = $('rp-kbd');
  svg.setAttribute('viewBox', `0 0 ${w} ${h}`);
  svg.replaceChildren();
  for (const k of layout.keys) {
    const r = t.rect(k.x0_m, k.y0_m, k.x1_m, k.y1_m);
    svg.append(el('rect', { x: r.x, y: r.y, width: r.w, height: r.h, class: 'mkey' }));
    const label = el('text', { x: r.x + r.w / 2, y: r.y + r.h / 2 + 4, class: 'mlabel' });
    label.textContent = keyLabel(k);
    svg.append(label);
  }
  svg.append(el('g', { id: 'rp-dots' }), el('g', { id: 'rp-over' }));
}

function show(k) {
  pos = clampPosition(k, timeline);
  $('rp-range').value = String(pos);
  const f = frameAt(timeline, pos, curvesData);
  if (!f) {
    $('rp-entry').textContent = 'this session has no samples or trials yet';
    return;
  }
  $('rp-pos').textContent = `step ${pos + 1} / ${timeline.length} · ${f.samples.length} samples · ${f.trials.length} trials`;
  $('rp-entry').textContent = describeEntry(f.entry, info?.goals);
  const dots = $('rp-dots');
  const frag = document.createDocumentFragment();
  for (const s of f.samples) {
    const [x, y] = t.toScreen([s.x, s.y]);
    frag.append(el('circle', { cx: x.toFixed(1), cy: y.toFixed(1), r: 3, class: s.heard ? 'heard' : 'silent' }));
  }
  dots.replaceChildren(frag);
  const over = $('rp-over');
  over.replaceChildren();
  for (const c of f.candidates ?? []) {
    const [x, y] = t.toScreen(c);
    over.append(el('circle', { cx: x, cy: y, r: 3, class: 'cand' }));
  }
  if (f.chosen) {
    const [x, y] = t.toScreen(f.chosen);
    over.append(el('circle', { cx: x, cy: y, r: 8, class: 'chosen' }));
  }
  if (f.target) {
    const [x, y] = t.toScreen(f.target);
    over.append(el('circle', { cx: x, cy: y, r: 10, class: 'trial-target' }));
  }
  // The arm at this touch (its stored links; before they were stored, a dashed line from the
  // assumed base, as the teaching page draws it).
  const poly = armPolyline(info.layout, f.fingertip ? { links: f.links, fingertip: f.fingertip } : null);
  if (poly) {
    const pts = poly.map((p) => t.toScreen(p).map((v) => v.toFixed(1)).join(',')).join(' ');
    over.append(el('polyline', { points: pts, class: f.links ? 'arm-links' : 'arm-links assumed', 'data-links': String(poly.length) }));
  }
  if (f.fingertip) {
    const [x, y] = t.toScreen(f.fingertip);
    over.append(el('circle', { cx: x, cy: y, r: 7, class: 'tip', 'data-tip': f.fingertip.join(',') }));
  }
  const heard = f.samples.filter((s) => s.heard).length;
  $('rp-kbd').setAttribute('aria-label', `the keyboard with ${f.samples.length} samples so far (${heard} heard a note)${f.fingertip ? `; fingertip at (${(f.fingertip[0] * 100).toFixed(1)}, ${(f.fingertip[1] * 100).toFixed(1)}) cm, on ${keyAt(info.layout, f.fingertip) >= 0 ? `key ${keyLabel(info.layout.keys[keyAt(info.layout, f.fingertip)])}` : 'no key'}` : ''}`);
  $('rp-kbd').dataset.candidates = String(f.candidates?.length ?? 0);
  $('rp-cands').textContent = f.entry.kind === 'sample'
    ? f.candidates ? `${f.candidates.length} candidates stored for this sample${Number.isFinite(f.entry.rec.scored) ? ` (of ${f.entry.rec.scored} scored)` : ''}` : 'no candidates stored for this sample (stored before issue 15, or a practice sample)'
    : '';
  chart.setData(f.points, curvesData.plateau_at !== null && curvesData.plateau_at <= (f.points.at(-1)?.sample ?? -1) ? curvesData.plateau_at : null);
  $('rp-curves').setAttribute('aria-label', curvesSummary(f.points, null));
  const last = f.points.at(-1);
  $('rp-curve-info').textContent = last ? `after ${last.sample} samples: real ${percent(last.real)}, estimated ${percent(last.estimated)}` : 'no curve point yet';
  $('rp-hear').disabled = f.entry.kind !== 'trial';
  const link = `#session=${encodeURIComponent(session.id)}&token=${encodeURIComponent(session.token)}&at=${pos}`;
  $('rp-link').href = link;
  clearTimeout(show.urlTimer);
  show.urlTimer = setTimeout(() => history.replaceState(null, '', link), 200);
}

function play() {
  if (timer) {
    clearInterval(timer);
    timer = null;
    $('rp-play').textContent = '▶ Play';
    $('rp-play').setAttribute('aria-label', 'play');
    return;
  }
  if (pos >= timeline.length - 1) show(0);
  $('rp-play').textContent = '⏸ Pause';
  $('rp-play').setAttribute('aria-label', 'pause');
  timer = setInterval(() => {
    if (pos >= timeline.length - 1) return play();
    show(pos + 1);
  }, Number($('rp-speed').value));
}

async function load() {
  if (!session.id || !session.token) {
    $('rp-status').textContent = 'no session';
    showError('Open a replay from the teaching page (its "Replay this session" link): the link names the session and its token.');
    return;
  }
  $('rp-session').textContent = session.id;
  $('back-link').href = `index.html#session=${encodeURIComponent(session.id)}&token=${encodeURIComponent(session.token)}`;
  const base = `/api/v1/sessions/${encodeURIComponent(session.id)}`;
  try {
    info = await api('GET', base, { token: session.token });
  } catch (e) {
    $('rp-status').textContent = 'not found';
    showError(e instanceof ApiError && (e.status === 404 || e.status === 401) ? `Session ${session.id} cannot be opened: ${e.message}` : e);
    return;
  }
  const [samples, trials, curves] = await Promise.all([
    fetchAll(`${base}/samples`, 'samples', session.token, { maxPages: 50 }),
    fetchAll(`${base}/trials`, 'trials', session.token, { maxPages: 50 }),
    api('GET', `${base}/curves`, { token: session.token }),
  ]);
  timeline = buildTimeline(samples, trials);
  curvesData = { points: curves.points ?? [], plateau_at: curves.plateau_at ?? null };
  drawKeys(info.layout);
  $('rp-range').max = String(Math.max(0, timeline.length - 1));
  $('rp-status').textContent = `${samples.length} samples · ${trials.length} trials`;
  document.body.dataset.loaded = String(timeline.length);
  const at = p.get('at');
  show(at === null ? timeline.length - 1 : Number(at));
}

$('rp-range').addEventListener('input', () => show(Number($('rp-range').value)));
$('rp-first').addEventListener('click', () => show(0));
$('rp-back').addEventListener('click', () => show(pos - 1));
$('rp-next').addEventListener('click', () => show(pos + 1));
$('rp-play').addEventListener('click', play);
$('rp-hear').addEventListener('click', async () => {
  const e = timeline[pos];
  if (e?.kind !== 'trial') return;
  try {
    const span = repetitionSpan(e.rec, timeline.filter((x) => x.kind === 'trial').map((x) => x.rec));
    const secs = await playPlayed(session, span.from, span.count);
    $('rp-hear').dataset.played = secs.toFixed(2);
  } catch (err) {
    showError(err);
  }
});
load().catch(showError);
window.notereachReplay = { get position() { return pos; }, get length() { return timeline.length; } };
