import { test } from 'node:test';
import assert from 'node:assert/strict';
import { backoffDelay, createBackoff } from '../../../web/src/lib/backoff.js';

const mid = () => 0.5;

test('grows exponentially up to the cap', () => {
  const o = { baseMs: 100, factor: 2, maxMs: 1000, jitter: 0 };
  assert.deepEqual([0, 1, 2, 3, 4, 5].map((a) => backoffDelay(a, o, mid)), [100, 200, 400, 800, 1000, 1000]);
});

test('jitter stays within ±jitter of the raw delay', () => {
  const o = { baseMs: 1000, factor: 2, maxMs: 8000, jitter: 0.25 };
  assert.equal(backoffDelay(0, o, () => 0), 750);
  assert.equal(backoffDelay(0, o, () => 0.999999), 1250);
});

test('reset starts again from the base delay', () => {
  const b = createBackoff({ baseMs: 10, factor: 3, maxMs: 1e6, jitter: 0 }, mid);
  assert.deepEqual([b.next(), b.next(), b.next()], [10, 30, 90]);
  assert.equal(b.attempts, 3);
  b.reset();
  assert.equal(b.next(), 10);
});
