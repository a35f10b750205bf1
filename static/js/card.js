// A plot card: a titled figure holding one uPlot chart (or a canvas) with a
// "PNG" button, a caption, and data-points = how many values it draws.
import uPlot from '../node_modules/uplot/dist/uPlot.esm.js';
import { el } from './util.js';

export class Card {
  constructor(parent, { id, title, caption = '', wide = false, aspect = 0.5, maxHeight = 320 }) {
    this.title = title;
    this.aspect = aspect;
    this.maxHeight = maxHeight;
    this.body = el('div', { class: 'card-body' });
    this.caption = el('figcaption', { class: 'small muted' }, caption);
    this.pngButton = el(
      'button',
      { type: 'button', class: 'small-btn', onclick: () => this.savePNG() },
      'PNG',
      el('span', { class: 'sr-only' }, ` of ${title}`),
    );
    this.root = el(
      'figure',
      { class: `card${wide ? ' wide' : ''}`, id, 'data-points': '0' },
      el('div', { class: 'card-head' }, el('h3', {}, title), this.pngButton),
      this.body,
      this.caption,
    );
    parent.append(this.root);
    this.chart = null;
    new ResizeObserver(() => this.resize()).observe(this.body);
  }

  set hidden(v) {
    this.root.hidden = v;
    if (!v) this.resize();
  }
  get hidden() {
    return this.root.hidden;
  }

  size() {
    const w = Math.max(240, Math.floor(this.body.clientWidth || 600));
    return { width: w, height: Math.round(Math.min(this.maxHeight, Math.max(200, w * this.aspect))) };
  }

  resize() {
    if (!this.chart || this.root.hidden) return;
    const s = this.size();
    if (s.width !== this.chart.width || s.height !== this.chart.height) this.chart.setSize(s);
  }

  // Replace the chart. opts are uPlot options without width/height.
  plot(opts, data) {
    if (this.chart) this.chart.destroy();
    this.body.replaceChildren();
    this.chart = new uPlot({ ...opts, ...this.size() }, data, this.body);
    this.count(data, opts.mode === 2);
    return this.chart;
  }

  update(data) {
    this.chart.setData(data);
    this.count(data, this.chart.mode === 2);
  }

  count(data, faceted) {
    let n = 0;
    const ys = faceted ? data.slice(1).map((d) => d[1]) : data.slice(1);
    for (const s of ys) for (const v of s) if (v != null) n++;
    this.root.dataset.points = String(n);
  }

  clear(message) {
    if (this.chart) {
      this.chart.destroy();
      this.chart = null;
    }
    this.body.replaceChildren(el('p', { class: 'muted empty' }, message));
    this.root.dataset.points = '0';
  }

  canvas() {
    return this.chart ? this.chart.ctx.canvas : this.body.querySelector('canvas');
  }

  // The chart with its title and a legend drawn under it, as a PNG file.
  savePNG() {
    const src = this.canvas();
    if (!src) return;
    const dpr = window.devicePixelRatio || 1,
      pad = 10 * dpr,
      head = 28 * dpr,
      row = 20 * dpr;
    const series = this.chart ? this.chart.series.slice(1).filter((s) => s.show && s.label) : [];
    const out = document.createElement('canvas');
    out.width = src.width + 2 * pad;
    out.height = src.height + head + pad + (series.length ? row * Math.ceil(series.length / 4) + pad : 0);
    const g = out.getContext('2d');
    g.fillStyle = '#fff';
    g.fillRect(0, 0, out.width, out.height);
    g.fillStyle = '#111';
    g.font = `600 ${14 * dpr}px system-ui, sans-serif`;
    g.textBaseline = 'middle';
    g.fillText(this.title, pad, head / 2 + 2 * dpr);
    g.drawImage(src, pad, head);
    g.font = `${12 * dpr}px system-ui, sans-serif`;
    const colW = (out.width - 2 * pad) / 4;
    series.forEach((s, i) => {
      const x = pad + (i % 4) * colW,
        y = head + src.height + pad + row * Math.floor(i / 4) + row / 2;
      g.strokeStyle =
        typeof s._stroke === 'string'
          ? s._stroke
          : typeof s.stroke === 'function'
            ? s.stroke(this.chart, i + 1)
            : '#333';
      g.lineWidth = 2 * dpr;
      g.setLineDash((s.dash || []).map((d) => d * dpr));
      g.beginPath();
      g.moveTo(x, y);
      g.lineTo(x + 20 * dpr, y);
      g.stroke();
      g.setLineDash([]);
      g.fillStyle = '#222';
      g.fillText(s.label, x + 26 * dpr, y);
    });
    const a = el('a', { href: out.toDataURL('image/png'), download: `${this.root.id || 'plot'}.png` });
    document.body.append(a);
    a.click();
    a.remove();
  }
}

export { uPlot };
