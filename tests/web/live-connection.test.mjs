// The live connection without a browser: a close reason the server gives is what the page shows.
import assert from 'node:assert/strict';
import { test } from 'node:test';

class FakeSocket {
  static last = null;
  constructor(url) { this.url = url; this.sent = []; FakeSocket.last = this; }
  send(text) { this.sent.push(text); }
  close() {}
}
globalThis.WebSocket = FakeSocket;
globalThis.location = new URL('http://127.0.0.1:8080/');
globalThis.localStorage = { getItem: () => null, setItem() {}, removeItem() {} };
globalThis.fetch = async () => ({ status: 200 });

const { LiveConnection } = await import('../../web/src/live.js');

function connection() {
  const states = [];
  const live = new LiveConnection({ onMessage() {}, onState: (state) => states.push(state), onOpen() {} });
  live.connect();
  FakeSocket.last.onopen();
  return { live, states };
}

test('the server\'s close reason is shown', async () => {
  const { live, states } = connection();
  await FakeSocket.last.onclose({ code: 1008, reason: 'too slow: 8388608 bytes queued, over --live-queue-bytes' });
  clearTimeout(live.retryTimer);
  const offline = states.at(-1);
  assert.equal(offline.state, 'offline');
  assert.equal(offline.reason, 'closed by the server: too slow: 8388608 bytes queued, over --live-queue-bytes');
});

test('without a reason the REST probe tells what happened', async () => {
  const { live, states } = connection();
  await FakeSocket.last.onclose({ code: 1006, reason: '' });
  clearTimeout(live.retryTimer);
  assert.equal(states.at(-1).reason, 'connection lost');
});
