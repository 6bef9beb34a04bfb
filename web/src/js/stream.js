// The session's WebSocket with automatic reconnect (exponential back-off), a keep-alive ping,
// and status callbacks so the page can say "reconnecting… / reconnected".
import { createBackoff } from '../lib/backoff.js';
import { parseJson } from './api.js';

const kPingMs = 20000;

export class Stream {
  /** url(): the URL to open; token(): sent as the first message {"type":"auth"}; onMessage(obj); onStatus(status, attempts). */
  constructor({ url, token, onMessage, onStatus }) {
    this.url = url;
    this.token = token;
    this.onMessage = onMessage;
    this.onStatus = onStatus;
    this.backoff = createBackoff();
    this.ws = null;
    this.closed = false;
    this.everOpened = false;
    this.retryTimer = null;
    this.pingTimer = null;
  }

  connect() {
    this.closed = false;
    this.onStatus(this.everOpened ? 'reconnecting' : 'connecting', this.backoff.attempts);
    let ws;
    try {
      ws = new WebSocket(this.url());
    } catch {
      this.scheduleRetry();
      return;
    }
    this.ws = ws;
    ws.onopen = () => {
      // Authenticate by the first message, so the token never shows in a URL (console, proxy logs).
      ws.send(JSON.stringify({ type: 'auth', token: this.token() }));
      this.backoff.reset();
      this.everOpened = true;
      this.pingTimer = setInterval(() => this.send({ type: 'ping' }), kPingMs);
    };
    ws.onmessage = (ev) => {
      let msg;
      try {
        msg = parseJson(ev.data); // 64-bit integers (world_seed) kept exact
      } catch {
        return;
      }
      if (msg.type === 'hello') this.onStatus('open', 0);
      if (msg.type !== 'pong') this.onMessage(msg);
    };
    ws.onclose = (ev) => {
      clearInterval(this.pingTimer);
      this.ws = null;
      if (this.closed) return;
      if (ev.code === 1008) {
        this.onStatus('closed', 0, 'the server refused the token (close 1008)');
        return;
      }
      this.everOpened = true; // a drop after (or before) hello: say "reconnecting"
      this.scheduleRetry();
    };
    ws.onerror = () => {}; // onclose follows and retries
  }

  scheduleRetry() {
    const delay = this.backoff.next();
    this.onStatus('reconnecting', this.backoff.attempts);
    clearTimeout(this.retryTimer);
    this.retryTimer = setTimeout(() => this.connect(), delay);
  }

  send(obj) {
    if (this.ws && this.ws.readyState === WebSocket.OPEN) this.ws.send(JSON.stringify(obj));
  }

  close() {
    this.closed = true;
    clearTimeout(this.retryTimer);
    clearInterval(this.pingTimer);
    if (this.ws) this.ws.close(1000, 'bye');
    this.ws = null;
  }
}
