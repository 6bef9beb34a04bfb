import { test } from 'node:test';
import assert from 'node:assert/strict';
import { createThrottles } from '../../../web/src/lib/throttle.js';

// A fake clock: schedule() queues, advance() runs what is due in time order.
function fakeClock() {
  let t = 0;
  const queue = [];
  return {
    now: () => t,
    schedule: (fn, ms) => { queue.push({ at: t + ms, fn }); return queue.length; },
    advance(ms) {
      const end = t + ms;
      for (;;) {
        queue.sort((a, b) => a.at - b.at);
        if (!queue.length || queue[0].at > end) break;
        const next = queue.shift();
        t = next.at;
        next.fn();
      }
      t = end;
    },
  };
}

test('runs at once the first time, then at most once per interval, dropping calls while pending', () => {
  const c = fakeClock();
  const throttle = createThrottles(undefined, c.now, c.schedule);
  const runs = [];
  const f = () => runs.push(c.now());
  throttle('a', 100, f);
  c.advance(0);
  assert.deepEqual(runs, [0]);
  throttle('a', 100, f);
  throttle('a', 100, f);  // dropped: one is pending
  c.advance(50);
  assert.deepEqual(runs, [0]);
  c.advance(60);
  assert.deepEqual(runs, [0, 100]);
  c.advance(500);
  throttle('a', 100, f);  // long after the last run: at once
  c.advance(0);
  assert.deepEqual(runs, [0, 100, 610]);
});

test('names are independent and every run goes through the wrapper', () => {
  const c = fakeClock();
  const wrapped = [];
  const throttle = createThrottles((fn) => { wrapped.push(fn.name); fn(); }, c.now, c.schedule);
  let a = 0, b = 0;
  function incA() { a += 1; }
  function incB() { b += 1; }
  throttle('a', 1000, incA);
  throttle('b', 1000, incB);
  c.advance(0);
  assert.equal(a, 1);
  assert.equal(b, 1);
  assert.deepEqual(wrapped, ['incA', 'incB']);
});
