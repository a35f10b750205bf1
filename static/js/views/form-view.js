// The problem panel: the preset picker (choosing one fills the form), the
// spec form, the spec as JSON, Solve, and the regime map that follows the
// form's game. It tells what the form holds: a preset as published, or what
// was changed from it.
import { SpecForm } from '../form.js';
import { RegimeMap } from '../regime.js';
import { el, fmt, clone } from '../util.js';
import { nameOf } from '../runs.js';

const $ = (id) => document.getElementById(id);

export class FormView {
  // regimeOf(game) -> Promise of the POST /regime answer (the controller's, cached).
  constructor(root, regimeCard, regimeOf) {
    this.root = root;
    this.handlers = {};
    this.regimeOf = regimeOf;
    this.presets = [];
    this.defaults = null;
    this.loaded = null; // the preset the form was filled from
    this.picker = $('preset');
    this.describe = $('preset-description');
    this.map = new RegimeMap(regimeCard, { onPick: (A0) => this.pickA0(A0) });
    this.form = new SpecForm($('form-fields'), () => this.changed());
    this.picker.addEventListener('change', () => this.handlers.preset?.(this.picker.value));
    $('apply-json').addEventListener('click', () => this.applyJSON());
    $('reset-form').addEventListener('click', () => {
      this.form.clear();
      this.summary([]);
      this.setPreset(null);
    });
    $('spec-form').addEventListener('submit', (ev) => {
      ev.preventDefault();
      const { spec, errors } = this.form.read();
      if (errors.length) return this.showErrors(errors, 'Some fields cannot be read');
      this.form.clearErrors();
      this.summary([]);
      this.handlers.submit?.(spec, this.form.task);
    });
    this.regimeSeq = 0;
  }

  // on('submit' | 'preset', fn)
  on(name, fn) {
    this.handlers[name] = fn;
  }

  setup({ defaults, presets }) {
    this.defaults = defaults;
    this.presets = presets;
    if (defaults) this.form.setDefaults(defaults);
    for (const [kind, label] of [
      ['solve', 'Control problems (paper figures)'],
      ['simulate', 'Simulations (figure 3)'],
    ]) {
      const ps = presets.filter((p) => p.kind === kind);
      if (ps.length)
        this.picker.append(el('optgroup', { label }, ...ps.map((p) => el('option', { value: p.name }, p.name))));
    }
    this.form.clear('solve');
  }

  set busy(v) {
    $('submit').disabled = v;
  }

  // Fill the form from a spec; preset: the preset it is (or null); from: the run
  // it came from, said when no preset is near it.
  fill(spec, task, preset = null, from = null) {
    this.summary([]);
    this.form.fill(clone(spec), task);
    this.setPreset(preset, from);
  }

  setPreset(p, from = null) {
    this.loaded = p;
    this.from = from;
    this.picker.value = p ? p.name : '';
    this.changed();
  }

  applyJSON() {
    try {
      const spec = JSON.parse($('spec-json').value);
      this.form.fill(spec, 'model' in spec && !('problem' in spec) ? 'simulate' : 'solve');
      this.summary([]);
    } catch (e) {
      this.summary([{ message: `JSON: ${e.message}` }]);
    }
  }

  pickA0(A0) {
    const { spec } = this.form.read();
    this.form.fill({ ...spec, game: { ...spec.game, A0 } }, this.form.task);
  }

  // The form changed: the JSON box, the button's word, the description, the map.
  changed() {
    if (!this.form) return; // still being built
    const { spec } = this.form.read();
    $('spec-json').value = JSON.stringify(spec, null, 2);
    $('submit').textContent = this.form.task === 'simulate' ? 'Simulate' : 'Solve';
    this.describePreset(spec);
    // The map needs A1 and theta for every pixel: the form's, else the server's defaults.
    const def = this.form.defaultSpec()?.game;
    this.map.update({ A0: spec.game.A0, A1: spec.game.A1 ?? def?.A1, theta: spec.game.theta ?? def?.theta });
    clearTimeout(this.regimeTimer);
    const label = this.map.label;
    this.regimeTimer = setTimeout(() => this.updateRegime(spec.game, label), 250);
  }

  // The preset the form holds, as published or with what was changed.
  describePreset(spec) {
    const p = this.loaded,
      box = this.describe;
    if (!p) {
      delete box.dataset.preset;
      box.textContent = this.from
        ? `Filled from ${this.from}, which no preset is within three changes of.`
        : 'A blank problem: empty fields take the defaults shown.';
      return;
    }
    box.dataset.preset = p.name;
    const { edits } = nameOf(spec, [p], this.defaults);
    const d = p.description.replace(/[.!?]?$/, '.');
    const paper = p.published_J != null ? ` Paper: J = ${p.published_J}.` : '';
    box.dataset.edited = edits.length ? 'true' : 'false';
    box.textContent = edits.length
      ? `Edited from ${p.name}: ${edits.map((e) => `${e.ptr} = ${JSON.stringify(e.value) ?? 'default'}`).join('; ')}. (${d})`
      : `${d}${paper}`;
  }

  // The form's game in the server's words: label, outcome, fixed points.
  async updateRegime(game, mapLabel) {
    const seq = ++this.regimeSeq;
    if (!Array.isArray(game.A0)) return this.map.setStatus('Enter A0 to classify the game.');
    try {
      const r = await this.regimeOf(game);
      if (seq !== this.regimeSeq) return; // a newer request is on its way
      // The map's own classifier must agree with the core's wherever it is asked.
      if (mapLabel && mapLabel !== r.label)
        console.error(`regime map: ${mapLabel} at A0 = ${game.A0}, the server says ${r.label}`);
      const fps = r.fixed_points.map((p) => `(${fmt(p.x, 3)}, ${fmt(p.n, 3)}) ${p.kind}`);
      this.map.setStatus(`A0 is ${r.label}: ${r.outcome}. Fixed points: ${fps.join('; ')}.`);
    } catch (e) {
      if (seq !== this.regimeSeq) return;
      this.map.setStatus(`Regime: ${e.errors?.map((x) => `${x.pointer} ${x.message}`).join('; ') || e.message}`);
    }
  }

  summary(errors) {
    const box = $('form-errors');
    box.hidden = !errors.length;
    box.replaceChildren(
      ...errors.map((e) => el('span', { class: 'err-line' }, e.pointer ? `${e.pointer}: ${e.message}` : e.message)),
    );
  }

  // errors: [{pointer, message}] (the API's or the form's); title: what failed.
  showErrors(errors, title) {
    const rest = this.form.showErrors(errors);
    const msg = [];
    if (title) msg.push({ message: `${title}${errors.length > rest.length ? ' — see the marked fields.' : ''}` });
    this.summary([...msg, ...rest]);
  }
}
