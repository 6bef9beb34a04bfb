// Reconnect delays: exponential back-off with full jitter bounds, reset after a connection that
// stayed up. Pure: the random source is passed in so tests are deterministic.

export const kDefaultBackoff = Object.freeze({ baseMs: 250, factor: 2, maxMs: 8000, jitter: 0.25 });

/** Delay before reconnect attempt `attempt` (0 = first retry), in ms. `random` returns [0, 1). */
export function backoffDelay(attempt, options = kDefaultBackoff, random = Math.random) {
  const { baseMs, factor, maxMs, jitter } = { ...kDefaultBackoff, ...options };
  const raw = Math.min(maxMs, baseMs * factor ** Math.max(0, attempt));
  const spread = raw * jitter;
  return Math.max(0, Math.round(raw - spread + 2 * spread * random()));
}

/** A stateful helper: next() gives the next delay, reset() after a successful connection. */
export function createBackoff(options = kDefaultBackoff, random = Math.random) {
  let attempt = 0;
  return {
    next() {
      return backoffDelay(attempt++, options, random);
    },
    reset() {
      attempt = 0;
    },
    get attempts() {
      return attempt;
    },
  };
}
