// A plot card: a titled figure holding one uPlot chart, its tools (scale
// toggles, Reset zoom, PNG), a caption and a text alternative. The chart takes
// the keyboard: arrow keys move the cursor point by point (Shift: 5% of the
// data, Home/End), and the values under it are announced and shown in the legend.
//
// A chart is given as a spec {build(theme, k) -> uPlot options, data, summary,
// file}: build is called again at k = 2 for the high-resolution PNG, in the
// light theme, and on a change of colour scheme.
import uPlot from './uplot.js';
import { el, fmt, download, fileSafe } from './util.js';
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
    this.pngButton = el(
      'button',
      { type: 'button', class: 'small-btn', onclick: () => this.savePNG() },
      'PNG',
      el('span', { class: 'sr-only' }, ` of ${title}`),
    );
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
        el('div', { class: 'card-tools' }, ...this.tools, group ? this.resetButton : '', this.pngButton),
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

  // The chart at twice the resolution at least (k = 2 times the device pixel
  // ratio), light theme, with its title and legend, as <run>-<plot>.png.
  async savePNG() {
    if (!this.spec) return;
    const k = 2,
      dpr = uPlot.pxRatio,
      s = k * dpr;
    const host = el('div', { style: 'position:fixed;left:-100000px;top:0', 'aria-hidden': 'true' });
    document.body.append(host);
    const light = theme(true);
    const u = new uPlot(
      { ...this.spec.build(light, k), ...this.size(k), legend: { show: false } },
      this.spec.data,
      host,
    );
    await new Promise((res) => setTimeout(res, 0)); // uPlot sizes and draws its canvas after a microtask
    const src = u.ctx.canvas;
    const pad = 12 * s,
      head = 30 * s,
      row = 22 * s;
    const series = u.series.slice(1).filter((x) => x.show && x.label);
    const out = document.createElement('canvas');
    out.width = src.width + 2 * pad;
    out.height = src.height + head + pad + (series.length ? row * Math.ceil(series.length / 3) + pad : 0);
    const g = out.getContext('2d');
    g.fillStyle = light.bg;
    g.fillRect(0, 0, out.width, out.height);
    g.fillStyle = light.ink;
    g.font = `600 ${15 * s}px system-ui, sans-serif`;
    g.textBaseline = 'middle';
    g.fillText(this.spec.fileTitle || this.title, pad, head / 2 + 2 * s);
    g.drawImage(src, pad, head);
    g.font = `${12 * s}px system-ui, sans-serif`;
    const colW = (out.width - 2 * pad) / 3;
    series.forEach((x, i) => {
      const px = pad + (i % 3) * colW,
        py = head + src.height + pad + row * Math.floor(i / 3) + row / 2;
      g.strokeStyle = typeof x._stroke === 'string' ? x._stroke : light.ink;
      g.lineWidth = 2 * s;
      g.setLineDash((x.dash || []).map((d) => d * dpr));
      g.beginPath();
      g.moveTo(px, py);
      g.lineTo(px + 24 * s, py);
      g.stroke();
      g.setLineDash([]);
      g.fillStyle = light.ink;
      g.fillText(x.label, px + 30 * s, py);
    });
    u.destroy();
    host.remove();
    const name = `${fileSafe(this.spec.file || 'run')}-${this.id.replace(/^plot-/, '')}.png`;
    out.toBlob((blob) => download(name, blob), 'image/png');
  }
}
