// The run view: the run card and the plots of one run, live while it solves.
// It draws what it is given (a run as the controller holds it); it fetches nothing.
import { Card, ZoomGroup, exportMenu } from '../card.js';
import {
  statesSpec,
  controlSpec,
  historySpec,
  historyData,
  phaseSpec,
  switchingSpec,
  floorOf,
  floorLabel,
} from '../charts.js';
import { renderCard } from './run-card.js';
import { el, fileSafe, fmt } from '../util.js';
import { short } from '../runs.js';
import { onThemeChange } from '../theme.js';

// The paper's figure layouts: states above the control (one time axis), and
// J beside |Θ| per iteration. panels(w, h): the boxes below the title.
const FIGURES = {
  'states-control': {
    title: 'states and control',
    short: 'states and u',
    cards: ['states', 'control'],
    size: { w: 720, h: 620 },
    panels: (w, h) => {
      const top = 30,
        split = Math.round((h - top) * 0.6);
      return [
        { x: 10, y: top, w: w - 20, h: split },
        { x: 10, y: top + split, w: w - 20, h: h - top - split - 6 },
      ];
    },
  },
  'J-theta': {
    title: 'J and |Θ| per iteration',
    short: 'J and |Θ|',
    cards: ['J', 'theta'],
    size: { w: 900, h: 380 },
    panels: (w, h) => [
      { x: 10, y: 30, w: (w - 30) / 2, h: h - 36 },
      { x: 20 + (w - 30) / 2, y: 30, w: (w - 30) / 2, h: h - 36 },
    ],
  },
};

// What the states plot says of a floor, in words beside it.
function floorCaption(f) {
  const held =
    f.feasible === false
      ? `No control found holds it: this one holds n ≥ ${fmt(f.held, 4)}.`
      : `The lowest n held is ${fmt(f.held, 5)}.`;
  const arcs = f.arcs.length
    ? `The tinted ${f.arcs.length === 1 ? 'band is where' : 'bands are where'} the floor binds (its multipliers are positive).`
    : 'It binds nowhere.';
  return `The dash-dotted line is the ${floorLabel(f)}. ${held} ${arcs}`;
}

export class RunView {
  constructor(root) {
    this.root = root;
    this.handlers = {};
    this.box = root.querySelector('#run-card');
    this.announce = root.querySelector('#announce');
    const plots = root.querySelector('#plots');
    this.intro = root.querySelector('#intro');
    this.time = new ZoomGroup('time');
    this.iter = new ZoomGroup('iterations');
    this.scales = { u: 'linear', J: 'linear', theta: 'log' };
    const toggle = (key, options) => ({
      label: 'Scale',
      options,
      value: this.scales[key],
      onChange: (v) => {
        this.scales[key] = v;
        if (this.run?.result?.trajectory) this.draw();
        else if (this.run?.history?.length) this.history(this.run);
      },
    });
    const lin = ['linear', 'linear'],
      log = ['log', 'log'];
    this.cards = {
      states: new Card(plots, { id: 'plot-states', title: 'States', wide: true, group: this.time }),
      control: new Card(plots, {
        id: 'plot-control',
        title: 'Control u(t)',
        wide: true,
        aspect: 0.3,
        maxHeight: 240,
        group: this.time,
        tools: [toggle('u', [lin, ['asinh', 'symmetric log']])],
      }),
      J: new Card(plots, {
        id: 'plot-J',
        title: 'Objective J(u_k) per iteration',
        group: this.iter,
        tools: [toggle('J', [lin, log])],
      }),
      theta: new Card(plots, {
        id: 'plot-theta',
        title: '|Θ(u_k)| per iteration',
        group: this.iter,
        tools: [toggle('theta', [log, lin])],
      }),
      phase: new Card(plots, { id: 'plot-phase', title: 'Phase portrait (x, n)', aspect: 0.8, maxHeight: 380 }),
      switching: new Card(plots, {
        id: 'plot-switching',
        title: 'Switching function φ(t) (incentive)',
        wide: true,
        aspect: 0.3,
        maxHeight: 240,
        group: this.time,
      }),
    };
    // The regime map's card (the form view draws into it).
    this.regimeCard = el(
      'section',
      { class: 'card', id: 'plot-regime', 'aria-labelledby': 'regime-heading' },
      el('div', { class: 'card-head' }, el('h3', { id: 'regime-heading' }, 'Regime map (A0 for the current A1, θ)')),
    );
    plots.append(this.regimeCard);
    for (const c of Object.values(this.cards)) c.hidden = true;
    this.tools = {
      json: root.querySelector('#download-json'),
      csv: root.querySelector('#download-csv'),
      history: root.querySelector('#download-history'),
      compare: root.querySelector('#compare-toggle'),
    };
    for (const [name, b] of Object.entries(this.tools))
      b.addEventListener('click', () => this.handlers[name]?.(this.run));
    // The paper's figure layouts, each one multi-panel figure.
    this.figures = Object.entries(FIGURES).map(([key, f]) =>
      exportMenu({
        id: `figure-${key}`,
        what: f.title,
        label: `Figure: ${f.short}`,
        size: () => f.size,
        save: (format, w, h) => this.saveFigure(key, format, w, h),
      }),
    );
    root.querySelector('.run-tools').append(...this.figures);
    for (const f of this.figures) f.hidden = true;
    // Where the form and the result are stacked (a phone, a narrow window), the result
    // is brought into view after Solve, and this button goes back to the form.
    root.querySelector('#to-form').addEventListener('click', () => {
      const form = document.getElementById('problem-panel');
      form.scrollIntoView({ block: 'start' });
      document.getElementById('preset').focus({ preventScroll: true });
    });
    onThemeChange(() => this.redraw());
  }

  // A figure layout (FIGURES) of the run shown, as one file.
  async saveFigure(key, format, w, h) {
    const f = FIGURES[key],
      run = this.run;
    const specs = f.cards.map((k) => this.cards[k].spec);
    if (!run || specs.some((x) => !x)) return;
    const { saveFigure } = await import('../figure.js');
    const panels = f.panels(w, h).map((box, i) => ({ ...box, spec: specs[i], title: this.cards[f.cards[i]].title }));
    return saveFigure(
      { title: `${run.label}: ${f.title}`, width: w, height: h, panels },
      format,
      `${this.file(run)}-${key}`,
    );
  }

  // Moves the view to the run (its card and first plot) when the form is above it
  // rather than beside it, or when the run is out of sight (opened from the run
  // table below); side by side and in sight, nothing moves. Focus goes to the run.
  reveal() {
    const form = document.getElementById('problem-panel');
    const f = form.getBoundingClientRect(),
      r = this.root.getBoundingClientRect();
    const stacked = !form.hidden && r.top >= f.bottom - 1;
    if (stacked || r.bottom < 0 || r.top > innerHeight) this.root.scrollIntoView({ block: 'start' });
    this.root.focus({ preventScroll: true });
  }

  // on('cancel' | 'partial' | 'json' | 'csv' | 'history' | 'compare', fn)
  on(name, fn) {
    this.handlers[name] = fn;
  }

  set hidden(v) {
    this.root.hidden = v;
    if (!v) for (const c of Object.values(this.cards)) c.resize();
  }

  redraw() {
    for (const c of Object.values(this.cards)) if (!c.hidden) c.redraw();
  }

  // The run card and what can be done with the run; compared: is it in the comparison.
  card(run, { compared, version }) {
    this.run = run;
    renderCard(this.box, run, {
      onCancel: (id) => this.handlers.cancel?.(id),
      onPartial: (id) => this.handlers.partial?.(id),
      onAnnotate: (id, patch) => this.handlers.annotate?.(id, patch),
      version,
    });
    const done = !!run?.result?.trajectory;
    this.tools.json.disabled = this.tools.csv.disabled = !done;
    this.tools.history.disabled = !(run?.kind === 'solve' && run.history?.length);
    this.tools.compare.disabled = !run;
    for (const f of this.figures) f.hidden = !(run?.kind === 'solve' && done); // the layouts need u and the iterations
    this.tools.compare.setAttribute('aria-pressed', String(!!compared));
    this.tools.compare.textContent = compared ? 'In comparison ✓' : 'Add to comparison';
    const say =
      run &&
      `${run.label}: ${run.kind === 'simulate' ? 'simulated' : run.status}${run.result?.J != null ? `, J = ${run.result.J}` : ''}`;
    if (say && this.announce.textContent !== say) this.announce.textContent = say;
  }

  // A PATCH the server refused: its reason beside the Save button.
  annotationError(e) {
    const say = document.getElementById('run-annotation-status');
    if (say) say.textContent = `Not saved: ${e.errors.map((x) => `${x.pointer} ${x.message}`).join('; ') || e.message}`;
  }

  // A new run: its cards, and messages where there is nothing to draw yet.
  start(run) {
    this.intro.hidden = true;
    this.time.reset();
    this.iter.reset();
    const solve = run.kind === 'solve';
    const c = this.cards;
    c.states.hidden = c.phase.hidden = false;
    c.J.hidden = c.theta.hidden = !solve;
    c.control.hidden = !solve;
    c.switching.hidden = true;
    c.states.setTitle('States');
    if (solve) for (const k of ['J', 'theta']) c[k].clear('Waiting for the first iterate…');
    this.message(solve ? 'Solving…' : 'Simulating…');
    c.states.root.dataset.afterHorizon = '';
    c.states.root.dataset.preview = '';
    for (const k of ['states', 'control', 'phase', 'switching']) c[k].caption.textContent = ''; // the last run's
  }

  message(text, cards = ['states', 'phase', 'control']) {
    for (const k of cards) if (!this.cards[k].hidden) this.cards[k].clear(text);
  }

  // The J and |Θ| history so far (live iterates, then the result's).
  history(run) {
    const caption =
      run.result?.history || !run.history.length || run.history[0].k === 0
        ? ''
        : `Live from k = ${run.history[0].k}: the stream opened after the job finished, or after more events than the server keeps (512); k = 0–${run.history[0].k - 1} come with the result.`;
    for (const key of ['J', 'theta']) {
      const card = this.cards[key];
      card.caption.textContent = key === 'theta' ? `Θ = 0 is the maximum principle. ${caption}` : caption;
      if (!run.history.length) {
        if (card.chart) card.clear('Waiting for the first iterate…'); // a restart dropped the iterates
        continue;
      }
      const log = this.scales[key] === 'log';
      const spec = historySpec([run], key, { log, file: this.file(run) });
      if (card.chart && card.spec && card.spec.log === log && card.runId === run.id)
        card.update(historyData([run.history], key), spec.summary);
      else {
        card.plot({ ...spec, log });
        card.runId = run.id;
      }
    }
  }

  file(run) {
    return run.kind === 'solve' ? `${fileSafe(run.label)}-${short(run.id)}` : fileSafe(run.label);
  }

  // u_0's states from the job's event stream, drawn while it solves (long
  // before the result) and marked as such; draw() replaces them.
  preview(run) {
    const c = this.cards.states,
      tr = run.preview;
    const vars = tr.o ? 'x, n, o' : 'x, n';
    c.setTitle(`States ${vars} under the initial control u_0`);
    const one = [{ label: run.label, result: { trajectory: tr } }];
    c.plot(statesSpec(one, { file: this.file(run), fileTitle: `${c.title}: ${run.label}` }));
    c.root.dataset.preview = 'u0';
    c.caption.textContent = `The states under u_0, the control the solve starts from (${tr.t.length} of the grid's points). The optimised states replace them when the solve ends.`;
  }

  // Everything of a run's result that has arrived ({trajectory, after?, history?}):
  // the states at once, the other plots in the next task, so the first is on
  // screen sooner.
  draw(run = this.run) {
    if (!run?.result?.trajectory) return;
    this.run = run;
    const c = this.cards,
      res = run.result,
      file = this.file(run);
    // While the continuation is on its way, the time axis already spans it (from the spec).
    const after = res.after?.t?.length > 1; // an empty continuation when after_horizon is 0
    const end = !res.after && run.spec?.after_horizon > 0 ? run.spec.horizon + run.spec.after_horizon : null;
    const vars = res.trajectory.o ? 'x, n, o' : 'x, n';
    c.states.setTitle(run.kind === 'solve' ? `States ${vars}` : `States ${vars} (simulation, no control)`);
    const one = [{ label: run.label, result: res, history: run.history }];
    const floor = floorOf(res);
    c.states.plot(statesSpec(one, { file, end, floor, fileTitle: `${c.states.title}: ${run.label}` }));
    c.states.root.dataset.preview = '';
    c.states.root.dataset.floor = floor ? String(floor.level) : '';
    c.states.root.dataset.arcs = floor ? JSON.stringify(floor.arcs) : '';
    c.states.root.dataset.afterHorizon = after
      ? `${res.trajectory.t.at(-1)}..${res.after.t.at(-1)}`
      : res.after
        ? 'none'
        : '';
    c.states.caption.textContent =
      (after ? 'The grey band is the after-horizon continuation without control. ' : '') +
      (floor ? `${floorCaption(floor)} ` : '') +
      'Drag to zoom; time plots zoom together.';
    clearTimeout(this.later);
    this.later = setTimeout(() => this.drawRest(run, end), 0);
  }

  // The phase portrait, with the interior fixed points the server found.
  phase(run) {
    const c = this.cards.phase,
      res = run.result;
    if (!res?.trajectory) return;
    c.plot(
      phaseSpec([{ label: run.label, result: res }], { fixedPoints: run.fixedPoints || [], file: this.file(run) }),
    );
    const inside = (run.fixedPoints || []).filter((p) => p.x > 0 && p.x < 1 && p.n > 0 && p.n < 1);
    c.caption.textContent =
      'Dot: initial state; arrows: the direction of time' +
      (res.after?.t?.length > 1 ? '; dashed: after T_f, without control.' : '.') +
      inside.map((p) => ` ×: interior fixed point (${p.x.toPrecision(4)}, ${p.n.toPrecision(4)}), ${p.kind}.`).join('');
  }

  drawRest(run, end) {
    const c = this.cards,
      res = run.result,
      file = this.file(run);
    const one = [{ label: run.label, result: res, history: run.history }];
    const hasU = !!res.trajectory.u;
    c.control.hidden = !hasU;
    if (hasU)
      c.control.plot(controlSpec(one, { scale: this.scales.u, end, file, fileTitle: `Control u: ${run.label}` }));
    c.control.caption.textContent = `Held on each interval${res.after?.t?.length > 1 ? '; none after T_f (shaded)' : ''}. The symmetric-log scale shows small values next to spikes.`;
    this.phase(run);
    const incentive = 'switching_function' in res.trajectory;
    c.switching.hidden = !incentive;
    if (incentive) {
      c.switching.plot(switchingSpec({ result: res }, { file }));
      c.switching.caption.textContent = 'u* = u_max·sign(φ); dashed lines mark the switching times.';
    }
    if (run.kind === 'solve' && run.history.length) this.history(run);
  }
}
