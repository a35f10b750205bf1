// A plot card: a titled figure holding one uPlot chart, its tools (scale
// toggles, Reset zoom, Export as PNG, SVG or PDF), a caption and a text alternative. The chart takes
// the keyboard: arrow keys move the cursor point by point (Shift: 5% of the
// data, Home/End), and the values under it are announced and shown in the legend.
//
// A chart is given as a spec {build(theme, k) -> uPlot options, data, summary,
// file}: build is called again on a change of colour scheme, and in the light
// theme for an exported figure (figure.js).
import uPlot from './uplot.js';
import { el, fmt } from './util.js';
import { theme } from './theme.js';

// Charts whose x scales zoom together (time plots; iteration plots).
export class ZoomGroup {
  constructor(name) {
    this.key = name;
    this.cards = new Set();
    this.busy = false;
    this.onZoom = null; // (zoomed) for the Reset buttons
  }
  hook(card) {
    return (u, key) => {
      if (key !== 'x' || this.busy || card.chart !== u) return;
      this.busy = true;
      const { min, max } = u.scales.x;
      for (const c of this.cards)
        if (c !== card && c.chart && !c.hidden && (c.chart.scales.x.min !== min || c.chart.scales.x.max !== max))
          c.chart.setScale('x', { min, max });
      this.busy = false;
      this.changed();
    };
  }
  zoomed() {
    return [...this.cards].some((c) => c.zoomed());
  }
  changed() {
    const z = this.zoomed();
    for (const c of this.cards) c.resetButton.disabled = !z;
  }
  reset() {
    this.busy = true;
    for (const c of this.cards) c.unzoom();
    this.busy = false;
    this.changed();
  }
}

export class Card {
  // tools: [{label, options: [[value, text]], value, onChange}] (shown as selects)
  constructor(parent, { id, title, wide = false, aspect = 0.5, maxHeight = 320, group = null, tools = [] }) {
    Object.assign(this, { id, title, aspect, maxHeight, group });
    this.spec = null;
    this.chart = null;
    this.body = el('div', { class: 'card-body' });
    this.caption = el('figcaption', { class: 'small muted' });
    this.readout = el('p', { class: 'sr-only', 'aria-live': 'polite' });
    this.resetButton = el(
      'button',
      { type: 'button', class: 'small-btn', disabled: true, onclick: () => this.group?.reset() },
      'Reset zoom',
    );
    this.exportBox = exportMenu({
      id: `export-${id}`,
      what: title,
      size: () => this.exportSize(),
      save: (format, w, h) => this.save(format, w, h),
    });
    this.tools = tools.map((t) => {
      const sel = el(
        'select',
        { class: 'small-select', 'aria-label': `${t.label} of ${title}`, onchange: () => t.onChange(sel.value) },
        ...t.options.map(([v, text]) => el('option', { value: v }, text)),
      );
      sel.value = t.value;
      return sel;
    });
    this.head = el('h3', {}, title);
    this.root = el(
      'figure',
      { class: `card${wide ? ' wide' : ''}`, id, 'data-points': '0' },
      el(
        'div',
        { class: 'card-head' },
        this.head,
        el('div', { class: 'card-tools' }, ...this.tools, group ? this.resetButton : '', this.exportBox),
      ),
      this.body,
      this.caption,
      this.readout,
    );
    parent.append(this.root);
    if (group) group.cards.add(this);
    new ResizeObserver(() => this.resize()).observe(this.body);
  }

  set hidden(v) {
    this.root.hidden = v;
    if (!v) this.resize();
  }
  get hidden() {
    return this.root.hidden;
  }
  setTitle(text) {
    this.title = text;
    this.head.textContent = text;
  }

  size(k = 1) {
    const w = Math.max(240, Math.floor(this.body.clientWidth || 600));
    return { width: w * k, height: Math.round(Math.min(this.maxHeight, Math.max(180, w * this.aspect))) * k };
  }

  resize() {
    if (!this.chart || this.root.hidden) return;
    const s = this.size();
    if (s.width !== this.chart.width || s.height !== this.chart.height) this.chart.setSize(s);
  }

  options(t, k) {
    const o = this.spec.build(t, k);
    if (this.group && k === 1) {
      o.hooks = { ...o.hooks, setScale: [...(o.hooks?.setScale || []), this.group.hook(this)] };
      if (o.mode !== 2) o.cursor = { ...o.cursor, sync: { key: this.group.key, setSeries: false } };
    }
    return o;
  }

  // Replace the chart (spec as above).
  plot(spec) {
    this.spec = spec;
    this.redraw();
  }

  redraw() {
    if (!this.spec) return;
    this.chart?.destroy();
    this.body.replaceChildren();
    this.chart = new uPlot({ ...this.options(theme(), 1), ...this.size() }, this.spec.data, this.body);
    this.count();
    this.accessible();
    this.group?.changed();
  }

  // New data for the same series (live history).
  update(data, summary) {
    this.spec.data = data;
    if (summary) this.spec.summary = summary;
    this.chart.setData(data);
    this.count();
    this.label();
  }

  count() {
    const d = this.spec.data;
    let n = 0;
    const ys = this.chart.mode === 2 ? d.slice(1).map((s) => s[1]) : d.slice(1);
    for (const s of ys) for (const v of s) if (v != null) n++;
    this.root.dataset.points = String(n);
    // The y scale's kind, for tests and styles: linear, log or asinh.
    this.root.dataset.yScale = { 1: 'linear', 3: 'log', 4: 'asinh' }[this.chart.scales.y?.distr] ?? '';
  }

  clear(message) {
    this.chart?.destroy();
    this.chart = null;
    this.spec = null;
    this.body.replaceChildren(el('p', { class: 'muted empty' }, message));
    this.root.dataset.points = '0';
    this.group?.changed();
  }

  zoomed() {
    const u = this.chart;
    if (!u || u.mode === 2 || this.root.hidden) return false;
    const xs = u.data[0];
    return xs.length > 1 && (u.scales.x.min > xs[0] || u.scales.x.max < xs[xs.length - 1]);
  }
  unzoom() {
    const u = this.chart;
    if (u && u.mode !== 2 && u.data[0].length > 1)
      u.setScale('x', { min: u.data[0][0], max: u.data[0][u.data[0].length - 1] });
  }

  // The text alternative: the plot area is an image described in words, and
  // takes the keyboard to read exact values.
  accessible() {
    const wrap = this.chart.root.querySelector('.u-wrap');
    wrap.setAttribute('role', 'img');
    wrap.tabIndex = 0;
    this.label();
    this.idx = null;
    wrap.addEventListener('keydown', (e) => this.key(e));
    wrap.addEventListener('blur', () => this.chart?.setCursor({ left: -10, top: -10 }));
  }
  label() {
    const wrap = this.chart?.root.querySelector('.u-wrap');
    if (!wrap) return;
    const keys = this.chart.mode === 2 ? '' : ' Focus it and use the arrow keys to read values.';
    wrap.setAttribute('aria-label', `${this.title}. ${this.spec.summary || ''}${keys}`);
  }

  key(e) {
    const u = this.chart;
    if (!u || u.mode === 2) return;
    const xs = u.data[0],
      n = xs.length;
    const step = e.shiftKey ? Math.max(1, Math.round(n / 20)) : 1;
    const moves = { ArrowRight: step, ArrowLeft: -step, Home: -n, End: n };
    if (!(e.key in moves) || !n) return;
    e.preventDefault();
    this.idx = Math.min(n - 1, Math.max(0, (this.idx ?? (e.key === 'ArrowLeft' ? n : -1)) + moves[e.key]));
    const x = xs[this.idx];
    const s = u.series.findIndex((s, i) => i > 0 && s.show && u.data[i][this.idx] != null);
    const y = s > 0 ? u.data[s][this.idx] : null;
    u.setCursor({
      left: u.valToPos(x, 'x'),
      top: y == null ? u.bbox.height / 2 / devicePixelRatio : u.valToPos(y, u.series[s].scale),
    });
    const parts = u.series
      .slice(1)
      .map((s, i) => (u.data[i + 1][this.idx] == null ? null : `${s.label} ${fmt(u.data[i + 1][this.idx], 5)}`))
      .filter(Boolean);
    this.readout.textContent = `${u.series[0].label} = ${fmt(x, 5)}: ${parts.join(', ') || 'no value'}`;
    this.root.dataset.readout = this.readout.textContent;
  }

  // The figure's default size: the chart's on the screen, with room for the title and legend.
  exportSize() {
    const { width, height } = this.size();
    const n = this.chart ? this.chart.series.slice(1).filter((x) => x.show && x.label).length : 1;
    return { w: width + 20, h: height + 48 + 18 * Math.ceil(n / Math.max(1, Math.floor(width / 170))) };
  }

  // The chart as a figure (figure.js, loaded now): title, axes, legend, light
  // theme, at w × h CSS px, as <run>-<plot>.<format>.
  async save(format, w, h) {
    if (!this.spec) return;
    const { saveFigure, single } = await import('./figure.js');
    const name = `${this.spec.file || 'run'}-${this.id.replace(/^(plot|cmp)-/, '')}`;
    return saveFigure(single(this.spec.fileTitle || this.title, this.spec, w, h), format, name);
  }
}

// An export menu: a disclosure with the figure's width and height (CSS px, the
// on-screen size unless changed) and a button per format. save(format, w, h).
export function exportMenu({ id, what, size, save, label = 'Export' }) {
  const num = (key, text) => {
    const input = el('input', { id: `${id}-${key}`, inputmode: 'numeric', size: 5, class: 'small-input' });
    return [el('label', { for: `${id}-${key}` }, text), input];
  };
  const [wl, w] = num('w', 'Width px'),
    [hl, h] = num('h', 'Height px');
  const go = (format) => () => {
    const d = size();
    save(format, Number(w.value) || d.w, Number(h.value) || d.h);
  };
  const buttons = ['png', 'svg', 'pdf'].map((f) =>
    el(
      'button',
      { type: 'button', class: 'small-btn', 'data-format': f, onclick: go(f) },
      f.toUpperCase(),
      el('span', { class: 'sr-only' }, ` of ${what}`),
    ),
  );
  const box = el(
    'details',
    { class: 'export' },
    el('summary', { class: 'small-btn' }, label, el('span', { class: 'sr-only' }, ` ${what}`)),
    el('div', { class: 'export-menu' }, wl, w, hl, h, ...buttons),
  );
  box.addEventListener('toggle', () => {
    if (!box.open) return;
    const d = size();
    w.placeholder = String(Math.round(d.w));
    h.placeholder = String(Math.round(d.h));
  });
  return box;
}
