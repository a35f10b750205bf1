// The run table: every job on the server (newest first, a page at a time) and
// the simulations kept in this page, with parameter columns. The server
// searches, filters (status, method, verdict) and sorts (the numeric columns)
// every stored job; the other columns sort the loaded rows. A checkbox per
// row puts the run in the comparison.
import { el, fmt, fmtValue, age } from '../util.js';
import { columns, PARAMS, STOP_SHORT, short } from '../runs.js';

const COLS = [
  ['status', 'Status'],
  ['label', 'Run'],
  ['problem', 'Problem'],
  ['method', 'Method'],
  ...PARAMS.filter(([k]) => !['T_f', 'K'].includes(k)).map(([k, h]) => [k, h]),
  ['regime', 'Regime'],
  ['J', 'J'],
  ['paper', 'Paper J'],
  ['theta_end', 'Θ'],
  ['verdict', 'Verdict'],
  ['stop', 'Stopped by'],
  ['time', 'Solve s'],
  ['created', 'Age'],
];
// The ranges the server filters by (api.js has their pointers), as
// "key:min:max" joined by ";" in the table's state and the URL.
const RANGES = [
  ['theta', 'θ'],
  ['C2', 'C2'],
  ['u_max', 'u_max'],
  ['J', 'J'],
];
const NUMERIC = new Set(['theta', 'C2', 'u_max', 'J', 'paper', 'theta_end', 'time']);

export class RunsTable {
  constructor(root) {
    this.root = root;
    this.sort = '-created';
    this.query = '';
    this.handlers = {};
    this.status = root.querySelector('#job-filter');
    this.method = root.querySelector('#job-method');
    this.verdict = root.querySelector('#job-verdict');
    this.search = root.querySelector('#job-search');
    this.table = root.querySelector('#job-table');
    this.tbody = this.table.querySelector('tbody');
    this.more = root.querySelector('#more-jobs');
    this.count = root.querySelector('#job-count');
    this.table
      .querySelector('thead')
      .replaceChildren(
        el(
          'tr',
          {},
          el('th', { scope: 'col' }, el('span', { class: 'sr-only' }, 'Compare')),
          ...COLS.map(([key, head]) =>
            el(
              'th',
              { scope: 'col', 'data-key': key },
              el('button', { type: 'button', class: 'sort', onclick: () => this.sortBy(key) }, head),
            ),
          ),
          el('th', { scope: 'col' }, 'Actions'),
        ),
      );
    this.ranges = {};
    root.querySelector('#job-range-fields').append(
      ...RANGES.map(([key, name]) => {
        const input = (end) =>
          (this.ranges[`${key}-${end}`] = el('input', {
            id: `range-${key}-${end}`,
            type: 'number',
            step: 'any',
            inputmode: 'decimal',
            'aria-label': `${name} ${end === 'min' ? 'at least' : 'at most'}`,
            placeholder: end === 'min' ? 'from' : 'to',
          }));
        return el(
          'div',
          { class: 'range' },
          el('span', { class: 'range-name' }, name),
          input('min'),
          '–',
          input('max'),
        );
      }),
    );
    // A range asks the server once typing pauses, as the search does.
    for (const input of Object.values(this.ranges))
      input.addEventListener('input', () => {
        clearTimeout(this.typing);
        this.typing = setTimeout(() => this.handlers.query?.(this.state()), 400);
      });
    for (const select of [this.status, this.method, this.verdict])
      select.addEventListener('change', () => this.handlers.query?.(this.state()));
    // The server searches: one request once typing pauses.
    this.search.addEventListener('input', () => {
      clearTimeout(this.typing);
      this.typing = setTimeout(() => {
        this.query = this.search.value;
        this.handlers.query?.(this.state());
      }, 250);
    });
    root.querySelector('#refresh-jobs').addEventListener('click', () => this.handlers.refresh?.());
    this.more.addEventListener('click', () => this.handlers.more?.());
  }

  // on('query' | 'refresh' | 'more' | 'open' | 'toggle' | 'delete', fn)
  on(name, fn) {
    this.handlers[name] = fn;
  }

  state() {
    return {
      status: this.status.value,
      q: this.query,
      method: this.method.value,
      verdict: this.verdict.value,
      ranges: RANGES.map(([key]) => [key, this.ranges[`${key}-min`].value, this.ranges[`${key}-max`].value])
        .filter(([, lo, hi]) => lo !== '' || hi !== '')
        .map((r) => r.join(':'))
        .join(';'),
      sort: this.sort,
    };
  }
  setState({ status = '', q = '', method = '', verdict = '', ranges = '', sort = '-created' }) {
    const given = Object.fromEntries(ranges.split(';').map((r) => [r.split(':')[0], r.split(':').slice(1)]));
    for (const [key] of RANGES) {
      this.ranges[`${key}-min`].value = given[key]?.[0] ?? '';
      this.ranges[`${key}-max`].value = given[key]?.[1] ?? '';
    }
    if (ranges) this.root.querySelector('#job-ranges').open = true;
    this.status.value = status;
    this.method.value = method;
    this.verdict.value = verdict;
    this.search.value = this.query = q;
    this.sort = sort;
  }

  sortBy(key) {
    this.sort = this.sort === key ? `-${key}` : this.sort === `-${key}` ? key : NUMERIC.has(key) ? `-${key}` : key;
    this.handlers.query?.(this.state());
  }

  // runs: run objects; compared: ids; current: id; more: another page on the server.
  render(runs, { compared, current, more, paperJ }) {
    const focusKey = this.tbody.contains(document.activeElement) ? document.activeElement.dataset.key : null;
    // The jobs listed are the server's answer to the search; the page's simulations it searches here.
    const q = this.query.trim().toLowerCase();
    const rows = runs
      .map((r) => ({ r, c: { ...columns(r), paper: paperJ(r) } }))
      .filter(
        ({ r, c }) =>
          !q || r.kind !== 'simulate' || [r.id, ...Object.values(c)].some((v) => fmtValue(v).toLowerCase().includes(q)),
      );
    const key = this.sort.replace(/^-/, ''),
      dir = this.sort.startsWith('-') ? -1 : 1;
    const cmp = (a, b) => {
      const x = a.c[key],
        y = b.c[key];
      if (x == null || y == null) return x == null ? (y == null ? 0 : 1) : -1; // blanks last
      return (typeof x === 'number' && typeof y === 'number' ? x - y : fmtValue(x).localeCompare(fmtValue(y))) * dir;
    };
    rows.sort(cmp);
    for (const th of this.table.querySelectorAll('th[data-key]'))
      if (th.dataset.key === key) th.setAttribute('aria-sort', dir > 0 ? 'ascending' : 'descending');
      else th.removeAttribute('aria-sort');
    this.count.textContent = `${rows.length} of ${runs.length} runs${more ? ' (more on the server)' : ''}`;
    this.more.hidden = !more;
    this.tbody.replaceChildren(
      ...(rows.length
        ? rows.map(({ r, c }) => this.row(r, c, compared.includes(r.id), r.id === current))
        : [
            el(
              'tr',
              {},
              el('td', { colspan: COLS.length + 2, class: 'muted' }, runs.length ? 'No run matches.' : 'No runs yet.'),
            ),
          ]),
    );
    if (focusKey) this.tbody.querySelector(`[data-key="${CSS.escape(focusKey)}"]`)?.focus();
  }

  row(r, c, compared, current) {
    const name = `${c.label} ${short(r.id)}`;
    const btn = (text, fn) =>
      el(
        'button',
        { type: 'button', class: 'small-btn', onclick: fn, 'data-key': `${r.id}:${text}` },
        text,
        el('span', { class: 'sr-only' }, ` ${name}`),
      );
    const cell = (k, v, attrs = {}) =>
      el(
        'td',
        { 'data-label': COLS.find(([key]) => key === k)[1], class: `c-${k}${NUMERIC.has(k) ? ' num' : ''}`, ...attrs },
        v,
      );
    const running = r.status === 'running' || r.status === 'queued';
    return el(
      'tr',
      { 'data-id': r.id, class: current ? 'current' : null, 'aria-current': current ? 'true' : null },
      el(
        'td',
        { class: 'c-pick' },
        el('input', {
          type: 'checkbox',
          checked: compared,
          'data-key': `${r.id}:compare`,
          'aria-label': `Compare ${name}`,
          onchange: (e) => this.handlers.toggle?.(r.id, e.target.checked),
        }),
      ),
      cell('status', el('span', { class: `badge ${r.status}` }, r.kind === 'simulate' ? 'simulated' : r.status)),
      cell(
        'label',
        r.name
          ? [el('span', { class: 'run-name' }, r.name), ' ', el('span', { class: 'muted small' }, c.label)]
          : c.label,
        { title: [r.id, r.notes, r.tags?.length ? `tags: ${r.tags.join(', ')}` : null].filter(Boolean).join('\n') },
      ),
      cell('problem', c.problem + (r.kind === 'simulate' ? ' (sim.)' : '')),
      cell('method', c.method ?? ''),
      ...PARAMS.filter(([k]) => !['T_f', 'K'].includes(k)).map(([k]) =>
        cell(k, c[k] === undefined ? '' : fmtValue(c[k])),
      ),
      cell('regime', c.regime ?? ''),
      cell('J', c.J == null ? '—' : fmt(c.J), c.J == null ? {} : { title: `J = ${c.J}` }),
      cell('paper', c.paper == null ? '' : fmt(c.paper)),
      cell('theta_end', c.theta_end == null ? '—' : fmt(c.theta_end, 3)),
      cell('verdict', c.verdict ? el('span', { class: `verdict ${c.verdict.replace(' ', '-')}` }, c.verdict) : ''),
      cell('stop', c.stop ? STOP_SHORT[c.stop] || c.stop : ''),
      cell('time', c.time == null ? '' : fmt(c.time / 1000, 3)),
      cell('created', r.kind === 'simulate' ? 'this page' : age(c.created)),
      el(
        'td',
        { class: 'row-actions' },
        btn('Open', () => this.handlers.open?.(r.id)),
        btn(running ? 'Cancel' : 'Delete', () => this.handlers.delete?.(r.id)),
      ),
    );
  }
}
