// The regime map of SPEC §4: the (b0, a0) = (S0-P0, R0-T0) plane for the
// current A1 and theta, its regions shaded and labelled, A0 marked.
// Clicking (or Enter on the keyboard cursor) picks a new A0.
//
// The server (POST /regime, core/src/regime.cpp) owns the classification and
// its words; the map classifies here only because it needs a label for every
// pixel. tests/e2e/regime.test.mjs checks classify against every case of
// tests/data/regime_cases.json, the table the core's tests read too, and the
// page reports (console.error) any A0 where the server's label differs.
import { el, fmt } from './util.js';
import { theme, onThemeChange } from './theme.js';

export const COLORS = {
  TOC1: '#f6c9c4',
  TOC2: '#f3ddc0',
  TOC3: '#e9b9b1',
  TOC4: '#f7e3d7',
  V1: '#cfe8d5',
  V2: '#bfe0e6',
  OTOC: '#ddd0ee',
  boundary: '#999999',
};

// The label of SPEC §4 for a0 = R0-T0, b0 = S0-P0 under A1 = [R1, S1, T1, P1].
export function classify(a0, b0, theta, A1) {
  const [R1, S1, T1, P1] = A1;
  const G0 = a0 + theta * b0;
  const delta = a0 * (P1 - S1) - b0 * (T1 - R1);
  if (a0 === 0 || b0 === 0) return 'boundary';
  if (a0 > 0 && b0 < 0) return G0 > 0 ? 'TOC1' : 'TOC2';
  if (a0 < 0 && b0 < 0) return 'TOC3';
  if (a0 < 0) return G0 > 0 ? 'V1' : 'TOC4';
  return delta < 0 ? 'V2' : delta > 0 ? 'OTOC' : 'boundary';
}

const PAD = { l: 44, r: 10, t: 10, b: 36 };

export class RegimeMap {
  constructor(container, { onPick }) {
    this.onPick = onPick;
    this.canvas = el('canvas', {
      tabindex: '0',
      role: 'img',
      class: 'regime-canvas',
      'aria-label': 'Regime map. Arrow keys move a cursor, Shift for larger steps, Enter sets A0 to the cursor.',
    });
    this.readout = el('p', { class: 'small readout', 'aria-live': 'polite' });
    container.append(this.canvas, this.readout);
    this.game = null; // {A0: [...] | null, A1, theta}: nothing is drawn before update()
    this.cursor = null;
    this.canvas.addEventListener('click', (e) => this.pick(this.fromPixel(e.offsetX, e.offsetY)));
    this.canvas.addEventListener('mousemove', (e) => this.hover(this.fromPixel(e.offsetX, e.offsetY)));
    this.canvas.addEventListener('mouseleave', () => this.hover(null));
    this.canvas.addEventListener('keydown', (e) => this.key(e));
    new ResizeObserver(() => this.draw()).observe(container);
    onThemeChange(() => this.draw());
  }

  get a0() {
    return this.game.A0[0] - this.game.A0[2];
  }
  get b0() {
    return this.game.A0[1] - this.game.A0[3];
  }

  // game: {A0, A1, theta} with the server's defaults filled in; A0 may be
  // missing or unreadable (then no marker), A1 and theta must be numbers.
  update({ A0, A1, theta }) {
    const numbers = (v, n) => Array.isArray(v) && v.length === n && v.every(Number.isFinite);
    if (!numbers(A1, 4) || !Number.isFinite(theta)) {
      this.game = null;
      return;
    }
    this.game = { A0: numbers(A0, 4) ? A0 : null, A1, theta };
    const m = this.game.A0 ? Math.max(Math.abs(this.a0), Math.abs(this.b0)) : 0;
    this.L = Math.max(5, Math.ceil(m * 1.3));
    this.draw();
  }

  // The label this map gives A0 (null without A0), to compare with the server's.
  get label() {
    return this.game?.A0 ? classify(this.a0, this.b0, this.game.theta, this.game.A1) : null;
  }

  fromPixel(px, py) {
    const w = this.canvas.clientWidth - PAD.l - PAD.r,
      h = this.canvas.clientHeight - PAD.t - PAD.b;
    const b0 = (((px - PAD.l) / w) * 2 - 1) * this.L,
      a0 = (1 - ((py - PAD.t) / h) * 2) * this.L;
    return { a0: Math.round(a0 * 10) / 10, b0: Math.round(b0 * 10) / 10 };
  }

  toPixel(a0, b0) {
    const w = this.canvas.clientWidth - PAD.l - PAD.r,
      h = this.canvas.clientHeight - PAD.t - PAD.b;
    return [PAD.l + ((b0 / this.L + 1) / 2) * w, PAD.t + ((1 - a0 / this.L) / 2) * h];
  }

  // A point's label only: its outcome in words is the server's, shown for A0.
  describe(p) {
    return `b0 = ${fmt(p.b0)}, a0 = ${fmt(p.a0)}: ${classify(p.a0, p.b0, this.game.theta, this.game.A1)}`;
  }

  hover(p) {
    if (!this.game) return;
    this.hoverPt = p;
    this.readout.textContent = p ? this.describe(p) : this.status || '';
    this.draw();
  }

  pick(p) {
    if (!p || !this.game) return;
    const [, , T0, P0] = this.game.A0 || [0, 0, 3, 3]; // no A0 yet: the paper's T0 = P0 = 3
    this.onPick([round(T0 + p.a0), round(P0 + p.b0), T0, P0]);
  }

  key(e) {
    const moves = { ArrowUp: [1, 0], ArrowDown: [-1, 0], ArrowRight: [0, 1], ArrowLeft: [0, -1] };
    if (!this.game) return;
    if (moves[e.key]) {
      e.preventDefault();
      const s = e.shiftKey ? 1 : 0.1;
      const c = this.cursor || { a0: this.game.A0 ? this.a0 : 0, b0: this.game.A0 ? this.b0 : 0 };
      this.cursor = { a0: round(c.a0 + moves[e.key][0] * s), b0: round(c.b0 + moves[e.key][1] * s) };
      this.readout.textContent = 'Cursor ' + this.describe(this.cursor) + '. Enter sets A0.';
      this.draw();
    } else if ((e.key === 'Enter' || e.key === ' ') && this.cursor) {
      e.preventDefault();
      this.pick(this.cursor);
      this.cursor = null;
    } else if (e.key === 'Escape') {
      this.cursor = null;
      this.draw();
    }
  }

  setStatus(text) {
    this.status = text;
    if (!this.hoverPt && !this.cursor) this.readout.textContent = text;
  }

  draw() {
    const c = this.canvas,
      dpr = window.devicePixelRatio || 1;
    const W = c.clientWidth,
      H = c.clientHeight;
    if (!W || !H || !this.game) return;
    c.width = Math.round(W * dpr);
    c.height = Math.round(H * dpr);
    const g = c.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    const t = theme();
    this.ink = t.ink;
    g.fillStyle = t.bg;
    g.fillRect(0, 0, W, H);
    const { theta, A1 } = this.game;
    const w = W - PAD.l - PAD.r,
      h = H - PAD.t - PAD.b,
      step = 2;
    const sums = {};
    for (let py = 0; py < h; py += step) {
      for (let px = 0; px < w; px += step) {
        const b0 = (((px + step / 2) / w) * 2 - 1) * this.L,
          a0 = (1 - ((py + step / 2) / h) * 2) * this.L;
        const lab = classify(a0, b0, theta, A1);
        g.fillStyle = COLORS[lab];
        g.fillRect(PAD.l + px, PAD.t + py, step, step);
        const s = sums[lab] || (sums[lab] = [0, 0, 0]);
        s[0] += px;
        s[1] += py;
        s[2]++;
      }
    }
    this.drawAxes(g, w, h);
    g.font = '600 13px system-ui, sans-serif';
    g.textAlign = 'center';
    g.textBaseline = 'middle';
    const mark = this.game.A0 ? this.toPixel(this.a0, this.b0) : [-1e9, -1e9];
    for (const [lab, s] of Object.entries(sums)) {
      if (lab === 'boundary' || s[2] < 40) continue;
      let x = PAD.l + s[0] / s[2],
        y = PAD.t + s[1] / s[2];
      if (Math.hypot(x - mark[0], y - mark[1]) < 30) y += y > mark[1] ? 18 : -18; // keep clear of the A0 marker
      g.fillStyle = '#1f2937'; // on the light region colours, in either theme
      g.fillText(lab, x, y);
    }
    if (this.game.A0) this.marker(g, this.a0, this.b0, '#111', 'A0');
    if (this.cursor) this.marker(g, this.cursor.a0, this.cursor.b0, '#c026d3', '');
  }

  drawAxes(g, w, h) {
    const L = this.L,
      tick = L <= 6 ? 1 : L <= 15 ? 2 : Math.ceil(L / 6);
    g.strokeStyle = 'rgba(0,0,0,.25)';
    g.lineWidth = 1;
    g.strokeRect(PAD.l + 0.5, PAD.t + 0.5, w, h);
    g.fillStyle = this.ink;
    g.font = '11px system-ui, sans-serif';
    for (let v = -Math.floor(L / tick) * tick; v <= L; v += tick) {
      const [x] = this.toPixel(0, v),
        [, y] = this.toPixel(v, 0);
      g.textAlign = 'center';
      g.textBaseline = 'top';
      g.fillText(v, x, PAD.t + h + 4);
      g.textAlign = 'right';
      g.textBaseline = 'middle';
      g.fillText(v, PAD.l - 5, y);
    }
    const [x0, y0] = this.toPixel(0, 0);
    g.strokeStyle = 'rgba(0,0,0,.55)';
    g.beginPath();
    g.moveTo(x0, PAD.t);
    g.lineTo(x0, PAD.t + h);
    g.moveTo(PAD.l, y0);
    g.lineTo(PAD.l + w, y0);
    g.stroke();
    g.textAlign = 'center';
    g.textBaseline = 'bottom';
    g.font = '12px system-ui, sans-serif';
    g.fillText('b0 = S0 − P0', PAD.l + w / 2, PAD.t + h + 34);
    g.save();
    g.translate(12, PAD.t + h / 2);
    g.rotate(-Math.PI / 2);
    g.textBaseline = 'middle';
    g.fillText('a0 = R0 − T0', 0, 0);
    g.restore();
  }

  marker(g, a0, b0, color, text) {
    const [x, y] = this.toPixel(a0, b0);
    g.fillStyle = color;
    g.strokeStyle = '#fff';
    g.lineWidth = 2;
    g.beginPath();
    g.arc(x, y, 5, 0, 2 * Math.PI);
    g.fill();
    g.stroke();
    if (text) {
      g.font = '600 12px system-ui, sans-serif';
      g.textAlign = 'left';
      g.textBaseline = 'bottom';
      g.fillStyle = color;
      g.fillText(text, x + 7, y - 3);
    }
  }
}

const round = (v) => Math.round(v * 1000) / 1000;
