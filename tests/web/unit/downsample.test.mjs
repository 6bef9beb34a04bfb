import { test } from 'node:test';
import assert from 'node:assert/strict';
import { lttbIndices, downsampleColumns, thinPoints, kMaxChartPoints } from '../../../web/src/lib/downsample.js';

test('short series are kept whole', () => {
  assert.deepEqual(lttbIndices([0, 1, 2], [1, 2, 3], 10), [0, 1, 2]);
});

test('long series keep at most max points, first and last, ascending', () => {
  const n = 100000;
  const x = Array.from({ length: n }, (_, i) => i);
  const y = x.map((i) => Math.sin(i / 500));
  const idx = lttbIndices(x, y, kMaxChartPoints);
  assert.equal(idx.length, kMaxChartPoints);
  assert.equal(idx[0], 0);
  assert.equal(idx.at(-1), n - 1);
  for (let i = 1; i < idx.length; ++i) assert.ok(idx[i] > idx[i - 1]);
});

test('a spike survives downsampling', () => {
  const n = 10000;
  const x = Array.from({ length: n }, (_, i) => i);
  const y = x.map((i) => (i === 5003 ? 100 : 0));
  const idx = lttbIndices(x, y, 100);
  assert.ok(idx.includes(5003));
});

test('columns stay aligned', () => {
  const n = 5000;
  const x = Array.from({ length: n }, (_, i) => i);
  const a = x.map((i) => i * 2);
  const b = x.map((i) => -i);
  const [dx, da, db] = downsampleColumns([x, a, b], 500);
  assert.equal(dx.length, 500);
  dx.forEach((xi, i) => {
    assert.equal(da[i], xi * 2);
    assert.equal(db[i], -xi);
  });
});

test('nulls in a series do not break it', () => {
  const n = 3000;
  const x = Array.from({ length: n }, (_, i) => i);
  const y = x.map((i) => (i % 7 ? i : null));
  assert.equal(downsampleColumns([x, y], 300)[0].length, 300);
});

test('thinPoints keeps the newest point and the cap', () => {
  const pts = Array.from({ length: 10000 }, (_, i) => [i, i]);
  const t = thinPoints(pts, 2000);
  assert.equal(t.length, 2000);
  assert.deepEqual(t.at(-1), [9999, 9999]);
});
