// uPlot charts of a result (SPEC §5), optionally overlaid with a second run.
import { uPlot } from './card.js';
import { fmt } from './util.js';

export const COLORS = {
  x: '#2563eb',
  n: '#16a34a',
  o: '#d97706',
  u: '#7c3aed',
  phi: '#0f766e',
  J: '#2563eb',
  theta: '#dc2626',
};
const DASH_B = [6, 4];
const stepped = uPlot.paths.stepped({ align: 1 });
// A y axis as wide as its longest tick label (about 7 px a character at 12 px).
const fit = (u, values) => 30 + 7 * Math.max(2, ...(values || []).map((v) => String(v ?? '').length));
const axis = (label, extra = {}) => ({
  label,
  labelSize: 18,
  size: fit,
  grid: { stroke: '#eee' },
  ticks: { stroke: '#ddd' },
  ...extra,
});
const xAxis = (label) => axis(label, { size: 40 });
const val = (u, v) => (v == null ? '—' : fmt(v, 5));

// t, states and u of a result (trajectory then after-horizon continuation),
// all of length N+1+M; u is held on each interval and absent after T_f.
// A result (SPEC §5): trajectory {t, x, n, o (opinion models), u (N values)};
// a solve's `after` starts at T_f from the trajectory's last state, so its
// first point is not repeated. A simulation has no `after` and u only under a
// given control.
export function timeline(res) {
  const tr = res.trajectory;
  const t = [...tr.t],
    Tf = t[t.length - 1];
  const s = { t, Tf, x: [...tr.x], n: [...tr.n], o: tr.o ? [...tr.o] : null };
  s.u = tr.u ? [...tr.u, tr.u[tr.u.length - 1]] : null;
  s.afterStart = t.length;
  const af = res.after;
  for (let i = 1; af && i < af.t.length; i++) {
    t.push(af.t[i]);
    s.x.push(af.x[i]);
    s.n.push(af.n[i]);
    if (s.o) s.o.push(af.o[i]);
    if (s.u) s.u.push(null);
  }
  return s;
}

const same = (a, b) => a.length === b.length && a[0] === b[0] && a[a.length - 1] === b[b.length - 1];

// Align series on different x grids: [[xA, ...ysA], [xB, ...ysB]] -> [x, ...ysA, ...ysB].
function joinXY(a, b) {
  if (!b) return a;
  if (same(a[0], b[0])) return [a[0], ...a.slice(1), ...b.slice(1)];
  return uPlot.join([a, b]);
}

// Shade [T_f, end] and mark T_f of each run, so the uncontrolled continuation is plain to see.
// spans: [{Tf, end, tag}]
function afterHorizonHooks(spans) {
  const live = () => spans.filter((s) => s && s.end > s.Tf);
  return {
    drawClear: [
      (u) => {
        for (const s of live()) {
          const x0 = u.valToPos(s.Tf, 'x', true),
            x1 = u.valToPos(s.end, 'x', true),
            { top, height } = u.bbox;
          u.ctx.save();
          u.ctx.fillStyle = 'rgba(100,116,139,.09)';
          u.ctx.fillRect(x0, top, x1 - x0, height);
          u.ctx.restore();
        }
      },
    ],
    draw: [
      (u) => {
        live().forEach((s, i) => {
          const g = u.ctx,
            x0 = u.valToPos(s.Tf, 'x', true),
            { top, height } = u.bbox,
            dpr = uPlot.pxRatio;
          g.save();
          g.strokeStyle = '#64748b';
          g.setLineDash([4 * dpr, 3 * dpr]);
          g.lineWidth = dpr;
          g.beginPath();
          g.moveTo(x0, top);
          g.lineTo(x0, top + height);
          g.stroke();
          g.fillStyle = '#475569';
          g.font = `${11 * dpr}px system-ui, sans-serif`;
          g.textBaseline = 'top';
          g.fillText(`after T_f${s.tag ? ` (${s.tag})` : ''}: no control`, x0 + 5 * dpr, top + (4 + 14 * i) * dpr);
          g.restore();
        });
      },
    ],
  };
}

function vlines(getTimes, color) {
  return [
    (u) => {
      const g = u.ctx,
        { top, height } = u.bbox,
        dpr = uPlot.pxRatio;
      g.save();
      g.strokeStyle = color;
      g.setLineDash([3 * dpr, 3 * dpr]);
      g.lineWidth = dpr;
      for (const t of getTimes()) {
        const x = u.valToPos(t, 'x', true);
        g.beginPath();
        g.moveTo(x, top);
        g.lineTo(x, top + height);
        g.stroke();
      }
      g.restore();
    },
  ];
}

// States x, n, o on [0, 1] and u on its own axis; B (dashed) is the overlay run.
export function statesChart(card, A, B, labels = ['A', 'B']) {
  const a = timeline(A),
    b = B && timeline(B);
  const keys = ['x', 'n', 'o', 'u'].filter((k) => a[k] || (b && b[k]));
  const series = [{ label: 't', value: val }];
  const cols = (r) => keys.map((k) => r[k] || r.t.map(() => null));
  const name = { x: 'x cooperators', n: 'n environment', o: 'o opinion', u: 'u control' };
  const mk = (k, tag, dash) => ({
    label: B ? `${name[k]} (${tag})` : name[k],
    stroke: dash ? COLORS[k] + 'aa' : COLORS[k],
    width: k === 'u' ? 1.25 : 2,
    dash,
    value: val,
    scale: k === 'u' ? 'u' : 'y',
    ...(k === 'u' ? { paths: stepped } : {}),
  });
  keys.forEach((k) => series.push(mk(k, labels[0])));
  if (b) keys.forEach((k) => series.push(mk(k, labels[1], DASH_B)));
  const data = joinXY([a.t, ...cols(a)], b && [b.t, ...cols(b)]);
  const span = (r, tag) => r && { Tf: r.Tf, end: r.t[r.t.length - 1], tag };
  const hasU = keys.includes('u');
  const hasAfter = a.t.length > a.afterStart || (b && b.t.length > b.afterStart);
  card.root.dataset.afterHorizon = a.t.length > a.afterStart ? `${a.Tf}..${a.t[a.t.length - 1]}` : '';
  card.caption.textContent =
    (hasU
      ? 'States on the left axis, the control u (held on each interval) on the right.'
      : 'States of the uncontrolled model.') +
    (hasAfter ? ' The shaded band is the after-horizon continuation without control.' : '') +
    (b ? ` Dashed: ${labels[1]}.` : '');
  return card.plot(
    {
      scales: { x: { time: false }, y: { range: [0, 1] }, u: { auto: true } },
      series,
      axes: [
        xAxis('t'),
        axis('state'),
        ...(hasU ? [axis('control u', { side: 1, scale: 'u', grid: { show: false } })] : []),
      ],
      hooks: afterHorizonHooks([span(a, b ? labels[0] : ''), span(b, labels[1])]),
      cursor: { drag: { x: true, y: false } },
    },
    data,
  );
}

// History of J or |Theta| per iteration (live while a job runs).
export function historyData(hists, key) {
  const cols = hists.map((h) => {
    const k = h.map((r) => r.k);
    const y = h.map((r) => (key === 'J' ? r.J : r.theta ? Math.abs(r.theta) : null));
    return [k, y];
  });
  if (!cols.length) return [[], []];
  return cols.length === 1 ? cols[0] : joinXY(cols[0], cols[1]);
}

export function historyChart(card, hists, key, labels = ['A', 'B']) {
  const log = key === 'theta';
  const series = [{ label: 'k', value: (u, v) => (v == null ? '—' : String(v)) }];
  hists.forEach((h, i) =>
    series.push({
      label: (log ? '|Θ|' : 'J') + (hists.length > 1 ? ` (${labels[i]})` : ''),
      stroke: COLORS[log ? 'theta' : 'J'],
      width: 2,
      dash: i ? DASH_B : undefined,
      value: val,
      points: { show: true, size: 4 },
      spanGaps: true,
    }),
  );
  return card.plot(
    {
      scales: { x: { time: false }, y: log ? { distr: 3, log: 10 } : { auto: true } },
      series,
      axes: [
        {
          ...xAxis('iteration k'),
          incrs: [1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 5000, 10000, 20000, 50000],
        },
        axis(
          log ? '|Θ(u_k)|' : 'J(u_k)',
          log ? { splits: decades, filter: (u, s) => s, values: (u, vs) => vs.map(decadeLabel) } : {},
        ),
      ],
    },
    historyData(hists, key),
  );
}

// Log axis ticks at powers of ten only (thinned when there are many).
function decades(u, axisIdx, min, max) {
  const lo = Math.floor(Math.log10(min)),
    hi = Math.ceil(Math.log10(max)),
    every = Math.ceil((hi - lo + 1) / 8);
  const out = [];
  for (let e = lo; e <= hi; e += every) {
    const v = Number(`1e${e}`);
    if (v >= min * 0.999 && v <= max * 1.001) out.push(v);
  }
  return out;
}

const decadeLabel = (v) => (v == null ? '' : v >= 1e-3 && v < 1e5 ? String(v) : `1e${Math.round(Math.log10(v))}`);

// Phase portrait (x, n): trajectory solid, continuation dotted, start dot, and
// the interior fixed points among those the server found (POST /regime).
export function phaseChart(card, A, B, labels = ['A', 'B'], fixedPoints = []) {
  const inside = fixedPoints.filter((p) => p.x > 0 && p.x < 1 && p.n > 0 && p.n < 1);
  card.caption.textContent =
    'Dot: initial state.' +
    inside.map((p) => ` ×: interior fixed point (${fmt(p.x, 4)}, ${fmt(p.n, 4)}), ${p.kind}.`).join('') +
    (B ? ` Dashed: ${labels[1]}.` : '');
  const a = timeline(A),
    b = B && timeline(B);
  const part = (s, from, to) => [s.x.slice(from, to), s.n.slice(from, to)];
  const data = [null, part(a, 0, a.afterStart)];
  const series = [
    {},
    { label: `trajectory${B ? ` (${labels[0]})` : ''}`, stroke: COLORS.x, width: 2, paths: polyline },
  ];
  if (a.t.length > a.afterStart) {
    data.push(part(a, a.afterStart - 1));
    series.push({ label: 'after T_f', stroke: '#64748b', width: 1.5, dash: [2, 3], paths: polyline });
  }
  if (b) {
    data.push(part(b, 0, b.t.length));
    series.push({ label: `trajectory (${labels[1]})`, stroke: COLORS.o, width: 2, dash: DASH_B, paths: polyline });
  }
  const marks = (u) => {
    const g = u.ctx,
      dpr = uPlot.pxRatio;
    const dot = (x, y, color, r) => {
      g.beginPath();
      g.arc(u.valToPos(x, 'x', true), u.valToPos(y, 'y', true), r * dpr, 0, 2 * Math.PI);
      g.fillStyle = color;
      g.fill();
    };
    g.save();
    g.setLineDash([]);
    dot(a.x[0], a.n[0], '#111', 4);
    if (b) dot(b.x[0], b.n[0], COLORS.o, 4);
    for (const p of inside) {
      const X = u.valToPos(p.x, 'x', true),
        Y = u.valToPos(p.n, 'y', true);
      g.strokeStyle = '#b91c1c';
      g.lineWidth = 2 * dpr;
      g.beginPath();
      g.moveTo(X - 5 * dpr, Y - 5 * dpr);
      g.lineTo(X + 5 * dpr, Y + 5 * dpr);
      g.moveTo(X + 5 * dpr, Y - 5 * dpr);
      g.lineTo(X - 5 * dpr, Y + 5 * dpr);
      g.stroke();
    }
    g.restore();
  };
  return card.plot(
    {
      mode: 2,
      scales: { x: { time: false, range: [0, 1] }, y: { range: [0, 1] } },
      series,
      legend: { live: false },
      cursor: { show: false },
      axes: [xAxis('x (cooperators)'), axis('n (environment)')],
      hooks: { draw: [marks] },
    },
    data,
  );
}

function polyline(u, sidx) {
  const [xs, ys] = u.data[sidx];
  const p = new Path2D(),
    n = xs.length,
    step = Math.max(1, Math.floor(n / 5000));
  for (let i = 0; i < n; i = i < n - 1 && i + step > n - 1 ? n - 1 : i + step) {
    const X = u.valToPos(xs[i], 'x', true),
      Y = u.valToPos(ys[i], 'y', true);
    if (i === 0) p.moveTo(X, Y);
    else p.lineTo(X, Y);
  }
  return { stroke: p, fill: null, clip: null, band: null, gaps: null, flags: 0 };
}

// Switching function phi(t) of an incentive result (the server's
// trajectory.switching_function), its switching times marked.
export function switchingChart(card, res) {
  const tr = res.trajectory,
    phi = tr.switching_function;
  const times = res.switching_times;
  const u = tr.u ? [...tr.u, tr.u[tr.u.length - 1]] : null;
  const series = [
    { label: 't', value: val },
    { label: 'φ switching function', stroke: COLORS.phi, width: 2, value: val },
  ];
  if (u) series.push({ label: 'u control', stroke: COLORS.u, width: 1, scale: 'u', paths: stepped, value: val });
  const zero = (g) => {
    const y = g.valToPos(0, 'y', true),
      { left, width } = g.bbox;
    g.ctx.save();
    g.ctx.setLineDash([]);
    g.ctx.strokeStyle = '#999';
    g.ctx.lineWidth = uPlot.pxRatio;
    g.ctx.beginPath();
    g.ctx.moveTo(left, y);
    g.ctx.lineTo(left + width, y);
    g.ctx.stroke();
    g.ctx.restore();
  };
  return card.plot(
    {
      scales: { x: { time: false }, y: { auto: true }, u: { auto: true } },
      series,
      axes: [xAxis('t'), axis('φ'), ...(u ? [axis('control u', { side: 1, scale: 'u', grid: { show: false } })] : [])],
      hooks: { draw: [zero, ...vlines(() => times, 'rgba(124,58,237,.6)')] },
    },
    [tr.t, phi, ...(u ? [u] : [])],
  );
}
