// Live view: the strip chart first (so it is in the first screenful, also on a phone), then one card per surface.
// The chart follows the last N seconds (uPlot, redrawn on animation frames), can be paused (the buffer keeps
// filling) or show a stored span of the selected devices (min/max downsampled at the plot's pixel width).
import uPlot from 'uplot';
import { api } from './api.js';
import { angleSeries, colour, eventMarkers, markerPlugin, plotDegrees, themedAxes, timeSeries, utcDate } from './chart-kit.js';
import { createDial } from './dial.js';
import { age, degrees, element, localTime, STATUS, statusNames, utcTime, vector } from './format.js';
import { setZero } from './calibration-view.js';
import { drawLimits, editLimits, isOpenAlarm, limitState, limitsText, rangeWithLimits, rateState } from './limits.js';
import { askName, notify, operatorAction } from './ui.js';

const STALE_DATA_S = 3;  // data older than this is shown as stale
const LIVE_WINDOWS_S = [10, 30, 60, 120];
const HISTORY_RANGES_S = { '5min': 300, '1h': 3600, '24h': 86400 };
export const POINTS_PER_PIXEL = 2;  // min/max downsampling: a minimum and a maximum per pixel column

export class LiveView {
  constructor(root, store, feed, openEvent) {
    this.root = root;
    this.store = store;
    this.feed = feed;
    this.openEvent = openEvent;
    this.cards = new Map();
    this.selected = new Set();
    this.windowSeconds = 30;
    this.paused = null;  // the x span frozen by Pause, seconds
    this.history = null;  // { from_s, to_s } while a stored span is shown
    this.cardGrid = element('div', { class: 'cards', id: 'live-cards' });
    this.empty = element('p', { class: 'empty', id: 'live-empty' });
    this.setEmptyText(null);
    this.rangeSelect = element('select', { id: 'strip-window', onchange: () => this.rangeChanged() },
      LIVE_WINDOWS_S.map((s) => element('option', { value: s, selected: s === this.windowSeconds, text: `live, last ${s} s` })),
      element('option', { value: '5min', text: 'last 5 min' }), element('option', { value: '1h', text: 'last 1 h' }),
      element('option', { value: '24h', text: 'last 24 h' }), element('option', { value: 'custom', text: 'custom (UTC)…' }));
    this.pauseButton = element('button', { class: 'secondary small', id: 'live-pause', type: 'button', 'aria-pressed': 'false', text: 'Pause', onclick: () => this.togglePause() });
    this.customFrom = element('input', { id: 'range-from', type: 'datetime-local', step: '1' });
    this.customTo = element('input', { id: 'range-to', type: 'datetime-local', step: '1' });
    this.custom = element('form', { class: 'row custom-range', hidden: true, onsubmit: (event) => { event.preventDefault(); this.showCustom(); } },
      element('label', { class: 'inline', for: 'range-from' }, 'From (UTC) ', this.customFrom),
      element('label', { class: 'inline', for: 'range-to' }, 'to (UTC) ', this.customTo),
      element('button', { class: 'small', type: 'submit', id: 'range-show', text: 'Show' }));
    this.title = element('h2', { id: 'strip-title', text: 'Angle, live (deg)' });
    this.chartBox = element('div', { class: 'chart', id: 'strip-chart' });
    this.legend = element('div', { class: 'chart-legend', id: 'strip-legend' });
    root.append(
      element('h1', { class: 'visually-hidden', text: 'Live' }),
      element('div', { class: 'panel chart-panel' },
        element('div', { class: 'row between' }, this.title,
          element('div', { class: 'row' }, element('label', { class: 'inline', for: 'strip-window' }, 'Range ', this.rangeSelect), this.pauseButton)),
        this.custom, this.chartBox, this.legend),
      this.empty, this.cardGrid,
    );
    this.drawnVersion = -1;
    store.onChange((what, serial) => {
      if (what === 'limits') this.drawnVersion = -1;  // setData again: the y range takes the limits in
      if (what !== 'device') return;
      this.ensureCard(serial);
      const index = this.plotSerials?.indexOf(serial) ?? -1;
      if (index >= 0 && this.plot.series[index + 1].label !== store.label(serial)) this.rebuildPlot();
    });
    feed.listeners.add(() => { this.markers = null; this.plot?.redraw(false); });
    setInterval(() => this.refreshText(), 200);
    new ResizeObserver(() => this.plot?.setSize(this.chartSize())).observe(this.chartBox);
    const frame = () => { this.drawChart(); this.moveNeedles(); requestAnimationFrame(frame); };
    requestAnimationFrame(frame);
  }

  // What the page says while no card is there: nothing reported yet, or why there is no connection.
  setEmptyText(text) {
    this.empty.textContent = text ?? 'No device has reported yet. Devices appear here when a gateway connects them.';
  }

  // max_points for a span drawn across the plot: two per pixel column, never more.
  maxPoints() { return POINTS_PER_PIXEL * Math.round(this.plot?.bbox.width / devicePixelRatio || this.chartSize().width); }

  // The strip chart starts filled: the live window from the store, at the plot's resolution.
  async fill(serial) {
    const seconds = Math.max(this.windowSeconds, 10);
    this.store.applyHistory(serial, await api.recent(serial, seconds, this.maxPoints()));
  }

  rangeChanged() {
    const value = this.rangeSelect.value;
    this.custom.hidden = value !== 'custom';
    if (value === 'custom') return;
    if (HISTORY_RANGES_S[value]) {
      const to_s = Date.now() / 1000;
      this.showHistory(to_s - HISTORY_RANGES_S[value], to_s);
      return;
    }
    this.history = null;
    this.windowSeconds = Number(value);
    this.title.textContent = 'Angle, live (deg)';
    this.pauseButton.disabled = false;
    this.drawnVersion = -1;
    operatorAction(() => Promise.all(this.plotSerials.map((serial) => this.fill(serial))));
  }

  showCustom() {
    const from = Date.parse(`${this.customFrom.value}Z`);
    const to = Date.parse(`${this.customTo.value}Z`);
    if (!Number.isFinite(from) || !Number.isFinite(to) || !(to > from)) {
      notify('Give a UTC start and an end after it.', 'error');
      return;
    }
    this.showHistory(from / 1000, to / 1000);
  }

  // A stored span of every device in the chart, downsampled by the server to the plot's width.
  async showHistory(from_s, to_s) {
    this.setPaused(false);
    this.history = { from_s, to_s };
    this.pauseButton.disabled = true;
    this.title.textContent = `Angle, ${utcTime(from_s * 1000)} – ${utcTime(to_s * 1000)} (deg)`;
    const maxPoints = this.maxPoints();
    this.chartBox.dataset.maxPoints = String(maxPoints);
    await operatorAction(async () => {
      const answers = await Promise.all(this.plotSerials.map(async (serial) => ({ ...(await api.range(serial, from_s * 1e9, to_s * 1e9, maxPoints)), serial })));
      if (this.history?.from_s !== from_s) return;  // another range was chosen meanwhile
      const tables = answers.map((answer) => {
        const series = answer.series?.[0] ?? { t_ns: [], angle_rad: [] };
        const unknown = this.hasNoAxis(answer.serial) ? 0 : undefined;
        return [series.t_ns.map((t) => t / 1e9), series.angle_rad.map((a, i) => plotDegrees(a, series.status?.[i] ?? unknown))];
      });
      this.plot.setData(tables.length === 1 ? tables[0] : tables.length ? uPlot.join(tables) : [[]], false);
      this.plot.setScale('x', { min: from_s, max: to_s });
      this.chartBox.dataset.points = String(tables.reduce((sum, [t]) => sum + t.length, 0));
    });
  }

  togglePause() { this.setPaused(!this.paused); }

  setPaused(paused) {
    const now_s = Date.now() / 1000;
    this.paused = paused ? { min: now_s - this.windowSeconds, max: now_s } : null;
    this.pauseButton.textContent = paused ? 'Resume' : 'Pause';
    this.pauseButton.setAttribute('aria-pressed', String(paused));
    this.chartBox.dataset.paused = String(paused);
    this.drawnVersion = -1;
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
      proposal: element('div', { class: 'note warn line invisible', 'data-testid': 'proposal-note' }),
      flags: element('div', { class: 'flags line', 'data-testid': 'flags' }),
      limits: element('div', { class: 'meta', 'data-testid': 'limits' }),
      alarm: element('div', { class: 'alarm line', 'data-testid': 'alarm' }),
    };
    const show = element('input', { type: 'checkbox', id: `show-${serial}`, checked: true,
      onchange: () => { if (show.checked) this.selected.add(serial); else this.selected.delete(serial); this.rebuildPlot(); } });
    const card = element('article', { class: 'card', 'data-serial': serial },
      element('header', { class: 'card-head' },
        element('div', {}, parts.name, parts.serial),
        element('div', { class: 'row' },
          element('button', { class: 'secondary small', onclick: () => this.zero(serial), 'aria-label': `Set zero of ${serial}`, text: 'Set zero…' }),
          element('button', { class: 'secondary small', onclick: () => this.rename(serial), 'aria-label': `Rename ${serial}`, text: 'Rename' }),
          element('button', { class: 'secondary small', onclick: () => editLimits(this.store, serial), 'aria-label': `Limits of ${serial}`, text: 'Limits…' }))),
      element('div', { class: 'readout' },
        element('div', {}, parts.angle, parts.unit, parts.sigma),
        dial.node),
      element('div', { class: 'badges' }, parts.motion, parts.link, parts.dataAge),
      parts.proposal, parts.axis, parts.direction, parts.zero, parts.limits, parts.flags, parts.alarm,
      element('label', { class: 'inline small-label', for: `show-${serial}` }, show, ' in chart'));
    card.style.setProperty('--accent', colour(index));  // CSSOM, not a style attribute: allowed by the CSP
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
    let worst = 0;
    for (const [serial, { parts }] of this.cards) {
      const device = this.store.devices.get(serial);
      const calibrated = Boolean(device.axis) || ((device.status ?? 0) & STATUS.axisValid);
      const status = device.status ?? 0;
      // Never a number that means nothing: no axis, or an axis whose angle starts only at the next stop.
      const waiting = calibrated && (status & STATUS.awaitingStop);
      const numeric = calibrated && !waiting;
      parts.name.textContent = device.name || serial;
      parts.serial.classList.toggle('invisible', !device.name);
      parts.angle.textContent = !calibrated ? 'no axis: calibrate' : waiting ? 'waiting for a stop' : degrees(device.angle_rad);
      parts.angle.classList.toggle('angle-words', !numeric);
      parts.unit.classList.toggle('invisible', !numeric);
      parts.sigma.textContent = numeric && Number.isFinite(device.sigma_rad) ? `± ${degrees(device.sigma_rad, 3)} deg (1σ)` : '';
      const pending = Boolean(device.proposal_pending || device.proposal) || Boolean(status & STATUS.proposalPending);
      // Shown or not, the note keeps its line: the card's height never changes with its state.
      parts.proposal.classList.toggle('invisible', !pending);
      parts.proposal.textContent = 'A calibration result waits: the previous axis is in use until you accept it (Calibration tab).';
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
      // Every bit set, by its protocol name, for the one who hovers (the text shows only what needs acting on).
      const bits = device.status !== undefined ? `status bits: ${statusNames(status).join(', ') || 'none'}` : '';
      parts.flags.title = [parts.flags.textContent, bits].filter(Boolean).join('\n');
      parts.limits.textContent = limitsText(device.limits);
      // Amber inside the warning band, red beyond a limit or too fast: only for an angle that means something.
      const travel = numeric && !stale ? limitState(device.limits, device.angle_rad) : null;
      const state = numeric && !stale && rateState(device.limits, device.rate_radps) === 'over' ? 'over' : travel;
      const card = this.cards.get(serial).card;
      card.classList.toggle('limit-near', state === 'near');
      card.classList.toggle('limit-over', state === 'over');
      card.dataset.limit = state ?? '';
      worst = Math.max(worst, { near: 1, over: 2 }[state] ?? 0);
      const alarms = this.feed.events.filter((e) => e.device === serial && isOpenAlarm(e));
      parts.alarm.textContent = alarms.length ? `Alarm: ${alarms.length} not acknowledged (Events)` : '';
      this.cards.get(serial).card.classList.toggle('card-stale', stale);
    }
    // The tab's title says it too, for a browser tab in the background.
    document.title = ['RAMS dashboard', 'Limit near · RAMS', 'LIMIT PASSED · RAMS'][worst];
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
    // Short screens (a laptop at 768 px, a phone) keep the cards' first row in view under the chart.
    return { width, height: Math.round(Math.min(360, 0.42 * innerHeight, Math.max(180, width * 0.35))) };
  }

  rebuildPlot() {
    this.plot?.destroy();
    this.plotSerials = [...this.cards.keys()].filter((serial) => this.selected.has(serial));
    const series = [timeSeries].concat(this.plotSerials.map((serial) => angleSeries(this.store.label(serial), this.cards.get(serial).colour, 2)));
    const markers = () => {
      if (this.markers?.version !== this.feed.version) this.markers = { version: this.feed.version, list: eventMarkers(this.feed.events, this.plotSerials) };
      return this.markers.list;
    };
    this.plot = new uPlot({
      ...this.chartSize(), series, legend: { show: true, mount: (u, el) => this.legend.replaceChildren(el) },
      scales: { x: { time: true }, y: { range: (u, min, max) => rangeWithLimits(min, max, this.limitEntries()) } },
      cursor: { drag: { x: false, y: false } },
      axes: themedAxes(), tzDate: utcDate,
      plugins: [markerPlugin(markers, this.openEvent)],
      hooks: { draw: [(u) => drawLimits(u, this.limitEntries()), (u) => drawSteps(u, this.steps)] },
    }, [[]].concat(this.plotSerials.map(() => [])), this.chartBox);
    this.markers = null;
    this.drawnVersion = -1;
    if (this.history) this.showHistory(this.history.from_s, this.history.to_s);
  }

  hasNoAxis(serial) {
    const device = this.store.devices.get(serial);
    return !device?.axis && !((device?.status ?? 0) & STATUS.axisValid);
  }

  limitEntries() {
    return (this.plotSerials ?? []).map((serial) => ({ limits: this.store.devices.get(serial)?.limits, colour: this.cards.get(serial).colour }));
  }

  // Called on every animation frame: the window slides with the clock, new samples appear as they come. Paused, the
  // frozen span stays (the store keeps every sample that arrives); a stored span is drawn once, by showHistory.
  drawChart() {
    if (!this.plot || this.root.hidden || this.history) return;
    const now_s = this.paused ? this.paused.max : Date.now() / 1000;
    const since = now_s - this.windowSeconds;
    if (this.drawnVersion !== this.store.liveVersion && !(this.paused && this.drawnVersion !== -1)) {
      // Samples the device flagged as a step (the reading jumped while still) get a mark on the chart.
      this.steps = [];
      const tables = this.plotSerials.map((serial) => {
        const [times, angles, status] = this.store.devices.get(serial).history.since(since - 1, this.paused ? now_s : Infinity);
        for (let i = 0; i < times.length; i += 1) {
          if (status[i] > 0 && (status[i] & STATUS.stepDetected)) this.steps.push({ t: times[i], deg: (angles[i] * 180) / Math.PI, colour: this.cards.get(serial).colour });
        }
        // Downsampled history has no status (-1): for a device without an axis now it is no angle either.
        const unknown = this.hasNoAxis(serial) ? 0 : -1;
        return [times, angles.map((a, i) => plotDegrees(a, status[i] < 0 ? unknown : status[i]))];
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
