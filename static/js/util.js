// Small helpers shared by the modules.

// el('div', {class: 'x', onclick: fn}, child, 'text', ...)
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v == null || v === false) continue;
    if (k.startsWith('on') && typeof v === 'function') e.addEventListener(k.slice(2), v);
    // Through the CSSOM: the server's Content-Security-Policy refuses style attributes.
    else if (k === 'style') e.style.cssText = v;
    else e.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children.flat()) if (c != null && c !== '') e.append(c instanceof Node ? c : String(c));
  return e;
}

export const clone = (o) => (o === undefined ? undefined : JSON.parse(JSON.stringify(o)));

export function getPtr(obj, ptr) {
  let o = obj;
  for (const k of ptr.split('/').slice(1)) {
    if (o == null || typeof o !== 'object') return undefined;
    o = o[k];
  }
  return o;
}

export function setPtr(obj, ptr, value) {
  const keys = ptr.split('/').slice(1);
  let o = obj;
  for (const k of keys.slice(0, -1)) {
    if (!o[k] || typeof o[k] !== 'object') o[k] = {};
    o = o[k];
  }
  o[keys[keys.length - 1]] = value;
}

// A JSON document's leaves by JSON pointer; arrays are leaves (A0 is one value).
export function leaves(obj, ptr = '', out = new Map()) {
  if (obj && typeof obj === 'object' && !Array.isArray(obj))
    for (const [k, v] of Object.entries(obj)) leaves(v, `${ptr}/${k}`, out);
  else out.set(ptr, obj);
  return out;
}

// RFC 7386 merge of patch onto base (a preset's spec onto the server's defaults).
export function merge(base, patch) {
  if (!patch || typeof patch !== 'object' || Array.isArray(patch)) return clone(patch);
  const out = base && typeof base === 'object' && !Array.isArray(base) ? clone(base) : {};
  for (const [k, v] of Object.entries(patch)) {
    if (v === null) delete out[k];
    else out[k] = merge(out[k], v);
  }
  return out;
}

export const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);

// Numbers for people: 6 significant digits, exponent form when tiny or huge.
export function fmt(x, digits = 6) {
  if (x == null || Number.isNaN(x)) return '—';
  if (typeof x !== 'number') return String(x);
  if (x === 0) return '0';
  const a = Math.abs(x);
  if (a < 1e-3 || a >= 1e6) return x.toExponential(Math.max(1, digits - 3));
  return String(Number(x.toPrecision(digits)));
}

// A spec value for people: arrays as [a, b, c].
export const fmtValue = (v) =>
  Array.isArray(v) ? `[${v.map((x) => fmt(x)).join(', ')}]` : v === undefined ? '—' : fmt(v);

export function age(iso) {
  const t = Date.parse(iso);
  if (!Number.isFinite(t)) return '';
  const s = Math.max(0, (Date.now() - t) / 1000);
  if (s < 60) return `${Math.round(s)} s`;
  if (s < 3600) return `${Math.round(s / 60)} min`;
  if (s < 86400) return `${Math.round(s / 3600)} h`;
  return `${Math.round(s / 86400)} d`;
}

// Save text or a Blob as a file.
export function download(name, data, type) {
  const url = URL.createObjectURL(data instanceof Blob ? data : new Blob([data], { type }));
  const a = el('a', { href: url, download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

// A run or plot name as part of a file name.
export const fileSafe = (s) =>
  String(s)
    .replace(/[^A-Za-z0-9._=-]+/g, '-')
    .replace(/^-+|-+$/g, '')
    .slice(0, 80) || 'run';

// base64url of UTF-8 text, and back (simulation specs in the URL).
export function toB64url(text) {
  let bin = '';
  for (const b of new TextEncoder().encode(text)) bin += String.fromCharCode(b);
  return btoa(bin).replace(/\+/g, '-').replace(/\//g, '_').replace(/=+$/, '');
}
export function fromB64url(s) {
  const bin = atob(s.replace(/-/g, '+').replace(/_/g, '/'));
  return new TextDecoder().decode(Uint8Array.from(bin, (c) => c.charCodeAt(0)));
}
