import { test } from 'node:test';
import assert from 'node:assert/strict';
import { parseSequence, formatSequence, formatNumberG, isValidNote, parseDurationLikeStod, SequenceError, kMaxSequenceLength } from '../../../web/src/lib/sequence.js';

test('parses the paper sequence', () => {
  assert.deepEqual(parseSequence('C:0.5 F:0.5 D:0.5 E:1'), [
    { note: 'C', duration: 0.5 }, { note: 'F', duration: 0.5 }, { note: 'D', duration: 0.5 }, { note: 'E', duration: 1 },
  ]);
});

test('commas, tabs and newlines separate tokens like the server', () => {
  assert.deepEqual(parseSequence(' C#:2,Bb:.5\tA:1e0\nG:+0.25 '), [
    { note: 'C#', duration: 2 }, { note: 'Bb', duration: 0.5 }, { note: 'A', duration: 1 }, { note: 'G', duration: 0.25 },
  ]);
});

test('hex floats are numbers to std::stod', () => {
  assert.deepEqual(parseSequence('C:0x1p-1'), [{ note: 'C', duration: 0.5 }]);
});

test('errors carry the server message', () => {
  const cases = [
    ['', 'empty sequence: give notes like "C:0.5 F:0.5 D:0.5 E:1"'],
    ['C', "sequence token 'C' must be NOTE:DURATION, e.g. C:0.5"],
    ['H:0.5', "sequence token 'H:0.5': unknown note 'H' (A..G with optional # or b)"],
    ['c:0.5', "sequence token 'c:0.5': unknown note 'c' (A..G with optional # or b)"],
    ['C:', "sequence token 'C:': duration '' is not a number"],
    ['C:0.5s', "sequence token 'C:0.5s': duration '0.5s' is not a number"],
    ['C:1e', "sequence token 'C:1e': duration '1e' is not a number"],
    ['C:1e999', "sequence token 'C:1e999': duration '1e999' is not a number"],
    ['C:0', "sequence token 'C:0': duration must lie in (0, 10] s"],
    ['C:-1', "sequence token 'C:-1': duration must lie in (0, 10] s"],
    ['C:10.5', "sequence token 'C:10.5': duration must lie in (0, 10] s"],
    ['C:inf', "sequence token 'C:inf': duration must lie in (0, 10] s"],
    ['C:nan', "sequence token 'C:nan': duration must lie in (0, 10] s"],
    ['C:0.5:1', "sequence token 'C:0.5:1': duration '0.5:1' is not a number"],
    ['C##:1', "sequence token 'C##:1': unknown note 'C##' (A..G with optional # or b)"],
  ];
  for (const [text, message] of cases) {
    assert.throws(() => parseSequence(text), (e) => e instanceof SequenceError && e.message === message, text);
  }
});

test('a long token is shown cut to 24 characters', () => {
  const token = `C:${'9'.repeat(40)}`;
  assert.throws(() => parseSequence(token), { message: `sequence token '${token.slice(0, 24)}': duration must lie in (0, 10] s` });
});

test('the first bad token is the one named', () => {
  assert.throws(() => parseSequence('C:0.5 X:1 Y'), { message: /'X:1'/ });
});

test('at most kMaxSequenceLength notes', () => {
  assert.equal(parseSequence(Array(kMaxSequenceLength).fill('C:0.5').join(' ')).length, kMaxSequenceLength);
  assert.throws(() => parseSequence(Array(kMaxSequenceLength + 1).fill('C:0.5').join(' ')), { message: 'sequence longer than 1000 notes' });
});

test('10 s is allowed, 10.000001 is not', () => {
  assert.equal(parseSequence('C:10')[0].duration, 10);
  assert.throws(() => parseSequence('C:10.000001'));
});

test('note names', () => {
  for (const n of ['A', 'G', 'C#', 'Db']) assert.ok(isValidNote(n), n);
  for (const n of ['', 'H', 'a', 'C#b', 'Cx', 'C ']) assert.ok(!isValidNote(n), n);
});

test('stod-like parsing', () => {
  assert.equal(parseDurationLikeStod('.5'), 0.5);
  assert.equal(parseDurationLikeStod('5.'), 5);
  assert.equal(parseDurationLikeStod('1e-400'), null); // underflow: stod throws out_of_range
  assert.equal(parseDurationLikeStod('0e0'), 0);
  assert.equal(parseDurationLikeStod(' 1'), null);
  assert.equal(parseDurationLikeStod('Infinity'), Infinity);
});

test('formatting matches ostream %g', () => {
  assert.equal(formatNumberG(0.5), '0.5');
  assert.equal(formatNumberG(1), '1');
  assert.equal(formatNumberG(2), '2');
  assert.equal(formatNumberG(0.1234567), '0.123457');
  assert.equal(formatNumberG(1e-5), '1e-05');
  assert.equal(formatNumberG(0.0001), '0.0001');
  assert.equal(formatNumberG(1234567), '1.23457e+06');
  assert.equal(formatNumberG(100000), '100000');
  assert.equal(formatNumberG(9.9999996), '10');
});

test('format is the inverse of parse', () => {
  const text = 'C:0.5 F:0.5 D:0.5 E:1 G#:2 Ab:0.25';
  assert.equal(formatSequence(parseSequence(text)), text);
  assert.equal(formatSequence(parseSequence('C:.50,F:1.0')), 'C:0.5 F:1');
});
