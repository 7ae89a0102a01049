// Live view: one card per surface and a strip chart of the last N seconds (uPlot, redrawn on animation frames).
import uPlot from 'uplot';
import { api } from './api.js';
import { createDial } from './dial.js';
import { age, degrees, element, STATUS } from './format.js';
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
      sigma: element('div', { class: 'sigma' }),
      motion: element('span', { class: 'badge', 'data-testid': 'motion' }),
      link: element('span', { class: 'badge', 'data-testid': 'link' }),
      dataAge: element('span', { class: 'meta', 'data-testid': 'age' }),
      axis: element('div', { class: 'meta', 'data-testid': 'axis-quality' }),
      flags: element('div', { class: 'flags' }),
    };
    const show = element('input', { type: 'checkbox', id: `show-${serial}`, checked: true,
      onchange: () => { if (show.checked) this.selected.add(serial); else this.selected.delete(serial); this.rebuildPlot(); } });
    const card = element('article', { class: 'card', 'data-serial': serial, style: `--accent: ${colour(index)}` },
      element('header', { class: 'card-head' },
        element('div', {}, parts.name, parts.serial),
        element('button', { class: 'secondary small', onclick: () => this.rename(serial), 'aria-label': `Rename ${serial}`, text: 'Rename' })),
      element('div', { class: 'readout' },
        element('div', {}, parts.angle, element('span', { class: 'unit', text: 'deg' }), parts.sigma),
        dial.node),
      element('div', { class: 'badges' }, parts.motion, parts.link, parts.dataAge),
      parts.axis, parts.flags,
      element('label', { class: 'inline small-label', for: `show-${serial}` }, show, ' in chart'));
    this.cards.set(serial, { card, parts, dial, colour: colour(index) });
    this.selected.add(serial);
    this.cardGrid.append(card);
    this.empty.hidden = true;
    this.refreshText();
    this.rebuildPlot();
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
      parts.name.textContent = device.name || serial;
      parts.serial.hidden = !device.name;
      parts.angle.textContent = calibrated ? degrees(device.angle_rad) : '—';
      parts.sigma.textContent = calibrated && Number.isFinite(device.sigma_rad) ? `± ${degrees(device.sigma_rad, 3)} deg (1σ)` : '';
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
      const status = device.status ?? 0;
      const flags = [];
      if (status & STATUS.calibrating) flags.push('Calibrating');
      if (status & STATUS.slipSuspected) flags.push('Clamp may have slipped: re-calibrate');
      if (status & STATUS.saturated) flags.push('Sensor saturated');
      if (calibrated && !(status & STATUS.zeroSet) && device.status !== undefined) flags.push('No zero set');
      parts.flags.textContent = flags.join(' · ');
      this.cards.get(serial).card.classList.toggle('card-stale', stale);
    }
  }

  moveNeedles() {
    for (const [serial, { dial }] of this.cards) {
      const device = this.store.devices.get(serial);
      dial.set(device.axis || ((device.status ?? 0) & STATUS.axisValid) ? device.angle_rad : NaN);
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
    }, [[]].concat(this.plotSerials.map(() => [])), this.chartBox);
    this.drawnVersion = -1;
  }

  // Called on every animation frame: the window slides with the clock, new samples appear as they come.
  drawChart() {
    if (!this.plot || this.root.hidden) return;
    const now_s = Date.now() / 1000;
    const since = now_s - this.windowSeconds;
    if (this.drawnVersion !== this.store.liveVersion) {
      const tables = this.plotSerials.map((serial) => {
        const [times, angles] = this.store.devices.get(serial).history.since(since - 1);
        return [times, angles.map((a) => (a * 180) / Math.PI)];
      });
      const data = tables.length === 1 ? tables[0] : tables.length ? uPlot.join(tables) : [[]];
      this.plot.setData(data);
      this.drawnVersion = this.store.liveVersion;
    }
    this.plot.setScale('x', { min: since, max: now_s });
  }
}

function setBadge(node, [text, kind]) {
  node.textContent = text;
  node.className = `badge ${kind}`;
}
