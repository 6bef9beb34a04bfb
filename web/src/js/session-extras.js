// Parts of the teaching page around a session: its own settings as the server states them, the
// job it was running when the server stopped ("interrupted at 22/300 — resume"), and per-sample
// CSV downloads (samples, trials, curves) built here from the REST records.
import { fetchAll, api } from './api.js';
import { toCsv } from '../lib/csv.js';

const kJobKey = 'notereach.jobs';
const kStoreKey = 'notereach.sessions'; // id → {token, observer_token?, at}: the sessions this browser opened

export function remember(id, tokens) {
  const all = JSON.parse(localStorage.getItem(kStoreKey) ?? '{}');
  all[id] = { ...(all[id] ?? {}), ...tokens, at: Date.now() };
  localStorage.setItem(kStoreKey, JSON.stringify(all));
  localStorage.setItem(`${kStoreKey}.last`, id);
}
export function recall(id) {
  return JSON.parse(localStorage.getItem(kStoreKey) ?? '{}')[id] ?? null;
}
export function lastSession() {
  return localStorage.getItem(`${kStoreKey}.last`);
}
/** Forgets a session this server does not have (and its remembered job). */
export function forgetSession(id) {
  const all = JSON.parse(localStorage.getItem(kStoreKey) ?? '{}');
  delete all[id];
  localStorage.setItem(kStoreKey, JSON.stringify(all));
  if (lastSession() === id) localStorage.removeItem(`${kStoreKey}.last`);
  forgetJob(id);
}

/** "unimodal · guitar · seed 7 · run 0 · world seed 123 · simulated time" as [label, value] pairs. */
export function settingsRows(s) {
  if (!s) return [];
  const rows = [
    ['layout', s.layout_name ?? s.layout?.name ?? '–'],
    ['timbre', s.timbre ?? '–'],
    ['seed', s.seed ?? '–'],
    ['run', s.run ?? '–'],
    ['world seed', s.world_seed ?? '–'],
    ['time', s.realtime === undefined ? '–' : s.realtime ? 'real time' : 'simulated (fast)'],
  ];
  return rows.map(([k, v]) => [k, String(v)]);
}

// The last job this page started or followed, per session (what it asked and how far it got, in
// the server's numbers), kept so that a job cut short by a restart can be resumed.
function allJobs() {
  try {
    return JSON.parse(localStorage.getItem(kJobKey) ?? '{}');
  } catch {
    return {};
  }
}
export function rememberJob(id, patch) {
  const all = allJobs();
  all[id] = { ...(all[id] ?? {}), ...patch };
  localStorage.setItem(kJobKey, JSON.stringify(all));
}
export function recallJob(id) {
  return allJobs()[id] ?? null;
}
export function forgetJob(id) {
  const all = allJobs();
  delete all[id];
  localStorage.setItem(kJobKey, JSON.stringify(all));
}

/**
 * What an interrupted session shows and re-posts: {text, path, body} or null. The server's
 * `interrupted_job` {kind, done, total, resume: {path, request}} when it gives one; else (an older
 * server) `last_job` and the last `progress` this page saw, with the request it posted.
 */
export function interruptedJob(session, remembered) {
  if (!session?.interrupted || session.job) return null;
  const ij = session.interrupted_job;
  if (ij && ij.kind) {
    const counted = Number.isInteger(ij.done) && Number.isInteger(ij.total) && ij.total > 0;
    const text = `${ij.kind} interrupted${counted ? ` at ${ij.done}/${ij.total}` : ''}`;
    return ij.resume?.path ? { text, path: ij.resume.path, body: ij.resume.request ?? {} } : { text: `${text} (the server restarted)`, path: null, body: null };
  }
  const kind = session.last_job?.kind ?? remembered?.kind;
  const done = session.last_job?.done ?? remembered?.done;
  const total = session.last_job?.total ?? remembered?.total;
  const known = Number.isInteger(done) && Number.isInteger(total) && total > 0;
  const at = known ? ` at ${done}/${total}` : '';
  const path = { explore: 'explore', body: 'body', imitate: 'imitate' }[kind];
  if (!path || !remembered?.body || remembered.kind !== kind) return { text: `${kind ?? 'the last job'} interrupted${at} (the server restarted)`, path: null, body: null };
  const left = known ? total - done : null;
  const body = { ...remembered.body };
  if (left !== null && left > 0) {
    if (kind === 'explore') body.samples = left;
    if (kind === 'body') body.reaches = left;
    if (kind === 'imitate' && body.repetitions) body.repetitions = Math.max(1, Math.ceil((body.repetitions * left) / total));
  }
  return { text: `${kind} interrupted${at}`, path, body };
}

/** The resume button's words: "Resume (295 more)" or "Resume" (a demonstration is heard again). */
export function resumeLabel(j) {
  const more = j.body?.samples ?? j.body?.reaches ?? j.body?.repetitions;
  return Number.isInteger(more) ? `Resume (${more} more)` : 'Resume';
}

function download(name, text) {
  const url = URL.createObjectURL(new Blob([text], { type: 'text/csv' }));
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

const kSampleColumns = ['seq', 't_s', 'x', 'y', 'heard', 'heard_duration_s', 'key', 'scored', 'real_mean', 'estimated_mean', 'real', 'estimated', 'chosen'];
const kTrialColumns = ['seq', 'repetition', 'from', 'to', 'success', 'use_body_model', 'estimated', 'error_mm', 'target', 'reached', 'movement_time_s', 'time_available_s'];

// The preferred columns that the records have, then any others (a newer server's fields), except the
// candidates list (up to 64 points: the replay shows them).
function columnsOf(rows, preferred) {
  const seen = new Set(rows.flatMap((r) => Object.keys(r)));
  return [...preferred.filter((c) => seen.has(c)), ...[...seen].filter((c) => !preferred.includes(c) && c !== 'candidates' && c !== 'kind')];
}

/** Downloads `${id}-samples.csv`, `-trials.csv` or `-curves.csv` from the session's records. */
export async function exportCsv(kind, id, token) {
  const base = `/api/v1/sessions/${encodeURIComponent(id)}`;
  let text;
  if (kind === 'samples' || kind === 'trials') {
    const rows = await fetchAll(`${base}/${kind}`, kind, token, { maxPages: 50 });
    text = toCsv(columnsOf(rows, kind === 'samples' ? kSampleColumns : kTrialColumns), rows);
  }
  else {
    const c = await api('GET', `${base}/curves`, { token });
    text = toCsv(['sample', 'real', 'estimated'], c.points ?? []);
  }
  download(`${id}-${kind}.csv`, text);
  return text;
}
