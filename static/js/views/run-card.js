// The run card: which run, its status, live "k of K", J and Θ, the stop reason
// in words, a warning when the solve has not converged, Cancel, and the run's
// details (otoc version, method, coordinates, passes, solve time, warnings).
// Rebuilt when the run or its status changes; otherwise only its numbers are
// updated in place, so a focused button stays put.
import { FINISHED } from '../api.js';
import { el, fmt } from '../util.js';
import { short, stopWords, verdictWords } from '../runs.js';

const NOT_REPORTED = 'not reported by the server';

export function renderCard(box, run, { onCancel, onPartial, onAnnotate, version }) {
  if (!run) return;
  const res = run.result;
  const key = [
    run.id,
    run.label,
    run.status,
    !!res?.history,
    run.kind,
    !!run.error,
    run.progress?.restarts,
    !!run.spec,
    JSON.stringify([run.name, run.notes, run.tags]),
  ].join('|');
  if (box.dataset.key !== key) {
    const hadFocus = box.contains(document.activeElement) ? document.activeElement.id : null;
    box.replaceChildren(...skeleton(run, onCancel, onPartial, onAnnotate, version));
    box.dataset.key = key;
    if (hadFocus) document.getElementById(hadFocus)?.focus();
  }
  if (run.kind !== 'solve') return;
  // progress is the status body's {iterations: K, restarts, iterate}.
  const { iterations: K, iterate } = run.progress;
  const k = res?.iterations_done ?? iterate?.k;
  const J = res?.J ?? iterate?.J,
    th = res?.theta ?? iterate?.theta;
  set('run-iteration', k == null ? '—' : `${k} of ${K}`);
  // J is the run's subject: every digit the API sends (the shortest text that reads back the same double).
  set('run-J', J == null ? '—' : String(J), J);
  set('run-theta', fmt(th), th);
  set('run-gradient', fmt(res?.gradient_norm), res?.gradient_norm);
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

const kv = (k, v, attrs = {}) => el('div', { class: 'kv' }, el('dt', {}, k), el('dd', attrs, v));

// The floor as the result reports it: held or not, the lowest n, its price.
function floorItem(c) {
  const text =
    c.n_min === 'max'
      ? `the highest holdable: n ≥ ${fmt(c.n_held, 5)}`
      : c.feasible
        ? `n ≥ ${fmt(c.n_min, 5)} held (lowest n ${fmt(c.n_held, 5)})${c.price == null ? '' : `, price dJ*/dn_min = ${fmt(c.price, 5)}`}`
        : `n ≥ ${fmt(c.n_min, 5)} not holdable: this control holds n ≥ ${fmt(c.n_held, 5)}`;
  return kv('Floor', text, {
    id: 'run-floor',
    'data-feasible': String(c.feasible),
    title: `KKT residual ${fmt(c.kkt_residual, 3)}, largest violation ${fmt(c.max_violation, 3)}`,
  });
}

function skeleton(run, onCancel, onPartial, onAnnotate, version) {
  const res = run.result,
    running = !FINISHED.has(run.status);
  // The problem beside the label, unless the label is the problem's name.
  const problem = run.problem || run.spec?.model || '';
  const head = el(
    'div',
    { class: 'run-title' },
    run.name ? el('strong', { id: 'run-name', class: 'run-name' }, run.name) : '',
    run.name ? ' ' : '',
    el(run.name ? 'span' : 'strong', { id: 'run-label' }, run.label || '…'),
    ' ',
    el('span', { class: 'muted' }, String(run.label ?? '').startsWith(problem) ? '' : problem),
    ' ',
    el(
      'span',
      { class: `badge ${run.status}`, id: 'run-status', 'data-status': run.status },
      run.kind === 'simulate' ? 'simulated' : run.status,
    ),
    run.kind === 'solve' ? el('span', { class: 'muted small' }, ` job ${short(run.id)}`) : '',
  );
  const items = [];
  if (run.kind === 'solve') {
    items.push(
      kv('Iteration', '—', { id: 'run-iteration' }),
      kv('J', '—', { id: 'run-J', class: 'big' }),
      kv('Θ', '—', { id: 'run-theta' }),
      kv('Gradient norm', '—', { id: 'run-gradient' }),
    );
    if (run.preset?.published_J != null && !run.edits?.length)
      items.push(kv('Paper', `J = ${run.preset.published_J}`, { id: 'run-paper' }));
    if (res?.history)
      items.push(kv('Stopped by', stopWords(res.status), { id: 'run-reason', 'data-status': res.status }));
    if (res?.convergence)
      items.push(
        kv('Convergence', verdictWords(res.convergence), {
          id: 'run-verdict',
          'data-verdict': res.convergence,
          title: res.convergence_reason ?? '',
        }),
      );
    if (res?.constraints) items.push(floorItem(res.constraints));
  } else if (res?.regime) {
    items.push(kv('Regime', `${res.regime.label}: ${res.regime.outcome}`, { id: 'run-regime' }));
  }
  const out = [head, el('dl', { class: 'kvs' }, ...items)];
  if (run.notes || run.tags?.length)
    out.push(
      el(
        'p',
        { class: 'run-notes small', id: 'run-notes' },
        run.tags?.length ? el('span', { class: 'muted' }, `tags: ${run.tags.join(', ')}`) : '',
        run.tags?.length && run.notes ? ' · ' : '',
        run.notes ?? '',
      ),
    );
  if (res?.starts) {
    // Loaded when a multi-start result first needs it: off the page's first load.
    const box = el('div');
    import('./starts-table.js').then((m) => box.append(m.startsTable(res.starts)));
    out.push(box);
  }
  if (res?.sensitivities) {
    // Loaded when a result with sensitivities first needs it, as the starts' table.
    const box = el('div');
    import('./sensitivities-chart.js').then((m) =>
      box.append(m.sensitivitiesChart(res.sensitivities, res.sensitivities_of)),
    );
    out.push(box);
  }
  if (run.progress?.restarts) out.push(el('p', { id: 'run-restart', class: 'restart-note small' }, restartText(run)));
  if (run.kind === 'solve' && running)
    out.push(el('progress', { id: 'run-progress', max: 1, value: 0, 'aria-label': 'solver progress' }));
  if (running) out.push(el('button', { type: 'button', id: 'cancel', onclick: () => onCancel(run.id) }, 'Cancel'));
  if (run.status === 'cancelled' && !res?.history)
    out.push(
      el('button', { type: 'button', id: 'load-partial', onclick: () => onPartial(run.id) }, 'Load partial result'),
    );
  // The core's verdict, as the server sent it: the page judges nothing itself.
  // A result stored before the verdict existed is judged by the server on read.
  if (run.kind === 'solve' && res?.convergence === 'not_converged')
    out.push(
      el(
        'p',
        { class: 'warn', id: 'run-convergence', role: 'note', 'data-verdict': res.convergence },
        res.convergence_reason,
      ),
    );
  const warn = [...(res?.warnings ?? []), ...(run.error ? [errText(run.error)] : [])];
  if (warn.length) out.push(el('ul', { class: 'warnings', id: 'run-warnings' }, ...warn.map((w) => el('li', {}, w))));
  if (run.kind === 'solve') out.push(annotation(run, onAnnotate));
  if (res?.stats || res?.history) out.push(details(run, version));
  return out;
}

// The job's name, notes and tags, kept by the server (PATCH /jobs/{id}) and found by its search.
function annotation(run, onAnnotate) {
  const name = el('input', { id: 'run-name-input', type: 'text', maxlength: 200, value: run.name ?? '' });
  const tags = el('input', { id: 'run-tags-input', type: 'text', value: (run.tags ?? []).join(', ') });
  const notes = el('textarea', { id: 'run-notes-input', rows: 3, maxlength: 10000 });
  notes.value = run.notes ?? '';
  const save = (e) => {
    e.preventDefault();
    onAnnotate?.(run.id, {
      name: name.value.trim() || null,
      notes: notes.value.trim() || null,
      tags: tags.value
        .split(',')
        .map((t) => t.trim())
        .filter(Boolean),
    });
  };
  const field = (label, input, hint) =>
    el(
      'div',
      { class: 'field' },
      el('label', { for: input.id }, label),
      input,
      hint ? el('span', { class: 'hint small' }, hint) : '',
    );
  const shown = [run.name, run.notes, ...(run.tags ?? [])].filter(Boolean).length;
  return el(
    'details',
    { class: 'run-annotation', id: 'run-annotation' },
    el('summary', {}, shown ? 'Edit the name, notes and tags' : 'Name, notes and tags'),
    el(
      'form',
      { onsubmit: save },
      field('Name', name),
      field('Tags', tags, 'comma-separated'),
      field('Notes', notes),
      el('button', { type: 'submit', id: 'run-annotate' }, 'Save'),
      el('span', { id: 'run-annotation-status', class: 'small', role: 'status' }),
    ),
  );
}

// Everything the API says about how the run was computed.
function details(run, version) {
  const res = run.result,
    st = res.stats || {},
    spec = run.spec || {};
  const rows = [
    ['otoc version', res.otoc_version ?? version ?? NOT_REPORTED],
    ['Method', res.method ?? spec.solver?.method ?? NOT_REPORTED],
    ['Coordinates', res.coordinates ?? spec.solver?.coordinates ?? '—'],
  ];
  if (run.kind === 'solve')
    rows.push(
      ['Passes', st.forward_passes == null ? '—' : `${st.forward_passes} forward, ${st.backward_passes} backward`],
      ['Solve time', st.solve_ms == null ? '—' : `${fmt(st.solve_ms / 1000, 3)} s`],
      ['Iterations', `${res.iterations_done ?? '—'} of ${run.progress?.iterations ?? spec.solver?.iterations ?? '—'}`],
      ['Attempts', run.attempts ?? '—'],
      ['Submitted', run.created_at ? new Date(run.created_at).toLocaleString() : '—'],
    );
  rows.push(['Warnings', res.warnings?.length ? res.warnings.join('; ') : 'none']);
  return el(
    'details',
    { class: 'run-details', id: 'run-details' },
    el('summary', {}, 'Run details'),
    el('dl', { class: 'kvs details' }, ...rows.map(([k, v]) => kv(k, String(v), { 'data-field': k }))),
  );
}

// A restart from the event stream says where and why; one seen only as
// progress.restarts (polling) says how often.
function restartText(run) {
  const r = run.restart,
    n = run.progress.restarts;
  const what = r
    ? `The solve restarted in ${r.coordinates} coordinates: ${r.reason}.`
    : `The solve restarted${n > 1 ? ` ${n} times` : ''}.`;
  return `${what} The iterates before were abandoned.`;
}

// A failed job's error: {type, detail}.
export const errText = (e) => `${e.type}: ${e.detail}`;
