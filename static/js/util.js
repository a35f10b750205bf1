// Small helpers shared by the modules.

// el('div', {class: 'x', onclick: fn}, child, 'text', ...)
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v == null || v === false) continue;
    if (k.startsWith('on') && typeof v === 'function') e.addEventListener(k.slice(2), v);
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

// Numbers for people: 6 significant digits, exponent form when tiny or huge.
export function fmt(x, digits = 6) {
  if (x == null || Number.isNaN(x)) return '—';
  if (x === 0) return '0';
  const a = Math.abs(x);
  if (a < 1e-3 || a >= 1e6) return x.toExponential(Math.max(1, digits - 3));
  return String(Number(x.toPrecision(digits)));
}

export function age(iso) {
  const t = Date.parse(iso);
  if (!Number.isFinite(t)) return '';
  const s = Math.max(0, (Date.now() - t) / 1000);
  if (s < 60) return `${Math.round(s)} s`;
  if (s < 3600) return `${Math.round(s / 60)} min`;
  if (s < 86400) return `${Math.round(s / 3600)} h`;
  return `${Math.round(s / 86400)} d`;
}

export function download(name, text, type) {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = el('a', { href: url, download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}
