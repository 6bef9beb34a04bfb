import test from 'node:test';
import assert from 'node:assert/strict';
import { interruptedJob, resumeLabel, settingsRows } from '../../../web/src/js/session-extras.js';

test('interrupted job from the server: its numbers and its resume request', () => {
  const s = { interrupted: true, job: null, interrupted_job: { kind: 'explore', done: 22, total: 300, resume: { path: 'explore', request: { strategy: 'prior', samples: 278, candidates: 10 } } } };
  const j = interruptedJob(s, null);
  assert.deepEqual(j, { text: 'explore interrupted at 22/300', path: 'explore', body: { strategy: 'prior', samples: 278, candidates: 10 } });
  assert.equal(resumeLabel(j), 'Resume (278 more)');
  const d = interruptedJob({ interrupted: true, interrupted_job: { kind: 'demonstrate', done: 1, total: 4, resume: { path: 'demonstration', request: { sequence: 'C:0.5' } } } });
  assert.equal(d.path, 'demonstration');
  assert.equal(resumeLabel(d), 'Resume');
});

test('interrupted job on an older server: the page\'s own memory of what it posted', () => {
  const s = { interrupted: true, job: null, last_job: { kind: 'explore', error: null, stopped: true } };
  const j = interruptedJob(s, { kind: 'explore', done: 5, total: 300, body: { strategy: 'posterior', samples: 300, candidates: 10 } });
  assert.deepEqual(j, { text: 'explore interrupted at 5/300', path: 'explore', body: { strategy: 'posterior', samples: 295, candidates: 10 } });
  const imitate = interruptedJob({ interrupted: true, last_job: { kind: 'imitate' } }, { kind: 'imitate', done: 5, total: 40, body: { repetitions: 10 } });
  assert.equal(imitate.body.repetitions, 9);
  assert.equal(interruptedJob({ interrupted: true, last_job: { kind: 'body' } }, null).path, null);
  assert.equal(interruptedJob({ interrupted: false }, null), null);
  assert.equal(interruptedJob({ interrupted: true, job: { kind: 'explore' } }, null), null);
});

test('settings rows: the session\'s own, world seed as the server wrote it', () => {
  const rows = Object.fromEntries(settingsRows({ layout_name: 'unimodal', timbre: 'banjo', seed: 7, run: 2, world_seed: '13309476754707697221', realtime: false }));
  assert.deepEqual(rows, { layout: 'unimodal', timbre: 'banjo', seed: '7', run: '2', 'world seed': '13309476754707697221', time: 'simulated (fast)' });
});
