import { test } from 'node:test';
import assert from 'node:assert/strict';
import { makeTransform, keyAt, keyLabel, keysForSound, layoutBounds, armPolyline } from '../../../web/src/lib/layout.js';

// The unimodal layout as the server sends it (sim::Unimodal: 7 × 3 keys of 4 cm).
const notes = ['A', 'B', 'C', 'D', 'E', 'F', 'G'];
const durations = [0.5, 1, 2];
const unimodal = {
  name: 'unimodal', width_m: 0.28, height_m: 0.12,
  keys: durations.flatMap((d, r) => notes.map((note, c) => ({
    note, duration_s: d, x0_m: 0.04 * c, y0_m: 0.04 * r, x1_m: 0.04 * (c + 1), y1_m: 0.04 * (r + 1), column: c, row: r,
  }))),
};

test('labels read "C 0.5"', () => {
  assert.equal(keyLabel(unimodal.keys[2]), 'C 0.5');
  assert.equal(keyLabel(unimodal.keys[20]), 'G 2');
});

test('keyAt uses half-open rectangles', () => {
  assert.equal(unimodal.keys[keyAt(unimodal, [0.0, 0.0])].note, 'A');
  assert.equal(unimodal.keys[keyAt(unimodal, [0.04, 0.0])].note, 'B');
  assert.equal(unimodal.keys[keyAt(unimodal, [0.05, 0.05])].duration_s, 1);
  assert.equal(keyAt(unimodal, [0.3, 0.05]), -1);
});

test('keysForSound finds the key of a note and duration', () => {
  assert.deepEqual(keysForSound(unimodal, 'C', 0.5), [2]);
  assert.deepEqual(keysForSound(unimodal, 'C', 1), [9]);
  assert.deepEqual(keysForSound(unimodal, 'C'), [2, 9, 16]);
  assert.deepEqual(keysForSound(unimodal, 'H', 1), []);
});

test('the transform keeps the aspect ratio and flips y', () => {
  const t = makeTransform({ xmin: 0, xmax: 0.28, ymin: 0, ymax: 0.12 }, 1000, 1000, 10);
  assert.ok(Math.abs(t.scale - 980 / 0.28) < 1e-9);
  const [x0, y0] = t.toScreen([0, 0]);
  const [x1, y1] = t.toScreen([0.28, 0.12]);
  assert.ok(Math.abs(x0 - 10) < 1e-9);
  assert.ok(Math.abs(x1 - 990) < 1e-9);
  assert.ok(y0 > y1, 'K y up is screen y down');
  assert.ok(Math.abs((y0 - y1) / (x1 - x0) - 0.12 / 0.28) < 1e-9, 'drawn to scale');
  const back = t.toK(t.toScreen([0.1, 0.07]));
  assert.ok(Math.abs(back[0] - 0.1) < 1e-12 && Math.abs(back[1] - 0.07) < 1e-12);
  const r = t.rect(0, 0, 0.04, 0.04);
  assert.ok(Math.abs(r.w - r.h) < 1e-9);
  assert.ok(Math.abs(r.y + r.h - y0) < 1e-9);
});

test('bad boxes are refused', () => {
  assert.throws(() => makeTransform({ xmin: 0, xmax: 0, ymin: 0, ymax: 1 }, 100, 100), RangeError);
});

test('bounds include extra points such as the arm base', () => {
  const b = layoutBounds(unimodal, [[0.14, -0.15]], 0);
  assert.deepEqual(b, { xmin: 0, xmax: 0.28, ymin: -0.15, ymax: 0.12 });
});

test('arm polyline prefers links from the stream', () => {
  const links = [[0.1, -0.1], [0.12, 0], [0.13, 0.05]];
  assert.deepEqual(armPolyline(unimodal, { links, fingertip: [0.13, 0.05] }), links);
  assert.deepEqual(armPolyline(unimodal, { fingertip: [0.1, 0.05] }), [[0.14, -0.15], [0.1, 0.05]]);
  assert.equal(armPolyline(unimodal, null), null);
});
