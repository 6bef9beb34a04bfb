// REST calls to the server that served this page (same origin only). Errors become ApiError with
// the problem+json title and detail, which the page shows to the user.
import { problemText } from '../lib/url.js';

export class ApiError extends Error {
  constructor(status, body) {
    super(problemText(status, body));
    this.name = 'ApiError';
    this.status = status;
    this.body = body;
  }
}

/** fetch + JSON; `token` goes in Authorization: Bearer. Returns the parsed body (null for 204). */
export async function api(method, path, { token, body, raw } = {}) {
  const headers = { accept: 'application/json, application/problem+json' };
  if (token) headers.authorization = `Bearer ${token}`;
  // The server takes changes only as JSON, also without a body (a cross-site form cannot send it).
  if (body !== undefined || method !== 'GET') headers['content-type'] = 'application/json';
  let res;
  try {
    res = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body), cache: 'no-store' });
  } catch (e) {
    throw new ApiError(0, { title: 'Network error', detail: `${method} ${path}: the server did not answer (${e.message})` });
  }
  if (!res.ok) {
    const type = res.headers.get('content-type') ?? '';
    let b = null;
    try {
      b = type.includes('json') ? await res.json() : await res.text();
    } catch {
      b = null;
    }
    throw new ApiError(res.status, b);
  }
  if (raw) return res;
  if (res.status === 204) return null;
  const type = res.headers.get('content-type') ?? '';
  return type.includes('json') ? parseJson(await res.text()) : res.text();
}

// Integers past 2^53 (a session's 64-bit world_seed) would lose digits as numbers: they are kept
// as their exact text (JSON.parse's source text access, where the browser has it).
function exactBigIntegers(key, value, context) {
  if (typeof value === 'number' && !Number.isSafeInteger(value) && Number.isInteger(value) && context?.source) return context.source;
  return value;
}
export function parseJson(text) {
  return JSON.parse(text, exactBigIntegers);
}

/** Every page of a cursor-paginated list route: {key: [...], next_cursor}. At most maxPages pages. */
export async function fetchAll(path, key, token, { limit = 1000, maxPages = 20 } = {}) {
  const out = [];
  let cursor = 0;
  for (let page = 0; page < maxPages && cursor !== null && cursor !== undefined; ++page) {
    const sep = path.includes('?') ? '&' : '?';
    const r = await api('GET', `${path}${sep}cursor=${cursor}&limit=${limit}`, { token });
    out.push(...(r[key] ?? []));
    cursor = r.next_cursor;
  }
  return out;
}
