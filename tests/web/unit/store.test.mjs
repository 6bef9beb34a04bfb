import { test } from 'node:test';
import assert from 'node:assert/strict';
import { initialState, reduce, successByPair, canControl, kMaxBodyErrors } from '../../../web/src/lib/store.js';

const layout = {
  name: 'tiny', width_m: 0.08, height_m: 0.04,
  keys: [
    { note: 'C', duration_s: 0.5, x0_m: 0, y0_m: 0, x1_m: 0.04, y1_m: 0.04, column: 0, row: 0 },
    { note: 'D', duration_s: 0.5, x0_m: 0.04, y0_m: 0, x1_m: 0.08, y1_m: 0.04, column: 1, row: 0 },
  ],
};
const session = { id: 's1', phase: 'created', layout, role: 'instructor', counts: { instrument_samples: 3, body_samples: 0, trials: 0 }, job: null };

const replay = (msgs, s = initialState()) => msgs.reduce(reduce, s);

test('hello sets the session, layout and role', () => {
  const s = replay([{ type: 'hello', instance: 'a', capabilities: ['state'], session }]);
  assert.equal(s.session.id, 's1');
  assert.equal(s.layout, layout);
  assert.equal(s.instrumentSamples, 3);
  assert.ok(canControl(s));
  assert.ok(!canControl(reduce(s, { type: 'session', session: { ...session, role: 'observer' } })));
});

test('a new instance id in hello marks a server restart', () => {
  const s = replay([{ type: 'hello', instance: 'a', session }, { type: 'hello', instance: 'a', session }]);
  assert.equal(s.serverRestarted, false);
  assert.equal(reduce(s, { type: 'hello', instance: 'b', session }).serverRestarted, true);
});

test('reconnecting then open says reconnected', () => {
  const s = replay([{ type: 'connection', status: 'open' }]);
  assert.equal(s.reconnected, false);
  const r = replay([{ type: 'connection', status: 'reconnecting', attempts: 2 }, { type: 'connection', status: 'open' }], s);
  assert.equal(r.reconnected, true);
  assert.equal(r.attempts, 0);
  assert.equal(reduce(r, { type: 'dismiss-reconnected' }).reconnected, false);
});

test('events light the key of their note and duration', () => {
  let s = replay([{ type: 'session', session }, { type: 'event', index: 0, t_s: 1, note: 'D', duration_s: 0.5, phase: 'imitating' }]);
  assert.deepEqual(s.lit.map((l) => l.key), [1]);
  s = reduce(s, { type: 'event', index: 1, t_s: 1.5, note: 'C', duration_s: 0.5 });
  assert.deepEqual(s.lit.map((l) => l.key), [0], 'the previous note ended');
  s = reduce(s, { type: 'event', index: 2, t_s: 2, note: null, duration_s: 0.5 });
  assert.deepEqual(s.lit, [], 'a silent event lights nothing');
});

test('samples count and feed body errors and trials', () => {
  const s = replay([
    { type: 'session', session },
    { type: 'sample', kind: 'instrument', seq: 3, x: 0.01, y: 0.01, heard: 'C', t_s: 1 },
    { type: 'sample', kind: 'instrument', seq: 4, x: 0.05, y: 0.01, heard: 'D', t_s: 2 },
    { type: 'sample', kind: 'body', seq: 0, error_mm: 12.5 },
    { type: 'sample', kind: 'trial', seq: 0, from: 0, to: 1, estimated: 0.7, success: true, use_body_model: true },
  ]);
  assert.equal(s.instrumentSamples, 5);
  assert.equal(s.samplesSinceScatter, 2);
  assert.deepEqual(s.bodyErrors, [12.5]);
  assert.equal(s.trials.length, 1);
  assert.equal(reduce(s, { type: 'scatter-refreshed' }).samplesSinceScatter, 0);
});

test('body errors are capped', () => {
  const samples = Array.from({ length: kMaxBodyErrors + 10 }, (_, i) => ({ error_mm: i }));
  const s = reduce(initialState(), { type: 'body-samples', samples });
  assert.equal(s.bodyErrors.length, kMaxBodyErrors);
  assert.equal(s.bodyErrors.at(-1), kMaxBodyErrors + 9);
});

test('progress tracks the job and clears it when finished', () => {
  let s = reduce(initialState(), { type: 'progress', job: 'explore', done: 5, total: 20, phase: 'exploring' });
  assert.deepEqual(s.job, { kind: 'explore', done: 5, total: 20 });
  s = reduce(s, { type: 'candidates', scored: 120, positions: [[0, 0]], chosen: [0.01, 0.02], time_left_s: 0.2 });
  assert.equal(s.candidates.scored, 120);
  s = reduce(s, { type: 'progress', job: 'explore', done: 20, total: 20, phase: 'idle', finished: true });
  assert.equal(s.job, null);
  assert.equal(s.phase, 'idle');
  assert.equal(s.candidates, null);
});

test('errors are kept (a few) and unknown messages ignored', () => {
  const s0 = initialState();
  assert.equal(reduce(s0, { type: 'nonsense' }), s0);
  assert.equal(reduce(s0, null), s0);
  const s = replay(Array.from({ length: 9 }, (_, i) => ({ type: 'error', title: `e${i}`, detail: 'd' })));
  assert.equal(s.errors.length, 5);
  assert.equal(s.errors.at(-1).title, 'e8');
  assert.ok(s.version > s0.version);
});

test('success per pair, split by body model use', () => {
  const rows = successByPair([
    { from: 0, to: 1, success: true, use_body_model: true },
    { from: 0, to: 1, success: false, use_body_model: true },
    { from: 0, to: 1, success: false, use_body_model: false },
    { from: 1, to: 2, success: true, use_body_model: true },
  ]);
  const with01 = rows.find((r) => r.from === 0 && r.to === 1 && r.use_body_model);
  assert.equal(with01.rate, 0.5);
  assert.equal(rows.find((r) => r.from === 0 && !r.use_body_model).rate, 0);
  assert.equal(rows.length, 3);
});

test('the layout object is kept while the session brings the same layout again', () => {
  const s1 = reduce(initialState(), { type: 'session', session });
  const s2 = reduce(s1, { type: 'session', session: { ...session, phase: 'idle', layout: JSON.parse(JSON.stringify(layout)) } });
  assert.equal(s2.layout, s1.layout, 'same data, same object: views do not rebuild');
  assert.equal(s2.phase, 'idle');
  const other = { ...layout, name: 'other' };
  assert.equal(reduce(s2, { type: 'session', session: { ...session, layout: other } }).layout, other);
});

test('an event naming its key lights only that key', () => {
  const twin = { ...layout, keys: [...layout.keys, { ...layout.keys[0], x0_m: 0.08, x1_m: 0.12, column: 2 }], width_m: 0.12 };
  let s = reduce(initialState(), { type: 'session', session: { ...session, layout: twin } });
  assert.deepEqual(reduce(s, { type: 'event', index: 0, t_s: 0, note: 'C', duration_s: 0.5 }).lit.map((l) => l.key), [0, 2]);
  s = reduce(s, { type: 'event', index: 0, t_s: 0, note: 'C', duration_s: 0.5, key: 2 });
  assert.deepEqual(s.lit.map((l) => l.key), [2]);
});

test('metrics set the sample count and the per-goal precisions', () => {
  let s = reduce(initialState(), { type: 'session', session });
  s = reduce(s, { type: 'sample', kind: 'instrument', seq: 9 });
  assert.equal(s.instrumentSamples, 4, 'one more than the session said');
  s = reduce(s, { type: 'metrics', samples: 12, goals: [{ index: 0, estimated_precision: 0.4, real_precision: 0.5 }] });
  assert.equal(s.instrumentSamples, 12);
  assert.equal(s.metrics.goals[0].real_precision, 0.5);
});
