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

/** The WebSocket URL of a session's stream from the page's location. */
export function streamUrl(location, session, token) {
  const scheme = location.protocol === 'https:' ? 'wss:' : 'ws:';
  return `${scheme}//${location.host}/api/v1/sessions/${encodeURIComponent(session)}/stream?token=${encodeURIComponent(token)}`;
}
