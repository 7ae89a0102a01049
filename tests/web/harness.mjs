// Runs the real chain rams-device-sim -> rams-gateway -> rams-server on loopback (ephemeral port, temp data
// dir) and a headless Debian chromium driven by playwright-core. Every process is killed at the end, also on
// failure or when the hard timeout fires.
import { spawn, execFileSync } from 'node:child_process';
import { mkdtempSync, mkdirSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { parseArgs } from 'node:util';

const { values: options } = parseArgs({
  options: {
    server: { type: 'string' }, gateway: { type: 'string' }, sim: { type: 'string' }, 'web-root': { type: 'string' },
    artifacts: { type: 'string' }, 'playwright-core': { type: 'string' }, chromium: { type: 'string', default: '/usr/bin/chromium' },
    timeout: { type: 'string', default: '90' },
  },
});
for (const key of ['server', 'gateway', 'sim', 'web-root', 'artifacts', 'playwright-core']) {
  if (!options[key]) { console.error(`missing --${key}`); process.exit(2); }
}
const { chromium } = await import(join(options['playwright-core'], 'index.mjs'));

const children = new Set();
let browser = null;
let lastPage = null;
const dataDir = mkdtempSync(join(tmpdir(), 'rams-web-test-'));
mkdirSync(options.artifacts, { recursive: true });

function killAll() {
  for (const child of children) { child.expectedExit = true; try { child.kill('SIGKILL'); } catch { /* gone */ } }
  children.clear();
}
process.on('exit', () => { killAll(); rmSync(dataDir, { recursive: true, force: true }); });
const hardTimer = setTimeout(() => { console.error(`FAIL: hard timeout of ${options.timeout} s`); killAll(); process.exit(1); },
  Number(options.timeout) * 1000);
hardTimer.unref();

export function log(...parts) { console.log(`[${new Date().toISOString().slice(11, 23)}]`, ...parts); }

export function check(condition, what) {
  if (!condition) throw new Error(`check failed: ${what}`);
  log(`ok: ${what}`);
}

// Starts a program; resolves with the first stdout match of `ready` (a RegExp), rejects after `waitMs`.
function start(name, file, args, ready, waitMs = 20000) {
  const child = spawn(file, args, { stdio: ['ignore', 'pipe', 'pipe'] });
  children.add(child);
  let stderrTail = '';
  child.on('exit', (code, signal) => {
    children.delete(child);
    if (!child.expectedExit) log(`${name} exited (${code ?? signal}); stderr tail:\n${stderrTail.slice(-1500)}`);
  });
  child.stderr.on('data', (chunk) => { stderrTail = (stderrTail + chunk).slice(-4000); });
  child.stderrTail = () => stderrTail;
  if (!ready) return Promise.resolve({ child });
  return new Promise((resolve, reject) => {
    let out = '';
    const timer = setTimeout(() => reject(new Error(`${name} not ready in ${waitMs} ms; stderr: ${stderrTail}`)), waitMs);
    child.stdout.on('data', (chunk) => {
      out += chunk;
      const match = ready.exec(out);
      if (match) { clearTimeout(timer); resolve({ child, match }); }
    });
    child.on('exit', (code) => { clearTimeout(timer); reject(new Error(`${name} exited (${code}); stderr: ${stderrTail}`)); });
  });
}

export function addToken(role, name) {
  const out = execFileSync(options.server, ['token', 'add', '--role', role, '--name', name, '--data-dir', dataDir], { encoding: 'utf8', timeout: 10000 });
  const token = /rams_[0-9a-f]+/.exec(out)?.[0];
  if (!token) throw new Error(`no token in: ${out}`);
  return token;
}

// anonymous: viewing without a token on (the dashboard tests also check what a page without a token shows);
// off is the server's default.
export async function startServer(wantedPort = 0, { anonymous = true } = {}) {
  const { child, match } = await start('rams-server', options.server,
    ['--listen', '127.0.0.1', '--port', String(wantedPort), '--data-dir', dataDir, '--web-root', options['web-root'],
      ...(anonymous ? ['--allow-anonymous-view'] : [])],
    /listening on 127\.0\.0\.1:(\d+)/);
  const port = Number(match[1]);
  // The line can come a moment before connections are accepted: wait for /healthz.
  await waitFor('rams-server answers /healthz', async () => {
    try { return (await fetch(`http://127.0.0.1:${port}/healthz`, { signal: AbortSignal.timeout(1000) })).ok; } catch { return false; }
  }, 15000, 100);
  return { child, port };
}

// The chain; simArgs e.g. ['--speed', '2', '--hold', '1.5']; extraSims: argument lists of more devices on the same gateway.
export async function startChain({ simArgs = [], extraSims = [] } = {}) {
  const gatewayToken = addToken('gateway', 'gw-test');
  const operatorToken = addToken('operator', 'op-test');
  const server = await startServer();
  const sims = [];
  for (const args of [simArgs, ...extraSims]) sims.push(await start('rams-device-sim', options.sim, args, /pty (\/dev\/pts\/\d+)/));
  const sim = sims[0];
  const gateway = await start('rams-gateway', options.gateway, ['--token', gatewayToken, '--gateway_id', 'gw-test',
    '--server', `ws://127.0.0.1:${server.port}/ws/gateway`, ...sims.flatMap((s) => ['--device', s.match[1]]), '--outbox', join(dataDir, 'outbox.sqlite'),
    '--outbox_sync', 'normal', '--reconnect_min', '200', '--reconnect_max', '1000'], null);
  const base = `http://127.0.0.1:${server.port}`;
  const chain = { server, sim, gateway, operatorToken, base, port: server.port };
  chain.restartServer = async () => {
    const exited = new Promise((resolve) => chain.server.child.once('exit', resolve));
    chain.server.child.expectedExit = true;
    chain.server.child.kill('SIGKILL');
    await exited;
    return async (serverOptions) => { chain.server = await startServer(chain.port, serverOptions); };
  };
  return chain;
}

export async function rest(chain, path, init = {}) {
  const response = await fetch(`${chain.base}/api/v1${path}`, {
    ...init, headers: { Authorization: `Bearer ${chain.operatorToken}`, 'Content-Type': 'application/json', ...(init.headers ?? {}) },
    signal: AbortSignal.timeout(5000),
  });
  if (!response.ok) throw new Error(`${path}: HTTP ${response.status} ${await response.text()}`);
  return response.json();
}

export async function waitFor(what, probe, timeoutMs = 20000, everyMs = 200) {
  const until = Date.now() + timeoutMs;
  for (;;) {
    const value = await probe();
    if (value) { log(`ok: ${what}`); return value; }
    if (Date.now() > until) throw new Error(`timed out waiting for: ${what}`);
    await new Promise((r) => setTimeout(r, everyMs));
  }
}

export async function openBrowser(viewport = { width: 1280, height: 900 }) {
  browser = await chromium.launch({ executablePath: options.chromium, args: ['--no-sandbox', '--disable-gpu'], timeout: 20000 });
  const context = await browser.newContext({ viewport, acceptDownloads: true, timezoneId: 'Europe/Berlin' });
  const page = await context.newPage();
  page.setDefaultTimeout(15000);
  lastPage = page;
  page.on('pageerror', (error) => { log('page error:', error.message); page.errors = (page.errors ?? 0) + 1; });
  return { browser, context, page };
}

export function artifact(name) { return join(options.artifacts, name); }

// Runs the test body, reports PASS/FAIL, always cleans up.
export async function run(name, body) {
  const started = Date.now();
  let failed = false;
  try {
    await body();
  } catch (error) {
    failed = true;
    console.error(`FAIL ${name}: ${error.stack ?? error}`);
    try { await lastPage?.screenshot({ path: artifact(`failed-${name}.png`), timeout: 5000 }); } catch { /* browser gone */ }
    for (const child of children) if (child.stderrTail) console.error(`--- ${child.spawnfile} stderr tail:\n${child.stderrTail().slice(-1500)}`);
  } finally {
    try { await browser?.close(); } catch { /* already gone */ }
    killAll();
  }
  log(`${failed ? 'FAIL' : 'PASS'} ${name} in ${((Date.now() - started) / 1000).toFixed(1)} s`);
  process.exit(failed ? 1 : 0);
}
