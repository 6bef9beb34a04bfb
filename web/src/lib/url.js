// The session link in the URL hash: "#session=ID&token=TOKEN"; and problem+json error text.

/** {session, token} from "#session=ID&token=T" (missing fields are null). */
export function parseHash(hash) {
  const params = new URLSearchParams(String(hash ?? '').replace(/^#/, ''));
  return { session: params.get('session'), token: params.get('token') };
}

/** "#session=ID&token=T". */
export function formatHash({ session, token }) {
  const params = new URLSearchParams();
  if (session) params.set('session', session);
  if (token) params.set('token', token);
  return `#${params.toString()}`;
}

/** The observer link to share: this page's URL with the observer token in the hash. */
export function observerLink(pageUrl, session, observerToken) {
  const base = String(pageUrl).split('#')[0];
  return `${base}${formatHash({ session, token: observerToken })}`;
}

/** One line for the user from an HTTP status and a (possibly problem+json) body. */
export function problemText(status, body) {
  if (body && typeof body === 'object' && (body.title || body.detail)) {
    const title = body.title ?? `HTTP ${status}`;
    return body.detail ? `${title}: ${body.detail}` : title;
  }
  if (typeof body === 'string' && body.trim()) return `HTTP ${status}: ${body.trim().slice(0, 200)}`;
  return `HTTP ${status}`;
}

/** The WebSocket URL of a session's stream from the page's location (no token: it goes in the first message). */
export function streamUrl(location, session) {
  const scheme = location.protocol === 'https:' ? 'wss:' : 'ws:';
  return `${scheme}//${location.host}/api/v1/sessions/${encodeURIComponent(session)}/stream`;
}

/** Any "#a=1&b=2" hash as an object of its last values (and `all(key)` for repeated keys). */
export function hashParams(hash) {
  const params = new URLSearchParams(String(hash ?? '').replace(/^#/, ''));
  return { get: (k) => params.get(k), all: (k) => params.getAll(k) };
}

/** The replay page's link for a session at a position: "replay.html#session=ID&token=T&at=K". */
export function replayLink(pageUrl, session, token, at) {
  const base = String(pageUrl).split('#')[0].replace(/[^/]*$/, '');
  const params = new URLSearchParams({ session, token });
  if (at !== undefined && at !== null) params.set('at', String(at));
  return `${base}replay.html#${params.toString()}`;
}

/**
 * The compare page's hash: sessions as "s=ID:TOKEN" and experiments as "e=ID", repeated:
 * "#s=a1:tok&s=b2:tok2&e=e9". parseCompareHash is its inverse.
 */
export function formatCompareHash({ sessions = [], experiments = [] }) {
  const params = new URLSearchParams();
  for (const s of sessions) params.append('s', `${s.id}:${s.token}`);
  for (const e of experiments) params.append('e', e);
  return `#${params.toString()}`;
}

export function parseCompareHash(hash) {
  const p = hashParams(hash);
  const sessions = p.all('s').map((v) => {
    const i = v.indexOf(':');
    return i > 0 ? { id: v.slice(0, i), token: v.slice(i + 1) } : null;
  }).filter((s) => s && s.id && s.token);
  return { sessions, experiments: p.all('e').filter(Boolean) };
}
