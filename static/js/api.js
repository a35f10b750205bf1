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
  health: () => call('GET', 'health'),
};

export const FINISHED = new Set(['succeeded', 'failed', 'cancelled']);

// Follow a job: SSE progress events, falling back to polling when the stream
// breaks. Calls onProgress({k, K, J, theta, step}) and onEnd(status body).
// Returns a function that stops following.
export function follow(id, { onProgress, onRestart, onEnd }) {
  let stopped = false,
    es = null,
    timer = null;
  const stop = () => {
    stopped = true;
    es && es.close();
    clearTimeout(timer);
  };
  const finish = async () => {
    if (stopped) return;
    stop();
    let st = null;
    for (let i = 0; i < 50 && !st; i++) {
      try {
        const s = await api.job(id);
        if (FINISHED.has(s.status)) st = s;
      } catch (e) {
        st = { id, status: 'failed', error: e.message };
      }
      if (!st) await new Promise((r) => setTimeout(r, 200));
    }
    if (st?.progress) onProgress(normalise(st));
    onEnd(st || { id, status: 'unknown' });
  };
  const poll = async () => {
    if (stopped) return;
    try {
      const s = await api.job(id);
      if (s.progress) onProgress(normalise(s));
      if (FINISHED.has(s.status)) return finish();
    } catch {
      /* keep trying */
    }
    timer = setTimeout(poll, 500);
  };
  // Server events: status (a status body, first and on changes), iteration (one
  // iterate), restart ({coordinates, reason}: the iterates so far are abandoned),
  // done (final status body), deleted, shutdown.
  const onEvent = (ev) => {
    let d = {};
    try {
      d = JSON.parse(ev.data);
    } catch {
      /* keep {} */
    }
    if (ev.type === 'done' || ev.type === 'deleted' || (d.status && FINISHED.has(d.status))) {
      if (d.progress) onProgress(normalise(d));
      return finish();
    }
    if (ev.type === 'restart') return onRestart?.(d);
    if (ev.type === 'shutdown') {
      es.close();
      es = null;
      timer = setTimeout(poll, 1000);
      return;
    }
    onProgress(normalise(d));
  };
  if (window.EventSource) {
    es = new EventSource(new URL(`jobs/${encodeURIComponent(id)}/events`, BASE));
    for (const t of ['message', 'status', 'iteration', 'restart', 'done', 'deleted', 'shutdown'])
      es.addEventListener(t, onEvent);
    es.onerror = () => {
      if (!stopped && es) {
        es.close();
        es = null;
        poll();
      }
    };
  } else poll();
  return stop;
}

// Progress arrives as an SSE `iteration` event (one iterate {k, J, theta, step,
// backtracks}) or as a status body's progress {iterations, restarts, iterate}.
function normalise(d) {
  if (!d.progress) return { k: d.k, J: d.J, theta: d.theta, step: d.step };
  const it = d.progress.iterate ?? {};
  return { k: it.k, K: d.progress.iterations, J: it.J, theta: it.theta, step: it.step };
}
