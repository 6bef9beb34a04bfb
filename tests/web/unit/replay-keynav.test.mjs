import test from 'node:test';
import assert from 'node:assert/strict';
import { buildTimeline, frameAt, clampPosition, repetitionSpan, describeEntry } from '../../../web/src/lib/replay.js';
import { nextKeyIndex } from '../../../web/src/lib/keynav.js';
import { formatCompareHash, parseCompareHash, replayLink, hashParams } from '../../../web/src/lib/url.js';

const samples = [
  { seq: 2, x: 0.1, y: 0.02, heard: 'C', candidates: [[0.1, 0.02], [0.2, 0.05]], chosen: [0.1, 0.02],
    links: [[0.14, -0.1], [0.1, -0.02], [0.1, 0.0], [0.1, 0.02]] },
  { seq: 1, x: 0.05, y: 0.01, heard: null },
];
const trials = [
  { seq: 1, from: 0, to: 1, success: true, repetition: 0, use_body_model: true, reached: [0.2, 0.03], target: [0.21, 0.03], error_mm: 4 },
  { seq: 2, from: 1, to: 2, success: false, repetition: 0, use_body_model: true, reached: [0.1, 0.03], target: [0.12, 0.03] },
  { seq: 3, from: 0, to: 1, success: false, repetition: -1, use_body_model: true },
  { seq: 4, from: 0, to: 1, success: true, repetition: 1, use_body_model: true },
];
const curves = { points: [{ sample: 1, real: 0.1, estimated: 0.2 }, { sample: 2, real: 0.3, estimated: 0.3 }] };

test('timeline: samples by seq, then trials', () => {
  const t = buildTimeline(samples, trials);
  assert.deepEqual(t.map((e) => `${e.kind}${e.rec.seq}`), ['sample1', 'sample2', 'trial1', 'trial2', 'trial3', 'trial4']);
  assert.equal(clampPosition(99, t), 5);
  assert.equal(clampPosition(-3, t), 0);
  assert.equal(clampPosition('x', t), 0);
});

test('frameAt: samples, curves and candidates up to k', () => {
  const t = buildTimeline(samples, trials);
  const f0 = frameAt(t, 0, curves);
  assert.equal(f0.samples.length, 1);
  assert.deepEqual(f0.points.map((p) => p.sample), [1]);
  assert.equal(f0.candidates, null);
  assert.equal(f0.links, null);
  assert.deepEqual(f0.fingertip, [0.05, 0.01]);
  const f1 = frameAt(t, 1, curves);
  assert.equal(f1.candidates.length, 2);
  assert.deepEqual(f1.chosen, [0.1, 0.02]);
  assert.equal(f1.links.length, 4);
  assert.deepEqual(f1.links.at(-1), [f1.fingertip[0], f1.fingertip[1]]);
  assert.equal(f1.points.length, 2);
  const f2 = frameAt(t, 2, curves);
  assert.equal(f2.entry.kind, 'trial');
  assert.deepEqual(f2.fingertip, [0.2, 0.03]);
  assert.deepEqual(f2.target, [0.21, 0.03]);
  assert.equal(f2.trials.length, 1);
  assert.equal(frameAt([], 0, curves), null);
});

test('repetitionSpan: consecutive trials of one repetition; practice alone', () => {
  assert.deepEqual(repetitionSpan(trials[1], trials), { from: 1, count: 2 });
  assert.deepEqual(repetitionSpan(trials[2], trials), { from: 3, count: 1 });
  assert.deepEqual(repetitionSpan(trials[3], trials), { from: 4, count: 1 });
  assert.equal(repetitionSpan(null, trials), null);
});

test('describeEntry', () => {
  const t = buildTimeline(samples, trials);
  assert.match(describeEntry(t[0]), /^sample 1: .* silence$/);
  assert.match(describeEntry(t[2], [{ note: 'C' }, { note: 'F' }]), /goal 1 \(C\) → 2 \(F\), success with the body model, 4.0 mm/);
});

const grid = { keys: [] };
for (let r = 0; r < 3; ++r) for (let c = 0; c < 7; ++c) grid.keys.push({ x0_m: 0.04 * c, x1_m: 0.04 * (c + 1), y0_m: 0.04 * r, y1_m: 0.04 * (r + 1) });

test('nextKeyIndex: arrows along rows and across them', () => {
  assert.equal(nextKeyIndex(grid, 0, 'ArrowRight'), 1);
  assert.equal(nextKeyIndex(grid, 0, 'ArrowLeft'), 0);
  assert.equal(nextKeyIndex(grid, 6, 'ArrowRight'), 6);
  assert.equal(nextKeyIndex(grid, 0, 'ArrowUp'), 7);
  assert.equal(nextKeyIndex(grid, 7, 'ArrowDown'), 0);
  assert.equal(nextKeyIndex(grid, 15, 'ArrowUp'), 15);
  assert.equal(nextKeyIndex(grid, 10, 'Home'), 7);
  assert.equal(nextKeyIndex(grid, 10, 'End'), 13);
  assert.equal(nextKeyIndex(grid, 3, 'x'), 3);
  assert.equal(nextKeyIndex(grid, -1, 'ArrowRight'), 0);
});

test('compare hash round trip and replay link', () => {
  const h = formatCompareHash({ sessions: [{ id: 'a1', token: 'x-y_z' }, { id: 'b2', token: 't:2' }], experiments: ['e9'] });
  assert.deepEqual(parseCompareHash(h), { sessions: [{ id: 'a1', token: 'x-y_z' }, { id: 'b2', token: 't:2' }], experiments: ['e9'] });
  assert.deepEqual(parseCompareHash('#s=bad&e='), { sessions: [], experiments: [] });
  assert.equal(replayLink('http://h:1/index.html#session=a', 'a', 't', 3), 'http://h:1/replay.html#session=a&token=t&at=3');
  assert.equal(hashParams('#a=1&a=2').all('a').length, 2);
});
