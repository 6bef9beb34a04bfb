#!/usr/bin/env node
// A small stand-in for `notereach serve`, written from docs/api.md, so that the browser lab and
// its end-to-end test can run before (and independently of) the C++ server. It learns nothing:
// samples, precisions and likelihoods are made up, but every route, message and error has the
// contract's shape. State is kept in the --db file (JSON), so a restart resumes the sessions.
// It also sends the fields proposed in docs/api.md "Proposed by web" (state.links, event.key,
// Trial.error_mm), so both the proposed and the fallback paths of the page get exercised: the
// page must work without them (the real server may not send them).
//
//   node tests/web/mock-server.mjs serve --port 8080 --bind 127.0.0.1 --db /tmp/db.json --web web/dist

import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';
import crypto from 'node:crypto';
import { createRequire } from 'node:module';
import { parseSequence, formatSequence } from '../../web/src/lib/sequence.js';
import { limitsOf, intField, numField, checkPlayable, shownJson, experimentFiles } from './mock-lib.mjs';

const require = createRequire(new URL('../../web/package.json', import.meta.url));
const { WebSocketServer } = require('ws');

const kVersion = '0.1.0-mock';
const kMaxBodyBytes = 64 * 1024;
// The real server's policy (server/src/net/http_session.cc), so the mock catches what it blocks.
const kContentSecurityPolicy = "default-src 'self'; connect-src 'self' ws: wss:; img-src 'self' data: blob:; media-src 'self' blob:";

function args(argv) {
  const o = { port: 8080, bind: '127.0.0.1', db: 'mock-db.json', web: 'web/dist' };
  for (let i = 0; i < argv.length; ++i) {
    if (argv[i].startsWith('--')) o[argv[i].slice(2)] = argv[i + 1], ++i;
  }
  return o;
}
const opts = args(process.argv.slice(2).filter((a) => a !== 'serve'));
const instance = crypto.randomBytes(8).toString('hex');

// ---- layouts (sim::Unimodal / sim::Multimodal) ----
const kOctave = ['A', 'B', 'C', 'D', 'E', 'F', 'G'];
function grid(name, columns, rows, cw, rh) {
  const keys = [];
  rows.forEach((d, r) => columns.forEach((note, c) => keys.push({ note, duration_s: d, x0_m: cw * c, y0_m: rh * r, x1_m: cw * (c + 1), y1_m: rh * (r + 1), column: c, row: r })));
  return { name, width_m: cw * columns.length, height_m: rh * rows.length, keys };
}
const layouts = { unimodal: grid('unimodal', kOctave, [0.5, 1, 2], 0.04, 0.04), multimodal: grid('multimodal', [...kOctave, ...kOctave], [0.5, 1, 2], 0.02, 0.04) };
const kLimits = limitsOf(layouts);

// ---- persistence ----
let db = { sessions: {}, experiments: [] };
try { db = JSON.parse(fs.readFileSync(opts.db, 'utf8')); } catch { /* new db */ }
// Written before the reply, as the real server commits before it acknowledges: a debounced write
// lost the experiment a test had just started when it killed the mock at once.
function save() {
  fs.writeFileSync(`${opts.db}.tmp`, JSON.stringify(db));
  fs.renameSync(`${opts.db}.tmp`, opts.db);
}
// Jobs do not survive a restart (the real server resumes models, not running jobs).
for (const s of Object.values(db.sessions)) {
  if (!s.job) continue;
  const { kind, done, total } = s.job;
  const request = { ...(s.jobRequest ?? {}) };
  if (kind === 'explore') request.samples = Math.max(1, total - done);
  if (kind === 'body') request.reaches = Math.max(1, total - done);
  if (kind === 'imitate') { const per = Math.max(1, Math.floor(total / Math.max(1, request.repetitions ?? 1))); request.repetitions = Math.max(1, Math.ceil((total - done) / per)); }
  s.interrupted_job = { kind, done, total, resume: { path: kind, request } };
  s.last_job = { kind, error: null, stopped: true, done, total };
  s.job = null; s.phase = 'idle'; s.interrupted = true;
}
for (const e of db.experiments) if (e.status === 'running' || e.status === 'queued') { e.status = 'interrupted'; e.error = 'the server stopped before the experiment finished'; e.finished_at = new Date().toISOString(); }

// ---- helpers ----
const sha = (t) => crypto.createHash('sha256').update(t).digest('hex');
const token = () => crypto.randomBytes(16).toString('base64url');
function rng(seed) {
  let a = seed >>> 0 || 1;
  return () => { a = (a + 0x6d2b79f5) >>> 0; let t = a; t = Math.imul(t ^ (t >>> 15), t | 1); t ^= t + Math.imul(t ^ (t >>> 7), t | 61); return ((t ^ (t >>> 14)) >>> 0) / 4294967296; };
}
function gauss(r) { return Math.sqrt(-2 * Math.log(1 - r())) * Math.cos(2 * Math.PI * r()); }
function keyAt(layout, x, y) { return layout.keys.find((k) => x >= k.x0_m && x < k.x1_m && y >= k.y0_m && y < k.y1_m) ?? null; }

function problem(res, status, title, detail) {
  const body = JSON.stringify({ type: 'about:blank', title, status, detail });
  res.writeHead(status, { 'content-type': 'application/problem+json', 'content-length': Buffer.byteLength(body) });
  res.end(body);
}
function json(res, status, obj) {
  const body = JSON.stringify(obj);
  res.writeHead(status, { 'content-type': 'application/json', 'content-length': Buffer.byteLength(body), 'cache-control': 'no-store' });
  res.end(body);
}
function readBody(req) {
  return new Promise((resolve, reject) => {
    const chunks = [];
    let size = 0;
    req.on('data', (c) => { size += c.length; if (size > kMaxBodyBytes) { reject(Object.assign(new Error('body too large'), { status: 413 })); req.destroy(); } else chunks.push(c); });
    req.on('end', () => {
      if (!size) return resolve({});
      try { resolve(JSON.parse(Buffer.concat(chunks).toString('utf8'))); } catch (e) { reject(Object.assign(new Error(`invalid JSON: ${e.message}`), { status: 400 })); }
    });
  });
}
function bearer(req, url) {
  const h = req.headers.authorization ?? '';
  if (h.startsWith('Bearer ')) return h.slice(7);
  return url.searchParams.get('token');
}
// → {session, role} or sends the error and returns null
function authorize(req, res, url, id, mutating) {
  const s = db.sessions[id];
  const t = bearer(req, url);
  if (!t) { problem(res, 401, 'Unauthorized', 'give the session token as Authorization: Bearer TOKEN'); return null; }
  const h = sha(t);
  const owner = Object.values(db.sessions).find((x) => x.token_hash === h || x.observer_hash === h);
  if (!owner) { problem(res, 401, 'Unauthorized', 'unknown token'); return null; }
  if (!s || owner.id !== id) { problem(res, 404, 'Not Found', 'no such session'); return null; }
  const role = s.token_hash === h ? 'instructor' : 'observer';
  if (mutating && role !== 'instructor') { problem(res, 403, 'Forbidden', 'the observer token is read only'); return null; }
  return { s, role };
}
function sessionView(s, role) {
  return {
    id: s.id, phase: s.phase, layout: s.layout, layout_name: s.layout.name, timbre: s.timbre, seed: s.seed, run: s.run ?? 0, world_seed: s.world_seed ?? (s.seed ?? 1) * 1000003 + 12345, realtime: s.realtime,
    interrupted: Boolean(s.interrupted), interrupted_job: s.interrupted ? s.interrupted_job ?? null : null, sequence: s.demonstration?.sequence ?? null,
    counts: { instrument_samples: s.samples.length, body_samples: s.body.length, trials: s.trials.length },
    fingerprint: { instrument: sha(`i${s.samples.length}`).slice(0, 16), body: sha(`b${s.body.length}`).slice(0, 16) },
    job: s.job, last_job: s.last_job ?? null, role, goals: s.demonstration ? s.demonstration.goals : null, created_at: s.created_at,
  };
}

// ---- WebSocket fan-out ----
const clients = new Map(); // session id → Set(ws)
function broadcast(id, msg) {
  const set = clients.get(id);
  if (!set) return;
  const text = JSON.stringify(msg);
  for (const ws of set) if (ws.readyState === 1) ws.send(text);
}

// ---- made-up learning ----
function precisionAt(n, g, estimated) {
  const base = 1 - Math.exp(-n / (12 + 3 * g));
  return Math.max(0, Math.min(1, estimated ? base * 0.95 + 0.03 * Math.sin(n / 4 + g) : base * 0.9));
}
function metrics(s) {
  const n = s.samples.length;
  const goals = (s.demonstration?.goals ?? []).map((g) => ({ index: g.index, estimated_precision: precisionAt(n, g.index, true), real_precision: precisionAt(n, g.index, false) }));
  return { type: 'metrics', samples: n, goals };
}
function curvePoint(s) {
  const m = metrics(s);
  const avg = (f) => (m.goals.length ? m.goals.reduce((a, g) => a + g[f], 0) / m.goals.length : 0);
  return { sample: m.samples, real: avg('real_precision'), estimated: avg('estimated_precision') };
}
function plateauAt(s) { return s.curves.length >= 40 ? s.curves[Math.max(0, s.curves.length - 1)].sample >= 40 ? 40 : null : null; }

function evaluation(s) {
  const d = s.demonstration;
  const n = s.samples.length;
  const m = metrics(s);
  const goals = (d?.goals ?? []).map((g, i) => ({ index: g.index, note: d.notes[i].note, estimated_precision: m.goals[i].estimated_precision, real_precision: m.goals[i].real_precision }));
  const pairs = (d?.pairs ?? []).map(([from, to]) => {
    const est = Math.min(0.95, precisionAt(n, to, true) * (to === 2 ? 0.3 : 0.9));
    const tr = s.trials.filter((t) => t.from === from && t.to === to);
    const obs = tr.length ? tr.filter((t) => t.success).length / tr.length : null;
    const text = est >= 0.5 ? `likely (${est.toFixed(2)})` : `unlikely (${est.toFixed(2)}): ${from}→${to} needs a faster reach than I can make`;
    return { from, to, estimated_success: est, observed_success: obs, attempts: tr.length, text };
  });
  const seqEst = pairs.reduce((a, p) => a * p.estimated_success, pairs.length ? 1 : 0);
  const reps = s.trials.length && pairs.length ? Math.floor(s.trials.length / pairs.length) : 0;
  const seqObs = reps ? Array.from({ length: reps }, (_, r) => s.trials.slice(r * pairs.length, (r + 1) * pairs.length).every((t) => t.success)).filter(Boolean).length / reps : null;
  return {
    samples: n, goals, pairs,
    sequence: { estimated_success: seqEst, observed_success: seqObs, text: seqEst >= 0.5 ? `likely (${seqEst.toFixed(2)})` : `unlikely (${seqEst.toFixed(2)}): the weakest pair limits the whole sequence` },
    plateau_at: plateauAt(s),
  };
}

function stopJob(s) { if (s.timer) { clearTimeout(s.timer); } s.stopRequested = true; }
const timers = new Map();

function runJob(s, kind, total, phase, step, request) {
  s.phase = phase;
  s.interrupted = false;
  s.interrupted_job = null;
  s.jobRequest = request;
  s.job = { kind, done: 0, total };
  save();
  const r = rng((s.seed ?? 1) * 7919 + s.samples.length + s.body.length + s.trials.length);
  const dt = s.realtime ? 250 : 40;
  let i = 0;
  const tick = () => {
    if (timers.get(s.id)?.stop || i >= total) {
      s.last_job = { kind, error: null, stopped: Boolean(timers.get(s.id)?.stop) };
      s.job = null;
      s.phase = 'idle';
      timers.delete(s.id);
      save();
      broadcast(s.id, { type: 'progress', job: kind, done: i, total, phase: 'idle', finished: true });
      return;
    }
    step(r, i);
    ++i;
    s.job = { kind, done: i, total };
    save();
    broadcast(s.id, { type: 'progress', job: kind, done: i, total, phase });
    timers.get(s.id).handle = setTimeout(tick, dt);
  };
  timers.set(s.id, { stop: false, handle: setTimeout(tick, dt) });
}

function armState(s, p, t) {
  const base = [s.layout.width_m / 2, -0.15];
  const elbow = [(base[0] + p[0]) / 2 - 0.05, (base[1] + p[1]) / 2];
  return { type: 'state', t_s: t, joints: [Math.atan2(p[1] - base[1], p[0] - base[0]), 0.7, -0.2], fingertip: p, object: p, links: [base, elbow, p] };
}

function explore(s, body) {
  const total = body.samples ?? 200;
  runJob(s, 'explore', total, 'exploring', (r, i) => {
    const L = s.layout;
    const positions = Array.from({ length: 48 }, () => [r() * L.width_m, r() * L.height_m]);
    const chosen = positions[Math.floor(r() * positions.length)];
    const t = (s.clock = (s.clock ?? 0) + 0.5);
    broadcast(s.id, { type: 'candidates', scored: 150 + Math.floor(r() * 200), positions, chosen, time_left_s: 0.5 * r() });
    broadcast(s.id, armState(s, chosen, t));
    const k = keyAt(L, chosen[0], chosen[1]);
    broadcast(s.id, { type: 'event', index: s.samples.length, t_s: t, note: k?.note ?? null, duration_s: k?.duration_s ?? 0.5, phase: 'exploring', key: k ? L.keys.indexOf(k) : null });
    const round = (p) => [Math.round(p[0] * 1e4) / 1e4, Math.round(p[1] * 1e4) / 1e4];
    // As the server: the job's first sample has no decision (nor stored arm) that aimed at it.
    const sample = i === 0
      ? { seq: s.samples.length + 1, x: chosen[0], y: chosen[1], heard: k?.note ?? null, t_s: t, scored: 0 }
      : { seq: s.samples.length + 1, x: chosen[0], y: chosen[1], heard: k?.note ?? null, t_s: t, scored: positions.length,
          candidates: positions.map(round), chosen: round(chosen), links: armState(s, chosen, t).links.map(round) };
    s.samples.push(sample);
    broadcast(s.id, { type: 'sample', kind: 'instrument', ...sample });
    if ((i + 1) % 3 === 0 || i + 1 === total) {
      s.curves.push(curvePoint(s));
      broadcast(s.id, metrics(s));
    }
  }, body);
}

function bodyJob(s, body) {
  runJob(s, 'body', body.reaches ?? 100, 'body', (r) => {
    const L = s.layout;
    const start = [r() * L.width_m, r() * L.height_m];
    const goal = [r() * L.width_m, r() * L.height_m];
    const err = Math.exp(2.2 + 0.6 * gauss(r));
    const a = r() * 2 * Math.PI;
    const reached = [goal[0] + Math.cos(a) * err / 1000, goal[1] + Math.sin(a) * err / 1000];
    const b = { seq: s.body.length + 1, start, goal, reached, movement_time_s: 0.3 + r() * 0.6, time_s: 0.4 + r() * 0.6, error_mm: err };
    s.body.push(b);
    broadcast(s.id, armState(s, reached, (s.clock = (s.clock ?? 0) + 0.5)));
    broadcast(s.id, { type: 'sample', kind: 'body', ...b });
  }, body);
}

function imitate(s, body) {
  const d = s.demonstration;
  const reps = body.repetitions ?? 10;
  const useBody = body.use_body_model ?? true;
  runJob(s, 'imitate', reps * d.notes.length, 'imitating', (r, i) => {
    const idx = i % d.notes.length;
    const note = d.notes[idx];
    const keys = s.layout.keys.filter((k) => k.note === note.note && Math.abs(k.duration_s - note.duration) < 1e-3);
    const ok = r() < 0.8;
    const key = keys[0];
    const p = key ? [(key.x0_m + key.x1_m) / 2 + (ok ? 0 : 0.03), (key.y0_m + key.y1_m) / 2] : [0, 0];
    const t = (s.clock = (s.clock ?? 0) + note.duration);
    broadcast(s.id, armState(s, p, t));
    const heard = keyAt(s.layout, p[0], p[1]);
    broadcast(s.id, { type: 'event', index: idx, t_s: t, note: heard?.note ?? null, duration_s: heard?.duration_s ?? note.duration, phase: 'imitating' });
    const [from, to] = d.pairs[(idx + d.pairs.length - 1) % d.pairs.length];
    const errMm = Math.exp((useBody ? 1.2 : 2.2) + 0.5 * gauss(r));
    const rep0 = Math.floor(i / d.notes.length);
    const trial = { seq: s.trials.length + 1, repetition: rep0, reached: p, target: key ? [(key.x0_m + key.x1_m) / 2, (key.y0_m + key.y1_m) / 2] : p, time_available_s: note.duration, from, to, estimated: evaluation(s).pairs.find((x) => x.from === from && x.to === to)?.estimated_success ?? 0.5, success: ok, use_body_model: useBody, error_mm: errMm };
    s.trials.push(trial);
    broadcast(s.id, { type: 'sample', kind: 'trial', ...trial });
  }, body);
}

function wav(notes) {
  const rate = 22050;
  const freqs = { C: 261.63, D: 293.66, E: 329.63, F: 349.23, G: 392.0, A: 440.0, B: 493.88 };
  const total = Math.round(notes.reduce((a, n) => a + n.duration, 0) * rate);
  const data = Buffer.alloc(total * 2);
  let o = 0;
  for (const n of notes) {
    const f = freqs[n.note[0]] * (n.note[1] === '#' ? 1.0595 : n.note[1] === 'b' ? 0.9439 : 1);
    const len = Math.round(n.duration * rate);
    for (let i = 0; i < len && o < total; ++i, ++o) data.writeInt16LE(Math.round((n.silent ? 0 : 9000) * Math.exp(-4 * i / rate) * Math.sin(2 * Math.PI * f * i / rate)), o * 2);
  }
  const h = Buffer.alloc(44);
  h.write('RIFF', 0); h.writeUInt32LE(36 + data.length, 4); h.write('WAVE', 8); h.write('fmt ', 12);
  h.writeUInt32LE(16, 16); h.writeUInt16LE(1, 20); h.writeUInt16LE(1, 22); h.writeUInt32LE(rate, 24);
  h.writeUInt32LE(rate * 2, 28); h.writeUInt16LE(2, 32); h.writeUInt16LE(16, 34); h.write('data', 36); h.writeUInt32LE(data.length, 40);
  return Buffer.concat([h, data]);
}

// ---- experiments ----
const kExperiments = ['strategies', 'snapshots', 'progress', 'body', 'imitation', 'calibration'];
function runExperiment(e) {
  e.status = 'running';
  const t0 = Date.now();
  const tick = () => {
    if (e.status !== 'running') return;
    e.progress.done = Math.min(e.progress.total, e.progress.done + 1);
    const el = (Date.now() - t0) / 1000;
    e.eta_s = e.progress.done ? (el / e.progress.done) * (e.progress.total - e.progress.done) : null;
    if (e.progress.done >= e.progress.total) {
      e.status = 'done';
      e.finished_at = new Date().toISOString();
      e.eta_s = 0;
      e.summary = { name: e.name, runs: e.options.runs, seed: e.options.seed, result: 'made up by the mock server' };
    } else setTimeout(tick, 150);
    save();
  };
  setTimeout(tick, 150);
}

function serveStatic(req, res, url) {
  const root = path.resolve(opts.web);
  let p = decodeURIComponent(url.pathname);
  if (p.endsWith('/')) p += 'index.html';
  const file = path.resolve(root, `.${p}`);
  if (!file.startsWith(root + path.sep)) return problem(res, 404, 'Not Found', 'no such file');
  fs.readFile(file, (err, data) => {
    if (err) return problem(res, 404, 'Not Found', `no file ${p}`);
    const types = { '.html': 'text/html; charset=utf-8', '.js': 'text/javascript; charset=utf-8', '.mjs': 'text/javascript; charset=utf-8', '.css': 'text/css; charset=utf-8', '.png': 'image/png', '.svg': 'image/svg+xml', '.json': 'application/json', '.ico': 'image/x-icon' };
    res.writeHead(200, { 'content-type': types[path.extname(file)] ?? 'application/octet-stream', 'content-length': data.length, 'content-security-policy': kContentSecurityPolicy, 'x-content-type-options': 'nosniff' });
    res.end(data);
  });
}

async function handle(req, res) {
  const url = new URL(req.url, 'http://localhost');
  const parts = url.pathname.split('/').filter(Boolean);
  if (parts[0] !== 'api') return serveStatic(req, res, url);
  if (parts[1] !== 'v1') return problem(res, 404, 'Not Found', 'unknown API version');
  const [, , top, id, sub, ...rest] = parts;
  const m = req.method;
  let body = {};
  if (m === 'POST') {
    try { body = await readBody(req); } catch (e) { return problem(res, e.status ?? 400, e.status === 413 ? 'Payload Too Large' : 'Bad Request', e.message); }
  }
  if (top === 'health' && m === 'GET') return json(res, 200, { status: 'ok', version: kVersion, instance });
  if (top === 'layouts' && m === 'GET') return json(res, 200, layouts);
  if (top === 'limits' && m === 'GET') return json(res, 200, kLimits);
  if (top === 'sessions' && !id) {
    if (m === 'GET') return json(res, 200, { sessions: Object.values(db.sessions).map((s) => ({ id: s.id, phase: s.phase, created_at: s.created_at })) });
    if (m !== 'POST') return problem(res, 405, 'Method Not Allowed', m);
    const layout = typeof body.layout === 'object' && body.layout ? body.layout : layouts[body.layout ?? 'unimodal'];
    if (!layout) return problem(res, 400, 'Bad Request', `unknown layout '${body.layout}' (known: unimodal, multimodal)`);
    const timbre = body.timbre ?? 'guitar';
    if (!['guitar', 'banjo'].includes(timbre)) return problem(res, 400, 'Bad Request', `unknown timbre '${timbre}' (known: guitar, banjo)`);
    const seed = body.seed ?? 1;
    if (!Number.isInteger(seed) || seed < 0) return problem(res, 400, 'Bad Request', 'seed must be a non-negative integer');
    const s = { id: crypto.randomBytes(6).toString('hex'), layout, timbre, seed, realtime: body.realtime ?? true, phase: 'created', job: null, samples: [], body: [], trials: [], curves: [], demonstration: null, created_at: new Date().toISOString() };
    const t = token();
    const ot = token();
    s.token_hash = sha(t);
    s.observer_hash = sha(ot);
    db.sessions[s.id] = s;
    save();
    return json(res, 201, { id: s.id, token: t, observer_token: ot });
  }
  if (top === 'sessions') {
    const mutating = m === 'POST' || m === 'DELETE';
    const a = authorize(req, res, url, id, mutating);
    if (!a) return;
    const { s, role } = a;
    const busy = () => s.job && problem(res, 409, 'Conflict', `a ${s.job.kind} job is running; stop it first`);
    if (!sub) {
      if (m === 'GET') return json(res, 200, sessionView(s, role));
      if (m === 'DELETE') { delete db.sessions[id]; save(); for (const ws of clients.get(id) ?? []) ws.close(1000, 'session deleted'); clients.delete(id); res.writeHead(204); return res.end(); }
    }
    if (sub === 'demonstration' && m === 'POST') {
      if (busy()) return;
      let notes;
      try {
        notes = body.notes ? body.notes.map((n) => ({ note: n.note, duration: n.duration })) : parseSequence(body.sequence ?? '');
        parseSequence(formatSequence(notes));
        const dl = kLimits.sessions.demonstration;
        if (notes.length > dl.max_notes) throw new Error(`at most ${dl.max_notes} notes`);
        checkPlayable(s.layout, notes);
        let total = 0;
        for (const n of notes) total += n.duration;
        if (total > dl.max_seconds) throw new Error(`the demonstration lasts ${total} s; at most ${dl.max_seconds} s`);
      } catch (e) { return problem(res, 400, 'Bad request', e.message); }
      const pairs = notes.map((_, i) => [i, (i + 1) % notes.length]);
      s.demonstration = { sequence: formatSequence(notes), notes, goals: notes.map((n, i) => ({ index: i, ioi_s: n.duration, heard_as: n.note })), pairs, wav: `/api/v1/sessions/${s.id}/demonstration.wav` };
      s.phase = 'demonstrated';
      save();
      let t = (s.clock = (s.clock ?? 0) + 0.5);
      notes.forEach((n, i) => { broadcast(s.id, { type: 'event', index: i, t_s: t, note: n.note, duration_s: n.duration, phase: 'demonstrated' }); t += n.duration; });
      // As the server: accepted (202), heard by the session's worker (here at once).
      s.last_job = { kind: 'demonstrate', error: null, stopped: false };
      return json(res, 202, { job: 'demonstrate', phase: 'demonstrating', total: notes.length });
    }
    if (sub === 'demonstration' && m === 'GET') return s.demonstration ? json(res, 200, s.demonstration) : problem(res, 404, 'Not Found', 'no demonstration yet');
    if (sub === 'demonstration.wav' && m === 'GET') {
      if (!s.demonstration) return problem(res, 404, 'Not Found', 'no demonstration yet');
      const w = wav(s.demonstration.notes);
      res.writeHead(200, { 'content-type': 'audio/wav', 'content-length': w.length });
      return res.end(w);
    }
    if (sub === 'explore' && m === 'POST') {
      if (!s.demonstration) return problem(res, 409, 'Conflict', 'demonstrate a sequence first');
      if (busy()) return;
      if (!['random', 'prior', 'posterior'].includes(body.strategy ?? 'posterior')) return problem(res, 400, 'Bad Request', `unknown strategy '${body.strategy}'`);
      const lx = kLimits.sessions.explore;
      try {
        intField(body, 'samples', 200, 1, lx.max_samples);
        if ('budget_ms' in body && 'candidates' in body) throw Object.assign(new Error('give budget_ms (anytime) or candidates (deterministic), not both'), { status: 400 });
        intField(body, 'candidates', 300, 1, lx.max_candidates);
        if (body.budget_ms !== 'auto') numField(body, 'budget_ms', 300, 1, lx.max_budget_ms);
      } catch (e) { return problem(res, 400, 'Bad field', e.message); }
      s.lastRequest = { kind: 'explore', body };
      explore(s, body);
      return json(res, 202, { job: 'explore', phase: 'exploring' });
    }
    if (sub === 'body' && m === 'POST') {
      try { intField(body, 'reaches', 100, 1, kLimits.sessions.body.max_reaches); } catch (e) { return problem(res, 400, 'Bad field', e.message); }
      if (busy()) return; bodyJob(s, body); return json(res, 202, { job: 'body', phase: 'body' }); }
    if (sub === 'imitate' && m === 'POST') {
      if (!s.demonstration) return problem(res, 409, 'Conflict', 'demonstrate a sequence first');
      try { intField(body, 'repetitions', 10, 1, kLimits.sessions.imitate.max_repetitions); } catch (e) { return problem(res, 400, 'Bad field', e.message); }
      if (busy()) return;
      imitate(s, body);
      return json(res, 202, { job: 'imitate', phase: 'imitating' });
    }
    if (sub === 'stop' && m === 'POST') { const t = timers.get(s.id); if (t) t.stop = true; return json(res, 200, sessionView(s, role)); }
    if (sub === 'evaluation' && m === 'GET') return json(res, 200, evaluation(s));
    const page = (list, key) => {
      const cursor = Number(url.searchParams.get('cursor') ?? 0);
      const limit = Math.min(1000, Number(url.searchParams.get('limit') ?? 100));
      const items = list.slice(cursor, cursor + limit);
      return json(res, 200, { [key]: items, next_cursor: cursor + limit < list.length ? cursor + limit : null });
    };
    if (sub === 'samples' && m === 'GET') return page(s.samples, 'samples');
    if (sub === 'trials.wav' && m === 'GET') {
      // As the server: rendered off the I/O threads, 202 + Retry-After until ready.
      if (!s.trials.length) return problem(res, 409, 'Conflict', 'no imitation trials yet: POST .../imitate first');
      let from = Number(url.searchParams.get('from') ?? 0);
      let count = Number(url.searchParams.get('count') ?? 0);
      if (!Number.isInteger(from) || from < 0 || from > s.trials.length) return problem(res, 400, 'Bad query', `from must lie in [1, ${s.trials.length}] (0: the latest repetition)`);
      if (!Number.isInteger(count) || count < 0 || count > 64) return problem(res, 400, 'Bad query', `count: must be an integer in [0, 64], got "${url.searchParams.get('count')}"`);
      if (from === 0) from = s.trials.at(-1).seq;
      const t0 = s.trials[from - 1];
      if (count === 0) count = s.trials.filter((t) => t.repetition === t0.repetition && t.repetition >= 0).length || 1;
      const key = `${from}:${count}:${s.trials.length}`;
      s.rendered = s.rendered ?? {};
      if (!s.rendered[key]) { s.rendered[key] = true; res.setHeader('retry-after', '1'); return json(res, 202, { status: 'computing' }); }
      const played = s.trials.slice(from - 1, from - 1 + count).map((t) => {
        const k = keyAt(s.layout, t.reached[0], t.reached[1]);
        return { note: k ? k.note : 'C', duration: s.demonstration.notes[t.to]?.duration ?? 0.5, silent: !k };
      });
      const w = wav(played);
      res.writeHead(200, { 'content-type': 'audio/wav', 'content-length': w.length });
      return res.end(w);
    }
    if (sub === 'body-samples' && m === 'GET') return page(s.body, 'samples');
    if (sub === 'trials' && m === 'GET') return page(s.trials, 'trials');
    if (sub === 'curves' && m === 'GET') return json(res, 200, { points: s.curves, plateau_at: plateauAt(s) });
    if (sub === 'model' && rest.join('/') === 'instrument/samples' && m === 'GET') {
      const goal = Number(url.searchParams.get('goal'));
      const n = Math.min(1000, Number(url.searchParams.get('n') ?? 1000));
      const d = s.demonstration;
      if (!d || !(goal >= 0 && goal < d.notes.length)) return problem(res, 400, 'Bad Request', 'goal must index a perceived goal');
      const r = rng(goal * 31 + s.samples.length);
      const keys = s.layout.keys.filter((k) => k.note === d.notes[goal].note && Math.abs(k.duration_s - d.notes[goal].duration) < 1e-3);
      const spread = Math.max(0.006, 0.08 * Math.exp(-s.samples.length / 25));
      const L = s.layout;
      const positions = Array.from({ length: n }, () => {
        const k = keys[Math.floor(r() * keys.length)] ?? L.keys[0];
        const x = Math.min(L.width_m, Math.max(0, (k.x0_m + k.x1_m) / 2 + spread * gauss(r)));
        const y = Math.min(L.height_m, Math.max(0, (k.y0_m + k.y1_m) / 2 + spread * gauss(r)));
        return [x, y];
      });
      return json(res, 200, { goal, positions });
    }
    if (sub === 'stream') return problem(res, 426, 'Upgrade Required', 'open it as a WebSocket');
    return problem(res, 404, 'Not Found', `no route ${m} ${url.pathname}`);
  }
  if (top === 'experiments') {
    if (!id && m === 'POST') {
      if (!kExperiments.includes(body.name)) return problem(res, 400, 'Bad Request', `unknown experiment '${body.name}' (known: ${kExperiments.join(', ')})`);
      const le = kLimits.experiments;
      try {
        intField(body, 'runs', 3, 1, le.max_runs);
        if (body.name === 'snapshots' && 'samples' in body) throw new Error('samples: does not apply to snapshots (the last of \'stages\' sets the run length)');
        intField(body, 'samples', 200, 1, le.max_samples);
        intField(body, 'seed', 1, 0, 2 ** 53);
        if ('budget' in body && 'budget_ms' in body) throw new Error('budget, budget_ms: give one of them, not both');
        if (body.budget_ms !== 'auto') numField(body, 'budget_ms', 300, 0, le.max_budget_ms, true);
        intField(body, 'budget', 300, 1, le.max_budget);
        intField(body, 'jobs', 2, 1, le.max_jobs);
        const L = layouts[body.layout ?? 'unimodal'];
        if (!L) throw new Error(`layout: unknown layout ${shownJson(body.layout)} (known: unimodal, multimodal)`);
        if (body.goals !== undefined) {
          if (String(body.goals).length > le.max_goals_chars) throw new Error(`goals: longer than ${le.max_goals_chars} characters`);
          try { checkPlayable(L, parseSequence(body.goals)); } catch (e) { throw new Error(`goals: ${e.message}`); }
        }
      } catch (e) { return problem(res, 400, 'Bad request', e.message); }
      const e = { id: crypto.randomBytes(6).toString('hex'), name: body.name, status: 'queued', options: { runs: 3, samples: 200, seed: 1, layout: 'unimodal', timbre: 'guitar', goals: 'C:0.5 F:0.5 D:0.5 E:1', budget: 300, jobs: 2, ...body }, progress: { done: 0, total: (body.runs ?? 3) * 4 }, eta_s: null, created_at: new Date().toISOString(), finished_at: null, summary: null, error: null };
      delete e.options.name;
      if ('budget_ms' in body) delete e.options.budget; // one of them, as the server
      db.experiments.unshift(e);
      save();
      runExperiment(e);
      return json(res, 202, e);
    }
    if (!id && m === 'GET') return json(res, 200, { experiments: db.experiments });
    const e = db.experiments.find((x) => x.id === id);
    if (!e) return problem(res, 404, 'Not Found', 'no such experiment');
    if (!sub && m === 'GET') return json(res, 200, e);
    if (sub === 'cancel' && m === 'POST') { if (e.status === 'running' || e.status === 'queued') e.status = 'cancelled'; save(); return json(res, 200, e); }
    const done = e.status === 'done';
    if (!done && ['results.csv', 'summary.json', 'report.html'].includes(sub)) return problem(res, 409, 'Conflict', 'the experiment has not finished');
    if (sub === 'results.csv') { res.writeHead(200, { 'content-type': 'text/csv' }); return res.end('run,strategy,samples,precision\n0,prior,200,0.9\n'); }
    if (sub === 'summary.json') return json(res, 200, e.summary);
    // The out-dir's files (as the CLI writes them: server/src/experiment_*.cc), made up.
    const files = done ? experimentFiles(e, rng) : {};
    if (sub === 'files' && rest.length === 0 && m === 'GET') return json(res, 200, { files: Object.entries(files).map(([name, text]) => ({ name, bytes: Buffer.byteLength(text), href: `/api/v1/experiments/${e.id}/files/${name}` })) });
    if (sub === 'files' && rest.length === 1 && m === 'GET') {
      const text = files[rest[0]];
      if (text === undefined) return problem(res, 404, 'Not Found', `no file '${rest[0]}' in this experiment's output`);
      const ext = rest[0].slice(rest[0].lastIndexOf('.'));
      res.writeHead(200, { 'content-type': ext === '.csv' ? 'text/csv' : ext === '.json' ? 'application/json' : ext === '.svg' ? 'image/svg+xml' : 'text/html; charset=utf-8' });
      return res.end(text);
    }
    if (sub === 'report.html') {
      res.writeHead(200, { 'content-type': 'text/html; charset=utf-8', 'content-security-policy': kContentSecurityPolicy });
      return res.end(`<!doctype html><meta charset="utf-8"><title>${e.name} report</title><body><h1>Experiment ${e.name}</h1><p>Report made up by the mock server (seed ${e.options.seed}, ${e.options.runs} runs).</p><svg width="300" height="120"><polyline fill="none" stroke="#36c" stroke-width="2" points="0,110 50,70 100,45 150,30 200,22 250,18 300,16"/></svg></body>`);
    }
    return problem(res, 404, 'Not Found', `no route ${m} ${url.pathname}`);
  }
  return problem(res, 404, 'Not Found', `no route ${m} ${url.pathname}`);
}

const server = http.createServer((req, res) => { handle(req, res).catch((e) => problem(res, 500, 'Internal Server Error', String(e))); });
const wss = new WebSocketServer({ noServer: true, maxPayload: 64 * 1024 });
server.on('upgrade', (req, socket, head) => {
  const url = new URL(req.url, 'http://localhost');
  const parts = url.pathname.split('/').filter(Boolean);
  if (parts.length !== 5 || parts[2] !== 'sessions' || parts[4] !== 'stream') { socket.destroy(); return; }
  const id = parts[3];
  // as the server (StreamHub::Accept): an unknown session is refused before the upgrade
  if (!db.sessions[id]) { socket.end('HTTP/1.1 404 Not Found\r\ncontent-type: application/problem+json\r\ncontent-length: 0\r\n\r\n'); return; }
  wss.handleUpgrade(req, socket, head, (ws) => {
    const open = (t) => {
      const s = db.sessions[id];
      const h = t ? sha(t) : '';
      if (!s || (s.token_hash !== h && s.observer_hash !== h)) { ws.close(1008, 'bad token'); return; }
      const role = s.token_hash === h ? 'instructor' : 'observer';
      if (!clients.has(id)) clients.set(id, new Set());
      clients.get(id).add(ws);
      ws.on('close', () => clients.get(id)?.delete(ws));
      ws.send(JSON.stringify({ type: 'hello', instance, version: kVersion, capabilities: ['state', 'event', 'sample', 'candidates', 'metrics', 'progress'], session: sessionView(s, role) }));
    };
    const t = url.searchParams.get('token');
    let authed = Boolean(t);
    if (t) open(t);
    ws.on('message', (data) => {
      let msg;
      try { msg = JSON.parse(String(data)); } catch { ws.send(JSON.stringify({ type: 'error', title: 'Bad Request', detail: 'messages are JSON' })); return; }
      if (msg.type === 'auth' && !authed) { authed = true; open(msg.token); return; }
      if (msg.type === 'ping') { ws.send(JSON.stringify({ type: 'pong' })); return; }
      ws.send(JSON.stringify({ type: 'error', title: 'Bad Request', detail: `unknown message type '${msg.type}'` }));
    });
  });
});
server.listen(Number(opts.port), opts.bind, () => {
  process.stderr.write(`mock notereach serve: http://${opts.bind}:${server.address().port}/ (instance ${instance})\n`);
});
const shutdown = () => { for (const set of clients.values()) for (const ws of set) ws.close(1001, 'going away'); process.exit(0); };
process.on('SIGTERM', shutdown);
process.on('SIGINT', shutdown);
