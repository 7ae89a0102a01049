// What the dashboard knows about devices, fed by REST (snapshots) and /ws/live (changes).
import { calibrationState } from './format.js';

// A live calibration result can reach the page before the server has committed it: a REST answer without the
// proposal clears a shown one only once the proposal is older than this.
const STORE_LAG_NS = 5e9;
const MAX_COMMANDS = 500;  // command states remembered (a long session must not grow without bound)
const HISTORY_CAPACITY = 16384;  // samples per device kept for the strip chart (> 60 s at 100 Hz, > 5 min at 50 Hz)

class Ring {
  constructor(capacity) {
    this.time_s = new Float64Array(capacity);
    this.angle_rad = new Float64Array(capacity);
    this.status = new Int32Array(capacity);  // AngleStatus bits; -1 = not known (downsampled history)
    this.start = 0;
    this.length = 0;
  }

  push(time_s, angle_rad, status = -1) {
    const capacity = this.time_s.length;
    const last = this.length ? this.time_s[(this.start + this.length - 1) % capacity] : -Infinity;
    if (time_s <= last) return;  // out of order or repeated after a reconnect
    const index = (this.start + this.length) % capacity;
    this.time_s[index] = time_s;
    this.angle_rad[index] = angle_rad;
    this.status[index] = status;
    if (this.length < capacity) this.length += 1;
    else this.start = (this.start + 1) % capacity;
  }

  // Samples with since_s <= time <= until_s, oldest first, as plain arrays for uPlot (status bits third).
  since(since_s, until_s = Infinity) {
    const capacity = this.time_s.length;
    const times = [];
    const angles = [];
    const status = [];
    for (let i = 0; i < this.length; i += 1) {
      const index = (this.start + i) % capacity;
      if (this.time_s[index] < since_s) continue;
      if (this.time_s[index] > until_s) break;
      times.push(this.time_s[index]);
      angles.push(this.angle_rad[index]);
      status.push(this.status[index]);
    }
    return [times, angles, status];
  }
}

export class Store {
  constructor() {
    this.devices = new Map();
    this.commands = new Map();   // command id (string) -> latest command_update / REST command
    this.calibrations = new Map();  // serial -> {progress, result, commandId}
    this.listeners = new Set();
    this.serverOnline = false;  // the live WebSocket is open
    this.liveVersion = 0;  // bumps on every live sample, the strip chart redraws when it changed
  }

  onChange(listener) { this.listeners.add(listener); }

  changed(what, serial) { for (const listener of this.listeners) listener(what, serial); }

  device(serial) {
    let device = this.devices.get(serial);
    if (!device) {
      device = { serial, name: '', link: 'down', connected: false, history: new Ring(HISTORY_CAPACITY) };
      this.devices.set(serial, device);
    }
    return device;
  }

  // GET /devices and /devices/{serial} entries. snapshot: the first answer after (re)connecting, which replaces
  // whatever the page believed about the device's calibration by what the device reports now.
  applyRest(entry, { snapshot = false } = {}) {
    const device = this.device(entry.serial);
    device.name = entry.name ?? '';
    device.gateway_id = entry.live?.gateway_id ?? entry.gateway_id ?? '';
    device.firmware = entry.firmware ?? '';
    device.info = entry.info ?? {};
    device.link = entry.live?.link ?? 'down';
    device.connected = Boolean(entry.live?.connected);
    device.last_seen_ns = Math.max(device.last_seen_ns ?? 0, entry.live?.last_seen_ns ?? entry.last_seen_ns ?? 0);
    if (entry.live && (device.last_t_ns ?? 0) <= (entry.live.last_t_ns ?? 0)) {
      device.angle_rad = entry.live.last_angle_rad;
      device.stationary = entry.live.stationary;
      device.last_t_ns = entry.live.last_t_ns;
    }
    if ('last_calibration' in entry) device.last_calibration = entry.last_calibration;
    // Until info.axis follows calibrations, the last applied calibration holds the current axis.
    device.axis = device.info.axis ?? (device.last_calibration?.ok ? device.last_calibration.axis : null);
    device.invert = Boolean(entry.invert ?? device.info.invert);
    device.positive_direction = entry.positive_direction ?? '';
    if ('zero' in entry) device.zero = entry.zero;
    device.calibrating = Boolean(device.info.calibrating);
    if ('proposal' in entry) {
      device.proposal = entry.proposal;
      device.proposal_pending = Boolean(entry.proposal) || Boolean(device.info.proposal_pending);
      this.reconcileCalibration(entry.serial, snapshot);
    }
    this.changed('device', entry.serial);
  }

  applyLive(message) {
    if (message.type !== 'live' && typeof message.device !== 'string') return undefined;
    switch (message.type) {
      case 'live': {  // every subscribed device's new samples of one server tick
        if (!Array.isArray(message.batches)) return undefined;
        for (const batch of message.batches) if (batch && typeof batch === 'object') this.applyBatch(batch);
        return undefined;
      }
      case 'device_update': {
        const device = this.device(message.device);
        if (message.name !== undefined) device.name = message.name;
        device.gateway_id = message.gateway_id ?? '';
        device.link = message.link;
        device.connected = message.link === 'up';
        if (message.last_seen_ns) device.last_seen_ns = Math.max(device.last_seen_ns ?? 0, message.last_seen_ns);
        if (message.firmware_version) device.firmware = message.firmware_version;
        if (message.axis) device.axis = message.axis;
        return this.changed('device', message.device);
      }
      case 'command_update':
        this.commands.delete(String(message.id));
        this.storeCommand(message);
        return this.changed('command', message.device);
      case 'calibration_progress': {
        const calibration = this.calibration(message.device);
        calibration.progress = message;
        if (message.active) calibration.result = null;
        return this.changed('calibration', message.device);
      }
      case 'calibration_result': {
        const calibration = this.calibration(message.device);
        const state = calibrationState(message);
        calibration.result = { ...message, state };
        calibration.progress = { ...(calibration.progress ?? {}), active: false };
        const device = this.device(message.device);
        // Only an applied axis is in use; a proposal waits, and the device measures with the previous axis meanwhile.
        if (state === 'applied') {
          device.axis = message.axis;
          device.last_calibration = { ok: true, axis: message.axis, result: { centre_mps2: message.centre_mps2, quality_figures: message.quality }, t_ns: message.t_ns };
        }
        if (state === 'proposed') {
          device.proposal = { ...message, quality_figures: message.quality };
          device.proposal_pending = true;
        } else if (state !== 'rejected') {
          device.proposal = null;
          device.proposal_pending = false;
        }
        this.changed('calibration', message.device);
        return this.changed('device', message.device);
      }
      default: return undefined;
    }
  }

  // A command as a REST reply gave it: kept only if the live socket has not already told a later state.
  rememberCommand(command) {
    if (!this.commands.has(String(command.id))) this.storeCommand(command);
  }

  storeCommand(command) {
    this.commands.set(String(command.id), command);
    if (this.commands.size > MAX_COMMANDS) this.commands.delete(this.commands.keys().next().value);
  }

  // The Calibration tab follows the device: a proposal it holds is shown as one, a proposal it no longer holds is not.
  reconcileCalibration(serial, snapshot) {
    const device = this.devices.get(serial);
    const calibration = this.calibration(serial);
    const shown = calibration.result;
    // A REST answer can be older than a result the live socket already brought (the answer was read before the
    // applied or discarded result was committed): that newer result stands.
    const newer = !snapshot && shown && shown.state !== 'proposed' && shown.state !== 'rejected'
      && (shown.t_ns ?? 0) >= (device.proposal?.t_ns ?? Infinity);
    if (newer) {
      device.proposal = null;
      device.proposal_pending = false;
    } else if (device.proposal) {
      if (shown?.state !== 'proposed' || shown.t_ns !== device.proposal.t_ns) calibration.result = proposalResult(serial, device.proposal);
    } else if (snapshot ? shown : shown?.state === 'proposed' && Date.now() * 1e6 - (shown.t_ns ?? 0) > STORE_LAG_NS) {
      // After a reconnect an old outcome ("finished", "rejected") is news from before: the device's state is what counts.
      calibration.result = null;
    }
    if (snapshot && calibration.progress?.active && !calibration.progress.pending && !device.calibrating) calibration.progress = null;
  }

  calibration(serial) {
    let calibration = this.calibrations.get(serial);
    if (!calibration) {
      calibration = { progress: null, result: null, commandId: null };
      this.calibrations.set(serial, calibration);
    }
    return calibration;
  }

  // GET /devices/{serial}/measurements of the last minutes, so the strip chart does not start empty.
  applyHistory(serial, answer) {
    const series = answer?.series?.[0];
    if (!series) return;
    const device = this.device(serial);
    const live = device.history.since(-Infinity);
    device.history = new Ring(HISTORY_CAPACITY);
    for (let i = 0; i < series.t_ns.length; i += 1) device.history.push(series.t_ns[i] / 1e9, series.angle_rad[i], series.status?.[i] ?? -1);
    for (let i = 0; i < live[0].length; i += 1) device.history.push(live[0][i], live[1][i], live[2][i]);
    this.liveVersion += 1;
  }

  applyBatch(batch) {
    const columns = ['t_ns', 'angle_rad', 'sigma_rad', 'stationary', 'status'];
    if (typeof batch.device !== 'string' || !columns.every((name) => Array.isArray(batch[name]))) return;  // not a batch
    const device = this.device(batch.device);
    const count = Math.min(batch.count ?? 0, ...columns.map((name) => batch[name].length));
    if (!(count > 0)) return;
    for (let i = 0; i < count; i += 1) {
      if (Number.isFinite(batch.t_ns[i]) && Number.isFinite(batch.angle_rad[i])) {
        device.history.push(batch.t_ns[i] / 1e9, batch.angle_rad[i], Number.isInteger(batch.status[i]) ? batch.status[i] : -1);
      }
    }
    const last = count - 1;
    // The rate over the newest two samples (rad/s), for the card's rate limit; the server checks every sample.
    const [t0, a0] = count > 1 ? [batch.t_ns[last - 1], batch.angle_rad[last - 1]] : [device.last_t_ns, device.angle_rad];
    const dt_s = (batch.t_ns[last] - t0) / 1e9;
    device.rate_radps = dt_s > 0 ? (batch.angle_rad[last] - a0) / dt_s : NaN;
    device.angle_rad = batch.angle_rad[last];
    device.sigma_rad = batch.sigma_rad[last];
    device.stationary = batch.stationary[last] === 1;
    device.status = batch.status[last];
    device.last_t_ns = batch.t_ns[last];
    device.last_seen_ns = Math.max(device.last_seen_ns ?? 0, batch.t_ns[last]);
    device.link = 'up';
    device.connected = true;
    device.decimation = batch.decimation;
    this.liveVersion += 1;
  }

  // The limits that apply to the device now (GET /devices/{serial}/limits), null for none.
  setLimits(serial, limits) {
    this.device(serial).limits = limits ?? null;
    this.changed('limits', serial);
  }

  label(serial) {
    const device = this.devices.get(serial);
    return device?.name || serial;
  }
}

// A stored proposal (GET /devices/{serial}.proposal) in the shape of a calibration_result message.
function proposalResult(serial, proposal) {
  return {
    type: 'calibration_result', device: serial, command_id: proposal.command_id == null ? '' : String(proposal.command_id),
    accepted: true, reason: 'none', state: 'proposed', warnings: proposal.warnings ?? 0, axis: proposal.axis,
    centre_mps2: proposal.centre_mps2, quality: proposal.quality_figures ?? {}, t_ns: proposal.t_ns,
    weak: Boolean(proposal.weak), weak_reasons: proposal.weak_reasons ?? [], advice: proposal.advice ?? [],
    zero_action: proposal.zero_action ?? 'kept',
  };
}
