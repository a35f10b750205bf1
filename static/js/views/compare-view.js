// The comparison of any number of runs: a table of them, the difference of
// their specs, and their plots, overlaid (one panel per variable, one colour
// per run) or side by side (one states panel per run, zooming together).
// Solves and simulations mix (Figure 3 side by side); the page says when runs
// solve different problems and which runs lack a variable.
import { Card, ZoomGroup } from '../card.js';
import { statesSpec, controlSpec, historySpec, phaseSpec } from '../charts.js';
import { el, fmt, fmtValue } from '../util.js';
import { specDiff, stopWords, short } from '../runs.js';
import { theme, runColor, onThemeChange } from '../theme.js';

export class CompareView {
  static urlKeys = ['layout'];

  constructor(root) {
    this.root = root;
    this.handlers = {};
    this.layout = 'overlay';
    this.cards = [];
    this.list = root.querySelector('#compare-runs');
    this.notes = root.querySelector('#compare-notes');
    this.diff = root.querySelector('#spec-diff');
    this.plots = root.querySelector('#compare-plots');
    this.layoutSelect = root.querySelector('#compare-layout');
    this.layoutSelect.addEventListener('change', () => {
      this.layout = this.layoutSelect.value;
      this.handlers.layout?.(this.layout);
      this.draw();
    });
    root.querySelector('#compare-clear').addEventListener('click', () => this.handlers.clear?.());
    onThemeChange(() => this.draw());
  }

  on(name, fn) {
    this.handlers[name] = fn;
  }

  set hidden(v) {
    this.root.hidden = v;
  }

  urlState() {
    return { layout: this.layout === 'overlay' ? null : this.layout };
  }
  applyUrl({ layout }) {
    this.layout = layout === 'side' ? 'side' : 'overlay';
    this.layoutSelect.value = this.layout;
  }

  // runs: [{id, label, kind, status, problem, spec, result, history}] in the
  // comparison's order; result is null while loading or when there is none.
  render(runs) {
    // Two runs of one preset must not share a legend entry: the job id tells them apart.
    const seen = new Map();
    for (const r of runs) seen.set(r.label, (seen.get(r.label) || 0) + 1);
    this.runs = runs.map((r, i) => ({
      ...r,
      spec: r.fullSpec ?? r.spec,
      label: seen.get(r.label) > 1 && r.kind === 'solve' ? `${r.label} · ${short(r.id)}` : r.label,
      color: i,
    }));
    this.root.querySelector('#compare-heading').textContent = runs.length
      ? `Comparing ${runs.length} run${runs.length > 1 ? 's' : ''}`
      : 'Compare';
    this.renderList();
    this.renderNotes();
    this.renderDiff();
    this.draw();
  }

  renderList() {
    const t = theme();
    const head = ['', 'Run', 'Problem', 'Status', 'J', 'Θ', 'Stopped by', 'Solve s', ''];
    this.list.replaceChildren(
      el('caption', { class: 'sr-only' }, 'The compared runs and their colours in the plots'),
      el(
        'thead',
        {},
        el(
          'tr',
          {},
          ...head.map((h, i) =>
            el('th', { scope: 'col' }, h || el('span', { class: 'sr-only' }, i ? 'Remove' : 'Colour')),
          ),
        ),
      ),
      el(
        'tbody',
        {},
        ...this.runs.map((r) => {
          const res = r.result;
          return el(
            'tr',
            { 'data-id': r.id },
            el(
              'td',
              {},
              el('span', { class: 'swatch', style: `background:${runColor(t, r.color)}`, 'aria-hidden': 'true' }),
            ),
            el(
              'td',
              {},
              el('button', { type: 'button', class: 'link', onclick: () => this.handlers.open?.(r.id) }, r.label),
              el(
                'span',
                { class: 'muted small' },
                r.kind !== 'solve' ? ' simulation' : r.label.endsWith(short(r.id)) ? '' : ` ${short(r.id)}`,
              ),
            ),
            el('td', {}, r.problem || r.spec?.model || ''),
            el('td', {}, el('span', { class: `badge ${r.status}` }, r.kind === 'simulate' ? 'simulated' : r.status)),
            el('td', { class: 'num', 'data-field': 'J' }, res?.J == null ? '—' : String(res.J)),
            el('td', { class: 'num' }, res?.theta == null ? '—' : fmt(res.theta, 3)),
            el('td', {}, res?.history ? stopWords(res.status) : ''),
            el('td', { class: 'num' }, res?.stats ? fmt(res.stats.solve_ms / 1000, 3) : ''),
            el(
              'td',
              {},
              el(
                'button',
                { type: 'button', class: 'small-btn', onclick: () => this.handlers.remove?.(r.id) },
                'Remove',
                el('span', { class: 'sr-only' }, ` ${r.label}`),
              ),
            ),
          );
        }),
      ),
    );
  }

  renderNotes() {
    const notes = [];
    const kinds = [...new Set(this.runs.map((r) => r.problem || `${r.spec?.model} simulation`).filter(Boolean))];
    if (kinds.length > 1) {
      const noO = this.runs.filter((r) => r.result?.trajectory && !r.result.trajectory.o).map((r) => r.label);
      notes.push(
        `These runs are of different problems (${kinds.join(', ')}).` +
          (noO.length
            ? ` o (opinion) is drawn only for the runs that have it; ${noO.join(', ')} ${noO.length > 1 ? 'have' : 'has'} none.`
            : '') +
          (this.runs.some((r) => r.kind === 'simulate') && this.runs.some((r) => r.kind === 'solve')
            ? ' Simulations have no control u and no iterations.'
            : ''),
      );
    }
    const missing = this.runs.filter((r) => !r.result?.trajectory);
    if (missing.length)
      notes.push(
        `No result to draw for ${missing.map((r) => `${r.label} (${r.loading ? 'loading' : r.status})`).join(', ')}.`,
      );
    if (this.runs.length < 2)
      notes.push('Tick runs in the table below (or "Add to comparison" on a run) to compare them.');
    this.notes.replaceChildren(...notes.map((n) => el('p', { class: 'note' }, n)));
  }

  renderDiff() {
    const withSpec = this.runs.filter((r) => r.spec);
    if (withSpec.length < 2) {
      this.diff.replaceChildren();
      return;
    }
    const rows = specDiff(withSpec.map((r) => r.spec));
    const t = theme();
    this.diff.replaceChildren(
      el(
        'h3',
        { id: 'diff-heading' },
        rows.length
          ? `The specs differ in ${rows.length} field${rows.length > 1 ? 's' : ''}`
          : 'The specs are identical',
      ),
      rows.length
        ? el(
            'div',
            { class: 'table-wrap', tabindex: '0', role: 'region', 'aria-label': 'The differences of the specs' },
            el(
              'table',
              { class: 'diff', 'aria-labelledby': 'diff-heading' },
              el(
                'thead',
                {},
                el(
                  'tr',
                  {},
                  el('th', { scope: 'col' }, 'Field'),
                  ...withSpec.map((r) =>
                    el(
                      'th',
                      { scope: 'col' },
                      el('span', {
                        class: 'swatch',
                        style: `background:${runColor(t, r.color)}`,
                        'aria-hidden': 'true',
                      }),
                      ` ${r.label}`,
                    ),
                  ),
                ),
              ),
              el(
                'tbody',
                {},
                ...rows.map((d) =>
                  el(
                    'tr',
                    { 'data-ptr': d.ptr },
                    el('th', { scope: 'row' }, d.ptr),
                    ...d.values.map((v) => el('td', {}, fmtValue(v))),
                  ),
                ),
              ),
            ),
          )
        : '',
    );
  }

  card(opts) {
    const c = new Card(this.plots, opts);
    this.cards.push(c);
    return c;
  }

  draw() {
    for (const c of this.cards) c.root.remove();
    this.cards = [];
    const runs = (this.runs || []).filter((r) => r.result?.trajectory);
    if (!runs.length) return;
    const time = new ZoomGroup('compare-time'),
      iter = new ZoomGroup('compare-iterations');
    const file = `compare-${runs.length}-runs`;
    if (this.layout === 'side') {
      for (const r of runs) {
        const spec = statesSpec([{ ...r, color: r.color }], { file: `${file}-${r.label}` });
        this.card({ id: `cmp-states-${r.color}`, title: `States: ${r.label}`, group: time, aspect: 0.55 }).plot(spec);
      }
    } else {
      for (const v of ['x', 'n', 'o']) {
        if (!runs.some((r) => r.result.trajectory[v])) continue;
        this.card({
          id: `cmp-${v}`,
          title: { x: 'x(t) cooperators', n: 'n(t) environment', o: 'o(t) opinion' }[v],
          group: time,
        }).plot(statesSpec(runs, { variable: v, file }));
      }
    }
    const solves = runs.filter((r) => r.kind === 'solve');
    if (solves.some((r) => r.result.trajectory.u))
      this.card({ id: 'cmp-u', title: 'Control u(t)', group: time, wide: true, aspect: 0.3, maxHeight: 240 }).plot(
        controlSpec(solves, { file }),
      );
    if (solves.length) {
      const hs = solves.filter((r) => r.history?.length);
      this.card({ id: 'cmp-J', title: 'J(u_k) per iteration', group: iter }).plot(historySpec(hs, 'J', { file }));
      this.card({ id: 'cmp-theta', title: '|Θ(u_k)| per iteration', group: iter }).plot(
        historySpec(hs, 'theta', { file }),
      );
    }
    this.card({ id: 'cmp-phase', title: 'Phase portrait (x, n)', aspect: 0.8, maxHeight: 380 }).plot(
      phaseSpec(runs, { file }),
    );
  }
}
