// uPlot chart specs for Card.plot (see card.js): what a result's members look
// like over time, per iteration and in the phase plane. A run here is
// {label, result: {trajectory, after?, history?, switching_times?}} as the API
// returns them; specs draw one run (colour = variable) or several (colour = run).
import uPlot from './uplot.js';
import { fmt } from './util.js';
import { DASH, runColor } from './theme.js';

const stepped = uPlot.paths.stepped({ align: 1 });
const val = (u, v) => (v == null ? '—' : fmt(v, 5));
const font = (k, size, weight = '') => `${weight}${Math.round(size * k)}px system-ui, sans-serif`;
const scaled = (d, k) => d && d.map((x) => x * k);

// An axis as wide as its longest tick label (about 7 px a character at 12 px).
function axis(t, k, label, extra = {}) {
  return {
    label,
    stroke: t.ink,
    font: font(k, 12),
    labelFont: font(k, 12, '600 '),
    labelSize: 18 * k,
    gap: 5 * k,
    size: (u, values) => (30 + 7 * Math.max(2, ...(values || []).map((v) => String(v ?? '').length))) * k,
    grid: { stroke: t.grid, width: 1 },
    ticks: { stroke: t.grid, width: 1, size: 6 * k },
    ...extra,
  };
}
const xAxis = (t, k, label) => axis(t, k, label, { size: 42 * k });

// A result's time line: trajectory then the after-horizon continuation (whose
// first point, T_f, is not repeated); u is held on each interval, absent after T_f.
export function timeline(res) {
  const tr = res.trajectory,
    af = res.after;
  const t = [...tr.t],
    Tf = t[t.length - 1],
    afterStart = t.length;
  const s = { t, Tf, afterStart, x: [...tr.x], n: [...tr.n], o: tr.o ? [...tr.o] : null };
  s.u = tr.u ? [...tr.u, tr.u[tr.u.length - 1]] : null;
  for (let i = 1; af && i < af.t.length; i++) {
    t.push(af.t[i]);
    s.x.push(af.x[i]);
    s.n.push(af.n[i]);
    if (s.o) s.o.push(af.o[i]);
    if (s.u) s.u.push(null);
  }
  s.end = t[t.length - 1];
  return s;
}

const sameGrid = (a, b) => a.length === b.length && a[0] === b[0] && a[a.length - 1] === b[b.length - 1];

// Columns of several runs on one x: [[x, ...ys], ...] -> [x, ...all ys].
function join(tables) {
  if (tables.length === 1) return tables[0];
  if (tables.every((tb) => sameGrid(tb[0], tables[0][0])))
    return [tables[0][0], ...tables.flatMap((tb) => tb.slice(1))];
  return uPlot.join(tables);
}

// The uncontrolled continuation: shaded from T_f, a dashed line at T_f and,
// where it fits, one label per distinct T_f (so overlays do not stack labels).
function afterHooks(t, k, spans) {
  const live = spans.filter((s) => s.end > s.Tf).filter((s, i, a) => a.findIndex((o) => o.Tf === s.Tf) === i);
  const px = (u, v) => u.valToPos(v, 'x', true);
  return {
    drawClear: [
      (u) => {
        const { top, height } = u.bbox;
        u.ctx.save();
        u.ctx.fillStyle = t.band;
        for (const s of live) u.ctx.fillRect(px(u, s.Tf), top, px(u, s.end) - px(u, s.Tf), height);
        u.ctx.restore();
      },
    ],
    draw: [
      (u) => {
        const g = u.ctx,
          { top, height, left, width } = u.bbox,
          r = uPlot.pxRatio * k;
        g.save();
        live.forEach((s, i) => {
          const x0 = px(u, s.Tf);
          if (x0 < left || x0 > left + width) return;
          g.strokeStyle = t.muted;
          g.setLineDash([4 * r, 3 * r]);
          g.lineWidth = r;
          g.beginPath();
          g.moveTo(x0, top);
          g.lineTo(x0, top + height);
          g.stroke();
          g.font = font(r, 11);
          g.textBaseline = 'top';
          g.textAlign = 'left'; // uPlot leaves its axes' alignment behind
          const room = Math.min(px(u, s.end), left + width) - x0 - 10 * r;
          const text = ['after T_f: no control', 'no control'].find((w) => g.measureText(w).width <= room);
          if (!text) return;
          const y = top + (4 + 15 * i) * r;
          g.fillStyle = `${t.bg}d9`; // a backing, so curves under the label do not hide it
          g.fillRect(x0 + 3 * r, y - 1 * r, g.measureText(text).width + 4 * r, 14 * r);
          g.fillStyle = t.ink;
          g.fillText(text, x0 + 5 * r, y);
        });
        g.restore();
      },
    ],
  };
}

// A time axis from 0 to `end` when the data does not reach it yet.
const xScale = (end) =>
  end ? { time: false, range: (u, lo, hi) => [Math.min(lo, 0), Math.max(hi, end)] } : { time: false };

const spanOf = (s) => ({ Tf: s.Tf, end: s.end });
const NAMES = { x: 'x cooperators', n: 'n environment', o: 'o opinion', u: 'u control' };
const many = (runs) => runs.length > 1;

// A result's floor as the states plot draws it (null without one): the level
// (the floor asked for; for "max", the floor the control holds), what the
// result says of it, and the active arcs ([[t_start, t_end], ...]) where its
// multipliers are positive. The result says all of it; nothing is re-derived.
export function floorOf(res) {
  const c = res?.constraints;
  if (!c || c.n_held == null) return null;
  const max = c.n_min === 'max';
  const level = max ? c.n_held : c.n_min;
  if (typeof level !== 'number') return null;
  return { level, max, held: c.n_held, feasible: c.feasible, arcs: Array.isArray(c.active_arcs) ? c.active_arcs : [] };
}

const plural = (n, one, many) => `${n} ${n === 1 ? one : many}`;
export const floorLabel = (f) =>
  f.max ? `highest floor held, n = ${fmt(f.level, 4)}` : `floor n_min = ${fmt(f.level, 4)}`;
export const arcsLabel = (f) => `floor binds (${plural(f.arcs.length, 'arc', 'arcs')})`;

// The active arcs, shaded under the grid and the curves. The floor often binds
// at single grid points (n touches it and rises again), so an arc is at least
// 3 px wide and marked by a dot on the floor line, or it would not be seen.
function arcHooks(t, k, floor) {
  const min = () => 3 * uPlot.pxRatio * k;
  const mid = (u, [a, b]) => (u.valToPos(a, 'x', true) + u.valToPos(b, 'x', true)) / 2;
  const width = (u, [a, b]) => Math.max(min(), u.valToPos(b, 'x', true) - u.valToPos(a, 'x', true));
  return {
    band: (u) => {
      const { top, height } = u.bbox;
      u.ctx.save();
      u.ctx.fillStyle = t.floorBand;
      for (const arc of floor.arcs) u.ctx.fillRect(mid(u, arc) - width(u, arc) / 2, top, width(u, arc), height);
      u.ctx.restore();
    },
    dots: (u) => {
      const y = u.valToPos(floor.level, 'y', true),
        r = 3.5 * uPlot.pxRatio * k;
      u.ctx.save();
      u.ctx.fillStyle = t.floorEdge;
      for (const arc of floor.arcs) {
        u.ctx.beginPath();
        u.ctx.arc(mid(u, arc), y, r, 0, 2 * Math.PI);
        u.ctx.fill();
      }
      u.ctx.restore();
    },
  };
}

// States x, n, o of one run, or one state of several runs (variable given).
// floor (floorOf, one run only): the floor as a line over [0, T_f], its
// active arcs shaded, each with a legend entry.
export function statesSpec(runs, { variable = null, end = null, file, fileTitle, floor = null } = {}) {
  const lines = runs.map((r) => timeline(r.result));
  const vars = variable ? [variable] : ['x', 'n', 'o'].filter((v) => lines.some((l) => l[v]));
  const withVar = runs.map((r, i) => i).filter((i) => vars.some((v) => lines[i][v]));
  const data = join(withVar.map((i) => [lines[i].t, ...vars.filter((v) => lines[i][v]).map((v) => lines[i][v])]));
  const onFloor = floor && runs.length === 1 && vars.includes('n') ? floor : null;
  if (onFloor) {
    const Tf = lines[0].Tf;
    data.push(data[0].map((t) => (t <= Tf ? onFloor.level : null)));
    if (onFloor.arcs.length) data.push(data[0].map(() => null)); // the arcs' legend entry draws no line
  }
  let summary = withVar
    .flatMap((i) =>
      vars
        .filter((v) => lines[i][v])
        .map((v) => describe(`${v}${many(runs) ? ` (${runs[i].label})` : ''}`, lines[i][v], lines[i].t)),
    )
    .join(' ');
  if (onFloor)
    summary +=
      ` ${floorLabel(onFloor)}; the lowest n held is ${fmt(onFloor.held, 5)}` +
      (onFloor.feasible === false ? ' (the floor asked for is not held).' : '.') +
      (onFloor.arcs.length
        ? ` The floor binds on ${plural(onFloor.arcs.length, 'arc', 'arcs')}: ${onFloor.arcs.map(([a, b]) => (a === b ? `t = ${fmt(a, 4)}` : `t = ${fmt(a, 4)} to ${fmt(b, 4)}`)).join(', ')}.`
        : ' It binds nowhere.');
  return {
    data,
    summary,
    file,
    fileTitle,
    floor: onFloor,
    build: (t, k) => {
      const hooks = afterHooks(
        t,
        k,
        withVar.map((i) => spanOf(lines[i])),
      );
      if (onFloor?.arcs.length) {
        const arcs = arcHooks(t, k, onFloor);
        hooks.drawClear.unshift(arcs.band);
        hooks.draw.push(arcs.dots);
      }
      return {
        scales: { x: xScale(end), y: { range: [0, 1] } },
        series: [
          { label: 't', value: val },
          ...withVar.flatMap((i) =>
            vars
              .filter((v) => lines[i][v])
              .map((v) => ({
                label: many(runs) ? runs[i].label : NAMES[v],
                stroke: many(runs) ? runColor(t, runs[i].color ?? i) : t[v],
                dash: scaled(many(runs) ? undefined : DASH[v], k),
                width: 2 * k,
                value: val,
              })),
          ),
          ...(onFloor
            ? [
                {
                  label: floorLabel(onFloor),
                  stroke: t.floor,
                  dash: scaled(DASH.floor, k),
                  width: 1.5 * k,
                  value: val,
                },
                ...(onFloor.arcs.length
                  ? [{ label: arcsLabel(onFloor), stroke: t.floorEdge, fill: t.floorBand, width: 6 * k, value: val }]
                  : []),
              ]
            : []),
        ],
        axes: [xAxis(t, k, 'time t'), axis(t, k, variable ? NAMES[variable] : 'state (fraction)')],
        hooks,
        cursor: { drag: { x: true, y: false } },
        legend: { live: true },
      };
    },
  };
}

// The control u(t), held on each interval, on its own axis: linear or asinh
// (a symmetric log that shows both the spikes and the small values).
export function controlSpec(runs, { scale = 'linear', end = null, file, fileTitle } = {}) {
  const lines = runs
    .map((r) => timeline(r.result))
    .map((l, i) => ({ l, i }))
    .filter(({ l }) => l.u);
  const data = join(lines.map(({ l }) => [l.t, l.u]));
  return {
    data,
    file,
    fileTitle,
    summary: lines.map(({ l, i }) => describe(`u${many(runs) ? ` (${runs[i].label})` : ''}`, l.u, l.t)).join(' '),
    build: (t, k) => ({
      scales: { x: xScale(end), y: scale === 'asinh' ? { distr: 4, asinh: 0.01 } : { auto: true } },
      series: [
        { label: 't', value: val },
        ...lines.map(({ i }) => ({
          label: many(runs) ? runs[i].label : NAMES.u,
          stroke: many(runs) ? runColor(t, runs[i].color ?? i) : t.u,
          width: 1.5 * k,
          paths: stepped,
          value: val,
        })),
      ],
      axes: [xAxis(t, k, 'time t'), axis(t, k, scale === 'asinh' ? 'control u (asinh scale)' : 'control u')],
      hooks: afterHooks(
        t,
        k,
        lines.map(({ l }) => spanOf(l)),
      ),
      cursor: { drag: { x: true, y: false } },
    }),
  };
}

// J or |Θ| per iteration k of several histories [{k, J, theta}].
export function historyData(histories, key) {
  const tables = histories.map((h) => [
    h.map((r) => r.k),
    h.map((r) => (key === 'J' ? r.J : r.theta ? Math.abs(r.theta) : null)),
  ]);
  return tables.length ? join(tables) : [[], []];
}

export function historySpec(runs, key, { log = key === 'theta', file, fileTitle } = {}) {
  const name = key === 'J' ? 'J' : '|Θ|';
  const data = historyData(
    runs.map((r) => r.history),
    key,
  );
  return {
    data,
    file,
    fileTitle,
    summary: runs
      .map((r, i) => describe(`${name}${many(runs) ? ` (${r.label})` : ''}`, data[i + 1], data[0], 'k'))
      .join(' '),
    build: (t, k) => ({
      scales: { x: { time: false }, y: log ? { distr: 3, log: 10 } : { auto: true } },
      series: [
        { label: 'k', value: (u, v) => (v == null ? '—' : String(v)) },
        ...runs.map((r, i) => ({
          label: many(runs) ? r.label : name,
          stroke: many(runs) ? runColor(t, r.color ?? i) : key === 'J' ? t.x : t.u,
          width: 2 * k,
          value: val,
          points: { show: true, size: 4 * k },
          spanGaps: true,
        })),
      ],
      axes: [
        {
          ...xAxis(t, k, 'iteration k'),
          incrs: [1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 5000, 10000],
        },
        axis(t, k, key === 'J' ? 'J(u_k)' : '|Θ(u_k)|', log ? { values: (u, vs) => vs.map(decade) } : {}),
      ],
      cursor: { drag: { x: true, y: false } },
    }),
  };
}
const decade = (v) => (v == null ? '' : v >= 1e-3 && v < 1e5 ? String(v) : v.toExponential(0));

// The phase portrait (x, n): each run's trajectory, its continuation after T_f
// (dashed, with arrows giving the direction of time), a dot at the start, and
// the interior fixed points the server found (POST /regime) for a single run.
export function phaseSpec(runs, { fixedPoints = [], file, fileTitle } = {}) {
  const inside = fixedPoints.filter((p) => p.x > 0 && p.x < 1 && p.n > 0 && p.n < 1);
  const lines = runs.map((r) => timeline(r.result));
  const data = [null],
    parts = [];
  lines.forEach((l, i) => {
    data.push([l.x.slice(0, l.afterStart), l.n.slice(0, l.afterStart)]);
    parts.push({ i, after: false });
    if (l.t.length > l.afterStart) {
      data.push([l.x.slice(l.afterStart - 1), l.n.slice(l.afterStart - 1)]);
      parts.push({ i, after: true });
    }
  });
  const summary =
    lines
      .map(
        (l, i) =>
          `${many(runs) ? `${runs[i].label}: ` : ''}from (${fmt(l.x[0], 3)}, ${fmt(l.n[0], 3)}) to (${fmt(l.x.at(-1), 3)}, ${fmt(l.n.at(-1), 3)}).`,
      )
      .join(' ') + inside.map((p) => ` Interior fixed point (${fmt(p.x, 4)}, ${fmt(p.n, 4)}), ${p.kind}.`).join('');
  return {
    data,
    summary,
    file,
    fileTitle,
    build: (t, k) => {
      const color = (p) => (many(runs) ? runColor(t, runs[p.i].color ?? p.i) : p.after ? t.after : t.x);
      const marks = (u) => {
        const g = u.ctx,
          r = uPlot.pxRatio * k;
        const P = (x, y) => [u.valToPos(x, 'x', true), u.valToPos(y, 'y', true)];
        g.save();
        g.setLineDash([]);
        parts.forEach((p, j) => arrows(g, u.data[j + 1], P, color(p), r, p.after ? 3 : 4));
        lines.forEach((l, i) => {
          const [X, Y] = P(l.x[0], l.n[0]);
          g.beginPath();
          g.arc(X, Y, 4.5 * r, 0, 2 * Math.PI);
          g.fillStyle = many(runs) ? runColor(t, runs[i].color ?? i) : t.fixed;
          g.fill();
        });
        for (const p of inside) {
          const [X, Y] = P(p.x, p.n);
          g.strokeStyle = t.fixed;
          g.lineWidth = 2 * r;
          g.beginPath();
          g.moveTo(X - 5 * r, Y - 5 * r);
          g.lineTo(X + 5 * r, Y + 5 * r);
          g.moveTo(X + 5 * r, Y - 5 * r);
          g.lineTo(X - 5 * r, Y + 5 * r);
          g.stroke();
        }
        g.restore();
      };
      return {
        mode: 2,
        scales: { x: { time: false, range: [0, 1] }, y: { range: [0, 1] } },
        series: [
          {},
          ...parts.map((p) => ({
            label: `${many(runs) ? `${runs[p.i].label} ` : ''}${p.after ? 'after T_f (no control)' : 'trajectory'}`,
            stroke: color(p),
            width: (p.after ? 1.75 : 2) * k,
            dash: p.after ? scaled(DASH.after, k) : undefined,
            paths: polyline,
          })),
        ],
        legend: { live: false },
        cursor: { show: false },
        axes: [xAxis(t, k, 'x (cooperators)'), axis(t, k, 'n (environment)')],
        hooks: { draw: [marks] },
      };
    },
  };
}

// Arrowheads at even steps along a path [xs, ys], pointing the way time runs.
function arrows(g, [xs, ys], P, color, r, count) {
  const n = xs.length;
  if (n < 3) return;
  g.fillStyle = color;
  for (let a = 1; a <= count; a++) {
    const i = Math.floor((a * (n - 1)) / (count + 1));
    const [x0, y0] = P(xs[i], ys[i]);
    let j = i + 1,
      x1 = x0,
      y1 = y0;
    while (j < n && Math.hypot(x1 - x0, y1 - y0) < 3 * r) [x1, y1] = P(xs[j++], ys[j - 1]);
    const ang = Math.atan2(y1 - y0, x1 - x0);
    if (!Number.isFinite(ang) || (x1 === x0 && y1 === y0)) continue;
    const L = 9 * r,
      W = 4.5 * r;
    g.beginPath();
    g.moveTo(x0 + Math.cos(ang) * L, y0 + Math.sin(ang) * L);
    g.lineTo(x0 - Math.sin(ang) * W, y0 + Math.cos(ang) * W);
    g.lineTo(x0 + Math.sin(ang) * W, y0 - Math.cos(ang) * W);
    g.closePath();
    g.fill();
  }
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

// The switching function φ(t) of an incentive result (the server's
// trajectory.switching_function), zero line and switching times marked.
export function switchingSpec(run, { file, fileTitle } = {}) {
  const tr = run.result.trajectory,
    times = run.result.switching_times || [];
  return {
    data: [tr.t, tr.switching_function],
    file,
    fileTitle,
    summary: `${describe('φ', tr.switching_function, tr.t)} ${times.length} switching times.`,
    build: (t, k) => ({
      scales: { x: { time: false }, y: { auto: true } },
      series: [
        { label: 't', value: val },
        { label: 'φ switching function', stroke: t.phi, width: 2 * k, value: val },
      ],
      axes: [xAxis(t, k, 'time t'), axis(t, k, 'switching function φ')],
      cursor: { drag: { x: true, y: false } },
      hooks: {
        draw: [
          (u) => {
            const g = u.ctx,
              { top, height, left, width } = u.bbox,
              r = uPlot.pxRatio * k;
            g.save();
            g.strokeStyle = t.muted;
            g.lineWidth = r;
            const y = u.valToPos(0, 'y', true);
            g.beginPath();
            g.moveTo(left, y);
            g.lineTo(left + width, y);
            g.stroke();
            g.strokeStyle = t.u;
            g.setLineDash([3 * r, 3 * r]);
            for (const s of times) {
              const x = u.valToPos(s, 'x', true);
              if (x < left || x > left + width) continue;
              g.beginPath();
              g.moveTo(x, top);
              g.lineTo(x, top + height);
              g.stroke();
            }
            g.restore();
          },
        ],
      },
    }),
  };
}

// A series in words, for the chart's text alternative.
function describe(name, ys, xs, xname = 't') {
  let lo = Infinity,
    hi = -Infinity,
    first = null,
    last = null;
  ys.forEach((v, i) => {
    if (v == null) return;
    if (first == null) first = i;
    last = i;
    lo = Math.min(lo, v);
    hi = Math.max(hi, v);
  });
  if (first == null) return `${name}: no values.`;
  return `${name} from ${fmt(ys[first], 3)} at ${xname} = ${fmt(xs[first], 3)} to ${fmt(ys[last], 3)} at ${xname} = ${fmt(xs[last], 3)}, between ${fmt(lo, 3)} and ${fmt(hi, 3)}.`;
}
