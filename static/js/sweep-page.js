// The sweep page: builds a sweep document from the problem form and the
// chosen axes (or takes a pasted one), submits it, follows its progress and
// refetches the finished points for the map while it runs. The sweep's id is
// in the URL (#/sweep?sweep=ID), so a link or a reload shows the same map.
// It knows the API client and the sweep view; the run of a clicked point
// opens through the controller (the run view's run id pt:SWEEP:INDEX).
export const POINT = 'pt:';

const FINISHED = ['succeeded', 'failed', 'cancelled'];

// Point `index`'s position on each axis of a sweep status body (docs/sweeps.md:
// grid, the first axis slowest; zip, the axes together).
export function coordinates(status, index) {
  const axes = status.axes;
  if (status.mode === 'zip') return axes.map(() => index);
  const at = [];
  for (let a = axes.length - 1; a >= 0; a--) {
    at[a] = index % axes[a].values.length;
    index = Math.floor(index / axes[a].values.length);
  }
  return at;
}

// A new sweep of some points of another (status: its status body, with the
// axes' values and its document): a zip sweep whose axes list those points'
// values, over the same base with another method or K where asked (an axis on
// the method or K takes the new value too).
export function rerunDocument(status, indices, { method = null, iterations = null } = {}) {
  const doc = status.document;
  const base = JSON.parse(JSON.stringify(doc.base));
  base.solver = { ...base.solver };
  if (method) {
    base.solver.method = method;
    // The method's own settings belong to it alone.
    if (method !== 'lbfgsb') delete base.solver.lbfgsb;
  }
  if (iterations != null) base.solver.iterations = iterations;
  const at = indices.map((i) => coordinates(status, i));
  const axes = status.axes.map((a, j) => {
    const given = a.path === '/solver/method' ? method : a.path === '/solver/iterations' ? iterations : null;
    return { path: a.path, values: at.map((c) => given ?? a.values[c[j]]) };
  });
  return { base, axes, mode: 'zip', keep: doc.keep ?? 'summary' };
}

export class SweepPage {
  // root: the page's element; ctx: {spec(): the form's spec, open(run id), writeUrl(push)}.
  // The view's module loads when the page is first shown (the first load's
  // weight stays the run page's).
  constructor(api, root, ctx) {
    Object.assign(this, { api, root, ctx });
    this.view = null;
    this.params = {};
    this.stop = null;
    this.loading = null;
    this.again = false;
  }

  loadView() {
    this.viewLoaded ??= import('./views/sweep-view.js').then(({ SweepView }) => {
      this.bind(new SweepView(this.root));
      this.view.applyUrl(this.params);
    });
    return this.viewLoaded;
  }

  bind(view) {
    this.view = view;
    view.on('submit', (what) => this.submit(what));
    view.on('document', ({ axes }) => view.setDocument(this.document(axes)));
    view.on('cancel', (id) => this.api.deleteSweep(id).catch((e) => view.showErrors([`Cancel failed: ${e.message}`])));
    view.on('open', (id, index) => this.ctx.open(`${POINT}${id}:${index}`));
    view.on('metric', () => this.ctx.writeUrl());
    view.on('csvUrl', (id) => this.api.sweepCsvUrl(id));
    view.on('listMore', () => this.loadList(this.listCursor));
    view.on('rerun', (what) => this.rerun(what));
  }

  // The stored sweeps, a page at a time (GET /sweeps).
  async loadList(cursor = null) {
    try {
      const page = await this.api.sweeps({ limit: 20, cursor });
      this.list = cursor ? [...this.list, ...page.sweeps] : page.sweeps;
      this.listCursor = page.next_cursor;
      this.view.showList(this.list, !!page.next_cursor);
    } catch (e) {
      this.view.showErrors([`Could not list the sweeps: ${e.message}`]);
    }
  }

  // Some points of the sweep shown, again, as a new sweep.
  async rerun({ indices, method, iterations }) {
    const s = this.view.status;
    if (!s?.document) return;
    if (!indices.length) return this.view.showErrors(['No point to re-run in that set.']);
    if (iterations != null && !(Number.isInteger(iterations) && iterations >= 0))
      return this.view.showErrors(['Iterations K: a whole number.']);
    await this.submit({ doc: rerunDocument(s, indices, { method, iterations }) });
  }

  // The page interface the controller uses (views.pages).
  set hidden(v) {
    this.root.hidden = v;
    if (v) this.follow(null);
  }
  urlState() {
    return this.view ? this.view.urlState() : this.params;
  }
  applyUrl({ sweep, metric }) {
    this.params = { sweep, metric };
    this.view?.applyUrl(this.params);
  }
  async enter() {
    await this.loadView();
    if (this.root.hidden) return;
    this.follow(this.view.sweepId);
    this.loadList();
  }

  document(axes) {
    const base = this.ctx.spec();
    // An axis over an optional member the form leaves out (a floor, constraints.n_min):
    // the base gets it at the axis's first value, so the server finds the field to sweep.
    for (const a of axes) {
      const keys = a.path.split('/').slice(1);
      if (keys[0] !== 'constraints' || keys.length !== 2) continue;
      base.constraints = { ...base.constraints };
      base.constraints[keys[1]] ??= a.from;
    }
    return {
      base,
      axes: axes.map((a) => ({ path: a.path, [a.spacing]: [a.from, a.to, a.count] })),
      mode: 'grid',
    };
  }

  async submit({ axes, doc }) {
    const body = doc ?? this.document(axes);
    this.view.showErrors([]);
    try {
      const s = await this.api.submitSweep(body);
      this.restored = s.id; // its document is the form's and the chooser's already
      this.view.setDocument(s.document ?? body, false);
      this.view.applyUrl({ sweep: s.id, metric: this.view.metric });
      this.ctx.writeUrl(true);
      this.follow(s.id);
    } catch (e) {
      const where = (p) => (p ? `${p}: ` : '');
      this.view.showErrors(
        e.errors?.length
          ? e.errors.map((x) => `${where(x.pointer)}${x.message}`)
          : [`Sweep not accepted: ${e.message}`],
      );
    }
  }

  // Follows the sweep `id` (null: none): its full status once (axis values
  // and the document), then the event stream; each progress reloads the points.
  async follow(id) {
    this.stop?.();
    this.stop = null;
    this.followed = id;
    if (!id) return;
    let s;
    try {
      s = await this.api.sweep(id);
    } catch (e) {
      if (this.followed === id) this.view.showStatus(null);
      return;
    }
    if (this.followed !== id) return;
    this.view.showStatus(s);
    // A sweep opened by its link (or from the list): its problem into the form,
    // its axes into the chooser, so Run sweep runs this sweep again.
    if (this.restored !== id && s.document) {
      this.restored = id;
      this.view.restore(s.document);
      this.ctx.fill(s.document.base, `sweep ${id.slice(-6).toLowerCase()}`);
    }
    this.points(id);
    if (FINISHED.includes(s.status) && !s.counts.running) return;
    this.stop = this.api.followSweep(id, {
      onStatus: (body) => {
        if (this.followed !== id) return;
        this.view.showStatus(body);
        this.points(id);
      },
      onEnd: (body) => {
        if (this.followed !== id) return;
        this.view.showStatus(body);
        this.points(id);
        this.loadList(); // its status in the list
      },
    });
  }

  // One table request at a time; a progress event during one asks for another.
  async points(id) {
    this.wanted = id; // the latest asked: what the next request is for
    if (this.loading) {
      this.again = true;
      return;
    }
    this.loading = this.api
      .sweepPoints(id)
      .then((t) => this.followed === id && this.view.showTable(t))
      .catch(() => {})
      .finally(() => {
        this.loading = null;
        if (this.again) {
          this.again = false;
          this.points(this.wanted);
        }
      });
  }

  // A point as a run of the run view: its spec and full result (the point's
  // result link: stored, or solved again to the same numbers).
  async run(runId) {
    const [id, index] = runId.slice(POINT.length).split(':');
    const p = await this.api.sweepPoint(id, Number(index));
    const [result, name] = await Promise.all([this.api.link(p.links.result), this.ctx.nameOf(p.spec)]);
    const sweep = `sweep ${id.slice(-6).toLowerCase()} point ${index}`;
    return {
      id: runId,
      kind: 'solve',
      point: true,
      status: 'succeeded',
      problem: p.spec.problem,
      // What tells it apart (its preset and the axes' values), and where it comes from.
      label: `${name.label} (${sweep})`,
      preset: name.preset,
      edits: name.edits,
      from: sweep,
      spec: p.spec,
      summary: p.summary,
      // As a finished job's status body has it (the run card reads it).
      progress: { iterations: p.spec.solver?.iterations, restarts: 0, iterate: null },
      result,
      history: result.history ?? [],
      fixedPoints: result.regime?.fixed_points ?? [],
    };
  }
}
