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
  time_limit: "the server's time limit for a job",
};
export const stopWords = (s) => STOP_WORDS[s] || s || '—';
// The same, short, for the run table.
export const STOP_SHORT = {
  iterations: 'K reached',
  tolerance: 'tolerance',
  line_search_stalled: 'stalled',
  breakdown: 'breakdown',
  cancelled: 'cancelled',
  time_limit: 'time limit',
};

// The core's verdicts (result.convergence, summary.convergence) in words.
export const VERDICT_WORDS = { converged: 'converged', not_converged: 'not converged', undetermined: 'undetermined' };
export const verdictWords = (v) => (v == null ? null : (VERDICT_WORDS[v] ?? v));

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
// completes it: a job's GET /spec is already complete. The server takes u₀ or
// a list of starts, not both, so starts leave the default u₀ out. The
// settings a spec has only with a method or with starts (defaults.solver:
// lbfgsb's, the starts' threads) are filled in every problem spec, so that
// specs compare by what they say, not by which of those they carry.
export function complete(spec, defaults) {
  if (!defaults || !spec) return spec;
  const base = spec.model ? defaults.simulations[spec.model] : defaults.problems[spec.problem];
  if (!base) return spec;
  const out = merge(spec.model ? base : merge(base, { solver: defaults.solver ?? {} }), spec);
  if (spec.solver?.starts && !spec.solver.initial_guess) delete out.solver.initial_guess;
  return out;
}

// Short names of the members a run name mentions; the rest by their last key.
const SHORT = {
  '/game/theta': 'θ',
  '/game/gamma': 'γ',
  '/game/epsilon': 'ε',
  '/initial/x': 'x(0)',
  '/initial/n': 'n(0)',
  '/initial/o': 'o(0)',
  '/horizon': 'T_f',
  '/after_horizon': 'after T_f',
  '/solver/iterations': 'K',
  '/solver/initial_guess/type': 'u₀',
  '/solver/initial_guess/value': 'u₀ value',
};
export const shortName = (ptr) => SHORT[ptr] ?? ptr.split('/').pop();

// A value as a run name shows it: numbers as fmt writes them, a list of starts
// by its length, other objects as compact JSON.
export function nameValue(ptr, v) {
  if (ptr === '/solver/starts' && Array.isArray(v)) return `${v.length} start${v.length === 1 ? '' : 's'}`;
  if (v === undefined) return 'default';
  if (Array.isArray(v) && v.every((x) => typeof x === 'number')) return fmtValue(v);
  if (v && typeof v === 'object') return JSON.stringify(v);
  return fmtValue(v);
}
const part = (e) =>
  e.ptr === '/solver/starts' ? nameValue(e.ptr, e.value) : `${shortName(e.ptr)} = ${nameValue(e.ptr, e.value)}`;

// The differences of spec `a` from spec `b` (both complete): [{ptr, value: a's}].
function edits(a, b) {
  const mine = leaves(a),
    theirs = leaves(b);
  const out = [];
  for (const ptr of new Set([...mine.keys(), ...theirs.keys()])) {
    // The starts stand for u₀: a run with starts is not also "u₀ = default".
    if (ptr.startsWith('/solver/initial_guess/') && (mine.has('/solver/starts') || theirs.has('/solver/starts')))
      continue;
    if (JSON.stringify(mine.get(ptr)) !== JSON.stringify(theirs.get(ptr))) out.push({ ptr, value: mine.get(ptr) });
  }
  return out;
}

// The name of a spec: what tells it apart. The preset it equals, else the
// closest preset of the same problem with what differs ("fig4a: C2 = 0.5"),
// the method beside the preset when it is not the preset's ("fig4a · lbfgsb"),
// else its problem. presets: GET /presets entries with their spec loaded.
export function nameOf(spec, presets, defaults) {
  if (!spec) return { label: null, preset: null, edits: [] };
  const kind = spec.problem ?? spec.model;
  const mine = complete(spec, defaults);
  let best = null;
  for (const p of presets) {
    if (!p.spec || (p.spec.problem ?? p.spec.model) !== kind) continue;
    const all = edits(mine, complete(p.spec, defaults));
    const method = all.find((e) => e.ptr === '/solver/method');
    const rest = all.filter((e) => e.ptr !== '/solver/method');
    if (!best || rest.length < best.edits.length || (rest.length === best.edits.length && !method && best.method))
      best = { preset: p, edits: rest, method, all };
  }
  const method = mine?.solver?.method;
  const withMethod = (label, m) => (m ? `${label} · ${m}` : label);
  if (!best || best.edits.length > 3) {
    // Far from every preset: its problem, and its method when it is not the default one.
    const dflt = defaults?.problems?.[spec.problem]?.solver?.method;
    return {
      label: withMethod(kind, method && dflt && method !== dflt ? method : null),
      preset: null,
      edits: best?.all ?? [],
    };
  }
  const { preset } = best;
  const label = withMethod(preset.name, best.method ? method : null);
  if (!best.edits.length) return { label, preset, edits: best.all };
  return { label: `${label}: ${best.edits.map(part).join(', ')}`, preset, edits: best.all };
}

// A submission that says which preset a spec came from ({preset, overrides}:
// the server merges the overrides over the preset's spec, RFC 7396), so
// that the server's search finds the run by its preset's name. The
// overrides are the whole spec, with null for what the preset has and the
// spec leaves out: the server solves exactly `spec`. A spec holding a null
// (which a merge patch would read as "remove") is sent as it is.
export function request(spec, preset) {
  if (!preset?.spec || JSON.stringify(spec).includes('null')) return spec;
  const over = (base, s) => {
    const out = { ...s };
    for (const [k, v] of Object.entries(base))
      if (!(k in s)) out[k] = null;
      else if (isObject(v) && isObject(s[k])) out[k] = over(v, s[k]);
    return out;
  };
  return { preset: preset.name, overrides: over(preset.spec, spec) };
}
const isObject = (v) => v != null && typeof v === 'object' && !Array.isArray(v);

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
    method: run.spec?.solver?.method ?? null,
    J: s.J ?? null,
    theta_end: s.theta ?? null,
    verdict: verdictWords(s.convergence ?? run.result?.convergence),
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
