// Events view: what GET /events holds (faults, drops, resets, link down/up, calibrations, zero changes), newest
// first, filtered by device, kind and a UTC time span; a marker on a chart opens its row here.
import { api } from './api.js';
import { degrees, element, utcTime } from './format.js';
import { isOpenAlarm } from './limits.js';
import { notify, operatorAction } from './ui.js';

const FETCH_LIMIT = 1000;  // the server's largest page: the filters below work on the newest 1000 events
const REFRESH_MS = 10000;

// The words for an event's kind (one place: the table, the marker tooltips and the filter use them).
const KIND_WORDS = {
  fault: 'Fault', measurements_dropped: 'Samples dropped', batches_lost: 'Batches lost by the database',
  device_reset: 'Device reset', link_down: 'Link down',
  link_up: 'Link up', zero_changed: 'Zero changed', calibration_proposed: 'Calibration proposed',
  calibration_applied: 'Calibration applied', calibration_discarded: 'Calibration discarded',
  calibration_expired: 'Calibration expired', calibration_rejected: 'Calibration rejected',
  limit_excursion: 'Limit passed', rate_excursion: 'Rate limit passed', slip_suspected: 'Clamp may have slipped', data_stale: 'No data',
  storage_failed: 'Storage failed', storage_reserve_reached: 'Disk reserve reached',
  test_start: 'Test started', test_stop: 'Test stopped',
};

export function kindWords(kind) { return KIND_WORDS[kind] ?? kind.replaceAll('_', ' '); }

function detailWords(event) {
  const d = event.detail ?? {};
  const parts = [];
  if (d.code) parts.push(d.code);
  if (Number.isFinite(d.count) && d.count > 0) parts.push(`${d.count} ${event.kind === 'batches_lost' ? 'batches' : 'samples'}`);
  if (d.message) parts.push(d.message);
  if (d.set_by) parts.push(`by ${d.set_by}`);
  if (d.reason && d.reason !== 'none') parts.push(d.reason);
  if (event.kind === 'limit_excursion') {
    parts.push(`${d.surface ?? ''} past its ${d.limit === 'max' ? 'highest' : 'lowest'} limit ${degrees(d.limit_rad)} deg, peak ${degrees(d.peak_rad)} deg`);
    parts.push(Number.isFinite(d.end_ns) ? `back after ${((d.end_ns - d.start_ns) / 1e9).toFixed(2)} s` : 'still beyond');
  }
  if (event.kind === 'rate_excursion') {
    parts.push(`${d.surface ?? ''} faster than ${degrees(d.limit_radps)} deg/s, peak ${degrees(d.peak_radps)} deg/s`);
    parts.push(Number.isFinite(d.end_ns) ? `back after ${((d.end_ns - d.start_ns) / 1e9).toFixed(2)} s` : 'still too fast');
  }
  return parts.join(' · ');
}

export function eventText(event) {
  const detail = detailWords(event);
  return `${kindWords(event.kind)}${event.device ? ` · ${event.device}` : ''} · ${utcTime(event.t_ns / 1e6)}${detail ? ` · ${detail}` : ''}`;
}

// A test's start and stop, as events (they are in the tests list, not in /events).
function testEvents(tests) {
  return tests.flatMap((test) => [['start', test.start_ns], ['stop', test.stop_ns]].filter(([, t]) => Number.isFinite(t))
    .map(([what, t_ns]) => ({ id: `test-${test.id}-${what}`, kind: `test_${what}`, device: null, t_ns, test: test.id,
      detail: { message: test.name }, devices: (test.surfaces ?? []).map((s) => s.device) })));
}

// The newest events, fetched again every few seconds while someone looks (a chart or this view).
export class EventFeed {
  constructor() {
    this.events = [];
    this.version = 0;
    this.listeners = new Set();
  }

  async refresh(force = false) {
    try {
      const [answer, tests] = await Promise.all([api.events(FETCH_LIMIT), api.tests()]);
      const stored = Array.isArray(answer?.events) ? answer.events.filter((e) => e && typeof e.kind === 'string' && Number.isFinite(e.t_ns)) : [];
      const events = stored.concat(testEvents(tests?.tests ?? [])).sort((a, b) => b.t_ns - a.t_ns);
      const acked = events.filter((e) => e.acked_by).length;
      if (!force && events.length === this.events.length && events[0]?.id === this.events[0]?.id && acked === this.acked) return;
      this.acked = acked;
      this.events = events;
      this.version += 1;
      for (const listener of this.listeners) listener();
    } catch { /* the connection pill says why; the next refresh tries again */ }
  }

  start() {
    this.refresh();
    clearInterval(this.timer);
    this.timer = setInterval(() => this.refresh(), REFRESH_MS);
  }
}

function utcInputNs(input) {
  if (!input.value) return undefined;
  const ms = Date.parse(`${input.value}Z`);  // datetime-local has no zone: the field is labelled UTC
  return Number.isFinite(ms) ? ms * 1e6 : undefined;
}

export class EventsView {
  constructor(root, store, feed) {
    this.root = root;
    this.store = store;
    this.feed = feed;
    this.device = element('select', { id: 'events-device', onchange: () => this.render() }, element('option', { value: '', text: 'every device' }));
    this.kind = element('select', { id: 'events-kind', onchange: () => this.render() }, element('option', { value: '', text: 'every kind' }),
      element('option', { value: 'open-alarms', text: 'alarms not acknowledged' }),
      Object.keys(KIND_WORDS).map((k) => element('option', { value: k, text: kindWords(k) })));
    this.from = element('input', { id: 'events-from', type: 'datetime-local', step: '1', onchange: () => this.render() });
    this.to = element('input', { id: 'events-to', type: 'datetime-local', step: '1', onchange: () => this.render() });
    this.body = element('tbody');
    this.count = element('p', { class: 'meta', id: 'events-count', 'aria-live': 'polite' });
    const filter = (label, control) => element('div', { class: 'field' }, element('label', { for: control.id, text: label }), control);
    root.append(
      element('h1', { class: 'visually-hidden', text: 'Events' }),
      element('div', { class: 'panel' },
        element('div', { class: 'row between' }, element('h2', { text: 'Events' }),
          element('button', { class: 'secondary', onclick: () => this.feed.refresh(), text: 'Refresh' })),
        element('div', { class: 'grid' }, filter('Device', this.device), filter('Kind', this.kind),
          filter('From (UTC)', this.from), filter('To (UTC)', this.to)),
        this.count,
        element('div', { class: 'table-wrap' }, element('table', { class: 'tests', id: 'events-table' },
          element('thead', {}, element('tr', {}, ['Time (UTC)', 'Device', 'Kind', 'Detail', 'Acknowledged'].map((h) => element('th', { scope: 'col', text: h })))),
          this.body))));
    feed.listeners.add(() => this.render());
    store.onChange((what, serial) => {
      if (what === 'device' && ![...this.device.options].some((o) => o.value === serial)) this.device.append(element('option', { value: serial, text: serial }));
    });
  }

  // A marker was clicked: show that event (filters cleared so that it is in the list) and put the focus on it.
  show(id) {
    for (const control of [this.device, this.kind, this.from, this.to]) control.value = '';
    this.highlight = String(id);
    this.render();
    const row = this.body.querySelector(`tr[data-event-id="${this.highlight}"]`);
    row?.scrollIntoView({ block: 'center' });
    row?.focus();
  }

  showOpenAlarms() {
    for (const control of [this.device, this.from, this.to]) control.value = '';
    this.kind.value = 'open-alarms';
    this.render();
  }

  // Who acknowledged an alarm and when; an operator's button while nobody has.
  ackCell(event) {
    if (event.acked_by) return `${event.acked_by}, ${utcTime(event.acked_ns / 1e6)}`;
    if (!isOpenAlarm(event)) return '—';
    return element('button', { class: 'small', text: 'Acknowledge', 'aria-label': `Acknowledge ${eventText(event)}`,
      onclick: () => operatorAction(async () => {
        await api.acknowledge(event.id);
        notify(`${kindWords(event.kind)} acknowledged.`, 'ok');
        await this.feed.refresh(true);
      }) });
  }

  render() {
    const from = utcInputNs(this.from);
    const to = utcInputNs(this.to);
    const shown = this.feed.events.filter((e) => (!this.device.value || e.device === this.device.value || Boolean(e.devices?.includes(this.device.value)))
      && (!this.kind.value || e.kind === this.kind.value || (this.kind.value === 'open-alarms' && isOpenAlarm(e))) && (from === undefined || e.t_ns >= from) && (to === undefined || e.t_ns <= to));
    this.body.replaceChildren(...shown.map((e) => element('tr', { 'data-event-id': e.id, tabindex: '-1', class: String(e.id) === this.highlight ? 'highlight' : '' },
      element('td', { text: utcTime(e.t_ns / 1e6) }),
      element('td', { text: e.device ? this.store.label(e.device) : e.devices?.map((d) => this.store.label(d)).join(', ') || '—' }),
      element('td', { text: kindWords(e.kind) }),
      element('td', { text: detailWords(e) || '—' }),
      element('td', {}, this.ackCell(e)))));
    if (!shown.length) this.body.append(element('tr', {}, element('td', { colspan: 5, class: 'empty', text: 'No events match.' })));
    this.count.textContent = `${shown.length} of the newest ${this.feed.events.length} events.`;
  }
}
