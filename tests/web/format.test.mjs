// The dashboard's names of device codes and status bits come from proto's tables (generated names.json), and
// cover every code and bit the device sends (node's own test runner: no browser, no processes).
import assert from 'node:assert/strict';
import { test } from 'node:test';
import { rejectionText, STATUS, statusNames } from '../../web/src/format.js';

test('every status bit has a name, including the engine refusal bits 13-15', () => {
  assert.equal(Object.keys(STATUS).length, 16);
  assert.equal(STATUS.axisValid, 1 << 0);
  assert.equal(STATUS.awaitingStop, 1 << 10);
  assert.equal(STATUS.proposalPending, 1 << 12);
  assert.equal(STATUS.accelRefused, 1 << 13);
  assert.equal(STATUS.zeroRateRefused, 1 << 14);
  assert.equal(STATUS.onsetRolledBack, 1 << 15);
  assert.deepEqual(statusNames((1 << 0) | (1 << 15)), ['axis_valid', 'onset_rolled_back']);
  assert.deepEqual(statusNames(0), []);
});

test('every rejection reason the device sends has operator words, also the last codes', () => {
  for (const reason of ['positions_too_close', 'cancelled', 'too_few_positions', 'not_finished']) {
    assert.doesNotMatch(rejectionText(reason), /Rejected by the device/, reason);
  }
  assert.match(rejectionText('from_a_newer_device'), /Rejected by the device \(from_a_newer_device\)/);
});
