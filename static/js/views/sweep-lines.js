// Line plots of a sweep: the metrics over one axis (a one-axis sweep's map, a
// zip sweep over its first axis), or slices of a two-axis map along one axis
// with the other fixed at one value or each of its values. Several metrics
// share the plot, each on its own y axis (left, right, then outward). A spec
// for Card.plot (card.js), so it reads from the keyboard and exports as the
// run's plots do.
import { fmt } from '../util.js';
import { runColor } from '../theme.js';

const DASHES = [undefined, [8, 4], [2, 3], [10, 3, 2, 3]];
const val = (u, v) => (v == null ? '—' : fmt(v, 5));

// xs: the axis values (numbers); lines: [{label, metric, ys, colour?, dash?}] (ys by
// position in xs); metrics: {key: name}; scales: {metric: shared scale} for metrics
// in one unit, named by scaleNames; xLabel, xLog.
export function linesSpec({
  xs,
  xLabel,
  xLog,
  lines,
  metrics,
  scales = {},
  scaleNames = {},
  file,
  fileTitle,
  summary,
}) {
  // uPlot wants x ascending: the points in the order of their axis value.
  const order = xs.map((x, i) => i).sort((a, b) => xs[a] - xs[b]);
  const data = [order.map((i) => xs[i]), ...lines.map((l) => order.map((i) => l.ys[i] ?? null))];
  const scaleOf = (m) => scales[m] ?? m;
  const keys = [...new Set(lines.map((l) => scaleOf(l.metric)))];
  const nameOf = (key) => {
    const own = lines.filter((l) => scaleOf(l.metric) === key).map((l) => l.metric);
    return own.length > 1 || !(own[0] in metrics) ? (scaleNames[key] ?? key) : metrics[own[0]];
  };
  return {
    data,
    order,
    yAxes: keys.map(nameOf),
    file,
    fileTitle,
    summary,
    build: (t, k) => ({
      scales: {
        x: { time: false, distr: xLog ? 3 : 1 },
        ...Object.fromEntries(keys.map((m) => [m, { auto: true }])),
      },
      series: [
        { label: xLabel, value: val },
        ...lines.map((l, i) => ({
          label: l.label,
          scale: scaleOf(l.metric),
          stroke: runColor(t, keys.length > 1 && lines.length === keys.length ? i : (l.colour ?? i)),
          dash: (keys.length > 1 && lines.length > keys.length
            ? DASHES[keys.indexOf(scaleOf(l.metric)) % 4]
            : l.dash
          )?.map((d) => d * k),
          width: 2 * k,
          value: val,
          points: { show: true, size: 5 * k },
          spanGaps: false,
        })),
      ],
      axes: [
        {
          label: xLabel,
          stroke: t.ink,
          font: `${12 * k}px system-ui, sans-serif`,
          labelFont: `600 ${12 * k}px system-ui, sans-serif`,
          grid: { stroke: t.grid, width: 1 },
          ticks: { stroke: t.grid, width: 1 },
        },
        ...keys.map((m, i) => ({
          scale: m,
          side: i % 2 ? 1 : 3,
          label: nameOf(m),
          stroke: keys.length > 1 ? runColor(t, i) : t.ink,
          font: `${12 * k}px system-ui, sans-serif`,
          labelFont: `600 ${12 * k}px system-ui, sans-serif`,
          size: (u, values) => (30 + 7 * Math.max(2, ...(values || []).map((v) => String(v ?? '').length))) * k,
          grid: { show: i === 0, stroke: t.grid, width: 1 },
          ticks: { stroke: t.grid, width: 1 },
        })),
      ],
      cursor: { drag: { x: false, y: false } },
      legend: { live: true },
    }),
  };
}
