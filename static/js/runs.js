// Runs as the dashboard names and describes them: a label from the preset a
// spec matches, the parameter columns, the difference between specs, stop
// reasons in words. Nothing here computes physics: it reads specs, status
// bodies and results as the API returns them.
import { leaves, merge, fmtValue } from './util.js';

// Job ids are time-ordered (their first characters are a timestamp): the end tells them apart.
export const short = (id) =>
  String(id || '')
    .slice(-6)
    .toLowerCase();

// The solver's stop reasons (result.status, summary.solver_status) in words.
export const STOP_WORDS = {
  iterations: 'the iteration limit K',
  tolerance: '|Θ| reaching the tolerance',
  line_search_stalled: 'a stalled line search (no trial step improved J)',
  breakdown: 'a numerical breakdown',
  cancelled: 'a cancel request',
};
export const stopWords = (s) => STOP_WORDS[s] || s || '—';
// The same, short, for the run table.
export const STOP_SHORT = {
  iterations: 'K reached',
  tolerance: 'tolerance',
  line_search_stalled: 'stalled',
  breakdown: 'breakdown',
  cancelled: 'cancelled',
};

// The parameter columns of the run table: [key, header, JSON pointer].
export const PARAMS = [
  ['theta', 'θ', '/game/theta'],
  ['C2', 'C2', '/objective/C2'],
  ['u_max', 'u_max', '/control/u_max'],
  ['A0', 'A0', '/game/A0'],
  ['T_f', 'T_f', '/horizon'],
  ['K', 'K', '/solver/iterations'],
];

// A spec completed with the server's defaults (GET /defaults), as the server
// completes it: a job's GET /spec is already complete.
export function complete(spec, defaults) {
  if (!defaults || !spec) return spec;
  const base = spec.model ? defaults.simulations[spec.model] : defaults.problems[spec.problem];
  return base ? merge(base, spec) : spec;
}

// The name of a spec: the preset it equals, else the closest preset of the
// same problem with what differs ("fig4a: C2 = 0.5"), else its problem.
// presets: GET /presets entries with their spec loaded.
export function nameOf(spec, presets, defaults) {
  if (!spec) return { label: null, preset: null, edits: [] };
  const mine = leaves(complete(spec, defaults));
  let best = null;
  for (const p of presets) {
    if (!p.spec || (p.spec.problem ?? p.spec.model) !== (spec.problem ?? spec.model)) continue;
    const theirs = leaves(complete(p.spec, defaults));
    const edits = [];
    for (const ptr of new Set([...mine.keys(), ...theirs.keys()]))
      if (JSON.stringify(mine.get(ptr)) !== JSON.stringify(theirs.get(ptr))) edits.push({ ptr, value: mine.get(ptr) });
    if (!best || edits.length < best.edits.length) best = { preset: p, edits };
  }
  const kind = spec.problem ?? spec.model;
  if (!best || best.edits.length > 3) return { label: kind, preset: null, edits: [] };
  const { preset, edits } = best;
  if (!edits.length) return { label: preset.name, preset, edits };
  const what = edits.map((e) => `${e.ptr.split('/').pop()} = ${fmtValue(e.value)}`).join(', ');
  return { label: `${preset.name}: ${what}`, preset, edits };
}

// Do two specs say the same, once completed with the server's defaults?
export const sameSpec = (a, b, defaults) => specDiff([complete(a, defaults), complete(b, defaults)]).length === 0;

// The pointers where specs differ, with each spec's value: [{ptr, values}].
export function specDiff(specs) {
  const maps = specs.map((s) => leaves(s || {}));
  const ptrs = [...new Set(maps.flatMap((m) => [...m.keys()]))].sort();
  return ptrs
    .map((ptr) => ({ ptr, values: maps.map((m) => m.get(ptr)) }))
    .filter((r) => r.values.some((v) => JSON.stringify(v) !== JSON.stringify(r.values[0])));
}

// A status body or simulation for the table: its values by column key.
export function columns(run) {
  const s = run.summary || {};
  const out = {
    status: run.status,
    label: run.label || run.problem || run.spec?.model || '',
    problem: run.problem || run.spec?.problem || run.spec?.model || '',
    J: s.J ?? null,
    theta_end: s.theta ?? null,
    stop: s.solver_status ?? null,
    regime: s.regime ?? run.result?.regime?.label ?? null, // the core's label, from the job summary
    time: s.solve_ms ?? null,
    created: run.created_at || '',
  };
  for (const [key, , ptr] of PARAMS)
    out[key] = ptr
      .split('/')
      .slice(1)
      .reduce((o, k) => o?.[k], run.spec);
  return out;
}
