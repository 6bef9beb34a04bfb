import test from 'node:test';
import assert from 'node:assert/strict';
import { csvField, toCsv, parseCsv, csvNumber } from '../../../web/src/lib/csv.js';
import { sessionSeries, experimentSeries, alignSeries } from '../../../web/src/lib/curves.js';

test('csvField: quoting, nulls, numbers', () => {
  assert.equal(csvField(null), '');
  assert.equal(csvField(undefined), '');
  assert.equal(csvField(NaN), '');
  assert.equal(csvField(0.1), '0.1');
  assert.equal(csvField(true), 'true');
  assert.equal(csvField('a,b'), '"a,b"');
  assert.equal(csvField('say "hi"'), '"say ""hi"""');
  assert.equal(csvField('two\nlines'), '"two\nlines"');
  assert.equal(csvField(' pad'), '" pad"');
  assert.equal(csvField([0.1, 0.2]), '0.1 0.2');
  assert.equal(csvField('plain'), 'plain');
});

test('toCsv: header, getters, trailing newline', () => {
  const text = toCsv(['seq', { name: 'heard', get: (r) => r.heard }, 'x'], [{ seq: 1, heard: null, x: 0.5 }, { seq: 2, heard: 'C', x: 1e-7 }]);
  assert.equal(text, 'seq,heard,x\n1,,0.5\n2,C,1e-7\n');
});

test('parseCsv: round trip of quoted fields and CRLF', () => {
  const text = toCsv(['a', 'b'], [{ a: 'x,"y"', b: 'z\nw' }, { a: null, b: 3 }]).replaceAll('\n1', '\r\n1');
  const { header, rows } = parseCsv(text);
  assert.deepEqual(header, ['a', 'b']);
  assert.deepEqual(rows, [{ a: 'x,"y"', b: 'z\nw' }, { a: '', b: '3' }]);
  assert.deepEqual(parseCsv('h\r\n1\r\n2\r\n').rows, [{ h: '1' }, { h: '2' }]);
  assert.deepEqual(parseCsv('').rows, []);
});

test('csvNumber', () => {
  assert.equal(csvNumber(''), null);
  assert.equal(csvNumber('0.25'), 0.25);
  assert.equal(csvNumber('nan'), null);
});

test('experimentSeries: strategies and progress files of the CLI', () => {
  const strategies = 'strategy,run,sample,real_precision\nrandom,0,1,0.05\nrandom,0,2,0.1\nprior,0,1,0.06\n';
  const s = experimentSeries('e1', strategies);
  assert.deepEqual(s.map((x) => x.label), ['e1 random run 0', 'e1 prior run 0']);
  assert.deepEqual(s[0].real, [0.05, 0.1]);
  assert.deepEqual(s[0].estimated, [null, null]);
  const progress = 'run,sample,real_precision,estimated_precision,real_derivative,estimated_derivative\n0,1,0.0485,0,0,0\n1,1,0.2,0.3,0,0\n';
  const p = experimentSeries('e2', progress);
  assert.deepEqual(p.map((x) => x.label), ['e2 run 0', 'e2 run 1']);
  assert.deepEqual(p[1].estimated, [0.3]);
  assert.deepEqual(experimentSeries('x', 'a,b\n1,2\n'), []);
});

test('alignSeries: union of x, nulls where a series has no point', () => {
  const a = sessionSeries('s', { points: [{ sample: 1, real: 0.1, estimated: 0.2 }, { sample: 3, real: 0.3, estimated: 0.4 }] });
  const b = experimentSeries('e', 'strategy,run,sample,real_precision\nprior,0,2,0.5\n');
  const { data, columns } = alignSeries([a, ...b]);
  assert.deepEqual(data[0], [1, 2, 3]);
  assert.deepEqual(data[1], [0.1, null, 0.3]);
  assert.deepEqual(data[2], [0.2, null, 0.4]);
  assert.deepEqual(data[3], [null, 0.5, null]);
  assert.deepEqual(columns.map((c) => c.label), ['s real', 's estimated', 'e prior run 0 real']);
});
