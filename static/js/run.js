// The run card: which job, its status, live "k of K", J and Theta, Cancel, a
// restart of the solve.
// Rebuilt when the job or its status changes; otherwise only its numbers are
// updated in place, so the Cancel button (and keyboard focus on it) stays put.
import { FINISHED } from './api.js';
import { el, fmt } from './util.js';
import { short } from './jobs.js';

export function renderRun(box, cur, { presets = [], onCancel, onLoad }) {
  if (!cur) return;
  const res = cur.result;
  const key = [cur.id, cur.label, cur.status, !!res, cur.kind, !!cur.error, cur.progress?.restarts].join('|');
  if (box.dataset.key !== key) {
    const hadFocus = box.contains(document.activeElement) ? document.activeElement.id : null;
    box.replaceChildren(...skeleton(cur, presets, onCancel, onLoad));
    box.dataset.key = key;
    if (hadFocus) document.getElementById(hadFocus)?.focus();
  }
  if (cur.kind !== 'solve') return;
  // progress is the status body's {iterations: K, restarts, iterate}, the
  // iterate kept up to date by the event stream.
  const { iterations: K, iterate } = cur.progress;
  const k = res ? res.iterations_done : iterate?.k;
  const J = res ? res.J : iterate?.J,
    th = res ? res.theta : iterate?.theta;
  set('run-iteration', k == null ? '—' : `${k} of ${K}`);
  set('run-J', fmt(J), J);
  set('run-theta', fmt(th), th);
  const bar = document.getElementById('run-progress');
  if (bar) {
    bar.max = K || 1;
    bar.value = k ?? 0;
  }
}

function set(id, text, value) {
  const e = document.getElementById(id);
  if (!e) return;
  if (e.textContent !== text) e.textContent = text;
  if (value !== undefined) e.dataset.value = value == null ? '' : String(value);
}

function skeleton(cur, presets, onCancel, onLoad) {
  const res = cur.result,
    running = !FINISHED.has(cur.status);
  const kv = (k, v, attrs = {}) => el('div', { class: 'kv' }, el('dt', {}, k), el('dd', attrs, v));
  const head = el(
    'div',
    { class: 'run-title' },
    el('strong', {}, cur.label),
    ' ',
    el('span', { class: 'muted' }, cur.problem || cur.spec?.model || ''),
    ' ',
    el('span', { class: `badge ${cur.status}`, id: 'run-status', 'data-status': cur.status }, cur.status),
    cur.id ? el('span', { class: 'muted small' }, ` job ${short(cur.id)}`) : '',
  );
  const items = [];
  if (cur.kind === 'solve') {
    items.push(kv('Iteration', '—', { id: 'run-iteration' }));
    items.push(kv('J', '—', { id: 'run-J', class: 'big' }));
    items.push(kv('Θ', '—', { id: 'run-theta' }));
    if (res) {
      items.push(kv('Stopped by', res.status, { id: 'run-reason' }));
      items.push(kv('Coordinates', res.coordinates, { id: 'run-coordinates' }));
      items.push(kv('Solve time', `${fmt(res.stats.solve_ms / 1000, 3)} s`));
      const pre = presets.find((q) => q.name === cur.label);
      if (pre?.published_J != null) items.push(kv('Paper', `J = ${pre.published_J}`));
    }
  } else if (res) {
    items.push(kv('Regime', `${res.regime.label}: ${res.regime.outcome}`, { id: 'run-regime' }));
  }
  const out = [head, el('dl', { class: 'kvs' }, ...items)];
  if (cur.progress?.restarts) out.push(el('p', { id: 'run-restart', class: 'restart-note small' }, restartText(cur)));
  if (cur.kind === 'solve' && running)
    out.push(el('progress', { id: 'run-progress', max: 1, value: 0, 'aria-label': 'solver progress' }));
  if (running && cur.id)
    out.push(el('button', { type: 'button', id: 'cancel', onclick: () => onCancel(cur.id) }, 'Cancel'));
  if (cur.status === 'cancelled' && !res && cur.id)
    out.push(el('button', { type: 'button', id: 'load-partial', onclick: onLoad }, 'Load partial result'));
  // A breakdown after u_0 is among the result's warnings (its status says breakdown).
  const warn = [...(res?.warnings ?? []), ...(cur.error ? [errText(cur.error)] : [])];
  if (warn.length) out.push(el('ul', { class: 'warnings' }, ...warn.map((w) => el('li', {}, w))));
  return out;
}

// A restart from the event stream says where and why; one seen only as
// progress.restarts (polling) says how often.
function restartText(cur) {
  const r = cur.restart,
    n = cur.progress.restarts;
  const what = r
    ? `The solve restarted in ${r.coordinates} coordinates: ${r.reason}.`
    : `The solve restarted${n > 1 ? ` ${n} times` : ''}.`;
  return `${what} The iterates before were abandoned.`;
}

// A failed job's error: {type, detail}.
export const errText = (e) => `${e.type}: ${e.detail}`;
