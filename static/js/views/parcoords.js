// Parallel coordinates of a sweep's points: one vertical axis per dimension
// (each sweep axis, each metric, the verdict), one line per point, coloured by
// a chosen dimension (viridis). Dragging along an axis brushes a range of it;
// a click on an axis clears its range. Drawn into any 2D context (the page's
// canvas, or a figure's recording). Loaded with the first sweep shown.
import { el, fmt } from '../util.js';
import { theme, onThemeChange } from '../theme.js';
import { colour } from './sweep-view.js';

const PAD = { left: 44, right: 44, top: 58, bottom: 28 };
// Room on the right for the last axis's category names (the verdict's).
const padRight = (dims) => (dims.at(-1)?.ticks ? 96 : PAD.right);

export class ParallelCoordinates {
  constructor(host, { onBrush }) {
    this.host = host;
    this.onBrush = onBrush;
    this.canvas = el('canvas', {
      class: 'pc-canvas',
      role: 'img',
      tabindex: '0',
      'aria-label': 'Parallel coordinates',
    });
    host.replaceChildren(this.canvas);
    this.model = null;
    this.drag = null;
    this.canvas.addEventListener('pointerdown', (e) => this.down(e));
    this.canvas.addEventListener('pointermove', (e) => this.move(e));
    this.canvas.addEventListener('pointerup', (e) => this.up(e));
    onThemeChange(() => this.draw());
    new ResizeObserver(() => this.draw()).observe(host);
  }

  // {dims: [{key, label, values, log?, ticks?}], colour: values | null, colourLabel, brushes: Map, selected: rows}
  set(model) {
    this.model = model;
    this.draw();
  }

  width() {
    const n = this.model?.dims.length ?? 1;
    return Math.max(this.host.clientWidth || 600, PAD.left + padRight(this.model?.dims ?? []) + 56 * (n - 1));
  }

  // Each dimension's scale: its finite range (log10 for a log axis), padded when flat.
  scales(dims) {
    return dims.map((d) => {
      const f = (x) => (x == null ? null : d.log ? (x > 0 ? Math.log10(x) : null) : x);
      let lo = Infinity,
        hi = -Infinity;
      for (const x of d.values) {
        const y = f(x);
        if (y == null || !Number.isFinite(y)) continue;
        lo = Math.min(lo, y);
        hi = Math.max(hi, y);
      }
      if (d.ticks) [lo, hi] = [0, Math.max(1, d.ticks.length - 1)];
      if (!(hi > lo)) [lo, hi] = Number.isFinite(lo) ? [lo - 0.5, lo + 0.5] : [0, 1];
      return { f, lo, hi };
    });
  }

  geometry(w, h) {
    const dims = this.model.dims,
      n = dims.length;
    const right = padRight(dims);
    const xs = dims.map(
      (_, i) => PAD.left + (n > 1 ? (i * (w - PAD.left - right)) / (n - 1) : (w - PAD.left - right) / 2),
    );
    const top = PAD.top,
      bottom = h - PAD.bottom;
    const sc = this.scales(dims);
    const y = (i, x) => {
      const v = sc[i].f(x);
      return v == null || !Number.isFinite(v)
        ? null
        : bottom - ((v - sc[i].lo) / (sc[i].hi - sc[i].lo)) * (bottom - top);
    };
    const value = (i, py) => {
      const v = sc[i].lo + ((bottom - py) / (bottom - top)) * (sc[i].hi - sc[i].lo);
      return dims[i].log ? 10 ** v : v;
    };
    return { xs, top, bottom, y, value };
  }

  // The whole plot into ctx, w × h CSS px, in theme t.
  paint(ctx, w, h, t) {
    const m = this.model;
    if (!m) return;
    const { dims, selected } = m;
    const G = this.geometry(w, h);
    const n = dims[0]?.values.length ?? 0;
    ctx.fillStyle = t.bg;
    ctx.fillRect(0, 0, w, h);
    const inSel = new Uint8Array(n);
    for (const k of selected) inSel[k] = 1;
    // Colour of a row: viridis over the colour dimension's range, in 12 buckets
    // (one path each: thousands of points draw at once).
    let clo = Infinity,
      chi = -Infinity;
    for (const v of m.colour ?? [])
      if (v != null && Number.isFinite(v)) [clo, chi] = [Math.min(clo, v), Math.max(chi, v)];
    const BUCKETS = 12;
    const bucket = (k) => {
      const v = m.colour?.[k];
      if (v == null || !Number.isFinite(v) || !(chi > clo)) return v == null || !Number.isFinite(v) ? -1 : 6;
      return Math.min(BUCKETS - 1, Math.floor(((v - clo) / (chi - clo)) * BUCKETS));
    };
    const line = (path, k) => {
      let pen = false;
      dims.forEach((d, i) => {
        const py = G.y(i, d.values[k]);
        if (py == null) return (pen = false);
        if (pen) path.lineTo(G.xs[i], py);
        else path.moveTo(G.xs[i], py);
        pen = true;
      });
    };
    ctx.lineWidth = 1;
    if (selected.length < n) {
      ctx.beginPath();
      for (let k = 0; k < n; k++) if (!inSel[k]) line(ctx, k);
      ctx.strokeStyle = t.grid;
      ctx.globalAlpha = 1;
      ctx.stroke();
    }
    ctx.globalAlpha = selected.length > 400 ? 0.45 : 0.85;
    for (let b = -1; b < BUCKETS; b++) {
      ctx.beginPath();
      let any = false;
      for (const k of selected)
        if (bucket(k) === b) {
          line(ctx, k);
          any = true;
        }
      if (!any) continue;
      ctx.strokeStyle = b < 0 ? t.muted : colour((b + 0.5) / BUCKETS);
      ctx.stroke();
    }
    ctx.globalAlpha = 1;
    // Axes, their ranges and names (names alternate between two rows so they do not collide).
    ctx.font = '11px system-ui, sans-serif';
    dims.forEach((d, i) => {
      const x = G.xs[i];
      const br = m.brushes.get(d.key);
      if (br) {
        const y0 = G.y(i, br[1]),
          y1 = G.y(i, br[0]);
        ctx.fillStyle = t.dark ? 'rgba(255,255,255,0.25)' : 'rgba(0,0,0,0.18)';
        ctx.fillRect(x - 7, Math.min(y0 ?? G.top, y1 ?? G.bottom), 14, Math.abs((y1 ?? G.bottom) - (y0 ?? G.top)));
        ctx.strokeStyle = t.ink;
        ctx.strokeRect(x - 7, Math.min(y0 ?? G.top, y1 ?? G.bottom), 14, Math.abs((y1 ?? G.bottom) - (y0 ?? G.top)));
      }
      ctx.strokeStyle = t.ink;
      ctx.lineWidth = 1;
      ctx.beginPath();
      ctx.moveTo(x, G.top);
      ctx.lineTo(x, G.bottom);
      ctx.stroke();
      ctx.fillStyle = t.ink;
      ctx.textAlign = i === 0 ? 'left' : i === dims.length - 1 && !d.ticks ? 'right' : 'center';
      ctx.textBaseline = 'bottom';
      ctx.font = '600 11px system-ui, sans-serif';
      // Names in two rows above the range's top value, so neighbours do not collide.
      ctx.fillText(d.label, i === 0 ? x - 6 : i === dims.length - 1 && !d.ticks ? x + 6 : x, G.top - (i % 2 ? 32 : 18));
      ctx.font = '10px system-ui, sans-serif';
      ctx.textAlign = 'left';
      if (d.ticks) {
        ctx.textBaseline = 'middle';
        for (const [v, text] of d.ticks) ctx.fillText(text, x + 4, G.y(i, v));
      } else {
        const sc = this.scales([d])[0];
        const inv = (v) => (d.log ? 10 ** v : v);
        ctx.textBaseline = 'top';
        ctx.textAlign = i === dims.length - 1 ? 'right' : 'center';
        ctx.fillText(fmt(inv(sc.lo), 3), x, G.bottom + 3);
        ctx.textBaseline = 'bottom';
        ctx.textAlign = i === dims.length - 1 ? 'right' : 'center';
        ctx.fillText(fmt(inv(sc.hi), 3), x, G.top - 3);
      }
    });
    return G;
  }

  draw() {
    if (!this.model) return;
    const w = this.width(),
      h = 360;
    const dpr = window.devicePixelRatio || 1;
    this.canvas.width = w * dpr;
    this.canvas.height = h * dpr;
    this.canvas.style.width = `${w}px`;
    this.canvas.style.height = `${h}px`;
    const ctx = this.canvas.getContext('2d');
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    this.G = this.paint(ctx, w, h, theme());
    if (this.drag?.moved) {
      ctx.fillStyle = 'rgba(230,159,0,0.35)';
      const { x, y0, y1 } = this.drag;
      ctx.fillRect(x - 8, Math.min(y0, y1), 16, Math.abs(y1 - y0));
    }
    const { dims, selected } = this.model;
    const n = dims[0]?.values.length ?? 0;
    this.canvas.setAttribute(
      'aria-label',
      `Parallel coordinates of ${n} points over ${dims.map((d) => d.label).join(', ')}; ${selected.length} inside the brushes` +
        (this.model.colourLabel ? `, coloured by ${this.model.colourLabel}` : '') +
        '. The points table below lists them.',
    );
    this.canvas.dataset.selected = String(selected.length);
    this.canvas.dataset.dims = dims.map((d) => d.key).join(' ');
    // Where the axes are, for the tests (CSS px in the canvas).
    this.canvas.dataset.axes = JSON.stringify({
      xs: this.G.xs.map(Math.round),
      top: this.G.top,
      bottom: this.G.bottom,
    });
  }

  // The dimension whose axis is under the pointer (within 14 px).
  axisAt(e) {
    if (!this.G) return -1;
    const r = this.canvas.getBoundingClientRect();
    const px = e.clientX - r.left;
    let best = -1,
      dist = 14;
    this.G.xs.forEach((x, i) => {
      if (Math.abs(x - px) < dist) [best, dist] = [i, Math.abs(x - px)];
    });
    return best;
  }

  down(e) {
    const i = this.axisAt(e);
    if (i < 0) return;
    const r = this.canvas.getBoundingClientRect();
    this.drag = { i, x: this.G.xs[i], y0: e.clientY - r.top, y1: e.clientY - r.top, moved: false };
    this.canvas.setPointerCapture(e.pointerId);
  }

  move(e) {
    if (!this.drag) return;
    const r = this.canvas.getBoundingClientRect();
    this.drag.y1 = Math.min(this.G.bottom, Math.max(this.G.top, e.clientY - r.top));
    this.drag.moved ||= Math.abs(this.drag.y1 - this.drag.y0) > 3;
    this.draw();
  }

  up() {
    const d = this.drag;
    this.drag = null;
    if (!d) return;
    const key = this.model.dims[d.i].key;
    if (!d.moved) return this.onBrush(key, null);
    const a = this.G.value(d.i, Math.max(d.y0, d.y1)),
      b = this.G.value(d.i, Math.min(d.y0, d.y1));
    this.onBrush(key, [Math.min(a, b), Math.max(a, b)]);
  }
}
