// Display helpers: SI inside, degrees and local time only here, at the edge.
// The device protocol's code and bit names come from proto's tables (proto/include/rams/proto/code_names.hpp),
// generated at build time into generated/names.json (web/CMakeLists.txt): never copied here.
import names from './generated/names.json' with { type: 'json' };

export const RAD_TO_DEG = 180 / Math.PI;

export function degrees(rad, digits = 2) {
  if (rad === null || rad === undefined || !Number.isFinite(rad)) return '—';
  const text = (rad * RAD_TO_DEG).toFixed(digits);
  return Number(text) === 0 ? (0).toFixed(digits) : text;  // no "-0.00"
}

// JSON.parse gives t_ns as a double (~0.25 µs resolution today), plenty for display.
export function localTime(t_ns, withDate = false) {
  if (!t_ns) return '—';
  const date = new Date(t_ns / 1e6);
  return withDate ? date.toLocaleString() : date.toLocaleTimeString();
}

// To the millisecond, for zoomed spans of a few seconds.
export function preciseTime(t_ns) {
  return new Date(t_ns / 1e6).toLocaleTimeString(undefined, { hour: '2-digit', minute: '2-digit', second: '2-digit', fractionalSecondDigits: 3 });
}

// UTC to the millisecond (the cursor read-out, markers, exports): "2026-12-17 21:03:04.123 UTC".
export function utcTime(t_ms) {
  if (!Number.isFinite(t_ms)) return '—';
  return `${new Date(t_ms).toISOString().replace('T', ' ').slice(0, 23)} UTC`;
}

export function age(t_ns, now_ms = Date.now()) {
  if (!t_ns) return 'never';
  const seconds = Math.max(0, now_ms / 1000 - t_ns / 1e9);
  if (seconds < 1) return `${Math.round(seconds * 1000)} ms`;
  if (seconds < 120) return `${seconds.toFixed(1)} s`;
  if (seconds < 7200) return `${Math.round(seconds / 60)} min`;
  return `${Math.round(seconds / 3600)} h`;
}

export function duration(from_ns, to_ns) {
  const s = Math.max(0, (to_ns - from_ns) / 1e9);
  if (s < 60) return `${s.toFixed(1)} s`;
  const m = Math.floor(s / 60);
  return m < 60 ? `${m} min ${Math.round(s % 60)} s` : `${Math.floor(m / 60)} h ${m % 60} min`;
}

export function vector(v, digits = 4) {
  return Array.isArray(v) ? `(${v.map((x) => Number(x).toFixed(digits)).join(', ')})` : '—';
}

// rams::proto::CalibrationRejectionCode names, in words an operator can act on (the table's advice).
const REJECTIONS = Object.fromEntries(names.calibration_rejections.map((entry) => [entry.name, entry.advice ?? entry.text]));

export function rejectionText(reason) {
  return REJECTIONS[reason] ?? `Rejected by the device (${reason}).`;
}

// The advice of a calibration result comes in plain words from the device protocol's table (calibration_result
// .advice); an older gateway sends only the warning bits.
export function adviceTexts(result) {
  if (Array.isArray(result?.advice) && result.advice.length) return result.advice.filter((text) => typeof text === 'string');
  return result?.warnings ? [`warning bits 0x${Number(result.warnings).toString(16)} (no advice from the gateway)`] : [];
}

// Where a calibration result stands; an older gateway sends no state (accepted then meant applied).
export function calibrationState(result) {
  return result?.state ?? (result?.accepted ? 'applied' : 'rejected');
}

// Every measurement status bit (rams::core::AngleStatus, mirrored in proto), by name: STATUS.axisValid,
// STATUS.awaitingStop, ..., STATUS.onsetRolledBack.
const camelCase = (name) => name.replace(/_([a-z])/g, (_, letter) => letter.toUpperCase());
export const STATUS = Object.freeze(Object.fromEntries(names.status_bits.map((entry) => [camelCase(entry.name), entry.bit])));

// The names of the bits set in a status word, e.g. ['axis_valid', 'zero_set'].
export function statusNames(status) {
  return names.status_bits.filter((entry) => (status & entry.bit) !== 0).map((entry) => entry.name);
}

export function element(tag, attributes = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attributes)) {
    if (value === undefined || value === null || value === false) continue;
    if (key === 'class') node.className = value;
    else if (key.startsWith('on')) node.addEventListener(key.slice(2), value);
    else if (key === 'text') node.textContent = value;
    else node.setAttribute(key, value === true ? '' : value);
  }
  for (const child of children.flat(Infinity)) {
    if (child === null || child === undefined || child === false) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}
