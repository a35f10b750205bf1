// The dashboard: wires the form, the API, the plots and the job list together.
import { api, follow, FINISHED } from './api.js';
import { SpecForm } from './form.js';
import { Card } from './card.js';
import { statesChart, historyChart, historyData, phaseChart, switchingChart } from './plots.js';
import { RegimeMap } from './regime.js';
import { JobList, problemOf, short, memo } from './jobs.js';
import { el, fmt, download, clone } from './util.js';
import { resultCSV } from './export.js';
import { renderRun as renderRun_, errText } from './run.js';

const $ = (id) => document.getElementById(id);
const state = {
  presets: [],
  // {id, kind, label, spec, problem, status, progress, restart, history[], result, fixedPoints, error}:
  // progress is the status body's {iterations: K, restarts, iterate}; restart the
  // last restart event {coordinates, reason}; fixedPoints the server's for the game.
  current: null,
  compare: null, // {id, label, result}
  stop: null, // stops following the current job
  results: new Map(),
};

// ---- plots -----------------------------------------------------------------
const plots = $('plots');
const cards = {
  states: new Card(plots, {
    id: 'plot-states',
    title: 'States x, n, o and control u',
    wide: true,
    caption:
      'States on the left axis, the control u (held on each interval) on the right; the shaded band is the after-horizon continuation without control.',
  }),
  J: new Card(plots, { id: 'plot-J', title: 'Objective J(u_k) per iteration' }),
  theta: new Card(plots, {
    id: 'plot-theta',
    title: '|Θ(u_k)| per iteration (log scale)',
    caption: 'Θ = 0 means the maximum principle holds.',
  }),
  phase: new Card(plots, {
    id: 'plot-phase',
    title: 'Phase portrait (x, n)',
    aspect: 0.8,
    maxHeight: 380,
    caption: 'Dot: initial state. ×: the interior fixed point, when the game has one.',
  }),
  regime: new Card(plots, {
    id: 'plot-regime',
    title: 'Regime map (A0 for the current A1, θ)',
    caption:
      'Click, or focus the map and use the arrow keys and Enter, to set A0 (T0 and P0 stay, R0 = T0 + a0, S0 = P0 + b0).',
  }),
  switching: new Card(plots, {
    id: 'plot-switching',
    title: 'Switching function φ(t) (incentive)',
    wide: true,
    caption: 'u* = u_max·sign(φ); dashed lines mark the switching times.',
  }),
};
// Until there is a run, only the regime map (which follows the form) is shown.
for (const k of ['states', 'J', 'theta', 'phase', 'switching']) {
  cards[k].clear('No data yet.');
  cards[k].hidden = true;
}
const showRunCards = (solve) => {
  $('intro').hidden = true;
  cards.states.hidden = cards.phase.hidden = false;
  cards.J.hidden = cards.theta.hidden = !solve;
};
const regimeMap = new RegimeMap(cards.regime.body, {
  onPick: (A0) => {
    const { spec } = form.read();
    form.fill({ ...spec, game: { ...spec.game, A0 } }, form.task);
  },
});

// ---- form ------------------------------------------------------------------
let regimeTimer = null,
  form = null;
form = new SpecForm($('form-fields'), () => {
  if (!form) return; // still being built
  const { spec } = form.read();
  $('spec-json').value = JSON.stringify(spec, null, 2);
  $('submit').textContent = form.task === 'simulate' ? 'Simulate' : 'Solve';
  // The map needs A1 and theta for every pixel: the form's, else the server's defaults.
  const def = form.defaultSpec()?.game;
  regimeMap.update({ A0: spec.game.A0, A1: spec.game.A1 ?? def?.A1, theta: spec.game.theta ?? def?.theta });
  clearTimeout(regimeTimer);
  const label = regimeMap.label;
  regimeTimer = setTimeout(() => updateRegime(spec.game, label), 250);
});

// POST /regime answers, one request per game.
const regimes = new Map();
function regimeOf(game) {
  const key = JSON.stringify(game);
  if (!regimes.has(key))
    regimes.set(
      key,
      api.regime(game).catch((e) => {
        regimes.delete(key);
        throw e;
      }),
    );
  return regimes.get(key);
}

// The form's game in the server's words: label, outcome, fixed points.
// mapLabel: the label the regime map gave the same game.
let regimeSeq = 0;
async function updateRegime(game, mapLabel) {
  const seq = ++regimeSeq;
  if (!Array.isArray(game.A0)) {
    regimeMap.setStatus('Enter A0 to classify the game.');
    return;
  }
  try {
    const r = await regimeOf(game);
    if (seq !== regimeSeq) return; // a newer request is on its way
    // The map's own classifier must agree with the core's wherever it is asked.
    if (mapLabel && mapLabel !== r.label)
      console.error(`regime map: ${mapLabel} at A0 = ${game.A0}, the server says ${r.label}`);
    const fps = r.fixed_points.map((p) => `(${fmt(p.x, 3)}, ${fmt(p.n, 3)}) ${p.kind}`);
    regimeMap.setStatus(`A0 is ${r.label}: ${r.outcome}. Fixed points: ${fps.join('; ')}.`);
  } catch (e) {
    if (seq !== regimeSeq) return;
    regimeMap.setStatus(`Regime: ${e.errors.map((x) => `${x.pointer} ${x.message}`).join('; ') || e.message}`);
  }
}

$('apply-json').addEventListener('click', () => {
  try {
    const spec = JSON.parse($('spec-json').value);
    form.fill(spec, 'model' in spec && !('problem' in spec) ? 'simulate' : 'solve');
    summary([]);
  } catch (e) {
    summary([{ message: `JSON: ${e.message}` }]);
  }
});
$('reset-form').addEventListener('click', () => {
  form.clear();
  summary([]);
  describePreset(null);
});

function summary(errors) {
  const box = $('form-errors');
  box.hidden = !errors.length;
  box.replaceChildren(
    ...errors.map((e) => el('span', { class: 'err-line' }, e.pointer ? `${e.pointer}: ${e.message}` : e.message)),
  );
}

function showErrors(errors, title) {
  const rest = form.showErrors(errors);
  const msg = [];
  if (title) msg.push({ message: `${title}${errors.length ? ' — see the marked fields.' : ''}` });
  summary([...msg, ...rest]);
}

// ---- presets ---------------------------------------------------------------
async function loadPresets() {
  try {
    state.presets = (await api.presets()).presets;
  } catch (e) {
    $('preset-description').textContent = `Presets unavailable: ${e.message}`;
    return;
  }
  const sel = $('preset');
  for (const [kind, label] of [
    ['solve', 'Control problems (paper figures)'],
    ['simulate', 'Simulations'],
  ]) {
    const ps = state.presets.filter((p) => p.kind === kind);
    if (ps.length) sel.append(el('optgroup', { label }, ...ps.map((p) => el('option', { value: p.name }, p.name))));
  }
}

function presetByName(name) {
  return state.presets.find((p) => p.name === name);
}

$('load-preset').addEventListener('click', async () => {
  const p = presetByName($('preset').value);
  summary([]);
  if (!p) {
    form.clear('solve');
    describePreset(null, 'A blank problem: empty fields take the defaults shown.');
    return;
  }
  try {
    if (!p.spec) p.spec = (await api.preset(p.name)).spec;
  } catch (e) {
    $('preset-description').textContent = `Could not load ${p.name}: ${e.message}`;
    return;
  }
  form.fill(clone(p.spec), p.kind);
  describePreset(p);
});

// The preset picker and its description follow what the form was filled from.
function describePreset(p, text) {
  const box = $('preset-description');
  $('preset').value = p ? p.name : '';
  state.loaded = p ? { name: p.name, spec: JSON.stringify(form.read().spec) } : null;
  if (p) box.dataset.preset = p.name;
  else delete box.dataset.preset;
  if (text || !p) {
    box.textContent = text || '';
    return;
  }
  const d = p.description;
  box.textContent =
    d + (p.published_J != null ? `${d && !/[.!?]$/.test(d) ? '.' : ''} Paper: J = ${p.published_J}.` : '');
}

// ---- submitting and following a job ----------------------------------------
$('spec-form').addEventListener('submit', async (ev) => {
  ev.preventDefault();
  const { spec, errors } = form.read();
  if (errors.length) return showErrors(errors, 'Some fields are not numbers');
  form.clearErrors();
  summary([]);
  const btn = $('submit');
  btn.disabled = true;
  try {
    if (form.task === 'simulate') await runSimulation(spec);
    else startJob(await api.submit(spec), spec);
  } catch (e) {
    showErrors(e.errors || [], `${e.body?.title || 'Request failed'}${e.body?.detail ? `: ${e.body.detail}` : ''}`);
  } finally {
    btn.disabled = false;
  }
});

// A run is named after the preset it was loaded from, while the form is unchanged.
function labelFor(spec) {
  if (!state.loaded) return null;
  return state.loaded.spec === JSON.stringify(spec) ? state.loaded.name : `${state.loaded.name} (edited)`;
}

// st: the status body POST /jobs answered.
function startJob(st, spec) {
  if (state.stop) state.stop();
  state.current = {
    id: st.id,
    kind: 'solve',
    spec,
    problem: st.problem,
    status: st.status,
    label: labelFor(spec) || `${st.problem} ${short(st.id)}`,
    progress: st.progress,
    restart: null,
    history: [],
    result: null,
    fixedPoints: [],
  };
  memo.set(st.id, { label: state.current.label, spec });
  $('download-json').disabled = $('download-csv').disabled = true;
  renderRun();
  showRunCards(true);
  cards.states.clear('Solving…');
  cards.phase.clear('Solving…');
  cards.switching.hidden = true;
  drawHistory();
  $('results').focus({ preventScroll: true });
  watch(st.id);
  jobs.load();
}

// The live history holds the iterates of the current attempt, by k.
function addIterate(cur, it) {
  const i = cur.history.findIndex((r) => r.k === it.k);
  if (i >= 0) cur.history[i] = it;
  else {
    cur.history.push(it);
    cur.history.sort((a, b) => a.k - b.k);
  }
}

function watch(id) {
  const mine = () => (state.current?.id === id ? state.current : null);
  state.stop = follow(id, {
    onStatus: (st) => {
      const cur = mine();
      if (!cur) return;
      // Polling sees a restart only as the count growing: the history is abandoned.
      if (st.progress.restarts > cur.progress.restarts) cur.history = [];
      cur.status = st.status;
      cur.progress = st.progress;
      if (st.progress.iterate) addIterate(cur, st.progress.iterate);
      drawHistory();
      renderRun();
    },
    onIterate: (it) => {
      const cur = mine();
      if (!cur) return;
      if (cur.status === 'queued') cur.status = 'running';
      cur.progress = { ...cur.progress, iterate: it };
      addIterate(cur, it);
      drawHistory();
      renderRun();
    },
    onRestart: (r) => {
      const cur = mine();
      if (!cur) return;
      cur.restart = r;
      cur.progress = { ...cur.progress, restarts: cur.progress.restarts + 1, iterate: null };
      cur.history = [];
      drawHistory();
      renderRun();
    },
    onEnd: (st) => {
      const cur = mine();
      if (!cur) return;
      jobs.load();
      if (!st) {
        cards.states.clear('The job was deleted.');
        cards.phase.clear('The job was deleted.');
        return;
      }
      cur.status = st.status;
      cur.error = st.error;
      renderRun();
      ended(cur);
    },
  });
}

// A job's result; retried briefly, since the status can say "succeeded" a moment
// before the server has stored the result (it answers 404 or 409 meanwhile).
async function fetchResult(id) {
  if (state.results.has(id)) return state.results.get(id);
  for (let attempt = 0; ; attempt++) {
    try {
      const res = await api.result(id);
      state.results.set(id, res);
      return res;
    } catch (e) {
      if (attempt >= 10 || (e.status !== 404 && e.status !== 409)) throw e;
      await new Promise((r) => setTimeout(r, 300));
    }
  }
}

// What a finished job shows: its result; for a cancelled job, a button that
// loads the best control found so far (results can be megabytes).
function ended(cur) {
  if (cur.status === 'succeeded') return loadResult(cur);
  const why =
    cur.status === 'cancelled'
      ? 'Cancelled: "Load partial result" shows the best control found so far.'
      : `Job ${cur.status}${cur.error ? `: ${errText(cur.error)}` : ''}.`;
  cards.states.clear(why);
  cards.phase.clear(why);
}

async function loadResult(cur) {
  cards.states.clear('Loading the result…');
  cards.phase.clear('Loading the result…');
  try {
    const res = await fetchResult(cur.id);
    if (state.current === cur) showResult(res);
  } catch (e) {
    if (state.current === cur) {
      cards.states.clear(`No result: ${e.message}`);
      cards.phase.clear('No result.');
    }
  }
}

function showResult(res) {
  const cur = state.current;
  cur.result = res;
  cur.history = res.history;
  renderRun();
  drawAll();
  $('download-json').disabled = $('download-csv').disabled = false;
  updateCompareOptions();
  // The phase portrait marks the game's fixed points, as the server finds them.
  if (cur.spec)
    regimeOf(cur.spec.game)
      .then((r) => {
        cur.fixedPoints = r.fixed_points;
        if (state.current === cur) drawPhase();
      })
      .catch(() => {}); // no marks: the form shows why the game is not classified
}

async function runSimulation(spec) {
  if (state.stop) state.stop();
  showRunCards(false);
  cards.states.clear('Simulating…');
  cards.phase.clear('Simulating…');
  let res;
  try {
    res = await api.simulate(spec);
  } catch (e) {
    cards.states.clear('The simulation was not run: see the form.');
    cards.phase.clear('No simulation.');
    throw e;
  }
  state.current = {
    id: null,
    kind: 'simulate',
    spec,
    status: 'succeeded',
    label: labelFor(spec) || 'simulation',
    history: [],
    result: res,
    fixedPoints: res.regime.fixed_points,
  };
  renderRun();
  drawAll();
  $('download-json').disabled = $('download-csv').disabled = false;
}

// ---- rendering ---------------------------------------------------------------
// The run card, and one short announcement per status change for screen readers.
function renderRun() {
  const cur = state.current;
  renderRun_($('run-card'), cur, { presets: state.presets, onCancel: cancelJob, onLoad: () => loadResult(cur) });
  const say = cur && `${cur.label}: ${cur.status}${cur.result?.J != null ? `, J = ${fmt(cur.result.J)}` : ''}`;
  if (say && $('announce').textContent !== say) $('announce').textContent = say;
}

function drawHistory() {
  const cur = state.current;
  const hs = [cur.history],
    labels = [cur.label];
  if (state.compare && cur.kind === 'solve') {
    hs.push(state.compare.result.history);
    labels.push(state.compare.label);
  }
  for (const key of ['J', 'theta']) {
    const card = cards[key];
    if (card.chart && card.chart.series.length === hs.length + 1 && !card.stale) card.update(historyData(hs, key));
    else historyChart(card, hs, key, labels);
    card.stale = false;
  }
}

function drawPhase() {
  const cur = state.current;
  if (!cur?.result) return;
  const B = state.compare && state.compare.id !== cur.id ? state.compare : null;
  phaseChart(cards.phase, cur.result, B?.result, [cur.label, B?.label], cur.fixedPoints);
}

function drawAll() {
  const cur = state.current,
    res = cur.result;
  if (!res) return;
  const B = state.compare && state.compare.id !== cur.id ? state.compare : null;
  const labels = [cur.label, B?.label];
  statesChart(cards.states, res, B?.result, labels);
  drawPhase();
  const solve = cur.kind === 'solve';
  showRunCards(solve);
  if (solve) {
    cards.J.stale = cards.theta.stale = true;
    drawHistory();
  }
  const incentive = solve && 'switching_function' in res.trajectory;
  cards.switching.hidden = !incentive;
  if (incentive) switchingChart(cards.switching, res);
}

async function cancelJob(id) {
  try {
    await api.remove(id);
  } catch (e) {
    summary([{ message: `Cancel failed: ${e.message}` }]);
  }
}

// ---- overlay, downloads, job list -------------------------------------------------
function updateCompareOptions() {
  const sel = $('compare'),
    cur = state.current;
  const done = jobs.jobs.filter((j) => j.status === 'succeeded' && j.id !== cur?.id);
  const keep = sel.value;
  sel.replaceChildren(
    el('option', { value: '' }, '(no second run)'),
    ...done.map((j) => el('option', { value: j.id }, `${problemOf(j)} · ${short(j.id)}`)),
  );
  sel.value = done.some((j) => j.id === keep) ? keep : '';
  sel.disabled = !cur?.result || !done.length;
}

async function setCompare(id) {
  if (!id) {
    state.compare = null;
    drawAll();
    return;
  }
  const j = jobs.jobs.find((x) => x.id === id);
  try {
    const result = await fetchResult(id);
    state.compare = { id, label: memo.get(id)?.label || (j ? problemOf(j) : short(id)), result };
    if (state.compare.label === state.current.label) state.compare.label += ` · ${short(id)}`;
    $('compare').value = id;
    drawAll();
  } catch (e) {
    summary([{ message: `Overlay failed: ${e.message}` }]);
  }
}
$('compare').addEventListener('change', (e) => setCompare(e.target.value));

$('download-json').addEventListener('click', () => {
  const cur = state.current;
  if (!cur?.result) return;
  const doc = cur.spec ? { ...cur.result, spec: cur.spec } : cur.result;
  download(`${cur.label}-result.json`, JSON.stringify(doc, null, 1), 'application/json');
});
$('download-csv').addEventListener('click', () => {
  const cur = state.current;
  if (cur?.result) download(`${cur.label}-trajectory.csv`, resultCSV(cur.result), 'text/csv');
});

async function openJob(j) {
  if (state.stop) state.stop();
  let st = j;
  try {
    st = await api.job(j.id);
  } catch {
    /* use the list entry */
  }
  const m = memo.get(j.id);
  let spec = m?.spec ?? null;
  // A job this browser did not submit (curl, a script): ask the server.
  if (!spec) {
    try {
      spec = await api.spec(j.id);
    } catch {
      /* reopen without the form */
    }
  }
  state.current = {
    id: j.id,
    kind: 'solve',
    spec,
    problem: st.problem,
    status: st.status,
    label: m?.label || problemOf(st),
    progress: st.progress,
    restart: null,
    error: st.error,
    history: [],
    result: null,
    fixedPoints: [],
  };
  if (state.compare?.id === j.id) state.compare = null;
  renderRun();
  showRunCards(true);
  if (spec) {
    form.fill(clone(spec), 'solve');
    const p = m?.label && presetByName(m.label);
    describePreset(p || null, p ? '' : `The spec of job ${short(j.id)}${m?.label ? ` (${m.label})` : ''}.`);
  }
  if (FINISHED.has(st.status)) ended(state.current);
  else {
    cards.states.clear('Solving…');
    drawHistory();
    watch(j.id);
  }
  $('results').focus({ preventScroll: true });
}

async function deleteJob(j) {
  try {
    await api.remove(j.id);
  } catch (e) {
    summary([{ message: `Delete failed: ${e.message}` }]);
  }
  state.results.delete(j.id);
  if (state.compare?.id === j.id) {
    state.compare = null;
    if (state.current?.result) drawAll();
  }
  jobs.load();
}

const jobs = new JobList({
  table: $('job-table'),
  filter: $('job-filter'),
  refresh: $('refresh-jobs'),
  more: $('more-jobs'),
  onOpen: openJob,
  onCompare: (j) => (state.current?.result ? setCompare(j.id) : openJob(j)),
  onDelete: deleteJob,
  onList: updateCompareOptions,
});

// ---- start -------------------------------------------------------------------
async function start() {
  try {
    const h = await api.health();
    $('server-status').textContent = `server ${h.status}`;
  } catch (e) {
    $('server-status').textContent = `server: ${e.message}`;
  }
  try {
    form.setDefaults(await api.defaults());
  } catch (e) {
    $('preset-description').textContent = `Defaults unavailable: ${e.message}`;
  }
  await loadPresets();
  form.clear('solve');
  jobs.load();
  setInterval(() => {
    if (document.visibilityState === 'visible') jobs.load();
  }, 10000);
  document.body.dataset.ready = 'true';
}
start();
