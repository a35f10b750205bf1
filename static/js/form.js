// The spec form: renders GROUPS, turns the inputs into a spec (leaving empty
// fields out so the server's defaults apply), fills them from a spec, and shows
// the API's field errors next to the field their JSON pointer names.
import { GROUPS, ALL_FIELDS, shown, placeholder, isRequired, defaultOf, defaultSpec } from './fields.js';
import { el, getPtr, setPtr, clone } from './util.js';

const idOf = (ptr) => 'f' + ptr.replace(/\//g, '-');

export class SpecForm {
  constructor(root, onChange) {
    this.root = root;
    this.onChange = onChange;
    this.extras = {}; // spec members the form has no input for (kept as loaded)
    this.task = 'solve';
    this.defaults = null; // GET /defaults, once loaded (setDefaults)
    this.render();
  }

  render() {
    const task = el(
      'div',
      { class: 'field' },
      el('label', { for: 'f-task' }, 'Task'),
      (this.taskSelect = el(
        'select',
        { id: 'f-task' },
        el('option', { value: 'solve' }, 'Solve a control problem'),
        el('option', { value: 'simulate' }, 'Simulate without control'),
      )),
    );
    this.taskSelect.addEventListener('change', () => {
      this.task = this.taskSelect.value;
      this.refresh();
    });
    this.groupEls = [];
    const groups = GROUPS.map((g) => {
      const fs = el('fieldset', { class: `group group-${g.id}` }, el('legend', {}, g.title));
      if (g.id === 'task') fs.append(task);
      for (const f of g.fields) fs.append(f.type === 'matrix' ? this.matrix(f) : this.field(f));
      this.groupEls.push([g, fs]);
      return fs;
    });
    this.root.replaceChildren(...groups);
    this.root.addEventListener('input', () => this.changed());
    this.root.addEventListener('change', () => this.changed());
    this.refresh();
  }

  field(f) {
    const id = idOf(f.ptr);
    const input =
      f.type === 'select'
        ? el('select', { id }, ...f.options.map((o) => el('option', { value: o }, o)))
        : f.type === 'json'
          ? el('textarea', { id, rows: 2, spellcheck: 'false' })
          : el('input', { id, type: 'text', inputmode: 'decimal', autocomplete: 'off', spellcheck: 'false' });
    const describedBy = [id + '-err'];
    const wrap = el(
      'div',
      { class: 'field', 'data-ptr': f.ptr, 'data-optional': f.optional ? 'true' : null },
      el('label', { for: id }, f.label, (f.star = star())),
      input,
    );
    f.errEl = el('p', { id: id + '-err', class: 'field-error', hidden: '' });
    wrap.append(f.errEl);
    if (f.hint) {
      wrap.append(el('small', { id: id + '-hint', class: 'hint' }, f.hint));
      describedBy.unshift(id + '-hint');
    }
    input.setAttribute('aria-describedby', describedBy.join(' '));
    f.input = input;
    f.wrap = wrap;
    return wrap;
  }

  matrix(f) {
    const id = idOf(f.ptr);
    const fs = el(
      'fieldset',
      { class: 'field matrix', 'data-ptr': f.ptr, 'aria-describedby': id + '-err' },
      el('legend', {}, f.label, (f.star = star())),
    );
    const grid = el('div', { class: 'cells' });
    for (const c of f.cells) {
      const cid = idOf(c.ptr);
      c.input = el('input', {
        id: cid,
        type: 'text',
        inputmode: 'decimal',
        autocomplete: 'off',
        'aria-describedby': id + '-err',
        title: c.hint,
      });
      c.wrap = el(
        'div',
        { class: 'cell', 'data-ptr': c.ptr },
        el('label', { for: cid }, c.label, el('span', { class: 'sr-only' }, ` (${c.hint})`)),
        c.input,
      );
      grid.append(c.wrap);
    }
    f.errEl = el('p', { id: id + '-err', class: 'field-error', hidden: '' });
    f.wrap = fs;
    fs.append(grid, f.errEl);
    return fs;
  }

  ctx() {
    const v = (p) => ALL_FIELDS.find((f) => f.ptr === p).input.value;
    return {
      task: this.task,
      problem: v('/problem'),
      model: v('/model'),
      guess: v('/solver/initial_guess/type'),
      starts: !!v('/solver/starts').trim(),
    };
  }

  setDefaults(defaults) {
    this.defaults = defaults;
    this.refresh();
  }

  // The server's complete spec for the current problem or model (null until loaded).
  defaultSpec() {
    return defaultSpec(this.defaults, this.ctx());
  }

  refresh() {
    const ctx = this.ctx(),
      d = this.defaults;
    for (const [g, fs] of this.groupEls) {
      fs.hidden = !shown(g, ctx);
      for (const f of g.fields) {
        f.wrap.hidden = !shown(f, ctx);
        f.star.hidden = f.optional || !isRequired(d, ctx, f.ptr);
        if (f.type === 'matrix') for (const c of f.cells) c.input.placeholder = String(defaultOf(d, ctx, c.ptr) ?? '');
        else if (f.type !== 'select') f.input.placeholder = f.optional ? 'optional' : placeholder(d, ctx, f);
      }
    }
    this._ctxKey = JSON.stringify(ctx);
    this.onChange && this.onChange();
  }

  changed() {
    if (this._ctxKey !== JSON.stringify(this.ctx())) this.refresh();
    else this.onChange && this.onChange();
  }

  visibleFields() {
    const ctx = this.ctx();
    const groupOf = (f) =>
      GROUPS.find((g) => g.fields.includes(f) || g.fields.some((m) => m.cells && m.cells.includes(f)));
    return ALL_FIELDS.filter((f) => {
      const g = groupOf(f);
      if (!shown(g, ctx)) return false;
      const parent = g.fields.find((m) => m.cells && m.cells.includes(f));
      return shown(parent || f, ctx);
    });
  }

  // Returns {spec, errors}: errors are the client's own (unparsable numbers).
  read() {
    const spec = clone(this.extras[this.task] || {});
    const errors = [];
    for (const f of this.visibleFields()) {
      if (f.type === 'matrix') {
        const vals = f.cells.map((c) => c.input.value.trim());
        if (vals.every((v) => v === '')) continue;
        const arr = vals.map((v, i) => {
          const def = defaultOf(this.defaults, this.ctx(), f.cells[i].ptr);
          if (v === '' && def !== undefined) return def;
          if (v === '') {
            errors.push({ pointer: f.cells[i].ptr, message: 'enter a number (all four entries are needed)' });
            return null;
          }
          const x = Number(v);
          if (!Number.isFinite(x)) errors.push({ pointer: f.cells[i].ptr, message: `"${v}" is not a number` });
          return x;
        });
        setPtr(spec, f.ptr, arr);
        continue;
      }
      if (f.ptr.match(/\/A[01]\/\d$/)) continue;
      const raw = f.input.value.trim();
      if (raw === '') continue;
      if (f.type === 'select') {
        setPtr(spec, f.ptr, raw);
        continue;
      }
      if (f.type === 'json') {
        try {
          setPtr(spec, f.ptr, JSON.parse(raw));
        } catch {
          errors.push({ pointer: f.ptr, message: 'not JSON' });
          setPtr(spec, f.ptr, raw);
        }
        continue;
      }
      const x = Number(raw);
      if (!Number.isFinite(x)) errors.push({ pointer: f.ptr, message: `"${raw}" is not a number` });
      setPtr(spec, f.ptr, Number.isFinite(x) ? x : raw);
    }
    // Always send the required objects, so the server names the missing fields inside.
    if (!spec.game) spec.game = {};
    if (!spec.initial) spec.initial = {};
    return { spec, errors };
  }

  // Fill the inputs from a spec; members without an input are kept as extras.
  fill(spec, task = 'solve') {
    this.task = task;
    this.taskSelect.value = task;
    const extras = clone(spec);
    for (const f of ALL_FIELDS) {
      if (f.type === 'matrix') {
        const arr = getPtr(spec, f.ptr);
        f.cells.forEach((c, i) => {
          c.input.value = Array.isArray(arr) && arr[i] != null ? String(arr[i]) : '';
        });
        deletePtr(extras, f.ptr);
        continue;
      }
      if (f.ptr.match(/\/A[01]\/\d$/)) continue;
      const v = getPtr(spec, f.ptr);
      // The task's selects come first, so the context is known when the others are filled.
      if (f.type === 'select') f.input.value = v ?? defaultOf(this.defaults, this.ctx(), f.ptr) ?? f.options[0];
      else f.input.value = v == null ? '' : f.type === 'json' ? JSON.stringify(v) : String(v);
      deletePtr(extras, f.ptr);
    }
    this.extras = { [task]: prune(extras) };
    this.clearErrors();
    this.refresh();
  }

  clear(task = this.task) {
    this.fill(task === 'solve' ? { problem: this.ctx().problem } : { model: 'game' }, task);
  }

  clearErrors() {
    for (const f of ALL_FIELDS) {
      if (f.input) f.input.removeAttribute('aria-invalid');
      if (f.errEl) {
        f.errEl.hidden = true;
        f.errEl.textContent = '';
      }
    }
  }

  // errors: [{pointer, message}]. Each goes next to the field its pointer (or the
  // nearest enclosing pointer) names; the rest are returned for a summary.
  showErrors(errors) {
    this.clearErrors();
    const unplaced = [];
    let first = null;
    for (const e of errors) {
      const f = this.fieldFor(e.pointer || '');
      if (!f) {
        unplaced.push(e);
        continue;
      }
      const target = f.errEl ? f : ALL_FIELDS.find((m) => m.cells && m.cells.includes(f));
      const cell = f.errEl ? null : f;
      // Inside the starts (/solver/starts/1/value) the message says where.
      const sub = e.pointer?.startsWith(f.ptr + '/') ? `${e.pointer.slice(f.ptr.length + 1)}: ` : '';
      const label = cell ? `${cell.label}: ` : sub;
      target.errEl.hidden = false;
      target.errEl.append(el('span', {}, label + e.message));
      (cell || target).input?.setAttribute('aria-invalid', 'true');
      if (target.cells && !cell) target.cells.forEach((c) => c.input.setAttribute('aria-invalid', 'true'));
      first = first || (cell || target.cells?.[0] || target).input;
    }
    if (first) first.focus();
    return unplaced;
  }

  // The field a pointer names, or the field that holds it (a cell of A0, the
  // initial guess for /solver/initial_guess/...). A pointer to a member the form
  // has no input for (an unknown field in the JSON) belongs to no field: it is
  // returned for the summary instead of marking a neighbour.
  fieldFor(pointer) {
    const visible = this.visibleFields();
    for (let p = pointer; p; p = p.slice(0, p.lastIndexOf('/'))) {
      const f = visible.find((m) => m.ptr === p || (p === '/solver/initial_guess' && m.ptr === p + '/type'));
      if (f) return f;
    }
    return null;
  }
}

const star = () => el('span', { class: 'req', title: 'required', hidden: '' }, ' *');

function deletePtr(obj, ptr) {
  const keys = ptr.split('/').slice(1);
  let o = obj;
  for (const k of keys.slice(0, -1)) {
    if (!o || typeof o !== 'object') return;
    o = o[k];
  }
  if (o && typeof o === 'object') delete o[keys[keys.length - 1]];
}

function prune(o) {
  if (!o || typeof o !== 'object' || Array.isArray(o)) return o;
  for (const k of Object.keys(o)) {
    o[k] = prune(o[k]);
    if (o[k] && typeof o[k] === 'object' && !Array.isArray(o[k]) && !Object.keys(o[k]).length) delete o[k];
  }
  return o;
}
