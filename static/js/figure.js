// Figures for papers: a plot (or several, as one multi-panel figure) drawn
// once into a recording 2D context, then written out as SVG (text stays text),
// PDF (one page, vector, the standard Helvetica and Symbol fonts) or PNG (the
// recording replayed onto a canvas at twice the resolution). Loaded on demand,
// when an export is asked for.
//
// Why by hand: the server serves uPlot alone from node_modules, and jsPDF's
// standard fonts have no Greek (θ, Θ, φ, γ, ε are in every label here); the
// recording covers what uPlot and this page's canvases draw (paths, Path2D,
// clips, dashes, text, transforms).
import uPlot from './uplot.js';
import { theme } from './theme.js';
import { download, fileSafe } from './util.js';

// ---- the recording ------------------------------------------------------------
// A Path2D that also keeps its segments (it stays a real one: a chart on the
// screen that draws while a figure is recorded keeps working).
class RecPath extends Path2D {
  constructor(from) {
    super(from);
    this.segs = from instanceof RecPath ? from.segs.map((s) => [...s]) : [];
  }
  moveTo(x, y) {
    super.moveTo(x, y);
    this.segs.push(['M', x, y]);
  }
  lineTo(x, y) {
    super.lineTo(x, y);
    this.segs.push(['L', x, y]);
  }
  bezierCurveTo(a, b, c, d, x, y) {
    super.bezierCurveTo(a, b, c, d, x, y);
    this.segs.push(['C', a, b, c, d, x, y]);
  }
  rect(x, y, w, h) {
    super.rect(x, y, w, h);
    this.segs.push(['M', x, y], ['L', x + w, y], ['L', x + w, y + h], ['L', x, y + h], ['Z']);
  }
  arc(x, y, r, a0, a1, ccw = false) {
    super.arc(x, y, r, a0, a1, ccw);
    this.segs.push(['A', x, y, r, a0, a1, ccw]);
  }
  closePath() {
    super.closePath();
    this.segs.push(['Z']);
  }
  addPath(p) {
    super.addPath(p);
    if (p instanceof RecPath) this.segs.push(...p.segs);
  }
}

// Arcs as cubic Béziers (quarter circles at most), in the path's own coordinates.
function arcSegs([, cx, cy, r, a0, a1, ccw], first) {
  let sweep = a1 - a0;
  if (!ccw && sweep < 0) sweep = (sweep % (2 * Math.PI)) + 2 * Math.PI;
  if (ccw && sweep > 0) sweep = (sweep % (2 * Math.PI)) - 2 * Math.PI;
  if (Math.abs(a1 - a0) >= 2 * Math.PI) sweep = ccw ? -2 * Math.PI : 2 * Math.PI;
  const n = Math.max(1, Math.ceil(Math.abs(sweep) / (Math.PI / 2)));
  const d = sweep / n,
    k = (4 / 3) * Math.tan(d / 4);
  const out = [[first ? 'M' : 'L', cx + r * Math.cos(a0), cy + r * Math.sin(a0)]];
  for (let i = 0, a = a0; i < n; i++, a += d) {
    const b = a + d;
    out.push([
      'C',
      cx + r * (Math.cos(a) - k * Math.sin(a)),
      cy + r * (Math.sin(a) + k * Math.cos(a)),
      cx + r * (Math.cos(b) + k * Math.sin(b)),
      cy + r * (Math.sin(b) - k * Math.cos(b)),
      cx + r * Math.cos(b),
      cy + r * Math.sin(b),
    ]);
  }
  return out;
}

const mul = (m, [a, b, c, d, e, f]) => [
  m[0] * a + m[2] * b,
  m[1] * a + m[3] * b,
  m[0] * c + m[2] * d,
  m[1] * c + m[3] * d,
  m[0] * e + m[2] * f + m[4],
  m[1] * e + m[3] * f + m[5],
];
const apply = (m, x, y) => [m[0] * x + m[2] * y + m[4], m[1] * x + m[3] * y + m[5]];

// Segments in figure coordinates (M, L, C, Z only).
function place(segs, m) {
  // As on a canvas, a lineTo (or arc) without a current point starts the path.
  const out = [];
  let started = false;
  for (const s of segs) {
    const parts = s[0] === 'A' ? arcSegs(s, !started) : [s];
    for (const p of parts) {
      if (p[0] === 'Z') out.push(['Z']);
      else if (p[0] === 'C') out.push(['C', ...apply(m, p[1], p[2]), ...apply(m, p[3], p[4]), ...apply(m, p[5], p[6])]);
      else out.push([started ? p[0] : 'M', ...apply(m, p[1], p[2])]);
      started = true;
    }
  }
  return out;
}

const STATE = () => ({
  m: [1, 0, 0, 1, 0, 0],
  fillStyle: '#000',
  strokeStyle: '#000',
  lineWidth: 1,
  lineCap: 'butt',
  lineJoin: 'miter',
  dash: [],
  font: '10px sans-serif',
  textAlign: 'start',
  textBaseline: 'alphabetic',
  globalAlpha: 1,
  clips: [],
});

// The subset of CanvasRenderingContext2D that uPlot and this page's canvases
// use; every drawing becomes an op in figure coordinates.
export class Recorder {
  constructor(width, height) {
    this.canvas = { width, height };
    this.ops = [];
    this.s = STATE();
    this.stack = [];
    this.path = new RecPath();
    this.measure = document.createElement('canvas').getContext('2d');
  }
  save() {
    this.stack.push({ ...this.s, m: [...this.s.m], dash: [...this.s.dash], clips: [...this.s.clips] });
  }
  restore() {
    if (this.stack.length) this.s = this.stack.pop();
  }
  translate(x, y) {
    this.s.m = mul(this.s.m, [1, 0, 0, 1, x, y]);
  }
  scale(x, y) {
    this.s.m = mul(this.s.m, [x, 0, 0, y, 0, 0]);
  }
  rotate(a) {
    this.s.m = mul(this.s.m, [Math.cos(a), Math.sin(a), -Math.sin(a), Math.cos(a), 0, 0]);
  }
  setTransform(a, b, c, d, e, f) {
    this.s.m = mul(this.base ?? [1, 0, 0, 1, 0, 0], [a, b, c, d, e, f]);
  }
  resetTransform() {
    this.setTransform(1, 0, 0, 1, 0, 0);
  }
  setLineDash(d) {
    this.s.dash = [...(d || [])];
  }
  getLineDash() {
    return [...this.s.dash];
  }
  beginPath() {
    this.path = new RecPath();
  }
  moveTo(x, y) {
    this.path.moveTo(x, y);
  }
  lineTo(x, y) {
    this.path.lineTo(x, y);
  }
  bezierCurveTo(...a) {
    this.path.bezierCurveTo(...a);
  }
  rect(x, y, w, h) {
    this.path.rect(x, y, w, h);
  }
  arc(...a) {
    this.path.arc(...a);
  }
  closePath() {
    this.path.closePath();
  }
  scaleOf() {
    const m = this.s.m;
    return Math.sqrt(Math.abs(m[0] * m[3] - m[1] * m[2]));
  }
  draw(kind, p = this.path) {
    const segs = place(p.segs ?? [], this.s.m);
    if (!segs.length) return;
    const s = this.s,
      k = this.scaleOf();
    this.ops.push({
      kind,
      segs,
      color: kind === 'fill' ? s.fillStyle : s.strokeStyle,
      width: s.lineWidth * k,
      dash: s.dash.map((d) => d * k),
      cap: s.lineCap,
      join: s.lineJoin,
      alpha: s.globalAlpha,
      clips: s.clips,
    });
  }
  stroke(p) {
    this.draw('stroke', p);
  }
  fill(p) {
    this.draw('fill', p instanceof Path2D ? p : undefined);
  }
  clip(p) {
    const segs = place((p instanceof Path2D ? p : this.path).segs ?? [], this.s.m);
    this.s.clips = [...this.s.clips, segs];
  }
  fillRect(x, y, w, h) {
    const p = new RecPath();
    p.rect(x, y, w, h);
    this.draw('fill', p);
  }
  strokeRect(x, y, w, h) {
    const p = new RecPath();
    p.rect(x, y, w, h);
    this.draw('stroke', p);
  }
  clearRect() {}
  measureText(text) {
    this.measure.font = this.s.font;
    return this.measure.measureText(text);
  }
  fillText(text, x, y) {
    const s = this.s,
      k = this.scaleOf();
    const [X, Y] = apply(s.m, x, y);
    const f = parseFont(s.font);
    this.ops.push({
      kind: 'text',
      text: String(text),
      x: X,
      y: Y,
      angle: Math.atan2(s.m[1], s.m[0]),
      size: f.size * k,
      weight: f.weight,
      align: s.textAlign,
      baseline: s.textBaseline,
      color: s.fillStyle,
      alpha: s.globalAlpha,
      clips: s.clips,
    });
  }
}
for (const key of [
  'fillStyle',
  'strokeStyle',
  'lineWidth',
  'lineCap',
  'lineJoin',
  'font',
  'textAlign',
  'textBaseline',
  'globalAlpha',
])
  Object.defineProperty(Recorder.prototype, key, {
    get() {
      return this.s[key];
    },
    set(v) {
      this.s[key] = v;
    },
  });
for (const key of ['globalCompositeOperation', 'imageSmoothingEnabled', 'miterLimit', 'shadowBlur', 'shadowColor'])
  Object.defineProperty(Recorder.prototype, key, { get: () => undefined, set() {} });

function parseFont(font) {
  const m = String(font).match(/(?:(\d{3}|bold)\s+)?(\d+(?:\.\d+)?)px/);
  return { size: m ? Number(m[2]) : 10, weight: m?.[1] === 'bold' || Number(m?.[1]) >= 600 ? 'bold' : 'normal' };
}

// ---- colours --------------------------------------------------------------------
const probe = () => (probe.ctx ??= document.createElement('canvas').getContext('2d'));
// [r, g, b, a] in 0..1 of any CSS colour the canvas accepts.
function rgba(css) {
  const g = probe();
  g.fillStyle = '#000';
  g.fillStyle = typeof css === 'string' ? css : '#000';
  const v = g.fillStyle; // #rrggbb or rgba(r, g, b, a)
  if (v.startsWith('#')) return [1, 3, 5].map((i) => parseInt(v.slice(i, i + 2), 16) / 255).concat(1);
  const n = v.match(/[\d.]+/g).map(Number);
  return [n[0] / 255, n[1] / 255, n[2] / 255, n[3] ?? 1];
}

// ---- SVG --------------------------------------------------------------------------
const num = (x) => String(Math.round(x * 100) / 100);
const d = (segs) => segs.map((s) => (s[0] === 'Z' ? 'Z' : s[0] + s.slice(1).map(num).join(' '))).join('');
const esc = (t) => t.replace(/&/g, '&amp;').replace(/</g, '&lt;').replace(/>/g, '&gt;');
const ANCHOR = { left: 'start', start: 'start', center: 'middle', right: 'end', end: 'end' };
const SVG_BASE = { top: 'text-before-edge', hanging: 'text-before-edge', middle: 'central', bottom: 'text-after-edge' };
const FAMILY = 'Helvetica, Arial, sans-serif';

export function toSVG(ops, width, height, title) {
  const clipIds = new Map(),
    defs = [];
  const clipRef = (clips) =>
    clips.map((c) => {
      if (!clipIds.has(c)) {
        clipIds.set(c, `c${clipIds.size}`);
        defs.push(`<clipPath id="${clipIds.get(c)}"><path d="${d(c)}"/></clipPath>`);
      }
      return clipIds.get(c);
    });
  const body = ops.map((o) => {
    const [r, g, b, a] = rgba(o.color);
    const paint = `rgb(${Math.round(r * 255)},${Math.round(g * 255)},${Math.round(b * 255)})`;
    const op = a * o.alpha < 1 ? ` ${o.kind === 'stroke' ? 'stroke' : 'fill'}-opacity="${num(a * o.alpha)}"` : '';
    let el;
    if (o.kind === 'text') {
      const rot = o.angle ? ` transform="rotate(${num((o.angle * 180) / Math.PI)} ${num(o.x)} ${num(o.y)})"` : '';
      const base = SVG_BASE[o.baseline] ? ` dominant-baseline="${SVG_BASE[o.baseline]}"` : '';
      el = `<text x="${num(o.x)}" y="${num(o.y)}" font-size="${num(o.size)}"${o.weight === 'bold' ? ' font-weight="bold"' : ''} fill="${paint}"${op} text-anchor="${ANCHOR[o.align] ?? 'start'}"${base}${rot}>${esc(o.text)}</text>`;
    } else if (o.kind === 'fill') el = `<path d="${d(o.segs)}" fill="${paint}"${op}/>`;
    else
      el =
        `<path d="${d(o.segs)}" fill="none" stroke="${paint}"${op} stroke-width="${num(o.width)}"` +
        `${o.cap !== 'butt' ? ` stroke-linecap="${o.cap}"` : ''}${o.join !== 'miter' ? ` stroke-linejoin="${o.join}"` : ''}` +
        `${o.dash.length ? ` stroke-dasharray="${o.dash.map(num).join(' ')}"` : ''}/>`;
    for (const id of clipRef(o.clips).reverse()) el = `<g clip-path="url(#${id})">${el}</g>`;
    return el;
  });
  return (
    `<?xml version="1.0" encoding="UTF-8"?>\n` +
    `<svg xmlns="http://www.w3.org/2000/svg" width="${num(width)}" height="${num(height)}" viewBox="0 0 ${num(width)} ${num(height)}" font-family="${FAMILY}">\n` +
    `<title>${esc(title)}</title>\n<defs>${defs.join('')}</defs>\n${body.join('\n')}\n</svg>\n`
  );
}

// ---- PDF ----------------------------------------------------------------------------
// The standard fonts: Helvetica in WinAnsi for Latin text, Symbol for Greek and
// the few mathematical signs Helvetica lacks.
const SYMBOL = {
  α: 'a',
  β: 'b',
  γ: 'g',
  δ: 'd',
  ε: 'e',
  ζ: 'z',
  η: 'h',
  θ: 'q',
  ι: 'i',
  κ: 'k',
  λ: 'l',
  μ: 'm',
  ν: 'n',
  ξ: 'x',
  π: 'p',
  ρ: 'r',
  σ: 's',
  τ: 't',
  υ: 'u',
  φ: 'f',
  χ: 'c',
  ψ: 'y',
  ω: 'w',
  Γ: 'G',
  Δ: 'D',
  Θ: 'Q',
  Λ: 'L',
  Ξ: 'X',
  Π: 'P',
  Σ: 'S',
  Φ: 'F',
  Ψ: 'Y',
  Ω: 'W',
  '−': '-',
  '×': '\xb4',
  '≤': '\xa3',
  '≥': '\xb3',
  '∞': '\xa5',
  '→': '\xae',
  '±': '\xb1',
};
const WINANSI = { '–': 0x96, '—': 0x97, '’': 0x92, '‘': 0x91, '“': 0x93, '”': 0x94, '•': 0x95, '…': 0x85 };
const SUB = { '₀': '0', '₁': '1', '₂': '2', '₃': '3', ₖ: 'k' };
// Runs of [font, bytes] for a string.
function runs(text) {
  const out = [];
  for (const ch of text.replace(/[₀-₃ₖ]/g, (c) => SUB[c])) {
    let font = 'F1',
      code;
    if (SYMBOL[ch]) [font, code] = ['F2', SYMBOL[ch].charCodeAt(0)];
    else if (WINANSI[ch]) code = WINANSI[ch];
    else code = ch.charCodeAt(0) < 256 ? ch.charCodeAt(0) : 63; // '?'
    if (out.length && out.at(-1)[0] === font) out.at(-1)[1].push(code);
    else out.push([font, [code]]);
  }
  return out;
}
const pdfStr = (codes) =>
  '(' +
  codes
    .map((c) =>
      c === 40 || c === 41 || c === 92
        ? `\\${String.fromCharCode(c)}`
        : c < 32 || c > 126
          ? `\\${c.toString(8).padStart(3, '0')}`
          : String.fromCharCode(c),
    )
    .join('') +
  ')';

function textWidth(text, size, weight) {
  const g = probe();
  let w = 0;
  for (const [font, codes] of runs(text)) {
    g.font = `${weight === 'bold' ? 'bold ' : ''}${size}px ${font === 'F2' ? 'Symbol, serif' : 'Helvetica, Arial, sans-serif'}`;
    w += g.measureText(font === 'F2' ? String.fromCharCode(...codes) : String.fromCharCode(...codes)).width;
  }
  return w;
}

export function toPDF(ops, width, height, title) {
  const f = (x) => (Math.round(x * 1000) / 1000).toString();
  const path = (segs) =>
    segs
      .map((s) =>
        s[0] === 'Z'
          ? 'h'
          : s[0] === 'M'
            ? `${f(s[1])} ${f(s[2])} m`
            : s[0] === 'L'
              ? `${f(s[1])} ${f(s[2])} l`
              : `${s.slice(1).map(f).join(' ')} c`,
      )
      .join('\n');
  const gstates = new Map();
  const alphaState = (a) => {
    const key = f(a);
    if (!gstates.has(key)) gstates.set(key, `GS${gstates.size}`);
    return gstates.get(key);
  };
  // CSS px to pt, y down: the page's coordinates are the figure's.
  const out = [`0.75 0 0 -0.75 0 ${f(height * 0.75)} cm`];
  for (const o of ops) {
    const [r, g, b, a] = rgba(o.color);
    const alpha = a * o.alpha;
    if (alpha <= 0) continue;
    out.push('q');
    for (const c of o.clips) out.push(path(c), 'W n');
    if (alpha < 1) out.push(`/${alphaState(alpha)} gs`);
    if (o.kind === 'text') {
      const w = textWidth(o.text, o.size, o.weight);
      const dx = { center: -w / 2, right: -w, end: -w }[o.align] ?? 0;
      const dy = { top: 0.75, hanging: 0.75, middle: 0.35, bottom: -0.22 }[o.baseline] ?? 0;
      const c = Math.cos(o.angle),
        s = Math.sin(o.angle);
      // Start of the baseline, moved along the text's own axes.
      const x = o.x + c * dx - s * dy * o.size,
        y = o.y + s * dx + c * dy * o.size;
      out.push(`${f(r)} ${f(g)} ${f(b)} rg`, 'BT', `${f(c)} ${f(s)} ${f(s)} ${f(-c)} ${f(x)} ${f(y)} Tm`);
      for (const [font, codes] of runs(o.text))
        out.push(`/${font}${o.weight === 'bold' && font === 'F1' ? 'B' : ''} ${f(o.size)} Tf ${pdfStr(codes)} Tj`);
      out.push('ET');
    } else if (o.kind === 'fill') out.push(`${f(r)} ${f(g)} ${f(b)} rg`, path(o.segs), 'f');
    else
      out.push(
        `${f(r)} ${f(g)} ${f(b)} RG ${f(o.width)} w ${{ butt: 0, round: 1, square: 2 }[o.cap] ?? 0} J ${{ miter: 0, round: 1, bevel: 2 }[o.join] ?? 0} j`,
        `[${o.dash.map(f).join(' ')}] 0 d`,
        path(o.segs),
        'S',
      );
    out.push('Q');
  }
  const content = out.join('\n');
  const font = (name) =>
    `<< /Type /Font /Subtype /Type1 /BaseFont /${name}${name === 'Symbol' ? '' : ' /Encoding /WinAnsiEncoding'} >>`;
  const gs = [...gstates].map(([a, n]) => `/${n} << /Type /ExtGState /ca ${a} /CA ${a} >>`).join(' ');
  const info = `(${title.replace(/[()\\]/g, (c) => `\\${c}`).replace(/[^\x20-\x7e]/g, '?')})`;
  const objs = [
    '<< /Type /Catalog /Pages 2 0 R >>',
    '<< /Type /Pages /Kids [3 0 R] /Count 1 >>',
    `<< /Type /Page /Parent 2 0 R /MediaBox [0 0 ${f(width * 0.75)} ${f(height * 0.75)}] /Resources << /Font << /F1 4 0 R /F1B 5 0 R /F2 6 0 R >> /ExtGState << ${gs} >> >> /Contents 7 0 R >>`,
    font('Helvetica'),
    font('Helvetica-Bold'),
    font('Symbol'),
    `<< /Length ${content.length} >>\nstream\n${content}\nendstream`,
    `<< /Title ${info} /Producer (otoc dashboard) >>`,
  ];
  let pdf = '%PDF-1.4\n';
  const offsets = [];
  objs.forEach((o, i) => {
    offsets.push(pdf.length);
    pdf += `${i + 1} 0 obj\n${o}\nendobj\n`;
  });
  const xref = pdf.length;
  pdf += `xref\n0 ${objs.length + 1}\n0000000000 65535 f \n${offsets.map((o) => `${String(o).padStart(10, '0')} 00000 n \n`).join('')}`;
  pdf += `trailer\n<< /Size ${objs.length + 1} /Root 1 0 R /Info ${objs.length} 0 R >>\nstartxref\n${xref}\n%%EOF\n`;
  return pdf; // ASCII only: every byte above 126 is escaped
}

// ---- PNG: the recording replayed on a canvas ---------------------------------------
function replay(g, ops) {
  const P = (segs) => {
    const p = new Path2D();
    for (const s of segs)
      if (s[0] === 'M') p.moveTo(s[1], s[2]);
      else if (s[0] === 'L') p.lineTo(s[1], s[2]);
      else if (s[0] === 'C') p.bezierCurveTo(...s.slice(1));
      else p.closePath();
    return p;
  };
  for (const o of ops) {
    g.save();
    for (const c of o.clips) g.clip(P(c));
    g.globalAlpha = o.alpha;
    if (o.kind === 'text') {
      g.translate(o.x, o.y);
      g.rotate(o.angle);
      g.font = `${o.weight === 'bold' ? 'bold ' : ''}${o.size}px ${FAMILY}`;
      g.textAlign = o.align;
      g.textBaseline = o.baseline;
      g.fillStyle = o.color;
      g.fillText(o.text, 0, 0);
    } else if (o.kind === 'fill') {
      g.fillStyle = o.color;
      g.fill(P(o.segs));
    } else {
      g.strokeStyle = o.color;
      g.lineWidth = o.width;
      g.lineCap = o.cap;
      g.lineJoin = o.join;
      g.setLineDash(o.dash);
      g.stroke(P(o.segs));
    }
    g.restore();
  }
}

function toPNG(ops, width, height, scale) {
  const c = document.createElement('canvas');
  c.width = Math.round(width * scale);
  c.height = Math.round(height * scale);
  const g = c.getContext('2d');
  g.scale(scale, scale);
  replay(g, ops);
  return new Promise((res) => c.toBlob(res, 'image/png'));
}

// ---- figures ------------------------------------------------------------------------
// A uPlot chart of a spec (charts.js: {build(theme, k), data}) drawn into the
// recorder inside the box (x, y, w, h), its legend below it when asked.
async function chartInto(rec, spec, t, { x, y, w, h, legend = true }) {
  const series = [];
  const legendH = (n) => (n ? 8 + 18 * Math.ceil(n / Math.max(1, Math.floor(w / 170))) : 0);
  const host = document.createElement('div');
  host.style.cssText = 'position:fixed;left:-100000px;top:0';
  host.setAttribute('aria-hidden', 'true');
  document.body.append(host);
  const opts = spec.build(t, 1);
  const n = legend ? opts.series.slice(1).filter((s) => s.label && s.show !== false).length : 0;
  const plotH = Math.max(80, h - legendH(n));
  const dpr = uPlot.pxRatio;
  const getContext = HTMLCanvasElement.prototype.getContext;
  const RealPath = window.Path2D;
  rec.save();
  rec.translate(x, y);
  rec.scale(1 / dpr, 1 / dpr); // uPlot draws in device pixels
  let u;
  try {
    HTMLCanvasElement.prototype.getContext = function () {
      return rec;
    };
    window.Path2D = RecPath;
    u = new uPlot(
      { ...opts, width: w, height: plotH, legend: { show: false }, cursor: { show: false } },
      spec.data,
      host,
    );
    HTMLCanvasElement.prototype.getContext = getContext;
    await new Promise((r) => setTimeout(r, 0)); // uPlot draws after a microtask
  } finally {
    HTMLCanvasElement.prototype.getContext = getContext;
    window.Path2D = RealPath;
    rec.restore();
  }
  if (legend) for (const s of u.series.slice(1)) if (s.show && s.label) series.push(s);
  u.destroy();
  host.remove();
  // The legend: one swatch (its colour, dash and width) and label per series.
  const cols = Math.max(1, Math.floor(w / 170)),
    colW = w / cols;
  rec.save();
  rec.font = '12px sans-serif';
  rec.textBaseline = 'middle';
  rec.textAlign = 'left';
  series.forEach((s, i) => {
    const lx = x + (i % cols) * colW,
      ly = y + plotH + 8 + 18 * Math.floor(i / cols) + 9;
    rec.strokeStyle = typeof s._stroke === 'string' ? s._stroke : t.ink;
    rec.lineWidth = Math.max(1.5, (s.width ?? 2) / 1);
    rec.setLineDash(s.dash ? s.dash.map((v) => v / dpr) : []);
    rec.beginPath();
    rec.moveTo(lx + 4, ly);
    rec.lineTo(lx + 28, ly);
    rec.stroke();
    rec.setLineDash([]);
    rec.fillStyle = t.ink;
    rec.fillText(s.label, lx + 34, ly);
  });
  rec.restore();
}

// fig: {title, width, height, panels: [{x, y, w, h, title?, spec? | draw?(ctx, w, h)}]}
// in CSS px; the title is drawn across the top. Returns the recorder's ops.
export async function record(fig) {
  const t = theme(true);
  const rec = new Recorder(fig.width, fig.height);
  rec.fillStyle = t.bg;
  rec.fillRect(0, 0, fig.width, fig.height);
  rec.fillStyle = t.ink;
  rec.font = '600 15px sans-serif';
  rec.textBaseline = 'middle';
  rec.textAlign = 'left';
  rec.fillText(fig.title, 10, 16);
  for (const p of fig.panels) {
    let top = p.y;
    if (p.title) {
      rec.fillStyle = t.ink;
      rec.font = '600 13px sans-serif';
      rec.textBaseline = 'middle';
      rec.textAlign = 'left';
      rec.fillText(p.title, p.x + 4, p.y + 10);
      top += 22;
    }
    const box = { x: p.x, y: top, w: p.w, h: p.h - (top - p.y) };
    if (p.spec) await chartInto(rec, p.spec, t, box);
    else {
      rec.save();
      rec.translate(box.x, box.y);
      rec.clip(rectPath(box.w, box.h));
      p.draw(rec, box.w, box.h, t);
      rec.restore();
    }
  }
  return rec.ops;
}
function rectPath(w, h) {
  const p = new RecPath();
  p.rect(0, 0, w, h);
  return p;
}

// Writes the figure as `format` (png, svg or pdf), named `name`.<format>.
export async function saveFigure(fig, format, name) {
  const ops = await record(fig);
  const file = `${fileSafe(name)}.${format}`;
  if (format === 'svg') download(file, toSVG(ops, fig.width, fig.height, fig.title), 'image/svg+xml');
  else if (format === 'pdf') download(file, toPDF(ops, fig.width, fig.height, fig.title), 'application/pdf');
  else download(file, await toPNG(ops, fig.width, fig.height, 2 * Math.max(1, devicePixelRatio || 1)));
  return file;
}

// One chart as a figure of width × height: its title across the top.
export const single = (title, spec, width, height) => ({
  title,
  width,
  height,
  panels: [{ x: 10, y: 32, w: width - 20, h: height - 40, spec }],
});
