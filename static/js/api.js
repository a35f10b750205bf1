// The one client of otoc-server's REST API (api/v1, relative to the page).
// Every response shape the dashboard reads is the documented one
// (server/README.md, GET /api/v1/openapi.json); nothing is normalised here.

// An error answer (application/problem+json): status, title, detail, errors[].
export class ApiError extends Error {
  constructor(status, body) {
    super(body?.detail || body?.title || `HTTP ${status}`);
    this.status = status;
    this.body = body || {};
    this.errors = Array.isArray(body?.errors) ? body.errors : [];
  }
}

export const FINISHED = new Set(['succeeded', 'failed', 'cancelled']);

// crypto.randomUUID needs a secure context; getRandomValues works on plain http too.
const randomKey = () =>
  [...crypto.getRandomValues(new Uint8Array(16))].map((b) => b.toString(16).padStart(2, '0')).join('');

const enc = encodeURIComponent;

// What the plots draw, in two requests: the result without the costates
// (nothing plots them), then the continuation after T_f. (Measured on a busy
// 2-core machine: the server parses the stored result once per request, so
// more, smaller requests in parallel arrive later, not sooner.)
const PARTS = {
  main: { exclude: ['trajectory.lambda', 'after'] },
  after: { fields: ['after'] },
};

// The run table's columns the server sorts by (GET /jobs?sort=pointer), as
// pointers into a job's spec or its summary; the default is newest first.
const SORT_POINTERS = {
  J: '/summary/J',
  theta_end: '/summary/theta',
  time: '/summary/solve_ms',
  theta: '/game/theta',
  C2: '/objective/C2',
  u_max: '/control/u_max',
};
// The run table's ranges (GET /jobs?range=pointer:min:max).
const RANGE_POINTERS = { theta: '/game/theta', C2: '/objective/C2', u_max: '/control/u_max', J: '/summary/J' };
export function serverSort(sort = '') {
  const pointer = SORT_POINTERS[sort.replace(/^-/, '')];
  return pointer ? { pointer, order: sort.startsWith('-') ? 'desc' : 'asc' } : null;
}

export class Api {
  constructor(base) {
    this.base = base;
  }

  async call(method, path, body, headers = {}) {
    const init = { method, headers: { Accept: 'application/json', ...headers } };
    if (body !== undefined) {
      init.headers['Content-Type'] = 'application/json';
      init.body = JSON.stringify(body);
    }
    let res;
    try {
      res = await fetch(new URL(path, this.base), init);
    } catch (e) {
      throw new ApiError(0, { title: 'Server unreachable', detail: String(e.message || e) });
    }
    const text = await res.text();
    let data = null;
    try {
      data = text ? JSON.parse(text) : null;
    } catch {
      data = { detail: text };
    }
    if (!res.ok) throw new ApiError(res.status, data);
    return data;
  }

  health = () => this.call('GET', 'health');
  defaults = () => this.call('GET', 'defaults');
  // Every preset with its spec, in one request (the specs name the runs).
  presets = () => this.call('GET', 'presets?include=spec');
  preset = (name) => this.call('GET', `presets/${enc(name)}`);
  // One key per press of Solve: a retried request cannot start the job twice.
  submit = (spec) => this.call('POST', 'jobs', spec, { 'Idempotency-Key': randomKey() });
  job = (id) => this.call('GET', `jobs/${enc(id)}`);
  spec = (id) => this.call('GET', `jobs/${enc(id)}/spec`);
  remove = (id) => this.call('DELETE', `jobs/${enc(id)}`);
  simulate = (spec) => this.call('POST', 'simulate', spec);
  regime = (game) => this.call('POST', 'regime', { game });

  // Sweeps (docs/sweeps.md). One key per press of Run sweep, as for jobs.
  submitSweep = (doc) => this.call('POST', 'sweeps', doc, { 'Idempotency-Key': randomKey() });
  sweep = (id) => this.call('GET', `sweeps/${enc(id)}`);
  deleteSweep = (id) => this.call('DELETE', `sweeps/${enc(id)}`);
  sweepPoint = (id, i) => this.call('GET', `sweeps/${enc(id)}/points/${i}`);
  // The columnar table of the finished points: {columns: {index: [...], J: [...], ...}}.
  sweepPoints = (id, columns) =>
    this.call('GET', `sweeps/${enc(id)}/points${columns ? `?columns=${columns.map(enc).join(',')}` : ''}`);
  sweepCsvUrl = (id) => new URL(`sweeps/${enc(id)}/points?format=csv`, this.base).href;
  // A link the server gave (e.g. a point's links.result), absolute from the host.
  link = (href) => this.call('GET', new URL(href, this.base).href);

  // Follow a sweep through GET /sweeps/{id}/events (progress at most every
  // 250 ms, then done or deleted), polling its status when the stream breaks.
  // Calls onStatus(sweep status body) and once onEnd(final body, or null if
  // deleted). Returns a function that stops.
  followSweep(id, { onStatus, onEnd }) {
    return this.#follow(
      `sweeps/${enc(id)}/events`,
      {
        fetchStatus: () => this.sweep(id),
        isEnd: (body) => FINISHED.has(body.status) && !body.counts.running,
        onStatus,
        onEnd,
      },
      ({ end }) => ({
        progress: onStatus,
        done: (body) => {
          onStatus(body);
          end(body);
        },
      }),
    );
  }

  // GET /jobs: {jobs: [status body, ...], next_cursor: id | null}; with
  // include = 'spec' each body carries its spec as solved.
  jobs({ status, limit = 50, cursor, include } = {}) {
    const q = new URLSearchParams({ limit });
    if (status) q.set('status', status);
    if (cursor) q.set('cursor', cursor);
    if (include) q.set('include', include);
    return this.call('GET', `jobs?${q}`);
  }

  // One page of the run table's query {status, q, method, verdict, ranges, sort}
  // (ranges: "key:min:max;..." with the keys of RANGE_POINTERS),
  // each job with its spec (the table's names and parameter columns) in the
  // one request. The server filters, searches and sorts every stored job;
  // a sort by a column it has no pointer for orders the loaded rows only.
  runsPage(query, { limit = 50, cursor } = {}) {
    const q = new URLSearchParams({ limit, include: 'spec' });
    if (query.status) q.set('status', query.status);
    if (query.method) q.set('method', query.method);
    if (query.verdict) q.set('convergence', query.verdict);
    if (query.q?.trim()) q.set('q', query.q.trim());
    for (const r of (query.ranges || '').split(';').filter(Boolean)) {
      const [key, lo = '', hi = ''] = r.split(':');
      if (RANGE_POINTERS[key]) q.append('range', `${RANGE_POINTERS[key]}:${lo}:${hi}`);
    }
    const sort = serverSort(query.sort);
    if (sort) {
      q.set('sort', sort.pointer);
      q.set('order', sort.order);
    }
    if (cursor) q.set('cursor', cursor);
    return this.call('GET', `jobs?${q}`);
  }

  // PATCH /jobs/{id}: its name, notes and tags (a merge patch: null clears).
  annotate = (id, patch) => this.call('PATCH', `jobs/${enc(id)}`, patch);

  // GET /sweeps: {sweeps: [status body without axis values, ...], next_cursor}
  sweeps({ limit = 20, cursor } = {}) {
    const q = new URLSearchParams({ limit });
    if (cursor) q.set('cursor', cursor);
    return this.call('GET', `sweeps?${q}`);
  }

  // A result, or the members named: fields keeps top-level members (J, theta
  // and status always stay), exclude drops members (dots reach inside).
  result(id, { fields, exclude } = {}) {
    const q = new URLSearchParams();
    if (fields) q.set('fields', fields.join(','));
    if (exclude) q.set('exclude', exclude.join(','));
    return this.call('GET', `jobs/${enc(id)}/result${q.size ? `?${q}` : ''}`);
  }

  // A part of a result: see PARTS.
  resultPart(id, name) {
    return this.result(id, PARTS[name]);
  }

  // Follow a job through its event stream (GET /jobs/{id}/events):
  //   status, done  a status body {id, status, progress: {iterations: K, restarts,
  //                 iterate: null | iterate}, summary?, error?}; done is the last
  //   iteration     one iterate {k, J, theta, step, backtracks}
  //   states        u_0's states {t, x, n, o?} (at most 2001 grid points), before k = 0
  //   restart       {coordinates, reason}: the iterates so far are abandoned
  //   deleted       the job is gone; shutdown: the server stops (poll until back)
  // When the stream breaks, it polls the status body instead. Calls
  // onStatus(body), onIterate(iterate), onStates(states), onRestart(restart)
  // and once onEnd(final status body, or null if deleted). Returns a function that stops.
  follow(id, { onStatus, onIterate, onStates, onRestart, onEnd }) {
    return this.#follow(
      `jobs/${enc(id)}/events`,
      { fetchStatus: () => this.job(id), isEnd: (body) => FINISHED.has(body.status), onStatus, onEnd },
      ({ status, fallBack }) => ({
        status,
        done: status,
        iteration: onIterate,
        states: onStates,
        restart: onRestart,
        shutdown: () => fallBack(1000),
      }),
    );
  }

  // What follow and followSweep share: an EventSource on `path` whose events
  // go to the handlers events({status, end, fallBack}) returns (each given
  // the event's parsed data; `deleted` ends with null), and once the stream
  // breaks, fetchStatus() every 500 ms instead. status(body) reports a status
  // body and ends on the last (isEnd); fallBack(ms) drops the stream for
  // polling after ms. Returns a function that stops.
  #follow(path, { fetchStatus, isEnd, onStatus, onEnd }, events) {
    let stopped = false,
      es = null,
      timer = null;
    const stop = () => {
      stopped = true;
      es?.close();
      clearTimeout(timer);
    };
    const end = (body) => {
      if (stopped) return;
      stop();
      onEnd(body);
    };
    const status = (body) => {
      onStatus(body);
      if (isEnd(body)) end(body);
    };
    const poll = async () => {
      if (stopped) return;
      try {
        status(await fetchStatus());
      } catch (e) {
        if (e.status === 404) return end(null);
        /* the server is unreachable for now: keep trying */
      }
      if (!stopped) timer = setTimeout(poll, 500);
    };
    const fallBack = (delay = 0) => {
      if (stopped || !es) return;
      es.close();
      es = null;
      if (delay) timer = setTimeout(poll, delay);
      else poll();
    };
    const handlers = { deleted: () => end(null), ...events({ status, end, fallBack }) };
    es = new EventSource(new URL(path, this.base));
    for (const [type, handle] of Object.entries(handlers))
      es.addEventListener(type, (ev) => !stopped && handle(JSON.parse(ev.data)));
    es.onerror = () => fallBack();
    return stop;
  }
}
