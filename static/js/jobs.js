// The job list: status, problem, J, age; open, overlay or delete a job.
import { api } from './api.js';
import { el, fmt, age } from './util.js';

export class JobList {
  constructor({ table, filter, refresh, more, onOpen, onCompare, onDelete, onList }) {
    this.tbody = table.querySelector('tbody');
    this.filter = filter;
    this.more = more;
    Object.assign(this, { onOpen, onCompare, onDelete, onList });
    this.jobs = [];
    filter.addEventListener('change', () => this.load());
    refresh.addEventListener('click', () => this.load());
    more.addEventListener('click', () => this.load(this.cursor));
  }

  async load(cursor) {
    let page;
    try {
      page = await api.jobs({ status: this.filter.value, limit: 25, cursor });
    } catch (e) {
      this.tbody.replaceChildren(
        el('tr', {}, el('td', { colspan: 5, class: 'muted' }, `Could not list jobs: ${e.message}`)),
      );
      return;
    }
    // GET /jobs: {jobs: [status body, ...], next_cursor: id | null}
    this.cursor = page.next_cursor;
    this.jobs = cursor ? [...this.jobs, ...page.jobs] : page.jobs;
    this.more.hidden = !this.cursor;
    this.render();
    this.onList && this.onList(this.jobs);
  }

  render() {
    // Keep keyboard focus: re-rendering under it would throw it to the page start.
    const focusId = this.tbody.contains(document.activeElement) ? document.activeElement.dataset.key : null;
    this.draw();
    if (focusId) this.tbody.querySelector(`[data-key="${CSS.escape(focusId)}"]`)?.focus();
  }

  draw() {
    if (!this.jobs.length) {
      this.tbody.replaceChildren(el('tr', {}, el('td', { colspan: 5, class: 'muted' }, 'No jobs yet.')));
      return;
    }
    this.tbody.replaceChildren(...this.jobs.map((j) => this.row(j)));
  }

  row(j) {
    const name = problemOf(j),
      J = jOf(j),
      done = j.status === 'succeeded';
    const btn = (text, fn, extra = {}) =>
      el(
        'button',
        { type: 'button', class: 'small-btn', onclick: fn, 'data-key': `${j.id}:${text}`, ...extra },
        text,
        el('span', { class: 'sr-only' }, ` job ${short(j.id)}`),
      );
    return el(
      'tr',
      { 'data-id': j.id },
      el('td', {}, el('span', { class: `badge ${j.status}` }, j.status)),
      el('td', { title: j.id }, name),
      el('td', { class: 'num' }, J == null ? '—' : fmt(J)),
      el('td', { class: 'num' }, age(j.created_at)),
      el(
        'td',
        { class: 'row-actions' },
        btn('Open', () => this.onOpen(j)),
        btn('Overlay', () => this.onCompare(j), { disabled: !done }),
        btn(j.status === 'running' || j.status === 'queued' ? 'Cancel' : 'Delete', () => this.onDelete(j)),
      ),
    );
  }
}

// What this browser remembers about the jobs it submitted: {label, spec} by id.
const KEY = 'otoc.jobs';
export const memo = {
  all() {
    try {
      return JSON.parse(localStorage.getItem(KEY) || '{}');
    } catch {
      return {};
    }
  },
  get(id) {
    return this.all()[id] || null;
  },
  set(id, v) {
    const m = this.all();
    m[id] = v;
    const ids = Object.keys(m);
    for (const old of ids.slice(0, Math.max(0, ids.length - 200))) delete m[old];
    try {
      localStorage.setItem(KEY, JSON.stringify(m));
    } catch {
      /* storage full or off */
    }
  },
};

// Ids are time-ordered (their first characters are a timestamp): the end tells them apart.
export const short = (id) =>
  String(id || '')
    .slice(-6)
    .toLowerCase();
// A finished job's J: its summary's (failed jobs have none).
export const jOf = (j) => (j.summary ? j.summary.J : null);
// A status body's name for people: the label this browser gave it, or its problem and id.
export function problemOf(j) {
  const m = memo.get(j.id),
    p = j.problem;
  return m?.label ? `${m.label}${m.label.startsWith(p) ? '' : ` · ${p}`}` : `${p} ${short(j.id)}`;
}
