import test from 'node:test';
import assert from 'node:assert/strict';
import { checkInteger, checkNumber, checkDemonstration, checkGoals, playableOf, inputNumber, shortest, exploreRanges } from '../../../web/src/lib/limits.js';

const unimodal = { name: 'unimodal', keys: ['A', 'B', 'C', 'D', 'E', 'F', 'G'].flatMap((note) => [0.5, 1, 2].map((d) => ({ note, duration_s: d }))) };
const playable = playableOf(unimodal);
const demo = { max_notes: 32, max_seconds: 30 };

test('integer fields: the server words (json_fields.cc)', () => {
  assert.equal(checkInteger('samples', 100000, 1, 5000), 'samples: must be an integer in [1, 5000], got 100000');
  assert.equal(checkInteger('samples', 200, 1, 5000), null);
  assert.equal(checkInteger('samples', 1.5, 1, 5000), 'samples: must be an integer in [1, 5000], got 1.5');
  assert.equal(checkInteger('runs', null, 1, 1000), 'runs: must be an integer in [1, 1000], got null');
  assert.equal(checkInteger('seed', 0, 0, 10), null);
});

test('number fields: closed and open ranges', () => {
  assert.equal(checkNumber('budget_ms', 0, 1, 10000), 'budget_ms: must be a number in [1, 10000], got 0');
  assert.equal(checkNumber('budget_ms', 0, 0, 10000, true), 'budget_ms: must be a number in (0, 10000], got 0');
  assert.equal(checkNumber('budget_ms', 60000, 0, 10000, true), 'budget_ms: must be a number in (0, 10000], got 60000');
  assert.equal(checkNumber('budget_ms', 0.5, 0, 10000, true), null);
});

test('inputNumber: empty and junk are null', () => {
  assert.equal(inputNumber(''), null);
  assert.equal(inputNumber(' 12 '), 12);
  assert.equal(inputNumber('abc'), null);
});

test('shortest: as std::to_chars', () => {
  assert.equal(shortest(31.5), '31.5');
  assert.equal(shortest(0.7), '0.7');
  assert.equal(shortest(30), '30');
  assert.equal(shortest(0.1 + 0.2), '0.30000000000000004');
});

test('demonstration: parse errors first, then count, keys, duration', () => {
  assert.match(checkDemonstration('C:0.5 H:1', { layoutName: 'unimodal', playable, demo }).error, /unknown note 'H'/);
  const many = Array.from({ length: 33 }, () => 'C:0.5').join(' ');
  assert.equal(checkDemonstration(many, { layoutName: 'unimodal', playable, demo }).error, 'at most 32 notes');
  const five00 = Array.from({ length: 500 }, () => 'C:0.5').join(' ');
  assert.equal(checkDemonstration(five00, { layoutName: 'unimodal', playable, demo }).error, 'at most 32 notes');
  assert.equal(checkDemonstration('C:0.5 C:0.7', { layoutName: 'unimodal', playable, demo }).error, "no key of layout 'unimodal' plays C:0.7");
  assert.equal(checkDemonstration('C#:1', { layoutName: 'unimodal', playable, demo }).error, "no key of layout 'unimodal' plays C#:1");
  const long = [...Array.from({ length: 15 }, () => 'C:2'), 'C:1', 'C:0.5'].join(' ');
  assert.equal(checkDemonstration(long, { layoutName: 'unimodal', playable, demo }).error, 'the demonstration lasts 31.5 s; at most 30 s');
  const ok = checkDemonstration('C:0.5 F:0.5 D:0.5 E:1', { layoutName: 'unimodal', playable, demo });
  assert.equal(ok.error, null);
  assert.equal(ok.notes.length, 4);
  assert.equal(ok.total, 2.5);
});

test('demonstration without limits: only the syntax (and keys when known)', () => {
  assert.equal(checkDemonstration(Array.from({ length: 40 }, () => 'C:0.5').join(' '), {}).error, null);
  assert.equal(checkDemonstration('C:0.7', { layoutName: 'x', playable: [] }).error, null);
});

test('experiment goals: prefixed by the field, against the chosen layout', () => {
  assert.equal(checkGoals('C:0.7', { layoutName: 'unimodal', playable }).error, "goals: no key of layout 'unimodal' plays C:0.7");
  assert.equal(checkGoals('C:0.5 X:1', { layoutName: 'unimodal', playable }).error, "goals: sequence token 'X:1': unknown note 'X' (A..G with optional # or b)");
  assert.equal(checkGoals('C:0.5 F:0.5', { layoutName: 'unimodal', playable }).error, null);
  assert.equal(checkGoals('C:0.5 '.repeat(1000), { maxChars: 4096 }).error, 'goals: longer than 4096 characters');
});

test('playableOf: from a layout or a limits list', () => {
  assert.deepEqual(playableOf([{ note: 'C', duration_s: 0.5 }]), [{ note: 'C', duration: 0.5 }]);
  assert.equal(playableOf(unimodal).length, 21);
  assert.deepEqual(playableOf(null), []);
});

test('exploreRanges: from limits, open above without them', () => {
  assert.deepEqual(exploreRanges({ sessions: { explore: { max_samples: 5000, max_candidates: 100000, max_budget_ms: 10000 } } }), { samples: 5000, candidates: 100000, budget_ms: 10000 });
  assert.equal(exploreRanges(null).samples, Infinity);
});
