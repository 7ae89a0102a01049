// /ws/live with automatic reconnect (exponential backoff with jitter), and a REST refresh after each reconnect.
import { token } from './api.js';

const MIN_DELAY_MS = 500;
const MAX_DELAY_MS = 10000;
export const LIVE_RATE_HZ = 50;  // per device: enough for 60 fps drawing, far less than the 1 kHz source

export class LiveConnection {
  constructor({ onMessage, onState, onOpen }) {
    this.onMessage = onMessage;
    this.onState = onState;
    this.onOpen = onOpen;
    this.attempt = 0;
    this.socket = null;
  }

  url() {
    const scheme = location.protocol === 'https:' ? 'wss:' : 'ws:';
    const base = new URL('ws/live', location.href);
    const query = token() ? `?token=${encodeURIComponent(token())}` : '';
    return `${scheme}//${base.host}${base.pathname}${query}`;
  }

  connect() {
    clearTimeout(this.retryTimer);
    if (this.stopped) return;
    this.onState({ state: 'connecting', attempt: this.attempt });
    let socket;
    try {
      socket = new WebSocket(this.url());
    } catch (error) {
      this.retry(`cannot open: ${error.message}`);
      return;
    }
    this.socket = socket;
    socket.onopen = () => {
      this.attempt = 0;
      socket.send(JSON.stringify({ v: 1, type: 'subscribe', devices: ['*'], max_rate_hz: LIVE_RATE_HZ }));
      this.onState({ state: 'connected' });
      this.onOpen();
    };
    socket.onmessage = (event) => {
      let message;
      try { message = JSON.parse(event.data); } catch { return; }
      if (message && typeof message === 'object') this.onMessage(message);
    };
    socket.onclose = async (event) => {
      if (this.socket !== socket) return;
      this.socket = null;
      // The server says why it cut a connection (too slow, over its memory budget): show its words.
      this.retry(event?.reason ? `closed by the server: ${event.reason}` : await this.whyClosed());
    };
  }

  // A refused upgrade looks like any lost connection to the page; the REST answer tells a missing token apart.
  async whyClosed() {
    try {
      const headers = token() ? { Authorization: `Bearer ${token()}` } : {};
      const response = await fetch('api/v1/devices', { headers, signal: AbortSignal.timeout(3000) });
      if (response.status === 401 || response.status === 403) return token() ? 'token refused' : 'a token is needed';
      return 'connection lost';
    } catch {
      return 'server unreachable';
    }
  }

  retry(reason) {
    if (this.stopped) return;
    this.attempt += 1;
    const delay = Math.min(MAX_DELAY_MS, MIN_DELAY_MS * 2 ** (this.attempt - 1)) * (0.75 + Math.random() * 0.5);
    this.onState({ state: 'offline', reason, retryAt: Date.now() + delay, attempt: this.attempt });
    this.retryTimer = setTimeout(() => this.connect(), delay);
  }

  // No more retries (a refused token stays refused) until restart(). A socket still opening, or a refusal still
  // being looked into, must not start a new attempt afterwards either.
  stop() {
    this.stopped = true;
    clearTimeout(this.retryTimer);
  }

  // A new token: reconnect with it.
  restart() {
    this.stopped = false;
    clearTimeout(this.retryTimer);
    const socket = this.socket;
    this.socket = null;
    socket?.close();
    this.attempt = 0;
    this.connect();
  }
}
