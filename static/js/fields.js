// The spec's fields (SPEC §5), grouped as the spec groups them. Each field is
// addressed by the JSON pointer the API uses in its validation errors.
//
//   when: which tasks/problems show the field ("solve", "simulate", "opinion", "incentive")
//   def:  the default shown as a placeholder; an empty field is left out of the spec

export const PROBLEMS = ['incentive', 'propaganda', 'awareness'];
export const TARGETS = ['R0', 'S0', 'T0', 'P0', 'R1', 'S1', 'T1', 'P1'];
export const GUESSES = ['zero', 'constant', 'sign_feedback', 'values'];
const COORDINATES = ['auto', 'plain', 'logit'];

const payoff = (m, defs) =>
  ['R', 'S', 'T', 'P'].map((e, i) => ({
    ptr: `/game/${m}/${i}`,
    label: `${e}${m[1]}`,
    def: defs && defs[i],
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
        required: true,
        hint: 'incentive: u shifts a payoff (eq. 5); propaganda: u pushes opinion (eq. 9); awareness: u speeds opinion (eq. 10)',
      },
      {
        ptr: '/model',
        label: 'Model',
        type: 'select',
        options: ['game', 'opinion'],
        when: 'simulate',
        required: true,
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
        required: true,
      },
      { ptr: '/game/A1', label: 'A1 (payoffs at n = 1, replete)', type: 'matrix', cells: payoff('A1', [3, 1, 6, 2]) },
      { ptr: '/game/theta', label: 'θ (theta)', def: 0.5, hint: 'enhancement / degradation ratio' },
      { ptr: '/game/gamma', label: 'γ (gamma)', def: 0.5, when: 'opinion', hint: 'opinion relaxation rate' },
      { ptr: '/game/epsilon', label: 'ε (epsilon)', def: 1, hint: 'strategy time scale' },
    ],
  },
  {
    title: 'Initial state',
    id: 'initial',
    fields: [
      { ptr: '/initial/x', label: 'x(0)', required: true, hint: 'cooperators, in (0, 1)' },
      { ptr: '/initial/n', label: 'n(0)', required: true, hint: 'environment, in (0, 1)' },
      { ptr: '/initial/o', label: 'o(0)', required: true, when: 'opinion', hint: 'public opinion, in (0, 1)' },
    ],
  },
  {
    title: 'Horizon',
    id: 'horizon',
    fields: [
      { ptr: '/horizon', label: 'T_f (horizon)', def: 100, defOpinion: 50, defSim: 300 },
      { ptr: '/after_horizon', label: 'After horizon', def: 0, when: 'solve', hint: 'uncontrolled continuation' },
      { ptr: '/dt', label: 'dt', def: 0.01, when: 'simulate' },
    ],
  },
  {
    title: 'Objective',
    id: 'objective',
    when: 'solve',
    fields: [
      { ptr: '/objective/C1', label: 'C1', def: 1, hint: 'weight of n²' },
      { ptr: '/objective/C2', label: 'C2', def: 0, defOpinion: 1, hint: 'cost of u²' },
    ],
  },
  {
    title: 'Control',
    id: 'control',
    when: 'incentive',
    fields: [
      { ptr: '/control/u_max', label: 'u_max', def: 1, hint: 'u in [−u_max, u_max]' },
      {
        ptr: '/control/target',
        label: 'Target',
        type: 'select',
        options: TARGETS,
        def: 'R0',
        hint: 'payoff entry u shifts',
      },
    ],
  },
  {
    title: 'Solver',
    id: 'solver',
    when: 'solve',
    fields: [
      { ptr: '/solver/iterations', label: 'Iterations K', def: 40, integer: true },
      { ptr: '/solver/dt', label: 'dt', def: 0.01 },
      { ptr: '/solver/alpha', label: 'α (Armijo)', def: 0.5 },
      { ptr: '/solver/beta', label: 'β (Armijo)', def: 0.5 },
      { ptr: '/solver/theta_tolerance', label: '|Θ| tolerance', def: 0, hint: 'stop when |Θ| ≤ this' },
      { ptr: '/solver/max_backtracks', label: 'Armijo limit', def: 50, integer: true, hint: 'trials per step' },
      {
        ptr: '/solver/coordinates',
        label: 'Coordinates',
        type: 'select',
        options: COORDINATES,
        def: 'auto',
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
        def: 'zero',
        hint: 'sign_feedback: u_max·sgn(x − x_c); values: one per interval, from the JSON',
      },
      { ptr: '/solver/initial_guess/value', label: 'Value', def: 0, when: 'constant', hint: 'for constant u₀' },
    ],
  },
];

export const ALL_FIELDS = GROUPS.flatMap((g) => g.fields.flatMap((f) => (f.type === 'matrix' ? [f, ...f.cells] : [f])));

// Is a field or group shown for this context {task, problem, guess}?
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
    case 'constant':
      return ctx.guess === 'constant';
    default:
      return true;
  }
}

export function placeholder(f, ctx) {
  if (ctx.task === 'simulate' && f.defSim !== undefined) return `default ${f.defSim}`;
  if (f.defOpinion !== undefined && ctx.task === 'solve' && ctx.problem !== 'incentive')
    return `default ${f.defOpinion}`;
  if (f.def === undefined) return f.required ? 'required' : '';
  return `default ${f.def}`;
}
