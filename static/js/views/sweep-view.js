// The sweep page's DOM: the axes chooser (one or two fields of the problem
// form, each a range with a count, linear or log) or a pasted sweep document,
// the progress bar with its ETA, and the map: a heatmap on a canvas with a
// colour bar for two axes, a line plot for one, the metric chooser and the
// CSV link. It draws what it is given and reports what is asked of it; the
// sweep page (sweep-page.js) talks to the server.
import uPlot from '../uplot.js';
import { ALL_FIELDS } from '../fields.js';
import { el, fmt } from '../util.js';
import { theme, onThemeChange } from '../theme.js';

// What a map can show: a point summary's numeric columns (docs/sweeps.md).
export const METRICS = [
  ['J', 'J (objective, maximised)'],
  ['theta', 'Θ (the paper’s optimality measure)'],
  ['gradient_norm', 'gradient norm (exact, projected)'],
  ['switches', 'switches of u'],
  ['x_T', 'x(T)'],
  ['n_T', 'n(T)'],
  ['o_T', 'o(T)'],
  ['mean_abs_u', 'mean |u|'],
  ['max_abs_u', 'max |u|'],
  ['iterations_done', 'iterations done'],
  ['solve_ms', 'solve ms'],
];

// Numeric fields of the form an axis can sweep (payoff entries included).
const AXIS_FIELDS = ALL_FIELDS.filter((f) => !f.type && f.ptr !== '/dt');

// Viridis at nine stops: perceptually even, readable under colour-vision deficiencies.
const VIRIDIS = [
  [68, 1, 84],
  [71, 44, 122],
  [59, 81, 139],
  [44, 113, 142],
  [33, 144, 141],
  [39, 173, 129],
  [92, 200, 99],
  [170, 220, 50],
  [253, 231, 37],
];
export function colour(t) {
  const x = Math.min(1, Math.max(0, t)) * (VIRIDIS.length - 1);
  const i = Math.min(VIRIDIS.length - 2, Math.floor(x)),
    f = x - i;
  const c = VIRIDIS[i].map((v, k) => Math.round(v + f * (VIRIDIS[i + 1][k] - v)));
  return `rgb(${c.join(',')})`;
}

const label = (ptr) => AXIS_FIELDS.find((f) => f.ptr === ptr)?.label ?? ptr;
const isPayoff = (ptr) => /^\/game\/A[01]\/\d$/.test(ptr);

export class SweepView {
  static urlKeys = ['sweep', 'metric'];

  constructor(root) {
    this.root = root;
    this.handlers = {};
    this.metric = 'J';
    this.sweepId = null;
    this.status = null;
    this.table = null;
    const q = (s) => root.querySelector(s);
    this.axesBox = q('#sweep-axes');
    this.docBox = q('#sweep-doc');
    this.errors = q('#sweep-errors');
    this.progress = q('#sweep-progress');
    this.progressText = q('#sweep-progress-text');
    this.metricSelect = q('#sweep-metric');
    this.csv = q('#sweep-csv');
    this.map = q('#sweep-map');
    this.canvas = q('#sweep-canvas');
    this.tip = q('#sweep-tip');
    this.alt = q('#sweep-alt');
    this.line = q('#sweep-line');
    this.heading = q('#sweep-heading');
    this.axisRows = [0, 1].map((i) => this.axisRow(i));
    this.axesBox.replaceChildren(...this.axisRows.map((r) => r.row));
    this.metricSelect.replaceChildren(...METRICS.map(([k, name]) => el('option', { value: k }, name)));
    this.metricSelect.addEventListener('change', () => {
      this.metric = this.metricSelect.value;
      this.handlers.metric?.(this.metric);
      this.draw();
    });
    q('#sweep-run').addEventListener('click', () => this.handlers.submit?.({ axes: this.readAxes() }));
    q('#sweep-run-doc').addEventListener('click', () => {
      try {
        this.handlers.submit?.({ doc: JSON.parse(this.docBox.value) });
      } catch (e) {
        this.showErrors([`Sweep document: ${e.message}`]);
      }
    });
    q('#sweep-fill-doc').addEventListener('click', () => this.handlers.document?.({ axes: this.readAxes() }));
    q('#sweep-cancel').addEventListener('click', () => this.sweepId && this.handlers.cancel?.(this.sweepId));
    this.cellText = q('#sweep-cell');
    this.canvas.addEventListener('keydown', (ev) => this.key(ev));
    this.canvas.addEventListener('focus', () => this.draw());
    this.canvas.addEventListener('blur', () => this.draw());
    this.canvas.addEventListener('mousemove', (ev) => this.hover(ev));
    this.canvas.addEventListener('mouseleave', () => (this.tip.hidden = true));
    this.canvas.addEventListener('click', (ev) => {
      const cell = this.cellAt(ev);
      if (cell && cell.row) this.handlers.open?.(this.sweepId, cell.index);
    });
    onThemeChange(() => this.draw());
    new ResizeObserver(() => this.draw()).observe(this.map);
  }

  on(name, fn) {
    this.handlers[name] = fn;
  }
  urlState() {
    return { sweep: this.sweepId, metric: this.metric === 'J' ? null : this.metric };
  }
  applyUrl({ sweep, metric }) {
    this.metric = METRICS.some(([k]) => k === metric) ? metric : 'J';
    this.metricSelect.value = this.metric;
    if ((sweep || null) !== this.sweepId) {
      this.sweepId = sweep || null;
      this.status = this.table = null;
      this.draw();
    }
  }

  axisRow(i) {
    const id = (s) => `sweep-axis${i}-${s}`;
    const field = el(
      'select',
      { id: id('path') },
      i ? el('option', { value: '' }, '(none: one axis)') : null,
      ...AXIS_FIELDS.map((f) => el('option', { value: f.ptr }, `${f.label} — ${f.ptr}`)),
    );
    const num = (s, v, attrs = {}) => el('input', { id: id(s), inputmode: 'decimal', value: v, ...attrs });
    const from = num('from', i ? '0.3' : '0.001'),
      to = num('to', i ? '0.9' : '1'),
      count = num('count', i ? '7' : '9', { inputmode: 'numeric' });
    const spacing = el(
      'select',
      { id: id('spacing') },
      el('option', { value: 'linspace' }, 'linear'),
      el('option', { value: 'logspace' }, 'log'),
    );
    field.value = i ? '/game/theta' : '/objective/C2';
    spacing.value = i ? 'linspace' : 'logspace';
    const lab = (s, text) => el('label', { for: id(s) }, text);
    const row = el(
      'fieldset',
      { class: 'sweep-axis' },
      el('legend', {}, i ? 'Second axis (y)' : 'First axis (x)'),
      el('div', { class: 'sweep-axis-path' }, lab('path', 'Field'), field),
      el('div', {}, lab('from', 'From'), from),
      el('div', {}, lab('to', 'To'), to),
      el('div', {}, lab('count', 'Count'), count),
      el('div', {}, lab('spacing', 'Spacing'), spacing),
    );
    return { row, field, from, to, count, spacing };
  }

  // [{path, spacing, from, to, count}] as typed (the server validates them).
  readAxes() {
    return this.axisRows
      .filter((r) => r.field.value)
      .map((r) => ({
        path: r.field.value,
        spacing: r.spacing.value,
        from: Number(r.from.value),
        to: Number(r.to.value),
        count: Number(r.count.value),
      }));
  }

  setDocument(doc) {
    this.docBox.value = JSON.stringify(doc, null, 2);
    this.docBox.closest('details').open = true;
  }

  showErrors(messages) {
    this.errors.hidden = !messages.length;
    this.errors.replaceChildren(...messages.map((m) => el('span', {}, m, el('br'))));
  }

  // A sweep's status body (GET /sweeps/{id} or an event).
  showStatus(s) {
    if (!s) {
      this.progress.value = 0;
      this.progressText.textContent = this.sweepId ? 'This sweep is gone.' : 'No sweep yet.';
      return;
    }
    if (s.axes?.[0]?.values) this.status = s;
    else if (this.status) this.status = { ...this.status, ...s, axes: this.status.axes };
    const { done, total } = s.progress;
    this.progress.max = total || 1;
    this.progress.value = done;
    const eta = s.eta_seconds == null ? '' : `, about ${Math.ceil(s.eta_seconds)} s left`;
    const failed = s.counts.failed ? `, ${s.counts.failed} failed` : '';
    this.progressText.textContent = `${s.status}: ${done} of ${total} points${failed}${eta}`;
    this.root.querySelector('#sweep-cancel').disabled = !['queued', 'running'].includes(s.status);
    this.csv.href = this.handlers.csvUrl?.(s.id) ?? '#';
    this.csv.hidden = false;
    this.heading.textContent = `Sweep ${s.id.slice(-6)} · ${s.points} points`;
  }

  // The finished points so far: {columns: {index: [...], J: [...], ...}}.
  showTable(table) {
    this.table = table;
    this.draw();
  }

  // ---- the map ------------------------------------------------------------
  grid() {
    const s = this.status;
    if (!s?.axes?.[0]?.values) return null;
    const axes = s.mode === 'zip' ? s.axes.slice(0, 1) : s.axes.slice(0, 2);
    const cols = this.table?.columns ?? { index: [] };
    const rows = new Map(cols.index.map((idx, k) => [idx, k]));
    const value = (idx) => {
      const k = rows.get(idx);
      return k === undefined ? undefined : cols[this.metric]?.[k];
    };
    return { s, axes, cols, rows, value };
  }

  draw() {
    const g = this.grid();
    const two = g && g.axes.length === 2;
    this.canvas.hidden = !two;
    this.root.querySelector('#sweep-colourbar-note').hidden = !two;
    this.line.hidden = !g || two;
    if (!g) {
      this.alt.textContent = 'No sweep to map yet: choose the axes and press Run sweep.';
      this.map.dataset.filled = '0';
      return;
    }
    this.map.dataset.filled = String(g.cols.index.length);
    this.map.dataset.cells = String(g.s.points);
    if (two) this.heatmap(g);
    else this.linePlot(g);
  }

  // Layout of the heatmap in CSS px.
  frame() {
    const w = Math.max(280, this.map.clientWidth || 600);
    const h = Math.round(Math.min(460, Math.max(240, w * 0.6)));
    return { w, h, left: 64, right: 96, top: 12, bottom: 46 };
  }

  heatmap(g) {
    const t = theme();
    const f = this.frame();
    const dpr = window.devicePixelRatio || 1;
    this.canvas.width = f.w * dpr;
    this.canvas.height = f.h * dpr;
    this.canvas.style.width = `${f.w}px`;
    this.canvas.style.height = `${f.h}px`;
    const ctx = this.canvas.getContext('2d');
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = t.bg;
    ctx.fillRect(0, 0, f.w, f.h);
    const [ax, ay] = g.axes;
    const nx = ax.values.length,
      ny = ay.values.length;
    const pw = f.w - f.left - f.right,
      ph = f.h - f.top - f.bottom;
    const cw = pw / nx,
      ch = ph / ny;
    const vals = [];
    for (let i = 0; i < nx * ny; i++) {
      const v = g.value(i);
      if (typeof v === 'number' && Number.isFinite(v)) vals.push(v);
    }
    const lo = vals.length ? Math.min(...vals) : 0,
      hi = vals.length ? Math.max(...vals) : 1;
    const scale = (v) => (hi > lo ? (v - lo) / (hi - lo) : 0.5);
    // Cells: x = first axis, y = second (up); point index = ix * ny + iy (grid order).
    for (let ix = 0; ix < nx; ix++)
      for (let iy = 0; iy < ny; iy++) {
        const idx = ix * ny + iy,
          v = g.value(idx);
        // Edges on whole pixels: neighbouring cells meet without a seam.
        const x0 = Math.round(f.left + ix * cw),
          x1 = Math.round(f.left + (ix + 1) * cw);
        const y0 = Math.round(f.top + (ny - 1 - iy) * ch),
          y1 = Math.round(f.top + (ny - iy) * ch);
        if (typeof v === 'number' && Number.isFinite(v)) ctx.fillStyle = colour(scale(v));
        else ctx.fillStyle = g.rows.has(idx) ? t.muted : t.grid; // failed / no value, or not yet
        ctx.fillRect(x0, y0, x1 - x0, y1 - y0);
      }
    // Regime boundaries: where neighbouring points' regime labels (the server's) differ.
    const regimes = g.cols.regime;
    const payoffAxes = isPayoff(ax.path) && isPayoff(ay.path);
    if (payoffAxes && regimes) {
      const reg = (i) => (g.rows.has(i) ? regimes[g.rows.get(i)] : undefined);
      ctx.beginPath();
      for (let ix = 0; ix < nx; ix++)
        for (let iy = 0; iy < ny; iy++) {
          const a = reg(ix * ny + iy);
          if (a === undefined) continue;
          const x = f.left + ix * cw,
            y = f.top + (ny - 1 - iy) * ch;
          const right = ix + 1 < nx ? reg((ix + 1) * ny + iy) : undefined;
          const up = iy + 1 < ny ? reg(ix * ny + iy + 1) : undefined;
          if (right !== undefined && right !== a) (ctx.moveTo(x + cw, y), ctx.lineTo(x + cw, y + ch));
          if (up !== undefined && up !== a) (ctx.moveTo(x, y), ctx.lineTo(x + cw, y));
        }
      // A light line inside a dark one: visible on every colour of the map.
      ctx.strokeStyle = '#000';
      ctx.lineWidth = 4;
      ctx.stroke();
      ctx.strokeStyle = '#fff';
      ctx.lineWidth = 2;
      ctx.stroke();
    }
    // A dot in each cell whose solve did not converge (the server's verdict).
    const verdicts = g.cols.convergence;
    let unconverged = 0;
    if (verdicts) {
      const r = Math.min(6, Math.max(2, Math.min(cw, ch) / 10));
      ctx.beginPath();
      for (let ix = 0; ix < nx; ix++)
        for (let iy = 0; iy < ny; iy++) {
          const k = g.rows.get(ix * ny + iy);
          if (k === undefined || verdicts[k] !== 'not_converged') continue;
          unconverged++;
          const x = f.left + (ix + 0.5) * cw,
            y = f.top + (ny - 1 - iy + 0.5) * ch;
          ctx.moveTo(x + r, y);
          ctx.arc(x, y, r, 0, 2 * Math.PI);
        }
      ctx.fillStyle = '#fff';
      ctx.fill();
      ctx.strokeStyle = '#000';
      ctx.lineWidth = 1;
      ctx.stroke();
    }
    this.boundaries = payoffAxes && !!regimes;
    const found = this.boundaries ? [...new Set(regimes)].sort() : [];
    this.root.querySelector('#sweep-colourbar-note').textContent =
      'Hover a cell for its values; click it to open that point\u2019s run (or focus the map, move with the arrow keys, Enter). Grey: not finished yet (lighter) or no value (darker).' +
      (unconverged ? ` Dots: ${unconverged} point(s) whose solve did not converge (the server\u2019s verdict).` : '') +
      (found.length > 1
        ? ` Lines: boundaries between the regimes of the points\u2019 games (${found.join(', ')}; the server\u2019s labels).`
        : '');
    // Axes: ticks at a few cells, the value there; log axes say so.
    ctx.fillStyle = t.ink;
    ctx.font = '12px system-ui, sans-serif';
    ctx.textAlign = 'center';
    ctx.textBaseline = 'top';
    for (const ix of ticks(nx)) ctx.fillText(val(ax.values[ix], 3), f.left + (ix + 0.5) * cw, f.top + ph + 4);
    ctx.fillText(axisTitle(ax), f.left + pw / 2, f.h - 18);
    ctx.textAlign = 'right';
    ctx.textBaseline = 'middle';
    for (const iy of ticks(ny)) ctx.fillText(val(ay.values[iy], 3), f.left - 4, f.top + (ny - 1 - iy + 0.5) * ch);
    ctx.save();
    ctx.translate(12, f.top + ph / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textAlign = 'center';
    ctx.fillText(axisTitle(ay), 0, 0);
    ctx.restore();
    // The colour bar, with the metric's range.
    const bx = f.w - f.right + 16,
      bw = 14;
    for (let k = 0; k < ph; k++) {
      ctx.fillStyle = colour(1 - k / ph);
      ctx.fillRect(bx, f.top + k, bw, 1.5);
    }
    ctx.strokeStyle = t.muted;
    ctx.lineWidth = 1;
    ctx.strokeRect(bx, f.top, bw, ph);
    ctx.fillStyle = t.ink;
    ctx.textAlign = 'left';
    ctx.textBaseline = 'top';
    ctx.fillText(fmt(hi, 4), bx + bw + 4, f.top);
    ctx.textBaseline = 'bottom';
    ctx.fillText(fmt(lo, 4), bx + bw + 4, f.top + ph);
    ctx.save();
    ctx.translate(bx + bw + 12, f.top + ph / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textAlign = 'center';
    ctx.textBaseline = 'middle';
    ctx.fillText(METRICS.find(([k]) => k === this.metric)[1], 0, 0);
    ctx.restore();
    this.layout = { f, nx, ny, cw, ch };
    this.outline(ctx, t);
    const name = METRICS.find(([k]) => k === this.metric)[1];
    const altText =
      `Heatmap of ${name} over ${axisTitle(ax)} (${nx} values, ${val(ax.values[0], 3)} to ${val(ax.values[nx - 1], 3)}) ` +
      `and ${axisTitle(ay)} (${ny} values, ${val(ay.values[0], 3)} to ${val(ay.values[ny - 1], 3)}): ` +
      `${g.cols.index.length} of ${nx * ny} points finished` +
      (vals.length ? `, ${name} from ${fmt(lo, 4)} to ${fmt(hi, 4)}` : '') +
      (this.boundaries ? '; black lines are the boundaries between the points’ regimes' : '') +
      (unconverged ? `; dotted cells: ${unconverged} point(s) not converged` : '') +
      '. The table is in the CSV.';
    this.canvas.setAttribute('aria-label', altText);
    this.alt.textContent = altText;
  }

  // Cell (ix, iy) of the heatmap: its point index and row (null: not finished).
  cell(ix, iy) {
    const L = this.layout,
      g = this.grid();
    if (!L || !g || g.axes.length !== 2 || ix < 0 || ix >= L.nx || iy < 0 || iy >= L.ny) return null;
    const index = ix * L.ny + iy;
    const k = g.rows.get(index);
    const row = k === undefined ? null : Object.fromEntries(Object.keys(g.cols).map((c) => [c, g.cols[c][k]]));
    return { ix, iy, index, row, g };
  }

  cellAt(ev) {
    const L = this.layout;
    if (!L) return null;
    const r = this.canvas.getBoundingClientRect();
    const ix = Math.floor((ev.clientX - r.left - L.f.left) / L.cw),
      iyDown = Math.floor((ev.clientY - r.top - L.f.top) / L.ch);
    return this.cell(ix, L.ny - 1 - iyDown);
  }

  describe(c) {
    const [ax, ay] = c.g.axes;
    return (
      `${axisTitle(ax)} = ${val(ax.values[c.ix], 4)}, ${axisTitle(ay)} = ${val(ay.values[c.iy], 4)}: ` +
      (c.row
        ? `${this.metric} = ${fmt(c.row[this.metric], 5)}${c.row.regime ? ` · ${c.row.regime}` : ''}` +
          `${c.row.convergence === 'not_converged' ? ' · not converged' : ''}` +
          `${c.row.warnings?.length ? ` · ${c.row.warnings.length} warning(s)` : ''} (click or Enter: open the run)`
        : 'not yet')
    );
  }

  hover(ev) {
    const c = this.cellAt(ev);
    if (!c) return (this.tip.hidden = true);
    this.tip.textContent = this.describe(c);
    const r = this.map.getBoundingClientRect();
    this.tip.style.left = `${Math.min(ev.clientX - r.left + 12, r.width - 220)}px`;
    this.tip.style.top = `${ev.clientY - r.top + 12}px`;
    this.tip.hidden = false;
    this.canvas.style.cursor = c.row ? 'pointer' : 'default';
  }

  // The keyboard: arrows move a selected cell (Shift: 5 at a time), Enter opens its run.
  key(ev) {
    const L = this.layout;
    if (!L) return;
    const step = ev.shiftKey ? 5 : 1;
    const move = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] }[ev.key];
    const sel = this.sel ?? { ix: 0, iy: 0 };
    if (move) {
      ev.preventDefault();
      this.sel = {
        ix: Math.min(L.nx - 1, Math.max(0, sel.ix + move[0])),
        iy: Math.min(L.ny - 1, Math.max(0, sel.iy + move[1])),
      };
    } else if (ev.key === 'Enter') {
      const c = this.cell(sel.ix, sel.iy);
      if (c?.row) this.handlers.open?.(this.sweepId, c.index);
      return;
    } else return;
    this.draw();
    const c = this.cell(this.sel.ix, this.sel.iy);
    if (c) this.cellText.textContent = this.describe(c);
  }

  // The selected cell's outline (keyboard), drawn over the map.
  outline(ctx, t) {
    const L = this.layout;
    if (!this.sel || !L || document.activeElement !== this.canvas) return;
    const { ix, iy } = this.sel;
    const x = L.f.left + ix * L.cw,
      y = L.f.top + (L.ny - 1 - iy) * L.ch;
    ctx.lineWidth = 3;
    ctx.strokeStyle = t.dark ? '#fff' : '#000';
    ctx.strokeRect(x + 1.5, y + 1.5, L.cw - 3, L.ch - 3);
  }

  linePlot(g) {
    const [ax] = g.axes;
    // Values that are not numbers (a values axis of objects) plot by their index.
    const numeric = ax.values.every((v) => typeof v === 'number');
    const xs = ax.values.map((v, i) => (numeric ? v : i)),
      ys = ax.values.map((_, i) => {
        const v = g.value(i);
        return typeof v === 'number' ? v : null;
      });
    const t = theme();
    const w = Math.max(280, this.map.clientWidth || 600);
    const name = METRICS.find(([k]) => k === this.metric)[1];
    const opts = {
      width: w,
      height: 320,
      scales: { x: { time: false, distr: ax.spacing === 'logspace' ? 3 : 1 } },
      axes: [
        { label: axisTitle(ax), stroke: t.ink, grid: { stroke: t.grid } },
        { label: name, stroke: t.ink, grid: { stroke: t.grid } },
      ],
      series: [{}, { label: name, stroke: t.x, width: 2, points: { show: true } }],
      legend: { show: false },
      cursor: { drag: { x: false, y: false } },
    };
    this.plot?.destroy();
    this.line.replaceChildren();
    this.plot = new uPlot(opts, [xs, ys], this.line);
    this.plot.over.addEventListener('click', () => {
      const i = this.plot.cursor.idx;
      if (i != null && g.rows.has(i)) this.handlers.open?.(this.sweepId, i);
    });
    const altText =
      `Line plot of ${name} over ${axisTitle(ax)} (${xs.length} values, ${val(ax.values[0], 3)} to ${val(ax.values[xs.length - 1], 3)}): ` +
      `${g.cols.index.length} of ${xs.length} points finished. Click a point to open its run; the table is in the CSV.`;
    this.line.setAttribute('aria-label', altText);
    this.alt.textContent = altText;
  }
}

// An axis value for people: a number as fmt writes it, anything else as JSON.
const val = (v, digits) => (typeof v === 'number' ? fmt(v, digits) : JSON.stringify(v));

function axisTitle(a) {
  return `${label(a.path)}${a.spacing === 'logspace' ? ' (log)' : ''}`;
}

// Tick positions over n cells: every cell up to six, else evenly spaced
// steps from the first (the last too when it lands on a step).
function ticks(n) {
  if (n <= 6) return Array.from({ length: n }, (_, i) => i);
  const step = Math.ceil((n - 1) / 5);
  return Array.from({ length: Math.floor((n - 1) / step) + 1 }, (_, i) => i * step);
}
