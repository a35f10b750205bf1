// The sweep page's DOM: the axes chooser (one or two fields of the problem
// form, each a range with a count, linear or log) or a pasted sweep document,
// the progress bar with its ETA, and the map: a heatmap on a canvas with a
// colour bar for two axes, a line plot for one, the metric chooser and the
// CSV link. It draws what it is given and reports what is asked of it; the
// sweep page (sweep-page.js) talks to the server.
import { ALL_FIELDS } from '../fields.js';
import { el, fmt, age } from '../util.js';
import { theme, onThemeChange } from '../theme.js';
import { Card, exportMenu } from '../card.js';
import { linesSpec } from './sweep-lines.js';
import { verdictWords, shortName } from '../runs.js';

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
  ['n_mean', 'mean n (the mean resource over [0, T_f])'],
  ['n_lowest', 'lowest n (the floor held)'],
  ['time_below_floor', 'time below the floor'],
  ['max_violation', 'largest violation of the floor'],
  ['price', 'price of the floor (dJ*/dn_min)'],
];

// Metrics in the units of n share one y axis on the line plot (the mean
// resource and the floor held are read against each other).
const SHARED_SCALES = { n_mean: 'n', n_lowest: 'n' };
const SCALE_NAMES = { n: 'n (resource)' };
// Axes whose one-axis sweep is a trade-off between the mean resource and the
// floor held: their line plot shows those two unless the user chose others.
const FRONT_AXES = /^\/(constraints\/|objective\/reward\/)/;
const FRONT_METRICS = ['n_mean', 'n_lowest'];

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
// A short name of an axis (a table's header, a parallel axis).
const shortLabel = (ptr) => shortName(ptr);
// The metrics' short names, for headers and parallel axes.
const METRIC_SHORT = {
  theta: 'Θ',
  gradient_norm: '|gradient|',
  mean_abs_u: 'mean |u|',
  max_abs_u: 'max |u|',
  iterations_done: 'k done',
  solve_ms: 'solve ms',
  n_mean: 'mean n',
  n_lowest: 'lowest n',
  time_below_floor: 'time below',
  max_violation: 'violation',
  price: 'price',
};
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
    this.extras();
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
      this.brushes = new Map();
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

  setDocument(doc, open = true) {
    this.docBox.value = JSON.stringify(doc, null, 2);
    if (open) this.docBox.closest('details').open = true;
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
    this.linesBox.hidden = !g;
    for (const b of [this.pointsBox, this.pcBox]) b.hidden = !g;
    if (!g) {
      this.alt.textContent = 'No sweep to map yet: choose the axes and press Run sweep.';
      this.map.dataset.filled = '0';
      return;
    }
    this.map.dataset.filled = String(g.cols.index.length);
    this.map.dataset.cells = String(g.s.points);
    if (two) this.heatmap(g);
    this.drawLines(g);
    this.drawPoints();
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
    const { ax, ay, nx, ny, cw, ch, lo, hi, vals, unconverged, boundaries, found, xTicks } = this.paintHeatmap(
      ctx,
      f,
      g,
      t,
    );
    this.canvas.dataset.xTicks = JSON.stringify(xTicks); // the x labels' extents, for the tests
    this.boundaries = boundaries;
    this.root.querySelector('#sweep-colourbar-note').textContent =
      'Hover a cell for its values; click it to open that point\u2019s run (or focus the map, move with the arrow keys, Enter). Grey: not finished yet (lighter) or no value (darker).' +
      (unconverged ? ` Dots: ${unconverged} point(s) whose solve did not converge (the server\u2019s verdict).` : '') +
      (found.length > 1
        ? ` Lines: boundaries between the regimes of the points\u2019 games (${found.join(', ')}; the server\u2019s labels).`
        : '');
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

  // The heatmap drawn into a 2D context (the page's canvas, or a figure's
  // recording) in the frame f (CSS px); returns what the text says of it.
  paintHeatmap(ctx, f, g, t) {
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
    const boundaries = payoffAxes && !!regimes;
    const found = boundaries ? [...new Set(regimes)].sort() : [];
    // Axes: ticks at a few cells, the value there; log axes say so.
    ctx.fillStyle = t.ink;
    ctx.font = '12px system-ui, sans-serif';
    ctx.textAlign = 'center';
    ctx.textBaseline = 'top';
    // As many x labels as fit side by side (a phone has room for few).
    const widest = Math.max(...ax.values.map((v) => ctx.measureText(val(v, 3)).width));
    const xTicks = [];
    for (const ix of ticks(nx, Math.max(1, Math.floor(pw / (widest + 10))))) {
      const text = val(ax.values[ix], 3),
        x = f.left + (ix + 0.5) * cw,
        half = ctx.measureText(text).width / 2;
      ctx.fillText(text, x, f.top + ph + 4);
      xTicks.push([Math.round(x - half), Math.round(x + half)]);
    }
    ctx.fillText(axisTitle(ax), f.left + pw / 2, f.h - 18);
    ctx.textAlign = 'right';
    ctx.textBaseline = 'middle';
    for (const iy of ticks(ny, Math.max(1, Math.floor(ph / 18))))
      ctx.fillText(val(ay.values[iy], 3), f.left - 4, f.top + (ny - 1 - iy + 0.5) * ch);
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
    return { ax, ay, nx, ny, cw, ch, lo, hi, vals, unconverged, boundaries, found, xTicks };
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

  // ---- the rest of the page: stored sweeps, lines, parallel coordinates, points --
  extras() {
    const root = this.root;
    // Stored sweeps (GET /sweeps), newest first; each a link that opens it.
    this.listTable = el('table', { id: 'sweep-list', class: 'sweep-list-table' });
    this.listMore = el('button', { type: 'button', id: 'sweep-list-more', hidden: true }, 'More');
    this.listMore.addEventListener('click', () => this.handlers.listMore?.());
    this.listBox = el(
      'details',
      { class: 'panel sweep-list', id: 'sweep-list-box', open: true },
      el('summary', {}, el('h3', { id: 'sweep-list-heading' }, 'Stored sweeps')),
      el(
        'div',
        { class: 'table-wrap', tabindex: '0', role: 'region', 'aria-label': 'The stored sweeps table' },
        this.listTable,
      ),
      this.listMore,
    );
    root.querySelector('.results-head').after(this.listBox);

    // Lines: the metrics over an axis; for two axes, slices of the map.
    const result = root.querySelector('.sweep-result');
    this.along = el('select', { id: 'sweep-along' });
    this.at = el('select', { id: 'sweep-at' });
    this.lineMetrics = new Set(['J']);
    this.metricBoxes = el(
      'fieldset',
      { class: 'sweep-metrics' },
      el('legend', {}, 'Metrics on the line plot'),
      ...METRICS.map(([k, name]) =>
        el(
          'label',
          { class: 'check' },
          el('input', {
            type: 'checkbox',
            value: k,
            'data-metric': k,
            checked: k === 'J',
            onchange: (e) => {
              if (e.target.checked) this.lineMetrics.add(k);
              else this.lineMetrics.delete(k);
              this.draw();
            },
          }),
          ` ${name}`,
        ),
      ),
    );
    for (const sel of [this.along, this.at]) sel.addEventListener('change', () => this.draw());
    this.sliceTools = el(
      'div',
      { class: 'sweep-tools slice-tools' },
      el('label', { for: 'sweep-along' }, 'Slices along'),
      this.along,
      el('label', { for: 'sweep-at' }, 'with the other axis at'),
      this.at,
    );
    this.lineHost = this.line;
    this.linesCard = new Card(this.lineHost, {
      id: 'sweep-lines-card',
      title: 'Metrics over the axis',
      wide: true,
      aspect: 0.45,
    });
    this.linesBox = el(
      'section',
      { class: 'panel sweep-lines', id: 'sweep-lines-box', 'aria-labelledby': 'sweep-lines-heading', hidden: true },
      el('h3', { id: 'sweep-lines-heading' }, 'Line plot'),
      this.sliceTools,
      this.metricBoxes,
    );
    this.lineHost.hidden = false;
    this.lineHost.removeAttribute('role');
    this.linesBox.append(this.lineHost);
    result.after(this.linesBox);
    this.mapExport = exportMenu({
      id: 'sweep-map-export',
      what: 'the sweep map',
      size: () => ({ w: this.frame().w + 20, h: this.frame().h + 40 }),
      save: (format, w, h) => this.saveMap(format, w, h),
    });
    root.querySelector('.sweep-tools').append(this.mapExport);

    // Parallel coordinates over every axis and metric, brushing the points below.
    this.brushes = new Map();
    this.pcColour = el(
      'select',
      { id: 'sweep-pc-colour' },
      ...METRICS.map(([k, name]) => el('option', { value: k }, name)),
    );
    this.pcColour.addEventListener('change', () => this.drawPoints());
    this.pcClear = el('button', { type: 'button', id: 'sweep-pc-clear', class: 'small-btn' }, 'Clear brushes');
    this.pcClear.addEventListener('click', () => {
      this.brushes = new Map();
      this.drawPoints();
    });
    this.pcHost = el('div', { class: 'pc-host', id: 'sweep-pc' });
    this.pcText = el('p', { class: 'small muted', id: 'sweep-pc-brushes', role: 'status' });
    this.pcBox = el(
      'section',
      { class: 'panel sweep-pc', id: 'sweep-pc-box', 'aria-labelledby': 'sweep-pc-heading', hidden: true },
      el(
        'div',
        { class: 'sweep-tools' },
        el('h3', { id: 'sweep-pc-heading' }, 'Parallel coordinates'),
        el('label', { for: 'sweep-pc-colour' }, 'Colour'),
        this.pcColour,
        this.pcClear,
        exportMenu({
          id: 'sweep-pc-export',
          what: 'the parallel coordinates',
          size: () => ({ w: Math.max(600, this.pcHost.clientWidth + 20), h: 420 }),
          save: (format, w, h) => this.savePC(format, w, h),
        }),
      ),
      el(
        'p',
        { class: 'small muted' },
        'One line per finished point through every axis and metric. Drag along an axis to keep the points in that range (on several axes: in all of them); a click on an axis clears its range. The points table follows.',
      ),
      this.pcHost,
      this.pcText,
    );

    // The points (the brushed ones), and re-running a set of them.
    this.pointsTable = el('table', { id: 'sweep-points', class: 'sweep-points' });
    this.pointsCount = el('p', { class: 'small', id: 'sweep-points-count', role: 'status' });
    this.rerunWhich = el('select', { id: 'rerun-which' });
    this.rerunMethod = el(
      'select',
      { id: 'rerun-method' },
      el('option', { value: '' }, 'as before'),
      el('option', { value: 'hill_climb' }, 'hill_climb'),
      el('option', { value: 'lbfgsb' }, 'lbfgsb'),
    );
    this.rerunK = el('input', { id: 'rerun-iterations', inputmode: 'numeric', size: 6 });
    this.rerunButton = el('button', { type: 'button', id: 'rerun', class: 'primary' }, 'Re-run as a new sweep');
    this.rerunButton.addEventListener('click', () => {
      const which = this.rerunWhich.value;
      const indices = this.pointSet(which);
      const K = this.rerunK.value.trim();
      this.handlers.rerun?.({ indices, method: this.rerunMethod.value || null, iterations: K ? Number(K) : null });
    });
    this.pointsBox = el(
      'section',
      {
        class: 'panel sweep-points-box',
        id: 'sweep-points-box',
        'aria-labelledby': 'sweep-points-heading',
        hidden: true,
      },
      el('h3', { id: 'sweep-points-heading' }, 'Points'),
      this.pointsCount,
      el(
        'div',
        { class: 'table-wrap points-wrap', tabindex: '0', role: 'region', 'aria-label': 'The points table' },
        this.pointsTable,
      ),
      el(
        'fieldset',
        { class: 'rerun' },
        el('legend', {}, 'Re-run points as a new sweep'),
        el('label', { for: 'rerun-which' }, 'Points'),
        this.rerunWhich,
        el('label', { for: 'rerun-method' }, 'Method'),
        this.rerunMethod,
        el('label', { for: 'rerun-iterations' }, 'Iterations K'),
        this.rerunK,
        this.rerunButton,
      ),
    );
    this.linesBox.after(this.pcBox, this.pointsBox);
  }

  // The stored sweeps: status bodies of GET /sweeps (axes without values).
  showList(sweeps, more) {
    const axes = (s) =>
      s.axes
        .map((a) => `${shortLabel(a.path)} (${a.count}${a.spacing === 'logspace' ? ', log' : ''})`)
        .join(s.mode === 'zip' ? ' with ' : ' × ');
    const head = ['Sweep', 'Axes', 'Points', 'Status', 'Done', 'Age'];
    this.listTable.replaceChildren(
      el('caption', { class: 'sr-only' }, 'Sweeps stored on the server, newest first; a sweep’s link opens it'),
      el('thead', {}, el('tr', {}, ...head.map((h) => el('th', { scope: 'col' }, h)))),
      el(
        'tbody',
        {},
        ...(sweeps.length
          ? sweeps.map((s) =>
              el(
                'tr',
                { 'data-id': s.id, class: s.id === this.sweepId ? 'current' : null },
                el(
                  'td',
                  {},
                  el(
                    'a',
                    { href: `#/sweep?sweep=${s.id}` },
                    `${s.preset ?? s.problem ?? ''} sweep ${s.id.slice(-6).toLowerCase()}`.trim(),
                  ),
                ),
                el('td', {}, axes(s)),
                el('td', { class: 'num' }, String(s.points)),
                el('td', {}, el('span', { class: `badge ${s.status}` }, s.status)),
                el('td', { class: 'num' }, `${s.progress.done} of ${s.progress.total}`),
                el('td', {}, age(s.created_at)),
              ),
            )
          : [el('tr', {}, el('td', { colspan: head.length, class: 'muted' }, 'No sweeps stored yet.'))]),
      ),
    );
    this.listMore.hidden = !more;
  }

  // A stored sweep's document into the axes chooser (what it can show: one or
  // two ranged axes of a grid) and the document box; says what it could not.
  restore(doc) {
    const ranged = doc.axes.every((a) => a.linspace || a.logspace);
    const fits = ranged && doc.axes.length <= 2 && (doc.mode !== 'zip' || doc.axes.length === 1);
    if (fits)
      this.axisRows.forEach((r, i) => {
        const a = doc.axes[i];
        if (!a) return (r.field.value = '');
        if (![...r.field.options].some((o) => o.value === a.path))
          r.field.append(el('option', { value: a.path }, a.path));
        r.field.value = a.path;
        const spacing = a.linspace ? 'linspace' : 'logspace';
        r.spacing.value = spacing;
        [r.from.value, r.to.value, r.count.value] = a[spacing].map(String);
      });
    this.showErrors(
      fits
        ? []
        : [
            'This sweep’s axes (values listed, zip, or more than two) do not fit the chooser: its document is under “Sweep document”, which runs it as it is.',
          ],
    );
    this.errors.classList.toggle('note', !fits);
    this.setDocument(doc, !fits);
  }

  // ---- lines ------------------------------------------------------------------
  // Axis `a`'s values as numbers (their index when they are not).
  static xs(a) {
    return a.values.every((v) => typeof v === 'number')
      ? { xs: a.values, numeric: true }
      : { xs: a.values.map((_, i) => i), numeric: false };
  }

  drawLines(g) {
    const s = g.s,
      two = g.axes.length === 2;
    const names = Object.fromEntries(METRICS);
    // A new one-axis sweep over a floor or the reward's form: the front's two quantities.
    if (!two && this.frontFor !== this.sweepId) {
      this.frontFor = this.sweepId;
      if (FRONT_AXES.test(g.axes[0].path)) {
        this.lineMetrics = new Set(FRONT_METRICS);
        for (const box of this.metricBoxes.querySelectorAll('input')) box.checked = this.lineMetrics.has(box.value);
      }
    }
    const metrics = METRICS.map(([k]) => k).filter((k) => this.lineMetrics.has(k) && g.cols[k]);
    this.sliceTools.hidden = !two;
    const v = (idx, m) => {
      const k = g.rows.get(idx);
      const x = k === undefined ? null : g.cols[m][k];
      return typeof x === 'number' && Number.isFinite(x) ? x : null;
    };
    let xs,
      xAxis,
      lines = [],
      title;
    if (!two) {
      const a = g.axes[0];
      ({ xs } = SweepView.xs(a));
      xAxis = a;
      lines = metrics.map((m) => ({
        label: names[m],
        metric: m,
        dash: m === 'n_lowest' && metrics.includes('n_mean') ? [8, 4] : undefined,
        ys: xs.map((_, i) => v(i, m)),
      }));
      const what = metrics.join() === FRONT_METRICS.join() ? 'The mean resource and the floor held' : 'Metrics';
      title =
        s.mode === 'zip' && s.axes.length > 1
          ? `${what} over ${axisTitle(a)} (zip: the points in the order of this axis)`
          : `${what} over ${axisTitle(a)}`;
    } else {
      const [ax, ay] = g.axes;
      const nx = ax.values.length,
        ny = ay.values.length;
      const key = `${ax.path}|${ay.path}|${nx}|${ny}`;
      if (this.sliceKey !== key) {
        this.sliceKey = key;
        this.along.replaceChildren(
          el('option', { value: '0' }, axisTitle(ax)),
          el('option', { value: '1' }, axisTitle(ay)),
        );
      }
      const along = Number(this.along.value || 0);
      const [A, B] = along ? [ay, ax] : [ax, ay];
      const atKey = `${key}|${along}`;
      if (this.atKey !== atKey) {
        this.atKey = atKey;
        this.at.replaceChildren(
          el('option', { value: 'all' }, `each value of ${axisTitle(B)}`),
          ...B.values.map((bv, j) => el('option', { value: String(j) }, `${axisTitle(B)} = ${val(bv, 4)}`)),
        );
      }
      ({ xs } = SweepView.xs(A));
      xAxis = A;
      const js = this.at.value === 'all' || this.at.value === '' ? B.values.map((_, j) => j) : [Number(this.at.value)];
      const idx = (i, j) => (along ? j * ny + i : i * ny + j);
      for (const j of js.slice(0, 12))
        for (const m of metrics)
          lines.push({
            label: `${metrics.length > 1 ? `${names[m]}, ` : ''}${shortLabel(B.path)} = ${val(B.values[j], 4)}`,
            metric: m,
            colour: js.indexOf(j),
            ys: xs.map((_, i) => v(idx(i, j), m)),
          });
      title = `Slices along ${axisTitle(A)}`;
    }
    this.linesCard.setTitle(title);
    if (!lines.length) return this.linesCard.clear('Tick a metric to plot it.');
    const summary = `${title}: ${lines.length} line(s) of ${metrics.map((m) => names[m]).join(', ')} over ${xs.length} values; the table is in the CSV.`;
    const spec = linesSpec({
      xs,
      xLabel: axisTitle(xAxis),
      xLog: xAxis.spacing === 'logspace',
      lines,
      metrics: names,
      scales: SHARED_SCALES,
      scaleNames: SCALE_NAMES,
      file: `sweep-${(this.sweepId || '').slice(-6).toLowerCase()}`,
      fileTitle: `Sweep ${(this.sweepId || '').slice(-6).toLowerCase()}: ${title}`,
      summary,
    });
    this.linesCard.plot(spec);
    this.lineHost.setAttribute('aria-label', `Line plot: ${summary}`);
    this.lineHost.dataset.lines = JSON.stringify(lines.map((l) => l.label));
    this.lineHost.dataset.yAxes = JSON.stringify(spec.yAxes);
    // A click on a one-axis plot opens the point under the cursor.
    const u = this.linesCard.chart;
    if (!two && u)
      u.over.addEventListener('click', () => {
        const i = u.cursor.idx;
        const index = i == null ? null : spec.order[i];
        if (index != null && g.rows.has(index)) this.handlers.open?.(this.sweepId, index);
      });
  }

  // ---- points, brushing and re-running ---------------------------------------------
  // The dimensions of the parallel coordinates: each axis, each metric with a
  // number, the verdict. values are by table row.
  dims() {
    const s = this.status,
      cols = this.table?.columns;
    if (!s?.axes || !cols?.index) return [];
    const dims = s.axes.map((a) => {
      const { numeric } = SweepView.xs(a);
      const col = cols[a.path] ?? [];
      return numeric
        ? {
            key: a.path,
            label: shortLabel(a.path),
            values: col.map((x) => (typeof x === 'number' ? x : null)),
            log: a.spacing === 'logspace',
          }
        : {
            key: a.path,
            label: shortLabel(a.path),
            values: col.map((x) => a.values.findIndex((y) => JSON.stringify(y) === JSON.stringify(x))),
            ticks: a.values.map((y, i) => [i, val(y, 3)]),
          };
    });
    this.constant = [];
    for (const [k] of METRICS) {
      const col = cols[k];
      const xs = (col ?? []).filter((x) => typeof x === 'number' && Number.isFinite(x));
      if (!xs.length) continue;
      // A metric with one value over every point separates nothing: said, not drawn.
      if (xs.length > 1 && xs.every((x) => x === xs[0])) {
        this.constant.push(`${METRIC_SHORT[k] ?? k} = ${fmt(xs[0], 6)}`);
        continue;
      }
      dims.push({
        key: k,
        label: METRIC_SHORT[k] ?? k,
        values: col.map((x) => (typeof x === 'number' && Number.isFinite(x) ? x : null)),
      });
    }
    if (cols.convergence) {
      const order = ['not_converged', 'undetermined', 'converged'];
      dims.push({
        key: 'convergence',
        label: 'verdict',
        values: cols.convergence.map((x) => (order.includes(x) ? order.indexOf(x) : null)),
        ticks: order.map((x, i) => [i, verdictWords(x)]),
      });
    }
    return dims;
  }

  // The table rows inside every brush.
  selection(dims = this.dims()) {
    const n = this.table?.columns?.index?.length ?? 0;
    const active = dims.filter((d) => this.brushes.has(d.key));
    const out = [];
    for (let k = 0; k < n; k++)
      if (
        active.every((d) => {
          const [lo, hi] = this.brushes.get(d.key),
            x = d.values[k];
          return x != null && x >= lo && x <= hi;
        })
      )
        out.push(k);
    return out;
  }

  // Point indices of a set: the unconverged, the brushed selection, the failed.
  pointSet(which) {
    const cols = this.table?.columns ?? { index: [] };
    const ks =
      which === 'brushed'
        ? this.selection()
        : cols.index
            .map((_, k) => k)
            .filter((k) =>
              which === 'failed' ? cols.status?.[k] === 'failed' : cols.convergence?.[k] === 'not_converged',
            );
    return ks.map((k) => cols.index[k]);
  }

  drawPoints() {
    const cols = this.table?.columns;
    if (!cols?.index || !this.status?.axes) return;
    const dims = this.dims();
    const sel = this.selection(dims);
    const n = cols.index.length;
    // The parallel coordinates: their code loads when a sweep is first shown here.
    this.pcModule ??= import('./parcoords.js');
    this.pcModule.then(({ ParallelCoordinates }) => {
      this.pc ??= new ParallelCoordinates(this.pcHost, {
        onBrush: (key, range) => {
          if (range) this.brushes.set(key, range);
          else this.brushes.delete(key);
          this.drawPoints();
        },
      });
      const colourKey = this.pcColour.value;
      const colourDim = dims.find((d) => d.key === colourKey);
      this.pc.set({
        dims,
        colour: colourDim?.values ?? null,
        colourLabel: colourDim?.label ?? '',
        brushes: this.brushes,
        selected: sel,
      });
    });
    const brushText = [...this.brushes].map(([key, [lo, hi]]) => {
      const d = dims.find((x) => x.key === key);
      return `${d?.label ?? key} in [${fmt(lo, 4)}, ${fmt(hi, 4)}]`;
    });
    this.pcText.textContent =
      (brushText.length
        ? `Brushed: ${brushText.join('; ')} — ${sel.length} of ${n} points.`
        : `No brush: all ${n} points.`) +
      (this.constant?.length ? ` The same at every point (not drawn): ${this.constant.join(', ')}.` : '');
    this.pcClear.disabled = !brushText.length;
    this.pcHost.dataset.brushes = JSON.stringify([...this.brushes]); // exact ranges, for the tests
    // The table: the brushed points (all when nothing is brushed), the first 100.
    const s = this.status;
    const show = ['J', 'theta', ...(this.metric !== 'J' && this.metric !== 'theta' ? [this.metric] : [])];
    const head = [
      'Point',
      ...s.axes.map((a) => shortLabel(a.path)),
      'Status',
      'Verdict',
      ...show.map((k) => METRIC_SHORT[k] ?? k),
    ];
    const LIMIT = 100;
    this.pointsTable.replaceChildren(
      el('caption', { class: 'sr-only' }, 'The finished points inside the brushes, by index'),
      el('thead', {}, el('tr', {}, ...head.map((h) => el('th', { scope: 'col' }, h)))),
      el(
        'tbody',
        {},
        ...sel
          .slice(0, LIMIT)
          .map((k) =>
            el(
              'tr',
              { 'data-index': String(cols.index[k]) },
              el(
                'td',
                {},
                el(
                  'button',
                  { type: 'button', class: 'link', onclick: () => this.handlers.open?.(this.sweepId, cols.index[k]) },
                  `#${cols.index[k]}`,
                ),
              ),
              ...s.axes.map((a) => el('td', { class: 'num' }, val(cols[a.path]?.[k], 6))),
              el('td', {}, cols.status?.[k] ?? ''),
              el('td', {}, verdictWords(cols.convergence?.[k]) ?? ''),
              ...show.map((m) =>
                el(
                  'td',
                  { class: 'num' },
                  cols[m]?.[k] == null ? '—' : m === 'J' ? String(cols[m][k]) : fmt(cols[m][k], 6),
                ),
              ),
            ),
          ),
      ),
    );
    this.pointsCount.textContent = `${sel.length} of ${n} finished points${this.brushes.size ? ' inside the brushes' : ''}${sel.length > LIMIT ? `; the first ${LIMIT} shown (all in the CSV)` : ''}.`;
    const counts = {
      unconverged: this.pointSet('unconverged').length,
      brushed: sel.length,
      failed: this.pointSet('failed').length,
    };
    const keep = this.rerunWhich.value || (this.brushes.size ? 'brushed' : 'unconverged');
    this.rerunWhich.replaceChildren(
      el('option', { value: 'unconverged' }, `the unconverged (${counts.unconverged})`),
      el('option', { value: 'brushed' }, `the brushed selection (${counts.brushed})`),
      el('option', { value: 'failed' }, `the failed (${counts.failed})`),
    );
    this.rerunWhich.value = keep;
    const K = s.document?.base?.solver?.iterations;
    this.rerunK.placeholder = K == null ? 'as before' : `as before (${K})`;
  }

  // ---- exports --------------------------------------------------------------------
  async saveMap(format, w, h) {
    const g = this.grid();
    if (!g) return;
    const { saveFigure } = await import('../figure.js');
    const name = `sweep-${(this.sweepId || '').slice(-6).toLowerCase()}-map-${this.metric}`;
    const title = `Sweep ${(this.sweepId || '').slice(-6).toLowerCase()}: ${METRICS.find(([k]) => k === this.metric)[1]}`;
    if (g.axes.length !== 2) return this.linesCard.save(format, w, h);
    const draw = (ctx, pw, ph, t) =>
      this.paintHeatmap(ctx, { w: pw, h: ph, left: 64, right: 96, top: 12, bottom: 46 }, g, t);
    return saveFigure(
      { title, width: w, height: h, panels: [{ x: 10, y: 32, w: w - 20, h: h - 40, draw }] },
      format,
      name,
    );
  }

  async savePC(format, w, h) {
    if (!this.pc) return;
    const { saveFigure } = await import('../figure.js');
    const id = (this.sweepId || '').slice(-6).toLowerCase();
    const draw = (ctx, pw, ph, t) => this.pc.paint(ctx, pw, ph, t);
    return saveFigure(
      {
        title: `Sweep ${id}: parallel coordinates`,
        width: w,
        height: h,
        panels: [{ x: 10, y: 32, w: w - 20, h: h - 40, draw }],
      },
      format,
      `sweep-${id}-parallel-coordinates`,
    );
  }
}

// An axis value for people: a number as fmt writes it, anything else as JSON.
const val = (v, digits) => (typeof v === 'number' ? fmt(v, digits) : JSON.stringify(v));

function axisTitle(a) {
  return `${label(a.path)}${a.spacing === 'logspace' ? ' (log)' : ''}`;
}

// Tick positions over n cells, at most `room` of them (and six): every cell
// when they fit, else evenly spaced steps from the first.
function ticks(n, room = 6) {
  const most = Math.max(1, Math.min(6, room));
  if (n <= most) return Array.from({ length: n }, (_, i) => i);
  const step = Math.ceil((n - 1) / Math.max(1, most - 1));
  return Array.from({ length: Math.floor((n - 1) / step) + 1 }, (_, i) => i * step);
}
