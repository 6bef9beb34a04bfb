// Replay of a session from its stored records (GET …/samples, …/trials, …/curves): one timeline of
// the instrument samples then the imitation trials, and what the views show at position k. Pure.

/** Timeline entries: [{kind: 'sample'|'trial', rec}] — samples by seq, then trials by seq. */
export function buildTimeline(samples, trials) {
  const bySeq = (a, b) => (a.seq ?? 0) - (b.seq ?? 0);
  return [...samples].sort(bySeq).map((rec) => ({ kind: 'sample', rec })).concat([...trials].sort(bySeq).map((rec) => ({ kind: 'trial', rec })));
}

/** Clamps a position to the timeline. */
export function clampPosition(k, timeline) {
  if (!timeline.length) return 0;
  const n = Math.round(Number(k));
  return Number.isFinite(n) ? Math.min(timeline.length - 1, Math.max(0, n)) : 0;
}

/**
 * What the replay shows at position k: the samples up to k (those are the scatter), the number of
 * samples, the curve's points up to that number, the entry at k, its candidates and chosen point
 * (stored with samples since issue 15; null before), the fingertip (the sample's point or the
 * trial's reached point), the arm's links at that touch as the robot believed it (stored with
 * samples since issue 15; null otherwise) and, for a trial, its target and the trials done so far.
 */
export function frameAt(timeline, k, curves) {
  if (!timeline.length) return null;
  const pos = clampPosition(k, timeline);
  const upto = timeline.slice(0, pos + 1);
  const samples = upto.filter((e) => e.kind === 'sample').map((e) => e.rec);
  const trials = upto.filter((e) => e.kind === 'trial').map((e) => e.rec);
  const entry = timeline[pos];
  const r = entry.rec;
  const n = samples.length;
  const lastSeq = n ? samples[n - 1].seq : 0;
  const points = (curves?.points ?? []).filter((p) => p.sample <= Math.max(n, lastSeq));
  const sample = entry.kind === 'sample';
  const fingertip = sample ? [r.x, r.y] : Array.isArray(r.reached) ? r.reached : null;
  return {
    position: pos,
    entry,
    samples,
    trials,
    points,
    candidates: sample && Array.isArray(r.candidates) ? r.candidates : null,
    chosen: sample && Array.isArray(r.chosen) ? r.chosen : null,
    fingertip,
    links: sample && Array.isArray(r.links) && r.links.length >= 2 ? r.links : null,
    target: !sample && Array.isArray(r.target) ? r.target : null,
  };
}

/** The trials of the repetition a trial belongs to ({from: first seq, count}); a practice trial alone. */
export function repetitionSpan(trial, trials) {
  if (!trial) return null;
  if (!(Number.isInteger(trial.repetition) && trial.repetition >= 0)) return { from: trial.seq, count: 1 };
  const same = trials.filter((t) => t.repetition === trial.repetition && t.use_body_model === trial.use_body_model).map((t) => t.seq).sort((a, b) => a - b);
  // consecutive seqs around the trial
  let lo = trial.seq;
  let hi = trial.seq;
  const set = new Set(same);
  while (set.has(lo - 1)) --lo;
  while (set.has(hi + 1)) ++hi;
  return { from: lo, count: Math.min(64, hi - lo + 1) };
}

/** One line for the entry at the replay's position. */
export function describeEntry(entry, goals) {
  if (!entry) return 'nothing stored yet';
  const r = entry.rec;
  if (entry.kind === 'sample') {
    const heard = r.heard ? `heard ${r.heard}${r.heard_duration_s ? ` ${r.heard_duration_s} s` : ''}` : 'silence';
    return `sample ${r.seq}: touched (${(r.x * 100).toFixed(1)}, ${(r.y * 100).toFixed(1)}) cm — ${heard}${Number.isFinite(r.scored) ? `, ${r.scored} candidates scored` : ''}`;
  }
  const name = (i) => (goals?.[i]?.note ? `${i + 1} (${goals[i].note})` : String(i + 1));
  const err = Number.isFinite(r.error_mm) ? `, ${r.error_mm.toFixed(1)} mm from the target` : '';
  return `trial ${r.seq}: goal ${name(r.from)} → ${name(r.to)}, ${r.success ? 'success' : 'failure'}${r.use_body_model ? ' with' : ' without'} the body model${err}`;
}
