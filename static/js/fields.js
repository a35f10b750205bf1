// The spec's fields (SPEC §5), grouped as the spec groups them. Each field is
// addressed by the JSON pointer the API uses in its validation errors.
//
//   when: which tasks/problems show the field ("solve", "simulate", "opinion", "incentive")
//
// Defaults are the server's (GET /api/v1/defaults, from the core's
// default_spec): an empty field is left out of the spec and shows the default
// the server will use, or "required".
import { getPtr } from './util.js';

export const PROBLEMS = ['incentive', 'propaganda', 'awareness'];
export const TARGETS = ['R0', 'S0', 'T0', 'P0', 'R1', 'S1', 'T1', 'P1'];
export const GUESSES = ['zero', 'constant', 'sign_feedback', 'values'];
const COORDINATES = ['auto', 'plain', 'logit'];

const payoff = (m) =>
  ['R', 'S', 'T', 'P'].map((e, i) => ({
    ptr: `/game/${m}/${i}`,
    label: `${e}${m[1]}`,
    hint: { R: 'C meets C', S: 'C meets D', T: 'D meets C', P: 'D meets D' }[e],
  }));

export const GROUPS = [
  {
    title: 'Task',
    id: 'task',
    fields: [
      {
        ptr: '/problem',
        label: 'Problem',
        type: 'select',
        options: PROBLEMS,
        when: 'solve',
        hint: 'incentive: u shifts a payoff (eq. 5); propaganda: u pushes opinion (eq. 9); awareness: u speeds opinion (eq. 10)',
      },
      {
        ptr: '/model',
        label: 'Model',
        type: 'select',
        options: ['game', 'opinion'],
        when: 'simulate',
        hint: 'uncontrolled simulation: game (x, n) or opinion (x, n, o)',
      },
    ],
  },
  {
    title: 'Game',
    id: 'game',
    fields: [
      {
        ptr: '/game/A0',
        label: 'A0 (payoffs at n = 0, depleted)',
        type: 'matrix',
        cells: payoff('A0'),
      },
      { ptr: '/game/A1', label: 'A1 (payoffs at n = 1, replete)', type: 'matrix', cells: payoff('A1') },
      { ptr: '/game/theta', label: 'θ (theta)', hint: 'enhancement / degradation ratio' },
      { ptr: '/game/gamma', label: 'γ (gamma)', when: 'opinion', hint: 'opinion relaxation rate' },
      { ptr: '/game/epsilon', label: 'ε (epsilon)', hint: 'strategy time scale' },
    ],
  },
  {
    title: 'Initial state',
    id: 'initial',
    fields: [
      { ptr: '/initial/x', label: 'x(0)', hint: 'cooperators, in (0, 1)' },
      { ptr: '/initial/n', label: 'n(0)', hint: 'environment, in (0, 1)' },
      { ptr: '/initial/o', label: 'o(0)', when: 'opinion', hint: 'public opinion, in (0, 1)' },
    ],
  },
  {
    title: 'Horizon',
    id: 'horizon',
    fields: [
      { ptr: '/horizon', label: 'T_f (horizon)' },
      { ptr: '/after_horizon', label: 'After horizon', when: 'solve', hint: 'uncontrolled continuation' },
      { ptr: '/dt', label: 'dt', when: 'simulate' },
    ],
  },
  {
    title: 'Objective',
    id: 'objective',
    when: 'solve',
    fields: [
      { ptr: '/objective/C1', label: 'C1', hint: 'weight of n²' },
      { ptr: '/objective/C2', label: 'C2', hint: 'cost of u²' },
    ],
  },
  {
    title: 'Floor',
    id: 'floor',
    when: 'solve',
    fields: [
      {
        ptr: '/constraints/n_min',
        label: 'n_min (floor)',
        optional: true,
        hint: 'n(t) ≥ n_min on the whole horizon; needs the lbfgsb method',
      },
    ],
  },
  {
    title: 'Control',
    id: 'control',
    when: 'incentive',
    fields: [
      { ptr: '/control/u_max', label: 'u_max', hint: 'u in [−u_max, u_max]' },
      {
        ptr: '/control/target',
        label: 'Target',
        type: 'select',
        options: TARGETS,
        hint: 'payoff entry u shifts',
      },
    ],
  },
  {
    title: 'Solver',
    id: 'solver',
    when: 'solve',
    fields: [
      { ptr: '/solver/iterations', label: 'Iterations K', integer: true },
      {
        ptr: '/solver/method',
        label: 'Method',
        type: 'select',
        options: ['hill_climb', 'lbfgsb'],
        hint: 'lbfgsb: L-BFGS-B on the exact gradient',
      },
      { ptr: '/solver/dt', label: 'dt' },
      { ptr: '/solver/alpha', label: 'α (Armijo)' },
      { ptr: '/solver/beta', label: 'β (Armijo)' },
      { ptr: '/solver/theta_tolerance', label: '|Θ| tolerance', hint: 'stop when |Θ| ≤ this' },
      { ptr: '/solver/max_backtracks', label: 'Armijo limit', integer: true, hint: 'trials per step' },
      {
        ptr: '/solver/coordinates',
        label: 'Coordinates',
        type: 'select',
        options: COORDINATES,
        hint: 'auto: plain, or logit x, n near a corner',
      },
    ],
  },
  {
    title: 'Initial guess',
    id: 'guess',
    when: 'solve',
    fields: [
      {
        ptr: '/solver/initial_guess/type',
        label: 'u₀',
        type: 'select',
        options: GUESSES,
        when: 'single',
        hint: 'sign_feedback: u_max·sgn(x − x_c); values: one per interval, from the JSON',
      },
      { ptr: '/solver/initial_guess/value', label: 'Value', when: 'constant', hint: 'for constant u₀' },
      {
        ptr: '/solver/starts',
        label: 'Starts',
        type: 'json',
        optional: true,
        hint: 'a JSON list of initial guesses instead of u₀',
      },
    ],
  },
];

export const ALL_FIELDS = GROUPS.flatMap((g) => g.fields.flatMap((f) => (f.type === 'matrix' ? [f, ...f.cells] : [f])));

// Is a field or group shown for this context {task, problem, guess, starts}?
// (The server takes u₀ or starts, not both.)
export function shown(item, ctx) {
  switch (item.when) {
    case undefined:
      return true;
    case 'solve':
    case 'simulate':
      return ctx.task === item.when;
    case 'opinion':
      return ctx.task === 'solve' ? ctx.problem !== 'incentive' : ctx.model === 'opinion';
    case 'incentive':
      return ctx.task === 'solve' && ctx.problem === 'incentive';
    case 'single':
      return !ctx.starts;
    case 'constant':
      return ctx.guess === 'constant' && !ctx.starts;
    default:
      return true;
  }
}

// defaults: the answer of GET /defaults, or null while it is not loaded.
// The spec the server completes a form's spec from: that of the problem being
// solved or of the model being simulated.
export function defaultSpec(defaults, ctx) {
  if (!defaults) return null;
  return ctx.task === 'simulate' ? defaults.simulations[ctx.model] : defaults.problems[ctx.problem];
}

// A field without a default: named (or inside an object named) in
// defaults.required, or absent from the default spec (the constant u₀'s value).
export function isRequired(defaults, ctx, ptr) {
  if (!defaults) return false;
  return (
    defaults.required.some((r) => ptr === r || ptr.startsWith(r + '/')) ||
    getPtr(defaultSpec(defaults, ctx), ptr) === undefined
  );
}

// The value the server uses for an empty field, or undefined.
export function defaultOf(defaults, ctx, ptr) {
  return isRequired(defaults, ctx, ptr) ? undefined : getPtr(defaultSpec(defaults, ctx), ptr);
}

export function placeholder(defaults, ctx, f) {
  if (!defaults) return '';
  return isRequired(defaults, ctx, f.ptr) ? 'required' : `default ${defaultOf(defaults, ctx, f.ptr)}`;
}
