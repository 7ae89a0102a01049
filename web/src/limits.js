// Travel and rate limits of a surface (GET/PUT/DELETE /devices/{serial}/limits, a test's override under
// /tests/{id}/surfaces/{serial}/limits), in rad and rad/s like every REST field: degrees only on screen, labelled.
import { api } from './api.js';
import { RAD_TO_DEG, degrees } from './format.js';
import { notify, operatorAction } from './ui.js';

// Event kinds that are alarms: they count in the header until an operator acknowledges them.
export const ALARM_KINDS = new Set(['limit_excursion', 'rate_excursion', 'slip_suspected', 'fault', 'data_stale']);

export function isOpenAlarm(event) { return ALARM_KINDS.has(event.kind) && !event.acked_by; }

// 'over' beyond a limit, 'near' inside the tolerance band of one, 'ok' between, null without limits or angle.
export function limitState(limits, angle_rad) {
  if (!limits || !Number.isFinite(angle_rad)) return null;
  if (angle_rad > limits.max_rad || angle_rad < limits.min_rad) return 'over';
  if (angle_rad > limits.max_rad - limits.tolerance_rad || angle_rad < limits.min_rad + limits.tolerance_rad) return 'near';
  return 'ok';
}

// 'over' when the rate (rad/s) is beyond the rate limit, 'ok' within, null without one or without a rate.
export function rateState(limits, rate_radps) {
  if (!(limits?.max_rate_radps > 0) || !Number.isFinite(rate_radps)) return null;
  return Math.abs(rate_radps) > limits.max_rate_radps ? 'over' : 'ok';
}

export function limitsText(limits) {
  if (!limits) return 'Limits: none set';
  const band = limits.tolerance_rad > 0 ? `, warn within ${degrees(limits.tolerance_rad)}` : '';
  const rate = limits.max_rate_radps > 0 ? `, rate up to ${degrees(limits.max_rate_radps)} deg/s` : '';
  return `Limits: ${degrees(limits.min_rad)} to ${degrees(limits.max_rad)} deg${band}${rate}`;
}

// Lines at each limit and the tolerance bands inside them, in the surface's colour.
export function drawLimits(u, entries) {
  const { ctx } = u;
  const { left, width, top, height } = u.bbox;
  ctx.save();
  ctx.beginPath();
  ctx.rect(left, top, width, height);
  ctx.clip();
  for (const { limits, colour } of entries) {
    if (!limits) continue;
    const y = (rad) => u.valToPos(rad * RAD_TO_DEG, 'y', true);
    ctx.globalAlpha = 0.12;
    ctx.fillStyle = colour;
    for (const [a, b] of [[limits.max_rad - limits.tolerance_rad, limits.max_rad], [limits.min_rad, limits.min_rad + limits.tolerance_rad]]) {
      ctx.fillRect(left, Math.min(y(a), y(b)), width, Math.abs(y(a) - y(b)));
    }
    ctx.globalAlpha = 1;
    ctx.strokeStyle = colour;
    ctx.lineWidth = 1.5 * devicePixelRatio;
    ctx.setLineDash([8 * devicePixelRatio, 4 * devicePixelRatio]);
    for (const rad of [limits.min_rad, limits.max_rad]) {
      ctx.beginPath();
      ctx.moveTo(left, y(rad));
      ctx.lineTo(left + width, y(rad));
      ctx.stroke();
    }
  }
  ctx.restore();
}

// The y range must show the limits too, or a line outside the data would not be drawn.
export function rangeWithLimits(min, max, entries) {
  const empty = !Number.isFinite(min) || !Number.isFinite(max);
  let lo = empty ? Infinity : min;
  let hi = empty ? -Infinity : max;
  for (const { limits } of entries) {
    if (!limits) continue;
    lo = Math.min(lo, limits.min_rad * RAD_TO_DEG);
    hi = Math.max(hi, limits.max_rad * RAD_TO_DEG);
  }
  if (!Number.isFinite(lo) || !Number.isFinite(hi)) return [-1, 1];
  const pad = (hi - lo) * 0.05 || 1;
  return [lo - pad, hi + pad];
}

// The limits dialog (index.html #limits-dialog): degrees in, rad to the server.
export function editLimits(store, serial) {
  const dialog = document.getElementById('limits-dialog');
  const device = store.devices.get(serial);
  const field = (id) => document.getElementById(id);
  const current = device?.limits;
  document.getElementById('limits-title').textContent = `Limits of ${store.label(serial)}`;
  field('limits-min').value = current ? (current.min_rad * RAD_TO_DEG).toFixed(2) : '';
  field('limits-max').value = current ? (current.max_rad * RAD_TO_DEG).toFixed(2) : '';
  field('limits-tolerance').value = current ? (current.tolerance_rad * RAD_TO_DEG).toFixed(2) : '0';
  field('limits-rate').value = current?.max_rate_radps > 0 ? (current.max_rate_radps * RAD_TO_DEG).toFixed(2) : '';
  dialog.returnValue = '';
  dialog.showModal();
  dialog.addEventListener('close', () => operatorAction(async () => {
    if (dialog.returnValue === 'remove') {
      await api.deleteLimits(serial);
      notify(`Limits of ${store.label(serial)} removed.`, 'ok');
    } else if (dialog.returnValue === 'save') {
      const rad = (id) => Number(field(id).value) / RAD_TO_DEG;
      // An empty rate field: no rate limit.
      const rate = field('limits-rate').value === '' ? null : rad('limits-rate');
      await api.setLimits(serial, { min_rad: rad('limits-min'), max_rad: rad('limits-max'), tolerance_rad: rad('limits-tolerance'), max_rate_radps: rate });
      notify(`Limits of ${store.label(serial)} saved.`, 'ok');
    } else return;
    store.setLimits(serial, (await api.limits(serial)).limits);
  }), { once: true });
}
