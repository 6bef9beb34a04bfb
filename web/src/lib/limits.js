// The server's limits (GET /api/v1/limits) and the checks the pages make with them before sending,
// worded exactly as the server words its 400s (server/src/codec/json_fields.cc,
// server/src/app/teaching_session.cc, sim::CheckPlayable), so a refused request reads the same
// whether the page or the server refused it. Pure: no DOM, no fetch.

import { parseSequence } from './sequence.js';

/** Shortest round-trip text of a number, as C++ std::to_chars (and JS String) write it. */
export function shortest(x) {
  return String(x);
}

/** The server's Shown(v): the JSON text of the value sent (null for what JSON cannot hold). */
export function shown(v) {
  const s = JSON.stringify(v === undefined || (typeof v === 'number' && !Number.isFinite(v)) ? null : v);
  return s.length > 40 ? `${s.slice(0, 40)}...` : s;
}

/** "samples: must be an integer in [1, 5000], got 100000", or null when `v` is such an integer. */
export function checkInteger(field, v, lo, hi) {
  const ok = typeof v === 'number' && Number.isFinite(v) && Number.isInteger(v) && v >= lo && v <= hi;
  return ok ? null : `${field}: must be an integer in [${lo}, ${hi}], got ${shown(v)}`;
}

/** "budget_ms: must be a number in [1, 10000], got 0" (loOpen: "(0, 10000]"), or null. */
export function checkNumber(field, v, lo, hi, loOpen = false) {
  const ok = typeof v === 'number' && Number.isFinite(v) && v <= hi && v >= lo && !(loOpen && v === lo);
  return ok ? null : `${field}: must be a number in ${loOpen ? '(' : '['}${shortest(lo)}, ${shortest(hi)}], got ${shown(v)}`;
}

/** The value an <input type=number> sends: its number, or null when empty or not a number. */
export function inputNumber(text) {
  const t = String(text ?? '').trim();
  if (t === '') return null;
  const n = Number(t);
  return Number.isFinite(n) ? n : null;
}

/** [{note, duration}] of the keys of a layout (or a limits' `playable` list). */
export function playableOf(layoutOrList) {
  if (!layoutOrList) return [];
  if (Array.isArray(layoutOrList)) return layoutOrList.map((p) => ({ note: p.note, duration: p.duration_s ?? p.duration }));
  return (layoutOrList.keys ?? []).map((k) => ({ note: k.note, duration: k.duration_s }));
}

/** The first note no key plays, as "no key of layout 'unimodal' plays C:0.7", or null. */
export function checkPlayable(notes, layoutName, playable) {
  for (const n of notes) {
    if (!playable.some((p) => p.note === n.note && p.duration === n.duration)) {
      return `no key of layout '${String(layoutName).slice(0, 64)}' plays ${n.note}:${shortest(n.duration)}`;
    }
  }
  return null;
}

/**
 * A demonstration's text checked as the server checks it, in its order: the sequence's syntax
 * (sim::ParseSequence), the number of notes, each note against the session's keys, the total
 * duration. → {notes, error}: notes when it would be accepted, else error (the server's words).
 * `demo` is limits.sessions.demonstration ({max_notes, max_seconds}) or null (not published).
 */
export function checkDemonstration(text, { layoutName, playable, demo } = {}) {
  let notes;
  try {
    notes = parseSequence(text);
  } catch (e) {
    return { notes: null, error: e.message };
  }
  if (demo && notes.length > demo.max_notes) return { notes: null, error: `at most ${demo.max_notes} notes` };
  if (playable && playable.length) {
    const bad = checkPlayable(notes, layoutName, playable);
    if (bad) return { notes: null, error: bad };
  }
  let total = 0;
  for (const n of notes) total += n.duration;
  if (demo && total > demo.max_seconds) {
    return { notes: null, error: `the demonstration lasts ${shortest(total)} s; at most ${shortest(demo.max_seconds)} s` };
  }
  return { notes, error: null, total };
}

/** Experiment goals: syntax, length and keys of the chosen layout; the server's words after "goals: ". */
export function checkGoals(text, { layoutName, playable, maxChars } = {}) {
  if (maxChars && new TextEncoder().encode(text).length > maxChars) return { notes: null, error: `goals: longer than ${maxChars} characters` };
  let notes;
  try {
    notes = parseSequence(text);
  } catch (e) {
    return { notes: null, error: `goals: ${e.message}` };
  }
  if (playable && playable.length) {
    const bad = checkPlayable(notes, layoutName, playable);
    if (bad) return { notes: null, error: `goals: ${bad}` };
  }
  return { notes, error: null };
}

/** The explore request's ranges from limits (null limits: only the lower bounds are known). */
export function exploreRanges(limits) {
  const x = limits?.sessions?.explore ?? {};
  return { samples: x.max_samples ?? Infinity, candidates: x.max_candidates ?? Infinity, budget_ms: x.max_budget_ms ?? Infinity };
}
