// The sweep page: builds a sweep document from the problem form and the
// chosen axes (or takes a pasted one), submits it, follows its progress and
// refetches the finished points for the map while it runs. The sweep's id is
// in the URL (#/sweep?sweep=ID), so a link or a reload shows the same map.
// It knows the API client and the sweep view; the run of a clicked point
// opens through the controller (the run view's run id pt:SWEEP:INDEX).
export const POINT = 'pt:';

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
    if (!this.root.hidden) this.follow(this.view.sweepId);
  }

  document(axes) {
    return {
      base: this.ctx.spec(),
      axes: axes.map((a) => ({ path: a.path, [a.spacing]: [a.from, a.to, a.count] })),
      mode: 'grid',
    };
  }

  async submit({ axes, doc }) {
    const body = doc ?? this.document(axes);
    this.view.showErrors([]);
    try {
      const s = await this.api.submitSweep(body);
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
    this.points(id);
    if (['succeeded', 'failed', 'cancelled'].includes(s.status) && !s.counts.running) return;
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
      },
    });
  }

  // One table request at a time; a progress event during one asks for another.
  async points(id) {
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
          this.points(id);
        }
      });
  }

  // A point as a run of the run view: its spec and full result (the point's
  // result link: stored, or solved again to the same numbers).
  async run(runId) {
    const [id, index] = runId.slice(POINT.length).split(':');
    const p = await this.api.sweepPoint(id, Number(index));
    const result = await this.api.link(p.links.result);
    return {
      id: runId,
      kind: 'solve',
      point: true,
      status: 'succeeded',
      problem: p.spec.problem,
      label: `sweep ${id.slice(-6)} point ${index}`,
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
