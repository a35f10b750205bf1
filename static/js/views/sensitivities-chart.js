// The run card's bar chart of a result's sensitivities: "which lever matters
// most". One bar per parameter with an elasticity ((p/J) dJ/dp, as the core
// computed it), the largest |elasticity| first; those without one (p or J
// is 0) are listed under the chart with their dJ. The page computes nothing:
// it sorts and draws what the result says.
import { el, fmt } from '../util.js';

const SVG = 'http://www.w3.org/2000/svg';
const svg = (tag, attrs = {}, ...children) => {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
};

// sensitivities: {pointer: {dJ, elasticity}}; of: "optimum" or "control".
export function sensitivitiesChart(sensitivities, of) {
  const rows = Object.entries(sensitivities).map(([pointer, s]) => ({ pointer, ...s }));
  const bars = rows.filter((r) => r.elasticity != null);
  const none = rows.filter((r) => r.elasticity == null);
  bars.sort((a, b) => Math.abs(b.elasticity) - Math.abs(a.elasticity));
  const top = Math.max(...bars.map((r) => Math.abs(r.elasticity)), 1e-300);
  const rowH = 18,
    label = 130,
    value = 70,
    width = 460,
    plot = width - label - value;
  const zero = label + plot / 2;
  const chart = svg(
    'svg',
    {
      id: 'run-sensitivities-chart',
      viewBox: `0 0 ${width} ${rowH * bars.length + 4}`,
      width: '100%',
      role: 'img',
      'aria-label': `elasticities of J, the largest first: ${bars
        .slice(0, 3)
        .map((r) => `${r.pointer} ${fmt(r.elasticity, 3)}`)
        .join(', ')}`,
    },
    svg('line', {
      x1: zero,
      x2: zero,
      y1: 0,
      y2: rowH * bars.length + 4,
      stroke: 'currentColor',
      'stroke-opacity': 0.4,
    }),
    ...bars.map((r, i) => {
      const w = (Math.abs(r.elasticity) / top) * (plot / 2);
      const y = i * rowH + 2;
      return svg(
        'g',
        { 'data-pointer': r.pointer, 'data-elasticity': r.elasticity },
        svg('title', {}, `${r.pointer}: elasticity ${fmt(r.elasticity)}, dJ ${fmt(r.dJ)}`),
        svg(
          'text',
          { x: label - 6, y: y + rowH * 0.7, 'text-anchor': 'end', 'font-size': 11, fill: 'currentColor' },
          r.pointer,
        ),
        svg('rect', {
          x: r.elasticity >= 0 ? zero : zero - w,
          y: y + 2,
          width: Math.max(w, 0.5),
          height: rowH - 6,
          fill: r.elasticity >= 0 ? '#3b82f6' : '#f59e0b',
        }),
        svg(
          'text',
          { x: width - 4, y: y + rowH * 0.7, 'text-anchor': 'end', 'font-size': 11, fill: 'currentColor' },
          fmt(r.elasticity, 3),
        ),
      );
    }),
  );
  const words =
    of === 'optimum'
      ? 'of the optimum J* (converged: dJ*/dp)'
      : "of this control's J (not converged: the policy held fixed)";
  return el(
    'figure',
    { id: 'run-sensitivities', class: 'sensitivities small', 'data-of': of },
    el('figcaption', {}, `Which lever matters most: elasticities (p/J) dJ/dp ${words}`),
    chart,
    none.length
      ? el(
          'p',
          { class: 'muted' },
          'No elasticity (p or J is 0): ',
          none.map((r) => `${r.pointer} dJ ${fmt(r.dJ)}`).join(', '),
        )
      : '',
  );
}
