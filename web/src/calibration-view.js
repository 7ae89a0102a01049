// Calibration view: start Algorithm A1 remotely, follow positions 1-2-3, then the device's PROPOSAL: its quality
// figures (green when sound, amber when weak, with the advice in words), Accept / Discard (weak: "Accept anyway"),
// the zero choice; zero (tare), the positive direction (invert) and its label.
import { api } from './api.js';
import { adviceTexts, degrees, element, localTime, rejectionText, vector } from './format.js';
import { confirmAction, notify, operatorAction } from './ui.js';

// Asks for a confirmation naming the surface, then zeroes it. Shared by this tab and the live cards.
export async function setZero(store, serial, follow) {
  const ok = await confirmAction(`Take the present position of ${store.label(serial)} as 0.00 deg? `
    + 'Every angle from now on is measured from here.', 'Set zero');
  if (!ok) return;
  await operatorAction(async () => {
    const command = await api.command(serial, 'zero');
    notify(`Zero requested for ${store.label(serial)}.`, 'info');  // before follow(): it may report done at once
    follow(serial, command, `${store.label(serial)} is zeroed: it reads 0.00 deg here.`);
  });
}

const CALIBRATION_TIMEOUT_MS = 120000;
const FINAL = new Set(['done', 'failed', 'timed_out']);

export class CalibrationView {
  constructor(root, store) {
    this.root = root;
    this.store = store;
    this.panels = new Map();
    this.list = element('div', { class: 'calibration-list' });
    root.append(
      element('h1', { class: 'visually-hidden', text: 'Calibration' }),
      element('p', { class: 'hint', text: 'Calibration finds the hinge axis from three still positions of the surface: '
        + 'press Calibrate, then move the surface to three different deflections and hold it still at each for about two seconds.' }),
      this.list);
    store.onChange((what, serial) => { if (serial) { this.ensurePanel(serial); this.render(serial); } });
  }

  ensurePanel(serial) {
    if (this.panels.has(serial)) return;
    const parts = {
      title: element('h2'),
      current: element('p', { class: 'meta' }),
      calibrate: element('button', { 'data-testid': 'calibrate', onclick: () => this.start(serial), text: 'Calibrate' }),
      cancel: element('button', { class: 'secondary', hidden: true, onclick: () => this.cancel(serial), text: 'Cancel calibration' }),
      zero: element('button', { class: 'secondary', 'data-testid': 'zero', onclick: () => this.zero(serial), text: 'Set zero…' }),
      invert: element('input', { type: 'checkbox', id: `invert-${serial}`, 'data-testid': 'invert', onchange: (event) => this.setInvert(serial, event.target) }),
      direction: element('input', { type: 'text', id: `direction-${serial}`, maxlength: '64', 'data-testid': 'direction', placeholder: 'e.g. trailing edge down' }),
      saveDirection: element('button', { class: 'secondary', onclick: () => this.saveDirection(serial), text: 'Save' }),
      zeroInfo: element('p', { class: 'meta', 'data-testid': 'zero-info' }),
      steps: element('ol', { class: 'steps', 'aria-label': 'Captured positions' }),
      instruction: element('p', { class: 'instruction', 'data-testid': 'instruction', 'aria-live': 'polite' }),
      command: element('p', { class: 'meta', 'data-testid': 'command-phase' }),
      result: element('div', { class: 'result', 'data-testid': 'result', hidden: true }),
    };
    const panel = element('article', { class: 'panel calibration', 'data-serial': serial },
      element('header', { class: 'row between' }, element('div', {}, parts.title, parts.current),
        element('div', { class: 'row' }, parts.calibrate, parts.cancel, parts.zero)),
      element('div', { class: 'row settings' },
        element('label', { class: 'inline', for: `invert-${serial}` }, parts.invert, ' Invert the positive direction'),
        element('label', { class: 'inline', for: `direction-${serial}` }, 'A positive angle means ', parts.direction),
        parts.saveDirection),
      parts.zeroInfo,
      parts.steps, parts.instruction, parts.command, parts.result);
    this.panels.set(serial, { panel, parts, directionShown: null });
    this.list.append(panel);
  }

  async start(serial) {
    const calibration = this.store.calibration(serial);
    await operatorAction(async () => {
      const command = await api.command(serial, 'calibrate', {}, CALIBRATION_TIMEOUT_MS);
      calibration.commandId = String(command.id);
      // The live socket can deliver the device's progress and the command's later states before this reply
      // arrives; those are newer than the reply and must not be overwritten by it.
      if (!calibration.progress?.active) {
        calibration.progress = { active: true, positions_captured: 0, positions_needed: 3, stationary: false, pending: true };
        calibration.result = null;
      }
      this.store.rememberCommand({ ...command, phase: command.state });
      this.render(serial);
    });
  }

  async cancel(serial) {
    await operatorAction(async () => { await api.command(serial, 'cancel_calibration'); });
  }

  zero(serial) { return setZero(this.store, serial, (...args) => this.follow(...args)); }

  async setInvert(serial, box) {
    const invert = box.checked;
    await operatorAction(async () => {
      const command = await api.command(serial, 'set_config', { invert });
      this.follow(serial, command, `${this.store.label(serial)}: the positive direction is ${invert ? 'inverted' : 'the default again'}.`);
    });
  }

  async saveDirection(serial) {
    const entry = this.panels.get(serial);
    const label = entry.parts.direction.value.trim();
    await operatorAction(async () => {
      this.store.applyRest(await api.setDirection(serial, label));
      entry.directionShown = null;
      notify(label ? `${this.store.label(serial)}: a positive angle means “${label}”.` : `${this.store.label(serial)}: no words for the positive direction.`, 'ok');
    });
  }

  async answer(serial, kind, args, doneText) {
    await operatorAction(async () => {
      const command = await api.command(serial, kind, args);
      notify(kind === 'discard_calibration' ? 'Discarding the proposed axis…' : 'Applying the proposed axis…', 'info');
      this.follow(serial, command, doneText);
    });
  }

  render(serial) {
    const entry = this.panels.get(serial);
    if (!entry) return;
    const { parts } = entry;
    const device = this.store.devices.get(serial);
    const calibration = this.store.calibration(serial);
    const progress = calibration.progress;
    const result = calibration.result;
    const command = calibration.commandId ? this.store.commands.get(calibration.commandId) : null;
    const phase = command?.phase ?? command?.state;
    const commandFailed = phase === 'failed' || phase === 'timed_out';
    const active = Boolean(progress?.active) && !result && !commandFailed;

    parts.title.textContent = device.name ? `${device.name} (${serial})` : serial;
    parts.invert.checked = Boolean(device.invert);
    if (entry.directionShown !== (device.positive_direction ?? '') && document.activeElement !== parts.direction) {
      parts.direction.value = device.positive_direction ?? '';
      entry.directionShown = device.positive_direction ?? '';
    }
    parts.zeroInfo.textContent = zeroText(device);
    parts.current.textContent = device.axis
      ? `Axis v in B ${vector(device.axis)}${device.last_calibration?.t_ns ? `, calibrated ${localTime(device.last_calibration.t_ns, true)}` : ''}`
      : 'Not calibrated yet.';
    parts.calibrate.hidden = active;
    parts.cancel.hidden = !active;
    parts.calibrate.textContent = result && !result.accepted ? 'Try again' : 'Calibrate';

    const needed = progress?.positions_needed ?? 3;
    const captured = result?.accepted || result?.state === 'discarded' || result?.state === 'expired' ? needed : progress?.positions_captured ?? 0;
    parts.steps.hidden = !progress;
    parts.steps.replaceChildren(...Array.from({ length: needed }, (_, i) => {
      const state = i < captured ? 'done' : i === captured && active ? 'current' : '';
      return element('li', { class: `step ${state}`, 'data-state': state || 'waiting' },
        element('span', { class: 'step-number', text: String(i + 1) }),
        element('span', { text: i < captured ? `Position ${i + 1} captured` : `Position ${i + 1}` }));
    }));

    let instruction = '';
    if (active && progress.pending) instruction = 'Starting calibration on the device…';
    else if (active) {
      instruction = progress.stationary
        ? `Hold still: capturing position ${Math.min(captured + 1, needed)} of ${needed}.`
        : `Move the surface to position ${Math.min(captured + 1, needed)} of ${needed}, then hold it still.`;
    } else if (result?.state === 'proposed') {
      instruction = 'Calibration finished: an axis is proposed. The device still measures with its previous axis and zero until you accept it.';
    } else if (result?.state === 'applied') instruction = 'The device measures about the new axis now.';
    else if (commandFailed && !result) instruction = `The calibration command ${phase === 'timed_out' ? 'timed out' : 'failed'}: ${command.message || command.code || 'no answer from the device'}.`;
    parts.instruction.textContent = instruction;
    parts.instruction.className = `instruction ${active && progress.stationary ? 'hold' : ''} ${commandFailed ? 'bad' : ''}`;
    parts.command.textContent = command && !result ? `Command ${calibration.commandId}: ${phaseText(phase)}` : '';

    this.renderResult(serial, entry, result);
    this.trackFollowUps(serial, calibration);
  }

  renderResult(serial, entry, result) {
    const { parts } = entry;
    parts.result.hidden = !result;
    // Rebuilt only for a new result: a status change must not reset the operator's zero choice.
    if (!result || entry.renderedResult === result) return;
    entry.renderedResult = result;
    const zeroWords = result.zero_action === 'set_at_first_position' ? 'The zero is now the first calibration stop.' : 'The zero was kept.';
    if (result.state === 'applied') {
      parts.result.className = 'result accepted';
      parts.result.dataset.state = 'applied';
      parts.result.replaceChildren(element('h3', { text: 'New axis applied' }),
        element('p', { 'data-testid': 'outcome', text: `${this.store.label(serial)} measures about axis ${vector(result.axis)} now. ${zeroWords}` }));
      return;
    }
    if (result.state === 'discarded' || result.state === 'expired') {
      parts.result.className = 'result rejected';
      parts.result.dataset.state = result.state;
      parts.result.replaceChildren(element('h3', { text: result.state === 'discarded' ? 'Proposal discarded' : 'Proposal expired' }),
        element('p', { 'data-testid': 'outcome', text: `${result.state === 'expired' ? 'Nobody answered the proposal in time. ' : ''}`
          + 'The previous axis and zero are in use, as before the calibration.' }));
      return;
    }
    if (result.state === 'rejected') {
      parts.result.className = 'result rejected';
      parts.result.replaceChildren(
        element('h3', { text: 'Calibration rejected' }),
        element('p', { 'data-testid': 'rejection', text: rejectionText(result.reason) }),
        element('p', { class: 'meta', text: 'The previous axis (if any) is still in use.' }));
      return;
    }
    const q = result.quality ?? {};
    const rows = [
      ['Axis v in B', vector(result.axis)],
      ['Axis direction 1σ', Number.isFinite(q.axis_sigma_rad) ? `${degrees(q.axis_sigma_rad, 4)} deg` : '—'],
      ['Plane residual', `${(q.plane_residual_mps2 * 1000).toFixed(2)} mm/s²`],
      ['Spread of positions', `${degrees(q.spread_rad, 1)} deg`],
      ['Axis elevation', `${degrees(q.elevation_rad, 2)} deg`],
      ['Gyro vs gravity axis', q.gyro_axis_angle_rad < 0 ? 'not available' : `${degrees(q.gyro_axis_angle_rad, 3)} deg`],
      ['Positions used', String(q.positions_used ?? '—')],
    ];
    // A proposal: the device still uses its previous axis; nothing changes until the operator answers.
    const weak = Boolean(result.weak);
    const advice = adviceTexts(result);
    const resetZero = element('input', { type: 'checkbox', id: `reset-zero-${serial}`, 'data-testid': 'reset-zero' });
    const label = this.store.label(serial);
    const accept = (acceptWeak) => this.answer(serial, 'accept_calibration', { accept_weak: acceptWeak, reset_zero: resetZero.checked },
      `${label} measures about the new axis now. ${resetZero.checked ? 'The zero is the first calibration stop.' : 'The zero was kept.'}`);
    parts.result.className = `result proposal ${weak ? 'weak' : 'sound'}`;
    parts.result.dataset.state = 'proposed';
    parts.result.dataset.quality = weak ? 'weak' : 'sound';
    parts.result.replaceChildren(
      element('h3', { text: weak ? 'Weak axis proposed: check before accepting' : 'Axis proposed: quality is good' }),
      element('p', { class: 'meta', text: 'Not in use yet: the device measures with its previous axis and zero until you accept.' }),
      element('dl', { class: 'figures' }, rows.map(([k, v]) => [element('dt', { text: k }), element('dd', { text: v })])),
      ...(advice.length ? [element('ul', { class: weak ? 'advice warn-text' : 'advice', 'data-testid': 'advice' }, advice.map((text) => element('li', { text })))] : []),
      element('label', { class: 'inline', for: `reset-zero-${serial}` }, resetZero,
        ' Also set the zero at the first calibration stop (otherwise the present zero is kept)'),
      element('div', { class: 'row' },
        weak
          ? element('button', { class: 'warn', 'data-testid': 'accept-anyway', text: 'Accept anyway', onclick: () => accept(true) })
          : element('button', { 'data-testid': 'accept', text: 'Accept', onclick: () => accept(false) }),
        element('button', { class: 'secondary', 'data-testid': 'discard', text: 'Discard',
          onclick: () => this.answer(serial, 'discard_calibration', {}, `${label} keeps its previous axis and zero.`) })));
  }

  // Commands after which only a notice is due (zero, set_axis): report each once it is final.
  follow(serial, command, doneText, onDone = () => {}) {
    const calibration = this.store.calibration(serial);
    calibration.followUps = calibration.followUps ?? new Map();
    calibration.followUps.set(String(command.id), { kind: command.kind, doneText, onDone });
    this.store.rememberCommand({ ...command, phase: command.state });
    this.trackFollowUps(serial, calibration);  // its final state may have come over the live socket already
  }

  trackFollowUps(serial, calibration) {
    for (const [id, followUp] of calibration.followUps ?? []) {
      const command = this.store.commands.get(id);
      if (!FINAL.has(command?.phase)) continue;
      calibration.followUps.delete(id);
      if (command.phase === 'done') {
        followUp.onDone();
        notify(followUp.doneText, 'ok');
      } else {
        notify(`${followUp.kind} of ${this.store.label(serial)} ${command.phase === 'timed_out' ? 'timed out' : 'failed'}: ${command.message || command.code}.`, 'error');
      }
    }
  }
}

function zeroText(device) {
  const zero = device.zero;
  if (!zero?.reference_mps2) return 'No zero set.';
  const who = zero.set_by ? ` by ${zero.set_by}` : '';
  return `Zero set ${localTime(zero.set_ns, true)}${who}, at the raw position ${vector(zero.reference_mps2, 3)} m/s².`;
}

function phaseText(phase) {
  return { pending: 'waiting to be sent', sent: 'sent to the gateway', acknowledged: 'running on the device', done: 'done',
    failed: 'failed', timed_out: 'timed out' }[phase] ?? phase ?? '';
}
