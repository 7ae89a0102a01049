// A dial showing the deflection: needle at theta, scale -90..+90 deg over the upper half circle.
const SVG = 'http://www.w3.org/2000/svg';
const RANGE_DEG = 90;

function svg(tag, attributes) {
  const node = document.createElementNS(SVG, tag);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
  return node;
}

export function createDial() {
  const root = svg('svg', { viewBox: '-110 -110 220 125', class: 'dial', role: 'img', 'aria-hidden': 'true' });
  root.append(svg('path', { d: 'M -100 0 A 100 100 0 0 1 100 0', class: 'dial-arc' }));
  for (let deg = -RANGE_DEG; deg <= RANGE_DEG; deg += 10) {
    const a = (deg * Math.PI) / 180;
    const inner = deg % 30 === 0 ? 82 : 90;
    root.append(svg('line', {
      x1: inner * Math.sin(a), y1: -inner * Math.cos(a), x2: 100 * Math.sin(a), y2: -100 * Math.cos(a),
      class: deg === 0 ? 'dial-tick zero' : 'dial-tick',
    }));
    if (deg % 45 === 0) {
      const label = svg('text', { x: 68 * Math.sin(a), y: -68 * Math.cos(a) + 4, class: 'dial-label' });
      label.textContent = String(deg);
      root.append(label);
    }
  }
  const needle = svg('line', { x1: 0, y1: 0, x2: 0, y2: -95, class: 'dial-needle' });
  root.append(needle, svg('circle', { cx: 0, cy: 0, r: 6, class: 'dial-hub' }));
  return {
    node: root,
    set(angle_rad) {
      const valid = Number.isFinite(angle_rad);
      const deg = valid ? Math.max(-RANGE_DEG - 5, Math.min(RANGE_DEG + 5, (angle_rad * 180) / Math.PI)) : 0;
      needle.setAttribute('transform', `rotate(${deg})`);
      needle.classList.toggle('invalid', !valid);
    },
  };
}
