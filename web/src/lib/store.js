// The page's state and the reducer that folds server messages (WebSocket frames and REST replies)
// into it. Pure: reduce(state, message) returns a new state and never touches the DOM, so the
// views can redraw from the state alone (once per animation frame) and tests can replay a stream.

import { keysForSound } from './layout.js';

export const kMaxBodyErrors = 5000;
export const kMaxTrials = 5000;
export const kMaxLitNotes = 8;
export const kMaxErrors = 5;

export function initialState() {
  return {
    connection: 'idle', // idle | connecting | open | reconnecting | closed
    reconnected: false, // true after a reconnect until the banner is dismissed
    attempts: 0,
    instance: null,
    serverRestarted: false,
    capabilities: [],
    session: null,
    role: null,
    layout: null,
    demonstration: null,
    arm: null, // {t_s, joints, fingertip, object, links?}
    lastEvent: null,
    lit: [], // [{key, index, until_t_s, note, duration_s}]
    candidates: null, // {scored, positions, chosen, time_left_s}
    metrics: null,
    curves: { points: [], plateau_at: null },
    evaluation: null,
    bodyErrors: [], // error_mm of body samples
    trials: [], // Trial records
    instrumentSamples: 0,
    samplesSinceScatter: 0,
    job: null,
    phase: null,
    errors: [], // [{title, detail}]
    version: 0, // bumps on every change: views redraw when it moved
  };
}

function capPush(list, items, cap) {
  const out = list.concat(items);
  return out.length > cap ? out.slice(out.length - cap) : out;
}

/** True if two layouts are the same data (each GET of the session brings a new object). */
export function sameLayout(a, b) {
  return a === b || (Boolean(a) && Boolean(b) && JSON.stringify(a) === JSON.stringify(b));
}

function withSession(state, session) {
  if (!session) return state;
  return {
    ...state,
    session,
    role: session.role ?? state.role,
    layout: session.layout && !sameLayout(state.layout, session.layout) ? session.layout : state.layout,
    phase: session.phase ?? state.phase,
    job: session.job ?? null,
    instrumentSamples: session.counts?.instrument_samples ?? state.instrumentSamples,
  };
}

/** Folds one message into the state. Unknown types are ignored (forward compatible). */
export function reduce(state, msg) {
  const s = reduceInner(state, msg);
  return s === state ? state : { ...s, version: state.version + 1 };
}

function reduceInner(state, msg) {
  if (!msg || typeof msg.type !== 'string') return state;
  switch (msg.type) {
    case 'connection': {
      const next = { ...state, connection: msg.status, attempts: msg.attempts ?? state.attempts };
      if (msg.status === 'open') {
        next.reconnected = state.connection === 'reconnecting';
        next.attempts = 0;
      }
      if (msg.status === 'reconnecting') next.reconnected = false;
      return next;
    }
    case 'dismiss-reconnected':
      return { ...state, reconnected: false };
    case 'hello': {
      const restarted = state.instance !== null && msg.instance !== state.instance;
      return withSession(
        { ...state, instance: msg.instance ?? null, serverRestarted: restarted || state.serverRestarted, capabilities: msg.capabilities ?? [] },
        msg.session);
    }
    case 'session':
      return withSession(state, msg.session);
    case 'demonstration':
      return { ...state, demonstration: msg.demonstration };
    case 'curves':
      return { ...state, curves: { points: msg.curves.points ?? [], plateau_at: msg.curves.plateau_at ?? null } };
    case 'evaluation':
      return { ...state, evaluation: msg.evaluation };
    case 'body-samples':
      return { ...state, bodyErrors: capPush(msg.reset ? [] : state.bodyErrors, msg.samples.map((b) => b.error_mm), kMaxBodyErrors) };
    case 'trials':
      return { ...state, trials: capPush(msg.reset ? [] : state.trials, msg.trials, kMaxTrials) };
    case 'state':
      return { ...state, arm: { t_s: msg.t_s, joints: msg.joints, fingertip: msg.fingertip, object: msg.object, links: msg.links } };
    case 'event': {
      // `key` (proposed in docs/api.md) names the very key; otherwise every key of that sound.
      const keys = Number.isInteger(msg.key) && msg.key >= 0 ? [msg.key] : msg.note ? keysForSound(state.layout, msg.note, msg.duration_s) : [];
      const until = (msg.t_s ?? 0) + (msg.duration_s ?? 0.5);
      const lit = capPush(
        state.lit.filter((l) => l.until_t_s > (msg.t_s ?? 0)),
        keys.map((key) => ({ key, index: msg.index, until_t_s: until, note: msg.note, duration_s: msg.duration_s })),
        kMaxLitNotes);
      return { ...state, lastEvent: msg, lit };
    }
    case 'sample': {
      if (msg.kind === 'instrument') {
        // one more sample; the exact count comes with `metrics` and with every GET of the session
        return { ...state, instrumentSamples: state.instrumentSamples + 1, samplesSinceScatter: state.samplesSinceScatter + 1 };
      }
      if (msg.kind === 'body') return { ...state, bodyErrors: capPush(state.bodyErrors, [msg.error_mm], kMaxBodyErrors) };
      if (msg.kind === 'trial') return { ...state, trials: capPush(state.trials, [msg], kMaxTrials) };
      return state;
    }
    case 'scatter-refreshed':
      return { ...state, samplesSinceScatter: 0 };
    case 'candidates':
      return { ...state, candidates: { scored: msg.scored, positions: msg.positions ?? [], chosen: msg.chosen ?? null, time_left_s: msg.time_left_s } };
    case 'metrics':
      return { ...state, metrics: msg, instrumentSamples: Number.isInteger(msg.samples) ? msg.samples : state.instrumentSamples };
    case 'progress': {
      const job = msg.finished ? null : { kind: msg.job, done: msg.done, total: msg.total };
      return { ...state, job, phase: msg.phase ?? state.phase, candidates: msg.finished ? null : state.candidates };
    }
    case 'error':
      return { ...state, errors: capPush(state.errors, [{ title: msg.title ?? 'error', detail: msg.detail ?? '' }], kMaxErrors) };
    case 'clear-errors':
      return { ...state, errors: [] };
    default:
      return state;
  }
}

/** True if the page may change the session (instructor token and a connection or REST path). */
export function canControl(state) {
  return state.role === 'instructor';
}

/** Per pair "from→to": {from, to, attempts, successes, rate}, split by use_body_model. */
export function successByPair(trials) {
  const map = new Map();
  for (const t of trials) {
    const k = `${t.from}→${t.to}${t.use_body_model === false ? ' (no body model)' : ''}`;
    const e = map.get(k) ?? { from: t.from, to: t.to, use_body_model: t.use_body_model !== false, attempts: 0, successes: 0 };
    e.attempts += 1;
    if (t.success) e.successes += 1;
    map.set(k, e);
  }
  return [...map.values()].map((e) => ({ ...e, rate: e.attempts ? e.successes / e.attempts : null }));
}
