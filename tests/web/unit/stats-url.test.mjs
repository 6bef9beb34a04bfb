import { test } from 'node:test';
import assert from 'node:assert/strict';
import { histogram, formatEta, percent, median, fractionAbove, progressFraction } from '../../../web/src/lib/stats.js';
import { parseHash, formatHash, observerLink, problemText, streamUrl } from '../../../web/src/lib/url.js';

test('histogram bins and overflow bin', () => {
  const h = histogram([0, 1.9, 2, 5, 100, NaN], 2, 10);
  assert.deepEqual(h.counts, [2, 1, 1, 0, 1]);
  assert.equal(h.edges.length, 6);
});

test('eta text', () => {
  assert.equal(formatEta(null), '–');
  assert.equal(formatEta(5.4), '5 s');
  assert.equal(formatEta(125), '2 min 05 s');
  assert.equal(formatEta(3720), '1 h 02 min');
});

test('small stats', () => {
  assert.equal(percent(0.123), '12 %');
  assert.equal(percent(null), '–');
  assert.equal(percent(-1), '–'); // the server's "unknown"
  assert.equal(percent(0.001), '< 1 %');
  assert.equal(percent(0), '0 %');
  assert.equal(median([3, 1, 2, 10]), 2.5);
  assert.equal(fractionAbove([5, 15, 20, 1], 10), 0.5);
  assert.equal(progressFraction({ done: 3, total: 4 }), 0.75);
  assert.equal(progressFraction({ done: 3, total: 0 }), 0);
});

test('hash round trip and observer link', () => {
  const h = formatHash({ session: 'abc', token: 't/+=' });
  assert.deepEqual(parseHash(h), { session: 'abc', token: 't/+=' });
  assert.deepEqual(parseHash(''), { session: null, token: null });
  assert.equal(observerLink('http://127.0.0.1:8080/#session=x&token=y', 'x', 'obs'), 'http://127.0.0.1:8080/#session=x&token=obs');
});

test('problem+json text', () => {
  assert.equal(problemText(403, { title: 'Forbidden', status: 403, detail: 'observer token' }), 'Forbidden: observer token');
  assert.equal(problemText(500, 'boom'), 'HTTP 500: boom');
  assert.equal(problemText(502, null), 'HTTP 502');
});

test('stream url', () => {
  // the token is never on the URL (issue 15, defect 6): the stream's first message carries it
  assert.equal(streamUrl({ protocol: 'http:', host: '127.0.0.1:9' }, 's 1', 'a&b'), 'ws://127.0.0.1:9/api/v1/sessions/s%201/stream');
  assert.ok(streamUrl({ protocol: 'https:', host: 'h' }, 's', 't').startsWith('wss://'));
});

test('experiment status: no "0 / 0 · ETA –" before the run counts (issue 15, defect 8)', async () => {
  const { experimentStatusText } = await import('../../../web/src/lib/stats.js');
  assert.equal(experimentStatusText({ status: 'running', progress: { done: 0, total: 0 }, eta_s: null }), 'running: starting…');
  assert.equal(experimentStatusText({ status: 'running', progress: { done: 3, total: 12 }, eta_s: 5 }), 'running: 3 / 12 · ETA 5 s');
  assert.equal(experimentStatusText({ status: 'interrupted', progress: { done: 22, total: 300 } }), 'interrupted at 22/300 (the server restarted) — run it again');
  assert.equal(experimentStatusText({ status: 'done', progress: { done: 4, total: 4 } }), 'done: 4 / 4');
});
