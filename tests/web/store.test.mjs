// The dashboard's store without a browser: hostile or odd live messages are ignored, history stays ordered
// and bounded, command states are capped.
import assert from 'node:assert/strict';
import { test } from 'node:test';
import { Store } from '../../web/src/store.js';

// One device's entry of a live message, and a live message holding entries.
const entry = (t0, count, extra = {}) => ({
  device: 'D1', decimation: 1, count,
  t_ns: Array.from({ length: count }, (_, i) => (t0 + i) * 1e7), angle_rad: Array.from({ length: count }, (_, i) => i * 0.01),
  sigma_rad: Array(count).fill(1e-4), stationary: Array(count).fill(1), bias_radps: Array(count).fill(0), status: Array(count).fill(3),
  ...extra,
});
const live = (...batches) => ({ v: 1, type: 'live', batches });
const batch = (t0, count, extra = {}) => live(entry(t0, count, extra));

test('a batch updates the device and its history', () => {
  const store = new Store();
  store.applyLive(batch(100, 5));
  const device = store.devices.get('D1');
  assert.equal(device.angle_rad, 0.04);
  assert.equal(device.stationary, true);
  assert.equal(device.status, 3);
  assert.deepEqual(device.history.since(-Infinity)[0], [1, 1.01, 1.02, 1.03, 1.04]);
});

test('hostile messages are ignored or clipped, never thrown on', () => {
  const store = new Store();
  for (const message of [{}, { type: 'live' }, { type: 'live', batches: 7 }, live(null, 3, 'x', { device: 7 }),
    { type: 'live_batch', device: 'D1' }, { type: 'device_update' }, batch(0, 3, { angle_rad: 'x' }),
    { type: 'calibration_result', device: null }, { type: 'something_new', device: 'D9' }]) {
    assert.doesNotThrow(() => store.applyLive(message));
  }
  assert.equal(store.devices.size, 0);
  store.applyLive(batch(0, 10, { angle_rad: [0.1, NaN, 0.3] }));  // count larger than a column: clipped
  assert.deepEqual(store.devices.get('D1').history.since(-Infinity)[1], [0.1, 0.3]);  // NaN skipped
});

test('one live message updates every device it carries', () => {
  const store = new Store();
  store.applyLive(live(entry(100, 2), entry(200, 3, { device: 'D2', decimation: 10 })));
  assert.deepEqual(store.devices.get('D1').history.since(-Infinity)[0], [1, 1.01]);
  assert.equal(store.devices.get('D2').angle_rad, 0.02);
  assert.equal(store.devices.get('D2').decimation, 10);
});

test('history keeps time order across a reconnect and is bounded', () => {
  const store = new Store();
  store.applyLive(batch(0, 4));
  store.applyLive(batch(2, 4));  // overlaps after a reconnect: repeated times dropped
  const [times] = store.devices.get('D1').history.since(-Infinity);
  assert.deepEqual(times, [0, 0.01, 0.02, 0.03, 0.04, 0.05]);
  for (let k = 0; k < 40; k += 1) store.applyLive(batch(10 + k * 1000, 1000));
  const [many] = store.devices.get('D1').history.since(-Infinity);
  assert.equal(many.length, 16384);
  assert.ok(many.every((t, i) => i === 0 || t > many[i - 1]));
});

test('command states are capped', () => {
  const store = new Store();
  for (let id = 1; id <= 600; id += 1) store.applyLive({ type: 'command_update', id: String(id), device: 'D1', kind: 'zero', phase: 'done' });
  assert.equal(store.commands.size, 500);
  assert.ok(store.commands.has('600') && !store.commands.has('100'));
});

test('a REST reply does not overwrite a later state the live socket already gave', () => {
  const store = new Store();
  store.applyLive({ type: 'command_update', id: '7', device: 'D1', kind: 'calibrate', phase: 'acknowledged' });
  store.rememberCommand({ id: 7, device: 'D1', kind: 'calibrate', state: 'pending', phase: 'pending' });
  assert.equal(store.commands.get('7').phase, 'acknowledged');
  store.rememberCommand({ id: 8, device: 'D1', kind: 'zero', state: 'pending', phase: 'pending' });
  assert.equal(store.commands.get('8').phase, 'pending');
  store.applyLive({ type: 'command_update', id: '8', device: 'D1', kind: 'zero', phase: 'done' });
  assert.equal(store.commands.get('8').phase, 'done');
});

test('a rejected calibration keeps the axis, an accepted one sets it', () => {
  const store = new Store();
  store.applyLive({ type: 'calibration_progress', device: 'D1', positions_captured: 1, positions_needed: 3, active: true, stationary: true });
  store.applyLive({ type: 'calibration_result', device: 'D1', accepted: false, reason: 'positions_too_close', axis: [1, 0, 0], quality: {} });
  assert.equal(store.devices.get('D1').axis, undefined);
  assert.equal(store.calibration('D1').progress.active, false);
  store.applyLive({ type: 'calibration_result', device: 'D1', accepted: true, reason: 'none', axis: [0, 1, 0], centre_mps2: [0, 0, 0], quality: {} });
  assert.deepEqual(store.devices.get('D1').axis, [0, 1, 0]);
});

test('a proposed axis is not in use; only an applied one sets the axis, a discard clears the proposal', () => {
  const store = new Store();
  store.applyRest({ serial: 'D1', info: { axis: [1, 0, 0] }, proposal: null, zero: null });
  const proposal = { type: 'calibration_result', device: 'D1', accepted: true, reason: 'none', state: 'proposed', weak: true,
    weak_reasons: ['positions_merged'], advice: ['hold positions at least 10 degrees apart'], axis: [0, 1, 0], centre_mps2: [0, 0, 0], quality: {}, t_ns: 5 };
  store.applyLive(proposal);
  assert.deepEqual(store.devices.get('D1').axis, [1, 0, 0]);
  assert.equal(store.devices.get('D1').proposal_pending, true);
  assert.equal(store.calibration('D1').result.state, 'proposed');
  store.applyLive({ ...proposal, state: 'discarded', accepted: false, t_ns: 6 });
  assert.deepEqual(store.devices.get('D1').axis, [1, 0, 0]);
  assert.equal(store.devices.get('D1').proposal, null);
  store.applyLive({ ...proposal, t_ns: 7 });
  store.applyLive({ ...proposal, state: 'applied', t_ns: 8 });
  assert.deepEqual(store.devices.get('D1').axis, [0, 1, 0]);
});

test('after a reconnect the calibration tab follows the device, not what the page saw before', () => {
  const store = new Store();
  store.applyLive({ type: 'calibration_result', device: 'D1', accepted: true, reason: 'none', state: 'applied', axis: [0, 1, 0], quality: {}, t_ns: 1 });
  store.applyRest({ serial: 'D1', info: { axis: [0, 1, 0] }, proposal: null }, { snapshot: true });
  assert.equal(store.calibration('D1').result, null, 'no stale "finished"');
  // A proposal the server holds is shown as one, with its advice.
  store.applyRest({ serial: 'D1', info: { axis: [0, 1, 0], proposal_pending: true },
    proposal: { t_ns: 9, weak: true, weak_reasons: ['gyro_axis_used'], advice: ['a'], axis: [1, 0, 0], quality_figures: { positions_used: 2 } } }, { snapshot: true });
  const shown = store.calibration('D1').result;
  assert.equal(shown.state, 'proposed');
  assert.equal(shown.weak, true);
  assert.deepEqual(shown.advice, ['a']);
  assert.equal(shown.quality.positions_used, 2);
});

test('the step flag of a sample is kept in the history for the chart', () => {
  const store = new Store();
  store.applyLive(batch(0, 3, { status: [3, 3 | (1 << 11), 3] }));
  assert.deepEqual(store.devices.get('D1').history.since(-Infinity)[2], [3, 3 | (1 << 11), 3]);
});

test('a REST answer read before the applied result was stored does not bring the proposal back', () => {
  const store = new Store();
  const proposal = { type: 'calibration_result', device: 'D1', accepted: true, reason: 'none', state: 'proposed', weak: false,
    weak_reasons: [], advice: [], axis: [0, 1, 0], centre_mps2: [0, 0, 0], quality: {}, t_ns: 10 };
  store.applyLive(proposal);
  store.applyLive({ ...proposal, state: 'applied', t_ns: 12 });
  store.applyRest({ serial: 'D1', info: { axis: [1, 0, 0], proposal_pending: true }, proposal: { t_ns: 10, axis: [0, 1, 0] } });
  assert.equal(store.calibration('D1').result.state, 'applied');
  assert.equal(store.devices.get('D1').proposal, null);
  // After a reconnect the server's word counts.
  store.applyRest({ serial: 'D1', info: {}, proposal: { t_ns: 20, axis: [0, 0, 1] } }, { snapshot: true });
  assert.equal(store.calibration('D1').result.state, 'proposed');
});
