// What the live and the stored-test charts share: colours from the theme, the cursor read-out in UTC to the
// millisecond with every surface's value, and the event markers (a line on the plot, a button above it).
import uPlot from 'uplot';
import { element, STATUS, utcTime } from './format.js';
import { eventText } from './events-view.js';

const COLOURS = ['#4cc9f0', '#f9c74f', '#f28482', '#90be6d', '#c77dff', '#f8961e', '#43aa8b', '#ff70a6'];

export function colour(index) { return COLOURS[index % COLOURS.length]; }

function cssVar(name) { return getComputedStyle(document.documentElement).getPropertyValue(name).trim(); }

// Axes in the theme's colours, read at each draw (a theme change needs only a redraw).
export function themedAxes() {
  const stroke = () => cssVar('--muted');
  const grid = { stroke: () => cssVar('--line') };
  return [{ stroke, grid, ticks: grid }, { stroke, grid, ticks: grid, label: 'deg', size: 60 }];
}

// The time axis in UTC, like the read-out and the exports (the cards' times are the browser's zone).
export const utcDate = (t_s) => uPlot.tzDate(new Date(t_s * 1000), 'Etc/UTC');

// The x series: its legend value is the cursor's time, UTC to the millisecond.
export const timeSeries = { label: 'Time (UTC)', value: (u, t) => (t === null || t === undefined ? '—' : utcTime(t * 1000)) };

export function angleSeries(label, stroke, digits) {
  return { label, stroke, width: digits > 2 ? 1.5 : 2, spanGaps: true,
    value: (u, v) => (v === null || v === undefined ? '—' : `${v.toFixed(digits)} deg`) };
}

// A sample without an angle (no axis, or waiting for the first stop) is a gap, never a line at 0 deg. Status
// unknown (-1, or absent: a downsampled span) draws the value as the server gave it.
export function plotDegrees(angle_rad, status) {
  const meaningless = Number.isInteger(status) && status >= 0 && (!(status & STATUS.axisValid) || (status & STATUS.awaitingStop));
  return meaningless ? null : (angle_rad * 180) / Math.PI;
}

// Markers: getMarkers() -> [{ id, t_s, kind, text }]; onOpen(marker) when one is clicked. The buttons sit in a
// layer above the plot area (not inside the cursor's overlay, so a click is not a drag-to-zoom).
export function markerPlugin(getMarkers, onOpen) {
  let layer;
  const buttons = new Map();
  return {
    hooks: {
      init: (u) => {
        layer = element('div', { class: 'markers', 'data-testid': 'markers' });
        u.over.parentNode.append(layer);
      },
      draw: (u) => {
        const markers = getMarkers() ?? [];
        const [min, max] = [u.scales.x.min, u.scales.x.max];
        const shown = markers.filter((m) => m.t_s >= min && m.t_s <= max);
        const { ctx } = u;
        ctx.save();
        ctx.setLineDash([4 * devicePixelRatio, 4 * devicePixelRatio]);
        ctx.lineWidth = devicePixelRatio;
        for (const marker of shown) {
          const x = u.valToPos(marker.t_s, 'x', true);
          ctx.strokeStyle = marker.kind === 'test' ? cssVar('--accent') : cssVar('--muted');
          ctx.beginPath();
          ctx.moveTo(x, u.bbox.top);
          ctx.lineTo(x, u.bbox.top + u.bbox.height);
          ctx.stroke();
        }
        ctx.restore();
        const keep = new Set(shown.map((m) => String(m.id)));
        for (const [id, button] of buttons) if (!keep.has(id)) { button.remove(); buttons.delete(id); }
        for (const marker of shown) {
          const id = String(marker.id);
          let button = buttons.get(id);
          if (!button) {
            button = element('button', { type: 'button', class: `marker marker-${marker.kind}`, 'data-event-id': id,
              title: marker.text, 'aria-label': marker.text, onclick: () => onOpen(marker) });
            buttons.set(id, button);
            layer.append(button);
          }
          button.style.left = `${u.bbox.left / devicePixelRatio + u.valToPos(marker.t_s, 'x')}px`;
        }
        layer.dataset.count = String(shown.length);
      },
    },
  };
}

// Events (GET /events entries) as markers; kinds the chart does not mark are left out.
export function eventMarkers(events, serials) {
  const wanted = new Set(serials);
  const concerns = (e) => (e.device ? wanted.has(e.device) : !e.devices || e.devices.some((d) => wanted.has(d)));
  const group = (kind) => (kind.startsWith('calibration') ? 'calibration' : kind.startsWith('test_') ? 'test' : kind);
  return events.filter(concerns).map((e) => ({ id: e.id, t_s: e.t_ns / 1e9, kind: group(e.kind), text: eventText(e) }));
}
