// The controller owns the dashboard's state — the runs it knows, the run
// shown, the runs compared, the table's filter and sort, the view — and keeps
// the URL in step with it, so a reload or a link restores the same page.
// Views draw and report; the API client talks to the server; only this file
// knows both.
import { FINISHED, serverSort } from './api.js';
import { nameOf, short, complete, sameSpec, request } from './runs.js';
import { resultCSV, historyCSV } from './export.js';
import { download, fileSafe, toB64url, fromB64url } from './util.js';
import { errText } from './views/run-card.js';
import { POINT } from './sweep-page.js';

const SIM = 'sim:';
const DEFAULT_SORT = '-created';

export class Controller {
  // views: {form, run, compare, table, nav, pages: {name: view}}; router: the URL (router.js).
  constructor(api, views, router) {
    Object.assign(this, { api, views, router });
    this.state = { view: 'run', current: null, compared: [], table: { status: '', q: '', sort: DEFAULT_SORT } };
    this.runs = new Map(); // id -> run (jobs and this page's simulations)
    this.order = []; // job ids as the server lists them, newest first
    this.sims = []; // simulation ids, newest first
    this.cursor = null;
    this.queries = 0; // the table's query changes: a listing asked before one is dropped
    this.specs = new Map(); // job id -> Promise of GET /jobs/{id}/spec
    this.regimes = new Map();
    this.stop = null; // stops following the current job
    this.bind();
  }

  bind() {
    const { form, run, compare, table } = this.views;
    form.on('submit', (spec, task) => (task === 'simulate' ? this.simulate(spec) : this.solve(spec)));
    form.on('preset', (name) => this.choosePreset(name));
    run.on('cancel', (id) =>
      this.api.remove(id).catch((e) => form.summary([{ message: `Cancel failed: ${e.message}` }])),
    );
    run.on('partial', (id) => this.loadResult(this.runs.get(id)));
    run.on('compare', (r) => this.toggleCompare(r.id, !this.state.compared.includes(r.id)));
    run.on('json', (r) => this.downloadResult(r, 'json'));
    run.on('annotate', (id, patch) => this.annotate(id, patch));
    run.on('csv', (r) => this.downloadResult(r, 'csv'));
    run.on('history', (r) => download(`${this.fileOf(r)}-history.csv`, historyCSV(r.history), 'text/csv'));
    compare.on('remove', (id) => this.toggleCompare(id, false));
    compare.on('clear', () => {
      this.state.compared = [];
      this.changed();
    });
    compare.on('open', (id) => this.open(id));
    compare.on('layout', () => this.writeUrl());
    table.on('query', (q) => {
      const was = this.state.table;
      const reload =
        ['status', 'q', 'method', 'verdict', 'ranges'].some((k) => (q[k] ?? '') !== (was[k] ?? '')) ||
        JSON.stringify(serverSort(q.sort)) !== JSON.stringify(serverSort(was.sort));
      this.state.table = q;
      this.writeUrl();
      if (reload) {
        this.order = []; // another query: the rows loaded before are not its answer
        this.cursor = null;
        this.queries++; // nor is a listing of the old one still on its way
        this.loadJobs();
      } else this.renderTable();
    });
    table.on('refresh', () => this.loadJobs());
    table.on('more', () => this.loadJobs(this.cursor));
    table.on('open', (id) => this.open(id));
    table.on('toggle', (id, on) => this.toggleCompare(id, on));
    table.on('delete', (id) => this.remove(id));
    this.router.onChange(() => this.applyUrl(this.router.read()));
  }

  async start() {
    const [health, defaults, presets] = await Promise.allSettled([
      this.api.health(),
      this.api.defaults(),
      this.api.presets(),
    ]);
    const h = health.value;
    this.version = h?.version ?? h?.otoc_version ?? null; // reported by servers that know it
    this.views.nav.status.textContent = h ? `server ${h.status}` : `server: ${health.reason.message}`;
    this.defaults = defaults.value ?? null;
    this.presets = presets.value?.presets ?? [];
    if (!this.defaults || !presets.value)
      this.views.form.summary([{ message: `The server's ${this.defaults ? 'presets' : 'defaults'} are unavailable.` }]);
    this.views.form.setup({ defaults: this.defaults, presets: this.presets });
    // Preset specs name the runs (nameOf); the listing carries them.
    this.presetSpecs = Promise.resolve();
    await this.applyUrl(this.router.read(), true);
    await this.loadJobs();
    setInterval(() => document.visibilityState === 'visible' && this.loadJobs(), 10000);
    document.body.dataset.ready = 'true';
  }

  // ---- the URL ------------------------------------------------------------
  urlParams(view = this.state.view) {
    const { status, q, method, verdict, ranges, sort } = this.state.table;
    const own = this.views.pages[view]?.urlState?.() ?? {};
    return {
      run: this.state.current,
      runs: this.state.compared,
      status,
      q,
      method,
      verdict,
      ranges,
      sort: sort === DEFAULT_SORT ? null : sort,
      ...own,
    };
  }

  writeUrl(push = false) {
    this.router.write(this.state.view, this.urlParams(), push);
    const { nav } = this.views;
    for (const [view, link] of Object.entries(nav.links)) {
      link.href = this.router.href(view, this.urlParams(view));
      link.toggleAttribute('aria-current', view === this.state.view);
      if (view === this.state.view) link.setAttribute('aria-current', 'page');
    }
    nav.count.textContent = this.state.compared.length ? ` (${this.state.compared.length})` : '';
  }

  async applyUrl({ view, params }, first = false) {
    const ids = (params.runs || '').split(',').filter(Boolean);
    this.state.compared = [...new Set(ids)];
    this.state.table = {
      status: params.status || '',
      q: params.q || '',
      method: params.method || '',
      verdict: params.verdict || '',
      ranges: params.ranges || '',
      sort: params.sort || DEFAULT_SORT,
    };
    this.views.table.setState(this.state.table);
    this.views.pages[view].applyUrl?.(params);
    this.show(view);
    const reopen = params.run && params.run !== this.state.current;
    this.writeUrl();
    if (reopen) await this.open(params.run, { fromUrl: true });
    if (!first) this.renderTable();
  }

  // One page of the views in views.pages is shown (the problem panel with the
  // run page); entering one loads what it draws.
  show(view) {
    this.state.view = view;
    document.querySelector('.layout').dataset.view = view;
    for (const [name, page] of Object.entries(this.views.pages)) page.hidden = name !== view;
    // The sweep page sweeps the form's problem, so the form stays.
    this.views.form.root.hidden = view !== 'run' && view !== 'sweep';
    ({ compare: () => this.loadCompare(), sweep: () => this.views.pages.sweep.enter() })[view]?.();
  }

  changed() {
    this.writeUrl();
    this.renderTable();
    this.refreshRun();
    if (this.state.view === 'compare') this.loadCompare();
  }

  // ---- runs -----------------------------------------------------------------
  jobRun(body) {
    let r = this.runs.get(body.id);
    if (!r) {
      r = {
        id: body.id,
        kind: 'solve',
        label: body.problem,
        preset: null,
        edits: [],
        spec: null,
        history: [],
        result: null,
        restart: null,
        fixedPoints: [],
      };
      this.runs.set(body.id, r);
    }
    // A status body: status, problem, created_at, attempts, progress, summary, error.
    for (const k of [
      'status',
      'problem',
      'created_at',
      'started_at',
      'finished_at',
      'attempts',
      'progress',
      'summary',
      'error',
    ])
      if (k in body) r[k] = body[k];
    // A status body leaves out the annotation's members that are not set.
    r.name = body.name ?? null;
    r.notes = body.notes ?? null;
    r.tags = body.tags ?? [];
    return r;
  }

  // PATCH a job's name, notes or tags; the run shows the server's answer.
  async annotate(id, patch) {
    try {
      this.jobRun(await this.api.annotate(id, patch));
      this.refreshRun();
      this.renderTable();
    } catch (e) {
      this.views.run.annotationError(e);
    }
  }

  name(r) {
    Object.assign(r, nameOf(r.spec, this.presets, this.defaults));
    if (!r.label) r.label = r.problem;
  }

  // The form filled from a spec (a stored sweep's base), with the preset it is near.
  async fillForm(spec, from) {
    const n = await this.nameOf(spec);
    this.views.form.fill(spec, 'solve', n.preset, from);
  }

  // A spec's name (runs.js nameOf), once the presets' specs are in.
  async nameOf(spec) {
    await this.presetSpecs;
    return nameOf(spec, this.presets, this.defaults);
  }

  // The spec as the server solved it (immutable, so asked once per job).
  specOf(r) {
    if (r.kind === 'simulate' || r.spec) return Promise.resolve(r.spec);
    if (!this.specs.has(r.id))
      this.specs.set(
        r.id,
        Promise.all([this.api.spec(r.id), this.presetSpecs]).then(
          ([spec]) => {
            r.spec = spec;
            this.name(r);
            this.tableSoon(); // its parameter columns and name
            return spec;
          },
          () => null,
        ),
      );
    return this.specs.get(r.id);
  }

  // A simulation's id says its spec: a preset's name, or the spec itself.
  simId(spec) {
    const p = this.presets.find((q) => q.kind === 'simulate' && q.spec && sameSpec(q.spec, spec, this.defaults));
    return SIM + (p ? p.name : toB64url(JSON.stringify(spec)));
  }
  simSpec(id) {
    const key = id.slice(SIM.length);
    const p = this.presets.find((q) => q.name === key);
    if (p) return p.spec ?? this.api.preset(p.name).then((x) => (p.spec = x.spec));
    return JSON.parse(fromB64url(key));
  }

  async runSimulation(spec, id = this.simId(spec)) {
    const result = await this.api.simulate(spec);
    await this.presetSpecs;
    const r = {
      id,
      kind: 'simulate',
      status: 'succeeded',
      spec,
      result,
      fixedPoints: result.regime.fixed_points,
      history: [],
    };
    r.problem = null;
    r.fullSpec = complete(spec, this.defaults); // for the spec diff, as complete as a job's GET /spec
    this.name(r);
    this.runs.set(id, r);
    this.sims = [id, ...this.sims.filter((s) => s !== id)];
    return r;
  }

  // A page of the run table's query: the first (a refresh: rows loaded before
  // with "More" stay, below the new first page) or the one after `cursor`.
  async loadJobs(cursor) {
    const sorted = !!serverSort(this.state.table.sort);
    const query = this.queries;
    let page;
    try {
      // A refresh of a sorted query asks again for as many rows as are shown.
      const limit = !cursor && sorted ? Math.min(1000, Math.max(50, this.order.length)) : 50;
      page = await this.api.runsPage(this.state.table, { limit, cursor });
    } catch (e) {
      this.views.table.count.textContent = `Could not list jobs: ${e.message}`;
      return;
    }
    await this.presetSpecs; // the names come from the presets' specs
    // A periodic refresh of the query before the last change, answered after it.
    if (query !== this.queries) return;
    const ids = page.jobs.map((b) => {
      const r = this.jobRun(b);
      if (b.spec && !r.spec) {
        r.spec = b.spec;
        this.specs.set(r.id, Promise.resolve(b.spec));
        this.name(r);
      }
      return r.id;
    });
    if (cursor) {
      this.order = [...this.order, ...ids.filter((id) => !this.order.includes(id))];
      this.cursor = page.next_cursor;
    } else if (sorted) {
      this.order = ids;
      this.cursor = page.next_cursor;
    } else {
      // Ids sort by creation time: what was loaded past the new first page stays.
      const last = ids.at(-1);
      const tail = page.next_cursor && last ? this.order.filter((id) => id < last && !ids.includes(id)) : [];
      this.order = [...ids, ...tail];
      this.cursor = tail.length ? this.cursor : page.next_cursor;
    }
    this.renderTable();
  }

  // One render for a burst of changes (the specs of a page of jobs arriving).
  tableSoon() {
    if (this.tableFrame) return;
    this.tableFrame = requestAnimationFrame(() => {
      this.tableFrame = null;
      this.renderTable();
    });
  }

  renderTable() {
    // The server filters the jobs; the page's simulations have no method
    // filter or verdict to pass, and the table searches them itself.
    const { status, method, verdict, ranges } = this.state.table;
    const sims =
      method || verdict || ranges ? [] : this.sims.filter((id) => !status || this.runs.get(id)?.status === status);
    const rows = [...sims, ...this.order].map((id) => this.runs.get(id)).filter(Boolean);
    const paperJ = (r) => (r.preset && !r.edits?.length ? r.preset.published_J : null);
    this.views.table.render(rows, {
      compared: this.state.compared,
      current: this.state.current,
      more: !!this.cursor,
      paperJ,
    });
  }

  refreshRun() {
    const r = this.runs.get(this.state.current);
    if (r) this.views.run.card(r, { compared: this.state.compared.includes(r.id), version: this.version });
  }

  fileOf(r) {
    return r.kind === 'solve' ? `${fileSafe(r.label)}-${short(r.id)}` : fileSafe(r.label);
  }

  // ---- the form -------------------------------------------------------------
  async choosePreset(name) {
    const { form } = this.views;
    const p = this.presets.find((q) => q.name === name);
    if (!p) {
      form.form.clear('solve');
      form.setPreset(null);
      return;
    }
    try {
      if (!p.spec) p.spec = (await this.api.preset(p.name)).spec;
      form.fill(p.spec, p.kind, p);
    } catch (e) {
      form.summary([{ message: `Could not load ${p.name}: ${e.message}` }]);
    }
  }

  regimeOf(game) {
    const key = JSON.stringify(game);
    if (!this.regimes.has(key))
      this.regimes.set(
        key,
        this.api.regime(game).catch((e) => {
          this.regimes.delete(key);
          throw e;
        }),
      );
    return this.regimes.get(key);
  }

  // A preset's overrides are the form's spec: their errors are the form's fields.
  failed(e) {
    this.views.form.showErrors(
      (e.errors || []).map((x) => ({ ...x, pointer: x.pointer?.replace(/^\/overrides(?=\/|$)/, '') })),
      `${e.body?.title || 'Request failed'}${e.body?.detail ? `: ${e.body.detail}` : ''}`,
    );
  }

  async solve(spec) {
    const { form } = this.views;
    form.busy = true;
    // Whatever of the shown run is still arriving is not drawn over the new one.
    const shown = this.state.current;
    this.state.current = null;
    let st;
    try {
      st = await this.api.submit(request(spec, nameOf(spec, this.presets, this.defaults).preset));
    } catch (e) {
      this.state.current = shown;
      return this.failed(e);
    } finally {
      form.busy = false;
    }
    const r = this.jobRun(st);
    r.spec = null;
    // Named from the submitted spec at once; the server's (complete) spec follows.
    Object.assign(r, nameOf(spec, this.presets, this.defaults));
    this.order = [r.id, ...this.order.filter((id) => id !== r.id)];
    // The server's spec (for the details and the diff) is asked with the result, not now: the
    // solve and its result would share the server with it.
    // The stream first: it connects while the page draws below (its events
    // are handled after this task, once the run view has started).
    this.state.current = r.id;
    this.follow(r);
    this.show('run');
    this.writeUrl(true);
    this.views.run.start(r);
    this.refreshRun();
    this.renderTable();
    this.views.run.reveal();
  }

  async simulate(spec) {
    const { form, run } = this.views;
    form.busy = true;
    this.stop?.();
    try {
      const r = await this.runSimulation(spec);
      this.state.current = r.id;
      this.writeUrl(true);
      run.start(r);
      run.reveal();
      this.refreshRun();
      run.draw(r);
      this.renderTable();
    } catch (e) {
      this.failed(e);
    } finally {
      form.busy = false;
    }
  }

  // ---- following a job --------------------------------------------------------
  follow(r) {
    this.stop?.();
    const mine = () => this.state.current === r.id;
    const live = () => {
      if (!mine()) return;
      this.refreshRun();
      this.views.run.history(r);
    };
    const add = (it) => {
      const i = r.history.findIndex((h) => h.k === it.k);
      if (i >= 0) r.history[i] = it;
      else {
        r.history.push(it);
        r.history.sort((a, b) => a.k - b.k);
      }
    };
    this.stop = this.api.follow(r.id, {
      onStatus: (st) => {
        // Polling sees a restart only as the count growing: the history is abandoned.
        if (st.progress.restarts > (r.progress?.restarts ?? 0)) r.history = [];
        this.jobRun(st);
        if (st.progress.iterate) add(st.progress.iterate);
        live();
      },
      onIterate: (it) => {
        if (r.status === 'queued') r.status = 'running';
        r.progress = { ...r.progress, iterate: it };
        add(it);
        live();
      },
      // u_0's states, drawn until the result's replace them.
      onStates: (states) => {
        r.preview = states;
        if (mine() && !r.result?.trajectory) this.views.run.preview(r);
      },
      onRestart: (x) => {
        r.restart = x;
        r.preview = null; // the new attempt's come next
        r.progress = { ...r.progress, restarts: r.progress.restarts + 1, iterate: null };
        r.history = [];
        live();
      },
      onEnd: (st) => {
        if (!st) {
          if (mine()) this.views.run.message('The job was deleted.');
          return this.loadJobs();
        }
        this.jobRun(st);
        if (mine()) this.ended(r);
        this.renderTable();
      },
    });
  }

  // What a finished job shows: its result; a cancelled job offers its best control so far.
  ended(r) {
    this.refreshRun();
    if (r.status === 'succeeded') return this.loadResult(r);
    this.views.run.message(
      r.status === 'cancelled'
        ? 'Cancelled: "Load partial result" shows the best control found so far.'
        : `Job ${r.status}${r.error ? `: ${errText(r.error)}` : ''}.`,
    );
  }

  // A result part, retried briefly: 404/409 while the server stores the result,
  // and a dropped connection (a keep-alive closed as it was reused).
  async part(promiseFn) {
    for (let attempt = 0; ; attempt++) {
      try {
        return await promiseFn();
      } catch (e) {
        if (attempt >= 10 || ![0, 404, 409].includes(e.status)) throw e; // 0: the connection dropped
        await new Promise((res) => setTimeout(res, 200));
      }
    }
  }

  // The parts of a job's result the plots draw, each drawn as it arrives
  // (draw: into the run view while the run is current).
  loadResult(r, draw = true) {
    if (r.loaded) return r.loaded.then(() => draw && this.state.current === r.id && this.views.run.draw(r));
    r.result = r.result ?? {};
    r.loading = true;
    const show = () => {
      if (!draw || this.state.current !== r.id) return;
      this.refreshRun();
      if (r.result.trajectory) this.views.run.draw(r);
    };
    // u_0's states, when the stream brought them, stay until the result's replace them.
    if (draw) this.views.run.message('Loading the result…', r.preview ? ['phase', 'control'] : undefined);
    const fetchPart = (name) =>
      this.part(() => this.api.resultPart(r.id, name)).then((p) => {
        Object.assign(r.result, p);
        if (p.history) r.history = p.history;
        if (p.trajectory) r.preview = null; // u_0's states: replaced
        show();
      });
    const each = [fetchPart('main').then(() => fetchPart('after'))];
    r.loaded = Promise.all(each)
      .then(() => this.specOf(r))
      .then((spec) => {
        // The card's Method is the spec's, which comes after the result.
        if (draw && this.state.current === r.id) this.refreshRun();
        return spec && this.regimeOf(spec.game);
      })
      .then((reg) => {
        if (reg) r.fixedPoints = reg.fixed_points;
        if (draw && this.state.current === r.id) this.views.run.phase(r); // only the phase plot marks them
      })
      .catch((e) => {
        r.loaded = null;
        if (draw && this.state.current === r.id) this.views.run.message(`No result: ${e.message}`);
      })
      .finally(() => (r.loading = false));
    return r.loaded;
  }

  // ---- opening, comparing, deleting -----------------------------------------------
  // A run by id: a job (asked from the server if unknown) or a simulation from its id.
  async runById(id) {
    if (this.runs.has(id)) return this.runs.get(id);
    if (id.startsWith(SIM)) {
      await this.presetSpecs;
      return this.runSimulation(await this.simSpec(id), id);
    }
    if (id.startsWith(POINT)) {
      // A sweep's point: the sweep page knows its spec and result link.
      const r = await this.views.pages.sweep.run(id);
      this.runs.set(id, r);
      return r;
    }
    return this.jobRun(await this.api.job(id));
  }

  async open(id, { fromUrl = false } = {}) {
    const { run, form } = this.views;
    this.stop?.();
    this.state.current = id;
    if (!fromUrl) {
      this.show('run');
      this.writeUrl(true);
    }
    let r;
    try {
      r = await this.runById(id);
    } catch (e) {
      run.start({ kind: 'solve' });
      run.message(`Cannot open run ${id}: ${e.message}`);
      return;
    }
    if (this.state.current !== id) return;
    run.start(r);
    if (!fromUrl) run.reveal();
    this.refreshRun();
    this.renderTable();
    const spec = await this.specOf(r);
    if (spec)
      form.fill(
        spec,
        r.kind === 'simulate' ? 'simulate' : 'solve',
        r.preset,
        r.from ?? (r.kind === 'solve' ? `job ${short(r.id)}` : null),
      );
    if (r.kind === 'simulate' || r.point) return run.draw(r);
    if (FINISHED.has(r.status)) {
      if (r.status === 'succeeded' || r.result?.trajectory) await this.loadResult(r);
      else this.ended(r);
    } else {
      run.history(r);
      run.message('Solving…');
      this.follow(r);
    }
    run.root.focus({ preventScroll: true });
  }

  toggleCompare(id, on) {
    const c = this.state.compared.filter((x) => x !== id);
    this.state.compared = on ? [...c, id] : c;
    this.changed();
  }

  // The compared runs with their results, drawn as they arrive.
  async loadCompare() {
    const ids = this.state.compared,
      view = this.views.compare;
    view.root.dataset.loaded = 'false';
    const draw = () => {
      if (this.state.view !== 'compare' || this.state.compared !== ids) return;
      view.render(ids.map((id) => this.runs.get(id) ?? { id, label: short(id), status: 'loading', loading: true }));
    };
    draw();
    await Promise.all(
      ids.map(async (id) => {
        try {
          const r = await this.runById(id);
          await this.specOf(r);
          if (r.kind === 'solve' && (r.status === 'succeeded' || r.status === 'cancelled'))
            await this.loadResult(r, false);
        } catch {
          /* shown as without result */
        }
      }),
    );
    draw();
    if (this.state.compared === ids) view.root.dataset.loaded = 'true';
  }

  async remove(id) {
    const r = this.runs.get(id);
    if (r?.kind === 'solve') {
      try {
        await this.api.remove(id);
      } catch (e) {
        this.views.form.summary([{ message: `Delete failed: ${e.message}` }]);
      }
      if (!FINISHED.has(r.status)) return this.loadJobs(); // cancelled, not deleted
    }
    this.runs.delete(id);
    this.specs.delete(id);
    this.sims = this.sims.filter((x) => x !== id);
    this.order = this.order.filter((x) => x !== id);
    this.state.compared = this.state.compared.filter((x) => x !== id);
    this.changed();
  }

  // The whole result (with the costates) for the downloads.
  async downloadResult(r, what) {
    const res = r.kind === 'simulate' ? r.result : await this.api.result(r.id);
    if (what === 'json')
      download(`${this.fileOf(r)}-result.json`, JSON.stringify({ ...res, spec: r.spec }, null, 1), 'application/json');
    else download(`${this.fileOf(r)}-trajectory.csv`, resultCSV(res), 'text/csv');
  }
}
