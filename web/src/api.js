// REST client of rams-server /api/v1 (server/openapi.json). The token lives in localStorage.

const TOKEN_KEY = 'rams.token';

export function token() {
  return localStorage.getItem(TOKEN_KEY) ?? '';
}

export function setToken(value) {
  if (value) localStorage.setItem(TOKEN_KEY, value);
  else localStorage.removeItem(TOKEN_KEY);
}

// "#token=..." in the address (a demo prints such a link): keep it, then drop it from the address bar.
export function takeTokenFromUrl() {
  const match = /(?:^#|&)token=([^&]+)/.exec(location.hash);
  if (!match) return;
  setToken(decodeURIComponent(match[1]));
  history.replaceState(null, '', location.pathname + location.search);
}

export class ApiError extends Error {
  constructor(status, code, message) {
    super(message);
    this.status = status;
    this.code = code;
  }
}

const TIMEOUT_MS = 10000;

export async function request(method, path, body) {
  const headers = { Accept: 'application/json' };
  if (token()) headers.Authorization = `Bearer ${token()}`;
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  let response;
  try {
    response = await fetch(`api/v1${path}`, {
      method, headers, body: body === undefined ? undefined : JSON.stringify(body), signal: AbortSignal.timeout(TIMEOUT_MS),
    });
  } catch (error) {
    throw new ApiError(0, 'network', `The server did not answer (${error.name === 'TimeoutError' ? 'timeout' : 'no connection'}).`);
  }
  const text = await response.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch { /* not JSON: reported below */ }
  if (!response.ok) {
    if (response.status === 401) throw new ApiError(401, 'unauthorized', 'This needs a valid token: use the Token button.');
    if (response.status === 403) {
      throw new ApiError(403, 'forbidden', token() ? `Your token may not do this (${data?.message ?? 'role too low'}).`
        : 'This needs an operator token: use the Token button.');
    }
    throw new ApiError(response.status, data?.code ?? 'http', data?.message ?? `Server answered ${response.status}.`);
  }
  if (data === null && text) throw new ApiError(response.status, 'bad_json', 'The server sent something that is not JSON.');
  return data;
}

export const api = {
  devices: () => request('GET', '/devices'),
  device: (serial) => request('GET', `/devices/${encodeURIComponent(serial)}`),
  recent: (serial, seconds, maxPoints) => {
    const from = BigInt(Date.now() - seconds * 1000) * 1000000n;
    return request('GET', `/devices/${encodeURIComponent(serial)}/measurements?from_ns=${from}&max_points=${maxPoints}`);
  },
  range: (serial, fromNs, toNs, maxPoints) => {
    const query = new URLSearchParams({ from_ns: BigInt(Math.round(fromNs)).toString(), to_ns: BigInt(Math.round(toNs)).toString(), max_points: String(maxPoints) });
    return request('GET', `/devices/${encodeURIComponent(serial)}/measurements?${query}`);
  },
  session: () => request('GET', '/session'),
  events: (limit) => request('GET', `/events?limit=${limit}`),
  acknowledge: (id) => request('POST', `/events/${encodeURIComponent(id)}/ack`, {}),
  limits: (serial) => request('GET', `/devices/${encodeURIComponent(serial)}/limits`),
  setLimits: (serial, limits) => request('PUT', `/devices/${encodeURIComponent(serial)}/limits`, limits),
  deleteLimits: (serial) => request('DELETE', `/devices/${encodeURIComponent(serial)}/limits`),
  testLimits: (id, serial) => request('GET', `/tests/${id}/surfaces/${encodeURIComponent(serial)}/limits`),
  rename: (serial, name) => request('PATCH', `/devices/${encodeURIComponent(serial)}`, { name }),
  setDirection: (serial, label) => request('PATCH', `/devices/${encodeURIComponent(serial)}`, { positive_direction: label }),
  command: (serial, kind, args = {}, timeoutMs) =>
    request('POST', `/devices/${encodeURIComponent(serial)}/commands/${kind}`, timeoutMs ? { args, timeout_ms: timeoutMs } : { args }),
  commandState: (id) => request('GET', `/commands/${encodeURIComponent(id)}`),
  tests: () => request('GET', '/tests?limit=200'),
  createTest: (test) => request('POST', '/tests', test),
  stopTest: (id) => request('POST', `/tests/${id}/stop`),
  testMeasurements: (id, fromNs, toNs, maxPoints) => {
    const query = new URLSearchParams({ max_points: String(maxPoints) });
    if (fromNs !== undefined) query.set('from_ns', BigInt(Math.round(fromNs)).toString());
    if (toNs !== undefined) query.set('to_ns', BigInt(Math.round(toNs)).toString());
    return request('GET', `/tests/${id}/measurements?${query}`);
  },
};

// A plain link cannot send a header, and a long-lived token in a URL ends up in histories and logs: the server
// signs links for this one download instead, valid for a few minutes, with the span (from_ns, to_ns) signed too.
// kind: 'csv' (the rows) or 'json' (the sidecar: test, surfaces, axis, zero, limits).
export async function exportUrl(testId, { from_ns, to_ns } = {}, kind = 'csv') {
  const query = new URLSearchParams();
  if (Number.isFinite(from_ns)) query.set('from_ns', BigInt(Math.round(from_ns)).toString());
  if (Number.isFinite(to_ns)) query.set('to_ns', BigInt(Math.round(to_ns)).toString());
  const links = await request('GET', `/tests/${testId}/export-link${query.size ? `?${query}` : ''}`);
  return kind === 'json' ? links.metadata_url : links.url;
}
