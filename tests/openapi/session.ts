// The README's session through a client typed from the served document
// (openapi-typescript's paths, openapi-fetch's client): submit a preset with
// overrides, poll, read the result, stream a job's events, run a sweep and
// read its table. tsc --strict compiles it, so each member used here is one
// the document declares, with its type; node runs it against a live server.
import createClient from 'openapi-fetch';
import type { paths } from './api.js';

const base = process.argv[2];
const api = createClient<paths>({ baseUrl: base });
let checks = 0;
function check(what: string, ok: boolean, detail = ''): void {
  checks++;
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}${detail ? `: ${detail}` : ''}`);
  if (!ok) throw new Error(`check failed: ${what}`);
}
const sleep = (ms: number) => new Promise((r) => setTimeout(r, ms));

async function pollJob(id: string) {
  for (let i = 0; i < 600; i++) {
    const { data } = await api.GET('/jobs/{id}', { params: { path: { id } } });
    if (data && !['queued', 'running'].includes(data.status)) return data;
    await sleep(100);
  }
  throw new Error(`job ${id} did not finish within 60 s`);
}

// The events of a stream, read with fetch (as an EventSource would, with
// its Last-Event-ID when given).
async function events(path: string, lastEventId?: string) {
  const res = await fetch(base + path, {
    headers: lastEventId ? { 'Last-Event-ID': lastEventId } : {},
  });
  const out: { event: string; id?: string; data: unknown }[] = [];
  if (res.status !== 200) return { status: res.status, events: out };
  const text = await res.text();
  for (const block of text.split('\n\n')) {
    let event = 'message',
      id: string | undefined,
      data = '';
    for (const line of block.split('\n')) {
      if (line.startsWith('event: ')) event = line.slice(7);
      else if (line.startsWith('id: ')) id = line.slice(4);
      else if (line.startsWith('data: ')) data += line.slice(6);
    }
    if (data) out.push({ event, id, data: JSON.parse(data) });
  }
  return { status: res.status, events: out };
}

// Submit: the preset form with overrides, as the README has it.
const submitted = await api.POST('/jobs', {
  body: { preset: 'fig4a', overrides: { solver: { iterations: 4 } } },
});
check('POST /jobs answers 202 with a job', submitted.response.status === 202 && !!submitted.data);
const id = submitted.data!.id;

// Poll.
const job = await pollJob(id);
check('the job succeeds', job.status === 'succeeded', job.status);
const summary = job.summary;
check(
  'its summary has J, x_T and regime',
  !!summary &&
    typeof summary.x_T === 'number' &&
    typeof summary.regime === 'string' &&
    summary.J === job.progress.iterate?.J,
);

// The result, typed: J, theta, history, trajectory and the provenance.
const result = await api.GET('/jobs/{id}/result', { params: { path: { id } } });
check('GET /result answers 200', result.response.status === 200 && !!result.data);
const r = result.data!;
check('result J is the summary J', r.J === summary!.J, `${r.J}`);
if ('history' in r && r.history && 'trajectory' in r && r.trajectory) {
  check('history has K + 1 iterates', r.history.length === 5, `${r.history.length}`);
  check('the trajectory has a time grid', (r.trajectory.t ?? []).length > 1);
} else {
  check('the full result has history and trajectory', false);
}
check(
  'the result names its spec by SHA-256',
  typeof r.otoc_version === 'string' && /^[0-9a-f]{64}$/.test(String(r.spec_sha256)),
);
const part = await api.GET('/jobs/{id}/result', {
  params: { path: { id }, query: { fields: 'J' } },
});
check('?fields=J answers J, theta and status', part.data?.J === r.J);
const unknown = await api.GET('/jobs/{id}/result', {
  params: { path: { id }, query: { fields: 'nosuch' } },
});
check('?fields=nosuch is a 400', unknown.response.status === 400);

// The events of the finished job: its status and done, with ids.
const stream = await events(`/jobs/${id}/events`);
const kinds = stream.events.map((e) => e.event);
check('a finished job streams status and done', kinds.join() === 'status,done', kinds.join());
check(
  'every event has an id',
  stream.events.every((e) => e.id !== undefined),
);

// A sweep over theta, its table.
const sweep = await api.POST('/sweeps', {
  body: {
    base: { preset: 'fig4a', overrides: { solver: { iterations: 2 }, horizon: 5 } },
    axes: [{ path: '/game/theta', values: [0.5, 0.7] }],
  },
});
check('POST /sweeps answers 202', sweep.response.status === 202 && !!sweep.data);
const sweepId = sweep.data!.id;
const getSweep = async () => (await api.GET('/sweeps/{id}', { params: { path: { id: sweepId } } })).data!;
let s = await getSweep();
for (let i = 0; i < 600 && ['queued', 'running'].includes(s.status); i++) {
  await sleep(100);
  s = await getSweep();
}
check('the sweep succeeds', s.status === 'succeeded' && s.counts.succeeded === 2, s.status);
const table = await api.GET('/sweeps/{id}/points', { params: { path: { id: s.id } } });
const columns = typeof table.data === 'object' ? table.data.columns : undefined;
check('its table has J per point', !!columns && Array.isArray(columns.J) && columns.J.length === 2);
const point = await api.GET('/sweeps/{id}/points/{index}', {
  params: { path: { id: s.id, index: 1 } },
});
check('a point has its spec and row', point.data?.spec.game.theta === 0.7 && point.data?.summary !== null);
const sweepEvents = await events(`/sweeps/${s.id}/events`);
check('a finished sweep streams done', sweepEvents.events.at(-1)?.event === 'done');

// Regime and simulate take the preset form too.
const regime = await api.POST('/regime', { body: { preset: 'fig5b' } });
check('POST /regime takes a preset', regime.data?.label === 'OTOC', regime.data?.label);
const simulation = await api.POST('/simulate', {
  body: { preset: 'fig3-v2', overrides: { horizon: 1 } },
});
check('POST /simulate takes a preset', (simulation.data?.trajectory.t.length ?? 0) > 1);
console.log(`typed client session: ${checks} checks passed`);
