// Tests view: start/stop a named test with surfaces and metadata, list of stored tests,
// history plot whose zoom refetches detail from the server (max_points = 2 x plot width: min/max per pixel),
// the test's events as markers, CSV download of exactly the span shown.
import uPlot from 'uplot';
import { api, exportUrl } from './api.js';
import { angleSeries, colour, eventMarkers, markerPlugin, plotDegrees, themedAxes, timeSeries, utcDate } from './chart-kit.js';
import { duration, element, localTime, preciseTime } from './format.js';
import { drawLimits, rangeWithLimits } from './limits.js';
import { POINTS_PER_PIXEL } from './live-view.js';
import { notify, operatorAction } from './ui.js';

const REFRESH_MS = 5000;

export class TestsView {
  constructor(root, store, feed, openEvent) {
    this.root = root;
    this.store = store;
    this.feed = feed;
    this.openEvent = openEvent;
    this.tests = [];
    this.form = this.buildForm();
    this.tableBody = element('tbody');
    this.detail = element('div', { class: 'panel', id: 'test-detail', hidden: true });
    root.append(
      element('h1', { class: 'visually-hidden', text: 'Tests' }),
      this.form,
      element('div', { class: 'panel' },
        element('div', { class: 'row between' }, element('h2', { text: 'Stored tests' }),
          element('button', { class: 'secondary', onclick: () => this.refresh(), text: 'Refresh' })),
        element('div', { class: 'table-wrap' }, element('table', { class: 'tests', id: 'test-table' },
          element('thead', {}, element('tr', {}, ['Name', 'Aircraft', 'Operator', 'Surfaces', 'Started', 'Length', 'State', ''].map((h) => element('th', { scope: 'col', text: h })))),
          this.tableBody))),
      this.detail);
    store.onChange((what) => { if (what === 'device') this.renderSurfaces(); });
    feed.listeners.add(() => { this.markers = null; this.plot?.redraw(false); });
    this.refreshTimer = setInterval(() => { if (!root.hidden) this.refresh(); }, REFRESH_MS);
  }

  buildForm() {
    const field = (id, label, attributes = {}) => element('div', { class: 'field' },
      element('label', { for: id, text: label }), element('input', { id, name: id, ...attributes }));
    this.surfaceBox = element('fieldset', { class: 'surfaces' }, element('legend', { text: 'Surfaces' }));
    const form = element('form', { class: 'panel', id: 'test-form', onsubmit: (event) => { event.preventDefault(); this.start(); } },
      element('h2', { text: 'Start a test' }),
      element('div', { class: 'grid' },
        field('test-name', 'Test name', { required: true, maxlength: 128, placeholder: 'e.g. elevator sweep 1' }),
        field('test-aircraft', 'Aircraft', { maxlength: 128, placeholder: 'e.g. D-EABC' }),
        field('test-operator', 'Operator', { maxlength: 128, placeholder: 'default: the token’s name' }),
        field('test-notes', 'Notes', { maxlength: 1024 })),
      this.surfaceBox,
      element('div', { class: 'row' }, element('button', { type: 'submit', id: 'test-start', text: 'Start test' })));
    return form;
  }

  renderSurfaces() {
    const existing = new Set([...this.surfaceBox.querySelectorAll('[data-serial]')].map((n) => n.dataset.serial));
    for (const serial of this.store.devices.keys()) {
      if (existing.has(serial)) continue;
      const id = `surface-${serial}`;
      this.surfaceBox.append(element('div', { class: 'surface-row', 'data-serial': serial },
        element('input', { type: 'checkbox', id, checked: true }),
        element('label', { for: id, text: serial }),
        element('input', { type: 'text', 'aria-label': `Surface name of ${serial}`, class: 'surface-name', placeholder: 'surface, e.g. left elevator',
          value: this.store.devices.get(serial).name || '', maxlength: 128 })));
    }
  }

  async start() {
    const value = (id) => this.form.querySelector(`#${id}`).value.trim();
    const surfaces = [...this.surfaceBox.querySelectorAll('.surface-row')]
      .filter((row) => row.querySelector('input[type=checkbox]').checked)
      .map((row) => ({ device: row.dataset.serial, surface: row.querySelector('.surface-name').value.trim() || this.store.label(row.dataset.serial) }));
    if (!surfaces.length) { notify('Select at least one surface for the test.', 'error'); return; }
    const body = { name: value('test-name'), aircraft: value('test-aircraft'), notes: value('test-notes'), surfaces };
    if (value('test-operator')) body.operator = value('test-operator');
    await operatorAction(async () => {
      const test = await api.createTest(body);
      notify(`Test “${test.name}” started.`, 'ok');
      this.form.querySelector('#test-name').value = '';
      await this.refresh();
    });
  }

  async stop(test) {
    await operatorAction(async () => {
      await api.stopTest(test.id);
      notify(`Test “${test.name}” stopped.`, 'ok');
      await this.refresh();
      if (this.openTest?.id === test.id) this.open(test.id);
    });
  }

  async refresh() {
    await operatorAction(async () => {
      const answer = await api.tests();
      const text = JSON.stringify(answer.tests ?? []);
      const running = (answer.tests ?? []).some((test) => test.state === 'running');
      if (text === this.testsText && !running) return;  // unchanged: keep the table (and the keyboard focus in it)
      this.testsText = text;
      this.tests = answer.tests ?? [];
      const focused = document.activeElement?.closest('tr')?.dataset.testId;
      const focusedLabel = document.activeElement?.textContent;
      this.renderTable();
      if (focused) [...this.tableBody.querySelectorAll(`tr[data-test-id="${focused}"] button`)].find((b) => b.textContent === focusedLabel)?.focus();
    });
  }

  renderTable() {
    const now_ns = Date.now() * 1e6;
    this.tableBody.replaceChildren(...this.tests.map((test) => element('tr', { 'data-test-id': test.id },
      element('td', { text: test.name }),
      element('td', { text: test.aircraft || '—' }),
      element('td', { text: test.operator || '—' }),
      element('td', { text: (test.surfaces ?? []).map((s) => s.surface || s.device).join(', ') }),
      element('td', { text: localTime(test.start_ns, true) }),
      element('td', { text: duration(test.start_ns, test.stop_ns ?? now_ns) }),
      element('td', {}, element('span', { class: `badge ${test.state === 'running' ? 'warn' : ''}`, text: test.state === 'running' ? 'Recording' : 'Stopped' })),
      element('td', {}, element('div', { class: 'actions' },
        test.state === 'running' ? element('button', { class: 'danger', text: 'Stop', onclick: () => this.stop(test) }) : null,
        element('button', { class: 'secondary', text: 'Open', onclick: () => this.open(test.id) }))))));
    if (!this.tests.length) this.tableBody.append(element('tr', {}, element('td', { colspan: 8, class: 'empty', text: 'No tests yet.' })));
  }

  async open(id) {
    await operatorAction(async () => {
      const width = this.plotWidth();
      const answer = await api.testMeasurements(id, undefined, undefined, POINTS_PER_PIXEL * width);
      // The limits each surface had in this test (its override, else the device's own), drawn on its chart.
      this.limits = await Promise.all(answer.series.map(async (s, i) => ({ limits: (await api.testLimits(id, s.device)).limits, colour: colour(i) })));
      this.openTest = answer.test;
      this.fullRange = [answer.test.start_ns, answer.test.stop_ns ?? Date.now() * 1e6];
      this.renderDetail(answer);
      this.detail.scrollIntoView({ behavior: 'smooth', block: 'start' });
    });
  }

  plotWidth() {
    return Math.max(300, Math.round((this.detail.clientWidth || this.root.clientWidth || 800) - 40));
  }

  renderDetail(answer) {
    const test = answer.test;
    this.zoomed = false;
    this.plot?.destroy();
    this.plot = null;
    this.seriesInfo = element('p', { class: 'meta', id: 'series-info', 'aria-live': 'polite' });
    const chart = element('div', { class: 'chart', id: 'history-chart' });
    this.detail.hidden = false;
    this.detail.replaceChildren(
      element('div', { class: 'row between' },
        element('h2', { text: `Test “${test.name}”` }),
        element('div', { class: 'row' },
          element('button', { class: 'secondary', id: 'zoom-reset', text: 'Show whole test', onclick: () => this.load(undefined, undefined) }),
          this.metaLink = element('a', { class: 'button secondary', id: 'meta-download', href: '#', text: 'Metadata (JSON)', onclick: (event) => this.download(event, 'json') }),
          this.csvLink = element('a', { class: 'button', id: 'csv-download', href: '#', text: 'Download CSV', onclick: (event) => this.download(event, 'csv') }))),
      element('dl', { class: 'figures inline-figures' },
        [['Aircraft', test.aircraft || '—'], ['Operator', test.operator || '—'], ['Started', localTime(test.start_ns, true)],
          ['Stopped', test.stop_ns ? localTime(test.stop_ns, true) : 'still recording'], ['Notes', test.notes || '—']]
          .map(([k, v]) => [element('dt', { text: k }), element('dd', { text: v })])),
      element('p', { class: 'hint', text: 'Drag across the plot to zoom in; the server then sends the finer detail of that span.' }),
      chart, this.seriesInfo);
    this.surfaceNames = new Map((test.surfaces ?? []).map((s) => [s.device, s.surface || s.device]));
    const serials = answer.series.map((s) => s.device);
    const markers = () => {
      if (this.markers?.version !== this.feed.version) this.markers = { version: this.feed.version, list: eventMarkers(this.feed.events, serials) };
      return this.markers.list;
    };
    this.markers = null;
    this.xRange = spanSeconds(answer.series);
    this.plot = new uPlot({
      width: this.plotWidth(), height: 320,
      series: [timeSeries].concat(serials.map((serial, i) => angleSeries(this.surfaceNames.get(serial) ?? serial, colour(i), 3))),
      // The x axis spans what was asked (the whole test, or the zoom), so that its start and stop markers show.
      scales: { x: { time: true, range: (u, min, max) => this.xRange ?? [min, max] }, y: { range: (u, min, max) => rangeWithLimits(min, max, this.limits) } },
      axes: themedAxes(), tzDate: utcDate,
      plugins: [markerPlugin(markers, this.openEvent)],
      cursor: { drag: { x: true, y: false, setScale: false } },
      hooks: { draw: [(u) => drawLimits(u, this.limits)], setSelect: [(u) => {
        if (u.select.width < 3) return;
        const from_s = u.posToVal(u.select.left, 'x');
        const to_s = u.posToVal(u.select.left + u.select.width, 'x');
        u.setSelect({ left: 0, width: 0 }, false);
        this.load(from_s * 1e9, to_s * 1e9);
      }] },
    }, toPlotData(answer.series), chart);
    this.serials = serials;
    this.describe(answer.series);
    this.feed.refresh();
    this.resizer?.disconnect();
    this.resizer = new ResizeObserver(() => this.plot?.setSize({ width: this.plotWidth(), height: 320 }));
    this.resizer.observe(this.detail);
  }

  // Fetches a signed link for this download (the span on screen), then follows it (the browser saves the file).
  async download(event, kind) {
    event.preventDefault();
    const testId = this.openTest.id;
    try {
      const link = element('a', { href: await exportUrl(testId, this.span, kind), download: `rams-test-${testId}.${kind}`, hidden: true });
      document.body.append(link);
      link.click();
      link.remove();
    } catch (error) {
      notify(`${kind === 'json' ? 'Metadata' : 'CSV'} export failed: ${error.message}`, 'error');
    }
  }

  async load(from_ns, to_ns) {
    const test = this.openTest;
    this.zoomed = from_ns !== undefined;
    await operatorAction(async () => {
      const answer = await api.testMeasurements(test.id, from_ns, to_ns, POINTS_PER_PIXEL * this.plotWidth());
      const order = new Map(answer.series.map((s) => [s.device, s]));
      const series = this.serials.map((serial) => order.get(serial) ?? { device: serial, t_ns: [], angle_rad: [] });
      this.xRange = spanSeconds(answer.series);
      this.plot.setData(toPlotData(series));
      this.describe(series);
    });
  }

  describe(series) {
    const points = series.reduce((sum, s) => sum + (s.count ?? s.t_ns.length), 0);
    const first = series[0];
    const detail = first?.downsampled ? `min/max per ${(first.bucket_ns / 1e6).toFixed(first.bucket_ns < 1e7 ? 1 : 0)} ms bucket` : 'every stored sample';
    const short = first && first.to_ns - first.from_ns < 120e9;
    this.seriesInfo.textContent = first
      ? `${short ? preciseTime(first.from_ns) : localTime(first.from_ns, true)} – ${short ? preciseTime(first.to_ns) : localTime(first.to_ns, true)}`
        + ` (${duration(first.from_ns, first.to_ns)}): ${points} points, ${detail}.`
      : 'No measurements in this test.';
    this.seriesInfo.dataset.from = first?.from_ns ?? '';
    // The download is exactly the span on screen (the whole test until a zoom).
    const span = first ? { from_ns: first.from_ns, to_ns: first.to_ns } : {};
    this.span = span;
    this.csvLink.dataset.from = span.from_ns ?? '';
    this.csvLink.dataset.to = span.to_ns ?? '';
    this.csvLink.textContent = this.zoomed ? 'Download CSV of this span' : 'Download CSV';
  }
}

// The span the server answered for, in seconds (null without series: the data's own range).
function spanSeconds(series) {
  const first = series[0];
  return first && Number.isFinite(first.from_ns) && Number.isFinite(first.to_ns) ? [first.from_ns / 1e9, first.to_ns / 1e9] : null;
}

function toPlotData(series) {
  const tables = series.map((s) => [s.t_ns.map((t) => t / 1e9), s.angle_rad.map((a, i) => plotDegrees(a, s.status?.[i]))]);
  if (!tables.length) return [[]];
  return tables.length === 1 ? tables[0] : uPlot.join(tables);
}
