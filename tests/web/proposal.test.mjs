// A calibration is a proposal: a weak result is amber, says why in words, and can only be taken with an explicit
// "Accept anyway"; the zero is kept unless asked; after a reload the tab shows what the device holds. The server is
// fed by a fake gateway in this process (a WebSocket on /ws/gateway), so the device's answers are scripted here.
import { addToken, artifact, check, openBrowser, run, startServer, waitFor } from './harness.mjs';

const SERIAL = 'RAMS-FAKE-0001';
const BARE = 'RAMS-FAKE-0002';  // no axis yet
const STATUS = { axisValid: 1, zeroSet: 2, stepDetected: 1 << 11, proposalPending: 1 << 12 };
const WEAK_ADVICE = 'two of the stops were only 5 degrees apart and were merged; hold positions at least 10 degrees apart';

// Speaks the gateway side of proto/README.md section 2 for two devices.
class FakeGateway {
  constructor(port, token) {
    if (typeof WebSocket !== 'function') throw new Error('this node has no WebSocket client: run it with --experimental-websocket');
    this.commands = [];
    this.seq = new Map();
    this.axis = [1, 0, 0];
    this.zero = [0.1, 0.2, 9.8];
    this.proposal = null;
    this.status = STATUS.axisValid | STATUS.zeroSet;
    this.stepPending = false;
    this.socket = new WebSocket(`ws://127.0.0.1:${port}/ws/gateway`);
    this.welcomed = new Promise((resolve, reject) => {
      this.socket.addEventListener('open', () => this.send({ type: 'gateway_hello', gateway_id: 'gw-fake', token, software_version: 'fake', min_version: 1, max_version: 1 }));
      this.socket.addEventListener('error', () => reject(new Error('fake gateway: WebSocket error')));
      this.socket.addEventListener('message', (event) => {
        const message = JSON.parse(event.data);
        if (message.type === 'welcome') resolve();
        else if (message.type === 'command') this.onCommand(message);
        else if (message.type === 'error') console.log('fake gateway got error', event.data);
      });
    });
  }

  send(message) { this.socket.send(JSON.stringify({ v: 1, ...message })); }
  now() { return Date.now() * 1e6; }

  hello(device, { axis = null, zero = null, zeroSource = 'unknown', pending = false } = {}) {
    this.send({ type: 'device_hello', device, firmware_version: '9.9.9', accel_chip_id: 237, gyro_chip_id: 15, sample_rate_hz: 1000,
      output_rate_hz: 50, raw_streaming: false, ...(axis ? { axis, centre_mps2: [0, 0, 0] } : {}), ...(zero ? { zero_reference_mps2: zero } : {}),
      t_ns: this.now(), invert: false, proposal_pending: pending, calibrating: false, zero_source: zeroSource });
  }

  helloMain() { this.hello(SERIAL, { axis: this.axis, zero: this.zero, zeroSource: this.zeroSource ?? 'field_tool', pending: Boolean(this.proposal) }); }

  batch(device, status, angle) {
    const seq = (this.seq.get(device) ?? 0) + 1;
    this.seq.set(device, seq);
    const t0 = this.now();
    const count = 5;
    const column = (value) => Array.from({ length: count }, () => value);
    const bits = column(status);
    if (device === SERIAL && this.stepPending) { bits[2] |= STATUS.stepDetected; this.stepPending = false; }
    this.send({ type: 'measurement_batch', device, seq, count, t_ns: Array.from({ length: count }, (_, i) => t0 + i * 20e6),
      angle_rad: column(angle), sigma_rad: column(0.0002), stationary: column(1), bias_radps: column(0), status: bits });
  }

  stream() {
    this.timer = setInterval(() => {
      this.batch(SERIAL, this.status | (this.proposal ? STATUS.proposalPending : 0), 0.2);
      this.batch(BARE, 0, 0);
    }, 100);
  }

  result(command, extra) {
    const weak = {
      device: SERIAL, command_id: command.id, accepted: true, reason: 'none', warnings: (1 << 1) | (1 << 4),
      axis: [0, 0.6, 0.8], centre_mps2: [0, 0, 0],
      quality: { plane_residual_mps2: 0.004, spread_rad: 0.3, elevation_rad: 0.9, gyro_axis_angle_rad: -1, axis_sigma_rad: 0.0175, positions_used: 2 },
      t_ns: this.now(), state: 'proposed', weak: true, weak_reasons: ['gyro_axis_used', 'positions_merged'],
      advice: ['the gyroscope axis was used because the stops did not fix the axis', WEAK_ADVICE], zero_action: 'kept',
    };
    this.send({ type: 'calibration_result', ...weak, ...extra });
  }

  onCommand(command) {
    this.commands.push(command);
    const done = (state = 'done', code = 'ok') => this.send({ type: 'command_result', id: command.id, device: command.device, state, code, message: '' });
    if (command.kind === 'calibrate') {
      done('acknowledged');
      let captured = 0;
      const step = setInterval(() => {
        captured += 1;
        this.send({ type: 'calibration_progress', device: SERIAL, command_id: command.id, positions_captured: captured, positions_needed: 3,
          stationary: true, active: captured < 3, t_ns: this.now() });
        if (captured < 3) return;
        clearInterval(step);
        this.proposal = command.id;
        this.result(command, {});
        done();
        this.helloMain();
      }, 300);
    } else if (command.kind === 'accept_calibration') {
      if (!this.proposal) return done('failed', 'no_proposal');
      if (command.args?.accept_weak !== true) return done('failed', 'needs_confirmation');
      const resetZero = command.args?.reset_zero === true;
      const calibrate = { id: this.proposal };
      this.proposal = null;
      this.axis = [0, 0.6, 0.8];
      if (resetZero) { this.zero = [0.3, 0.3, 9.7]; this.zeroSource = 'calibration'; }
      done();
      this.result(calibrate, { state: 'applied', zero_action: resetZero ? 'set_at_first_position' : 'kept', t_ns: this.now() });
      this.helloMain();
      this.stepPending = true;  // and a step in the reading later, to be marked on the chart
    } else {
      done('failed', 'not_supported');
    }
  }

  close() { clearInterval(this.timer); this.socket.close(); }
}

await run('proposal', async () => {
  const gatewayToken = addToken('gateway', 'gw-fake');
  const operatorToken = addToken('operator', 'olivia');
  const server = await startServer();
  const base = `http://127.0.0.1:${server.port}`;
  const gateway = new FakeGateway(server.port, gatewayToken);
  await gateway.welcomed;
  gateway.helloMain();
  gateway.hello(BARE);
  gateway.stream();
  const rest = async (path, init = {}) => fetch(`${base}/api/v1${path}`, {
    ...init, headers: { Authorization: `Bearer ${operatorToken}`, 'Content-Type': 'application/json' }, signal: AbortSignal.timeout(5000) });
  await waitFor('both devices known to the server', async () => (await (await rest('/devices')).json()).devices?.length === 2);
  check((await (await rest(`/devices/${SERIAL}`, { method: 'PATCH', body: JSON.stringify({ name: 'rudder', positive_direction: 'trailing edge left' }) })).json()).positive_direction === 'trailing edge left', 'positive direction stored');

  const { page } = await openBrowser();
  await page.goto(`${base}/#token=${operatorToken}`);
  const card = page.locator(`.card[data-serial="${SERIAL}"]`);
  const bare = page.locator(`.card[data-serial="${BARE}"]`);
  await waitFor('a device without an axis shows no number', async () => (await bare.locator('[data-testid=angle]').textContent()) === 'no axis: calibrate', 10000, 100);
  await waitFor('the card shows the angle', async () => (await card.locator('[data-testid=angle]').textContent()) === '11.46', 10000, 100);
  // The angle comes with live data, the zero and the direction with the device's record: either may render first.
  await waitFor('zero: when, by whom, raw position', async () => /Zero: .* by field tool, raw \(0\.100, 0\.200, 9\.800\) m\/s²/.test(await card.locator('[data-testid=zero]').textContent()), 5000, 100);
  await waitFor('positive direction on the card', async () => (await card.locator('[data-testid=direction]').textContent()) === 'Positive: trailing edge left', 5000, 100);

  await page.getByRole('tab', { name: 'Calibration' }).click();
  const panel = page.locator(`.calibration[data-serial="${SERIAL}"]`);
  await panel.getByRole('button', { name: 'Calibrate' }).click();
  const result = panel.locator('[data-testid=result]');
  await waitFor('a weak proposal is shown', async () => (await result.getAttribute('data-quality')) === 'weak', 15000, 100);
  const text = await result.textContent();
  check(text.includes('Weak axis proposed') && text.includes(WEAK_ADVICE), 'amber, with the advice in plain words');
  check(await panel.getByRole('button', { name: 'Accept', exact: true }).count() === 0, 'no plain Accept for a weak result');
  check(await panel.getByRole('button', { name: 'Accept anyway' }).isVisible(), '"Accept anyway" offered');
  check(!(await panel.locator('[data-testid=reset-zero]').isChecked()), 'keeping the zero is the default');
  check((await panel.locator('.meta').first().textContent()).includes('(1.0000, 0.0000, 0.0000)'), 'the previous axis is still the current one');
  await page.screenshot({ path: artifact('proposal-weak.png') });
  const refused = await rest(`/devices/${SERIAL}/commands/accept_calibration`, { method: 'POST', body: JSON.stringify({ args: {} }) });
  check(refused.status === 409 && (await refused.json()).message.includes('positions_merged'), 'REST refuses a weak accept without accept_weak (409)');

  // A reload (a reconnect) shows what the server and the device hold: the same proposal, still unanswered.
  await page.getByRole('tab', { name: 'Live' }).click();
  await waitFor('the card notes the waiting proposal', async () => card.locator('[data-testid=proposal-note]').isVisible(), 5000, 100);
  await page.reload();
  await page.getByRole('tab', { name: 'Calibration' }).click();
  await waitFor('the proposal is back after a reload', async () => (await result.getAttribute('data-quality')) === 'weak', 10000, 100);
  await panel.getByRole('button', { name: 'Accept anyway' }).click();
  await waitFor('the applied result says what happened to the zero', async () => /New axis applied.*The zero was kept\./.test(await result.textContent()), 10000, 100);
  const accept = gateway.commands.find((c) => c.kind === 'accept_calibration');
  check(accept?.args?.accept_weak === true && accept.args.reset_zero === false, 'accept_calibration sent with accept_weak, zero kept');
  await waitFor('the new axis is the current one', async () => (await panel.locator('.meta').first().textContent()).includes('(0.0000, 0.6000, 0.8000)'), 10000, 100);
  await page.screenshot({ path: artifact('proposal-applied.png') });

  // No stale "finished" after a reload: nothing waits, so no result is shown.
  await page.reload();
  await page.getByRole('tab', { name: 'Calibration' }).click();
  await panel.waitFor();
  await waitFor('panel rendered with the device state', async () => (await panel.locator('.meta').first().textContent()).includes('0.6000'), 10000, 100);
  check(await result.isHidden(), 'no stale result after the reload');
  await page.getByRole('tab', { name: 'Live' }).click();
  // The reloaded page learns the device's state from its REST answer, a moment after the card first renders.
  await waitFor('no proposal note once applied', async () => card.locator('[data-testid=proposal-note]').isHidden(), 5000, 100);
  gateway.stepPending = true;
  await waitFor('the step is marked on the chart', async () => Number(await page.locator('#strip-chart').getAttribute('data-steps')) >= 1, 10000, 100);
  await page.screenshot({ path: artifact('proposal-step-mark.png') });
  const events = (await (await rest(`/events?device=${SERIAL}`)).json()).events.map((e) => e.kind);
  check(events.includes('calibration_proposed') && events.includes('calibration_applied'), `calibration events stored (${events.join(', ')})`);
  check(!page.errors, 'no page errors');
  gateway.close();
});
