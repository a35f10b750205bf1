// The REST API of otoc-server (under api/v1, relative to the page).
const BASE = new URL('api/v1/', document.baseURI);

// An error answer (application/problem+json): status, title, detail, errors[].
export class ApiError extends Error {
  constructor(status, body) {
    super(body?.detail || body?.title || `HTTP ${status}`);
    this.status = status;
    this.body = body || {};
    this.errors = Array.isArray(body?.errors) ? body.errors : [];
  }
}

async function call(method, path, body, headers = {}) {
  const init = { method, headers: { Accept: 'application/json', ...headers } };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  let res;
  try {
    res = await fetch(new URL(path, BASE), init);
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

// crypto.randomUUID needs a secure context; getRandomValues works on plain http too.
const randomKey = () =>
  [...crypto.getRandomValues(new Uint8Array(16))].map((b) => b.toString(16).padStart(2, '0')).join('');

export const api = {
  presets: () => call('GET', 'presets'),
  preset: (name) => call('GET', `presets/${encodeURIComponent(name)}`),
  // One key per press of Solve: a retried request cannot start the job twice.
  submit: (spec) => call('POST', 'jobs', spec, { 'Idempotency-Key': randomKey() }),
  job: (id) => call('GET', `jobs/${encodeURIComponent(id)}`),
  result: (id) => call('GET', `jobs/${encodeURIComponent(id)}/result`),
  spec: (id) => call('GET', `jobs/${encodeURIComponent(id)}/spec`),
  remove: (id) => call('DELETE', `jobs/${encodeURIComponent(id)}`),
  jobs: ({ status, limit = 50, cursor } = {}) => {
    const q = new URLSearchParams({ limit });
    if (status) q.set('status', status);
    if (cursor) q.set('cursor', cursor);
    return call('GET', `jobs?${q}`);
  },
  simulate: (spec) => call('POST', 'simulate', spec),
  regime: (game) => call('POST', 'regime', { game }),
  defaults: () => call('GET', 'defaults'),
  health: () => call('GET', 'health'),
};

export const FINISHED = new Set(['succeeded', 'failed', 'cancelled']);

// Follow a job through its event stream (GET /jobs/{id}/events):
//   status, done  a status body {id, status, progress: {iterations: K, restarts,
//                 iterate: null | iterate}, summary?, error?}; done is the last
//   iteration     one iterate {k, J, theta, step, backtracks}
//   restart       {coordinates, reason}: the iterates so far are abandoned and
//                 the solve starts again at k = 0
//   deleted       the job is gone; shutdown: the server stops (poll until it is back)
// When the stream breaks, it polls the status body instead (restarts then show
// only as progress.restarts growing). Calls onStatus(body), onIterate(iterate),
// onRestart(restart) and once onEnd(final status body, or null if deleted).
// Returns a function that stops following.
export function follow(id, { onStatus, onIterate, onRestart, onEnd }) {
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
    if (FINISHED.has(body.status)) end(body);
  };
  const poll = async () => {
    if (stopped) return;
    try {
      status(await api.job(id));
    } catch (e) {
      if (e.status === 404) return end(null);
      /* the server is unreachable for now: keep trying */
    }
    if (!stopped) timer = setTimeout(poll, 500);
  };
  const handlers = {
    status,
    done: status,
    iteration: onIterate,
    restart: onRestart,
    deleted: () => end(null),
    shutdown: () => {
      es.close();
      es = null;
      timer = setTimeout(poll, 1000);
    },
  };
  if (!window.EventSource) {
    poll();
    return stop;
  }
  es = new EventSource(new URL(`jobs/${encodeURIComponent(id)}/events`, BASE));
  for (const [type, handle] of Object.entries(handlers))
    es.addEventListener(type, (ev) => !stopped && handle(JSON.parse(ev.data)));
  es.onerror = () => {
    if (!stopped && es) {
      es.close();
      es = null;
      poll();
    }
  };
  return stop;
}
