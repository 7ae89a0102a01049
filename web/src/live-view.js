// Live view: one card per surface and a strip chart of the last N seconds (uPlot, redrawn on animation frames).
import uPlot from 'uplot';
import { api } from './api.js';
import { createDial } from './dial.js';
import { age, degrees, element, localTime, STATUS, vector } from './format.js';
import { setZero } from './calibration-view.js';
import { askName, notify, operatorAction } from './ui.js';

const COLOURS = ['#4cc9f0', '#f9c74f', '#f28482', '#90be6d', '#c77dff', '#f8961e', '#43aa8b', '#ff70a6'];
const STALE_DATA_S = 3;  // data older than this is shown as stale

export function colour(index) { return COLOURS[index % COLOURS.length]; }

export class LiveView {
  constructor(root, store) {
    this.root = root;
    this.store = store;
    this.cards = new Map();
    this.selected = new Set();
    this.windowSeconds = 30;
    this.cardGrid = element('div', { class: 'cards', id: 'live-cards' });
    this.empty = element('p', { class: 'empty', text: 'No device has reported yet. Devices appear here when a gateway connects them.' });
    this.windowSelect = element('select', { id: 'strip-window', onchange: () => { this.windowSeconds = Number(this.windowSelect.value); this.drawnVersion = -1; } },
      [10, 30, 60, 120].map((s) => element('option', { value: s, selected: s === this.windowSeconds, text: `${s} s` })));
    this.chartBox = element('div', { class: 'chart', id: 'strip-chart' });
    this.legend = element('div', { class: 'chart-legend', id: 'strip-legend' });
    root.append(
      element('h1', { class: 'visually-hidden', text: 'Live' }),
      this.empty, this.cardGrid,
      element('div', { class: 'panel' },
        element('div', { class: 'row between' },
          element('h2', { text: 'Angle, last seconds (deg)' }),
          element('label', { class: 'inline' }, 'Window ', this.windowSelect)),
        this.legend, this.chartBox),
    );
    this.drawnVersion = -1;
    store.onChange((what, serial) => {
      if (what !== 'device') return;
      this.ensureCard(serial);
      const index = this.plotSerials?.indexOf(serial) ?? -1;
      if (index >= 0 && this.plot.series[index + 1].label !== store.label(serial)) this.rebuildPlot();
    });
    setInterval(() => this.refreshText(), 200);
    new ResizeObserver(() => this.plot?.setSize(this.chartSize())).observe(this.chartBox);
    const frame = () => { this.drawChart(); this.moveNeedles(); requestAnimationFrame(frame); };
    requestAnimationFrame(frame);
  }

  ensureCard(serial) {
    if (this.cards.has(serial)) return;
    const index = this.cards.size;
    const dial = createDial();
    const parts = {
      name: element('h2', { class: 'card-name' }),
      serial: element('div', { class: 'card-serial', text: serial }),
      angle: element('output', { class: 'angle', 'data-testid': 'angle', 'aria-live': 'off' }),
      unit: element('span', { class: 'unit', text: 'deg' }),
      sigma: element('div', { class: 'sigma' }),
      motion: element('span', { class: 'badge', 'data-testid': 'motion' }),
      link: element('span', { class: 'badge', 'data-testid': 'link' }),
      dataAge: element('span', { class: 'meta', 'data-testid': 'age' }),
      axis: element('div', { class: 'meta', 'data-testid': 'axis-quality' }),
      direction: element('div', { class: 'meta', 'data-testid': 'direction' }),
      zero: element('div', { class: 'meta', 'data-testid': 'zero' }),
      proposal: element('div', { class: 'note warn', 'data-testid': 'proposal-note', hidden: true }),
      flags: element('div', { class: 'flags' }),
    };
    const show = element('input', { type: 'checkbox', id: `show-${serial}`, checked: true,
      onchange: () => { if (show.checked) this.selected.add(serial); else this.selected.delete(serial); this.rebuildPlot(); } });
    const card = element('article', { class: 'card', 'data-serial': serial, style: `--accent: ${colour(index)}` },
      element('header', { class: 'card-head' },
        element('div', {}, parts.name, parts.serial),
        element('div', { class: 'row' },
          element('button', { class: 'secondary small', onclick: () => this.zero(serial), 'aria-label': `Set zero of ${serial}`, text: 'Set zero…' }),
          element('button', { class: 'secondary small', onclick: () => this.rename(serial), 'aria-label': `Rename ${serial}`, text: 'Rename' }))),
      element('div', { class: 'readout' },
        element('div', {}, parts.angle, parts.unit, parts.sigma),
        dial.node),
      element('div', { class: 'badges' }, parts.motion, parts.link, parts.dataAge),
      parts.proposal, parts.axis, parts.direction, parts.zero, parts.flags,
      element('label', { class: 'inline small-label', for: `show-${serial}` }, show, ' in chart'));
    this.cards.set(serial, { card, parts, dial, colour: colour(index) });
    this.selected.add(serial);
    this.cardGrid.append(card);
    this.empty.hidden = true;
    this.refreshText();
    this.rebuildPlot();
  }

  zero(serial) {
    return setZero(this.store, serial, (_, command, doneText) => {
      const id = String(command.id);
      this.store.rememberCommand({ ...command, phase: command.state });
      const check = () => {
        const phase = this.store.commands.get(id)?.phase;
        if (phase === 'done') notify(doneText, 'ok');
        else if (phase === 'failed' || phase === 'timed_out') notify(`Zero of ${this.store.label(serial)} ${phase === 'failed' ? 'failed' : 'timed out'}: ${this.store.commands.get(id).message || this.store.commands.get(id).code}.`, 'error');
        else setTimeout(check, 200);
      };
      check();
    });
  }

  async rename(serial) {
    const current = this.store.devices.get(serial)?.name || '';
    const name = await askName(serial, current);
    if (name === null || name === current) return;
    await operatorAction(async () => {
      await api.rename(serial, name);
      this.store.applyRest(await api.device(serial));
      notify(`${serial} is now called “${name || serial}”.`, 'ok');
    });
  }

  refreshText() {
    const now = Date.now();
    for (const [serial, { parts }] of this.cards) {
      const device = this.store.devices.get(serial);
      const calibrated = Boolean(device.axis) || ((device.status ?? 0) & STATUS.axisValid);
      const status = device.status ?? 0;
      // Never a number that means nothing: no axis, or an axis whose angle starts only at the next stop.
      const waiting = calibrated && (status & STATUS.awaitingStop);
      const numeric = calibrated && !waiting;
      parts.name.textContent = device.name || serial;
      parts.serial.hidden = !device.name;
      parts.angle.textContent = !calibrated ? 'no axis: calibrate' : waiting ? 'waiting for a stop' : degrees(device.angle_rad);
      parts.angle.classList.toggle('angle-words', !numeric);
      parts.unit.hidden = !numeric;
      parts.sigma.textContent = numeric && Number.isFinite(device.sigma_rad) ? `± ${degrees(device.sigma_rad, 3)} deg (1σ)` : '';
      const pending = Boolean(device.proposal_pending || device.proposal) || Boolean(status & STATUS.proposalPending);
      parts.proposal.hidden = !pending;
      parts.proposal.textContent = pending ? 'A calibration result waits: the previous axis is in use until you accept it (Calibration tab).' : '';
      parts.direction.textContent = `Positive: ${device.positive_direction || 'not described'}${device.invert ? ' (direction inverted)' : ''}`;
      parts.zero.textContent = !device.zero?.reference_mps2 ? 'Zero: none set'
        : `Zero: ${localTime(device.zero.set_ns, true)} by ${device.zero.set_by || 'unknown'}, raw ${vector(device.zero.reference_mps2, 3)} m/s²`;
      const ageSeconds = device.last_seen_ns ? now / 1000 - device.last_seen_ns / 1e9 : Infinity;
      const stale = ageSeconds > STALE_DATA_S;
      setBadge(parts.motion, device.stationary === undefined || stale ? ['—', ''] : device.stationary ? ['Stationary', 'ok'] : ['Moving', 'warn']);
      const linkUp = device.connected && device.link === 'up';
      setBadge(parts.link, !this.store.serverOnline ? ['Server unreachable', 'bad']
        : linkUp ? [`Link up${device.gateway_id ? ` · ${device.gateway_id}` : ''}`, 'ok'] : ['Link down', 'bad']);
      parts.dataAge.textContent = `data ${age(device.last_seen_ns, now)} old`;
      parts.dataAge.classList.toggle('stale', stale);
      const sigma = device.last_calibration?.result?.quality_figures?.axis_sigma_rad;
      parts.axis.textContent = !calibrated ? 'Not calibrated: use Calibration'
        : `Axis quality: ${Number.isFinite(sigma) ? `σ ${degrees(sigma, 3)} deg` : 'calibrated'}`;
      const flags = [];
      if (status & STATUS.calibrating) flags.push('Calibrating');
      if (status & STATUS.slipSuspected) flags.push('Clamp may have slipped: re-calibrate');
      if (status & STATUS.saturated) flags.push('Sensor saturated');
      if (status & STATUS.stepDetected) flags.push('Step in the reading while still');
      if (calibrated && !(status & STATUS.zeroSet) && device.status !== undefined) flags.push('No zero set');
      parts.flags.textContent = flags.join(' · ');
      this.cards.get(serial).card.classList.toggle('card-stale', stale);
    }
  }

  moveNeedles() {
    for (const [serial, { dial }] of this.cards) {
      const device = this.store.devices.get(serial);
      const status = device.status ?? 0;
      dial.set((device.axis || (status & STATUS.axisValid)) && !(status & STATUS.awaitingStop) ? device.angle_rad : NaN);
    }
  }

  chartSize() {
    const width = Math.max(280, this.chartBox.clientWidth);
    return { width, height: Math.round(Math.min(360, Math.max(200, width * 0.35))) };
  }

  rebuildPlot() {
    this.plot?.destroy();
    this.plotSerials = [...this.cards.keys()].filter((serial) => this.selected.has(serial));
    const series = [{}].concat(this.plotSerials.map((serial) => ({
      label: this.store.label(serial), stroke: this.cards.get(serial).colour, width: 2, spanGaps: true,
      value: (u, v) => (v === null || v === undefined ? '—' : `${v.toFixed(2)} deg`),
    })));
    this.plot = new uPlot({
      ...this.chartSize(), series, legend: { show: true, mount: (u, el) => this.legend.replaceChildren(el) },
      scales: { x: { time: true }, y: { auto: true } }, cursor: { drag: { x: false, y: false } },
      axes: [{ stroke: '#9aa4b2', grid: { stroke: '#2a3240' } }, { stroke: '#9aa4b2', grid: { stroke: '#2a3240' }, label: 'deg', size: 60 }],
      hooks: { draw: [(u) => drawSteps(u, this.steps)] },
    }, [[]].concat(this.plotSerials.map(() => [])), this.chartBox);
    this.drawnVersion = -1;
  }

  // Called on every animation frame: the window slides with the clock, new samples appear as they come.
  drawChart() {
    if (!this.plot || this.root.hidden) return;
    const now_s = Date.now() / 1000;
    const since = now_s - this.windowSeconds;
    if (this.drawnVersion !== this.store.liveVersion) {
      // Samples the device flagged as a step (the reading jumped while still) get a mark on the chart.
      this.steps = [];
      const tables = this.plotSerials.map((serial) => {
        const [times, angles, status] = this.store.devices.get(serial).history.since(since - 1);
        for (let i = 0; i < times.length; i += 1) {
          if (status[i] > 0 && (status[i] & STATUS.stepDetected)) this.steps.push({ t: times[i], deg: (angles[i] * 180) / Math.PI, colour: this.cards.get(serial).colour });
        }
        // A sample without an angle (no axis, or waiting for the first stop) is a gap, not a line at 0 deg.
        return [times, angles.map((a, i) => (status[i] >= 0 && (!(status[i] & STATUS.axisValid) || (status[i] & STATUS.awaitingStop))
          ? null : (a * 180) / Math.PI))];
      });
      this.chartBox.dataset.steps = String(this.steps.length);
      const data = tables.length === 1 ? tables[0] : tables.length ? uPlot.join(tables) : [[]];
      this.plot.setData(data);
      this.drawnVersion = this.store.liveVersion;
    }
    this.plot.setScale('x', { min: since, max: now_s });
  }
}

// Marks the samples flagged step_detected: a line across the plot and a ring at the reading.
function drawSteps(u, steps) {
  if (!steps?.length) return;
  const { ctx } = u;
  ctx.save();
  ctx.strokeStyle = '#f8961e';
  ctx.lineWidth = 2 * devicePixelRatio;
  for (const step of steps) {
    const x = u.valToPos(step.t, 'x', true);
    const y = u.valToPos(step.deg, 'y', true);
    if (!Number.isFinite(x) || !Number.isFinite(y)) continue;
    ctx.beginPath();
    ctx.moveTo(x, u.bbox.top);
    ctx.lineTo(x, u.bbox.top + u.bbox.height);
    ctx.stroke();
    ctx.beginPath();
    ctx.arc(x, y, 5 * devicePixelRatio, 0, 2 * Math.PI);
    ctx.stroke();
  }
  ctx.restore();
}

function setBadge(node, [text, kind]) {
  node.textContent = text;
  node.className = `badge ${kind}`;
}
