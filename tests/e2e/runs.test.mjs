#!/usr/bin/env node
// End-to-end test of the run table against many stored jobs: the real
// otoc-server on a free port, the page in headless Chromium. Measures the
// page's weight (bytes transferred, as served) and request count at load with
// 1 and with 500 stored jobs (the count must not grow, the weight stays within
// 120 KiB), checks the names runs get, the method and verdict columns, that
// rows loaded with "More" survive a refresh, that the server searches,
// filters and sorts every stored job, and a run's name, notes and tags.
//
//   node runs.test.mjs --server build/bin/otoc-server --static static
//
// Exit 0 = pass, 1 = fail, 77 = skipped (no browser or no playwright-core).
import path from 'node:path';
import { harness, ARTIFACTS } from './harness.mjs';

const WEIGHT_KIB = 120;
const h = harness('e2e_runs', { budgetS: Number(process.env.OTOC_E2E_TIMEOUT || 150) });
const { log, check } = h;

async function main() {
  const page = await h.browser({ width: 1440, height: 900 });
  if (!page) return;
  const base = await h.startServer();
  log(`server at ${base}`);
  const api = async (p, init) => (await fetch(new URL(`api/v1/${p}`, base), init)).json();
  const post = (p, body) =>
    api(p, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
  const settled = async () => {
    for (let i = 0; i < 600; i++) {
      if (!(await api('jobs?status=queued,running&limit=1')).jobs.length) return;
      await new Promise((r) => setTimeout(r, 100));
    }
    throw new Error('jobs still queued or running after 60 s');
  };
  // Everything the page transferred until it was ready (responses as served:
  // compressed where the server compressed them), and how many requests.
  const load = async (label) => {
    await page.goto(base);
    await page.waitForSelector('body[data-ready="true"]', { timeout: 20000 });
    await page.waitForTimeout(500); // anything started at load ends
    const w = await page.evaluate(() => {
      const es = [performance.getEntriesByType('navigation')[0], ...performance.getEntriesByType('resource')];
      const api = es.filter((e) => e.name.includes('/api/v1/'));
      return {
        bytes: es.reduce((s, e) => s + e.transferSize, 0),
        requests: es.length,
        apiRequests: api.length,
        api: api.reduce((s, e) => s + e.transferSize, 0),
        names: es.map((e) => new URL(e.name).pathname),
      };
    });
    log(
      `load with ${label}: ${(w.bytes / 1024).toFixed(1)} KiB in ${w.requests} requests (${w.apiRequests} to the API, ${(w.api / 1024).toFixed(1)} KiB)`,
    );
    return w;
  };
  const rows = () => page.$$eval('#job-table tbody tr[data-id]', (trs) => trs.map((tr) => tr.dataset.id));
  // The table's answer to a change of its query: the server's listing, drawn.
  const listed = async (change, want) => {
    const asked = page.waitForResponse((r) => {
      const u = new URL(r.url());
      return u.pathname.endsWith('/api/v1/jobs') && Object.entries(want).every(([k, v]) => u.searchParams.get(k) === v);
    });
    await change();
    await asked;
    await page.waitForTimeout(100); // drawn
    return rows();
  };
  // Every id the API lists for a query, following its cursor.
  const every = async (query) => {
    const out = [];
    let cursor = '';
    do {
      const page = await api(`jobs?limit=1000&${query}${cursor ? `&cursor=${encodeURIComponent(cursor)}` : ''}`);
      out.push(...page.jobs);
      cursor = page.next_cursor;
    } while (cursor);
    return out;
  };
  const cell = (id, key) => page.textContent(`#job-table tr[data-id="${id}"] td.c-${key}`);

  // ---- one stored job --------------------------------------------------------------------
  const fig4a = (await post('jobs', { preset: 'fig4a' })).id;
  await settled();
  const one = await load('1 stored job');
  await page.waitForSelector(`#job-table tr[data-id="${fig4a}"]`);
  check('one job: named after its preset', (await cell(fig4a, 'label')) === 'fig4a', await cell(fig4a, 'label'));
  const summary = (await api(`jobs/${fig4a}`)).summary;
  check(
    'the method and verdict columns show the spec’s method and the summary’s verdict',
    (await cell(fig4a, 'method')) === 'hill_climb' &&
      summary.convergence === 'converged' &&
      (await cell(fig4a, 'verdict')) === 'converged',
    `${await cell(fig4a, 'method')}, ${await cell(fig4a, 'verdict')}`,
  );
  check(
    'the page asks for no job’s spec one by one (the listing carries them)',
    !one.names.some((n) => /\/jobs\/[^/]+\/spec$/.test(n)) && one.names.some((n) => n.endsWith('/api/v1/jobs')),
    one.names.filter((n) => n.includes('/api/')).join(' '),
  );

  // ---- names: what tells a run apart --------------------------------------------------------
  const named = {
    global: (await post('jobs', { preset: 'fig2-global', overrides: { solver: { iterations: 1 } } })).id,
    starts: (
      await post('jobs', {
        preset: 'fig4a',
        overrides: {
          horizon: 5,
          after_horizon: 0,
          solver: { initial_guess: null, starts: [{ type: 'zero' }, { type: 'constant', value: 0.5 }] },
        },
      })
    ).id,
    lbfgsb: (await post('jobs', { preset: 'fig4a', overrides: { solver: { method: 'lbfgsb', iterations: 3 } } })).id,
    far: (
      await post('jobs', {
        preset: 'fig4a',
        overrides: {
          horizon: 10,
          objective: { C1: 2, C2: 0.5 },
          initial: { x: 0.4 },
          solver: { method: 'lbfgsb', iterations: 3 },
        },
      })
    ).id,
  };
  await settled();
  await page.click('#refresh-jobs');
  await page.waitForSelector(`#job-table tr[data-id="${named.far}"]`);
  const labels = Object.fromEntries(
    await Promise.all(Object.entries(named).map(async ([k, id]) => [k, await cell(id, 'label')])),
  );
  check(
    'names say the preset, the method when not the preset’s, and what differs; never [object Object] or the server’s fillings',
    labels.global === 'fig2-global: K = 1' &&
      labels.starts === 'fig4a: after T_f = 0, T_f = 5, 2 starts' &&
      labels.lbfgsb === 'fig4a · lbfgsb: K = 3' &&
      labels.far === 'propaganda · lbfgsb' &&
      !Object.values(labels).some((l) => /object|threads|lbfgsb\/|memory/.test(l.replace(' · lbfgsb', ''))),
    JSON.stringify(labels),
  );
  const byMethod = await listed(() => page.fill('#job-search', 'lbfgsb'), { q: 'lbfgsb' });
  check(
    'a search for a method finds the runs of that method (the server searches)',
    byMethod.length === 2 && byMethod.includes(named.lbfgsb) && byMethod.includes(named.far),
    byMethod.join(' '),
  );
  const byVerdict = await listed(() => page.fill('#job-search', 'not converged'), { q: 'not converged' });
  const unconverged = (await api('jobs?limit=50')).jobs
    .filter((j) => j.summary?.convergence === 'not_converged')
    .map((j) => j.id);
  check(
    'a search for a verdict finds the runs with that verdict',
    byVerdict.length === unconverged.length && unconverged.every((id) => byVerdict.includes(id)),
    `${byVerdict.length} rows, ${unconverged.length} not converged`,
  );
  await listed(() => page.fill('#job-search', ''), {});

  // ---- a name, notes and tags, kept by the server -------------------------------------------
  await page.click(`#job-table tr[data-id="${named.far}"] button:has-text("Open")`);
  await page.waitForSelector('#run-annotation');
  await page.click('#run-annotation summary');
  await page.fill('#run-name-input', 'far from fig4a');
  await page.fill('#run-tags-input', 'draft, C1=2');
  await page.fill('#run-notes-input', 'C1 and C2 moved together');
  const patched = page.waitForResponse((r) => r.request().method() === 'PATCH');
  await page.click('#run-annotate');
  const sent = JSON.parse((await patched).request().postData());
  await page.waitForSelector('#run-name');
  const stored = await api(`jobs/${named.far}`);
  check(
    'a run’s name, notes and tags are saved on the server (PATCH) and shown',
    JSON.stringify(sent) ===
      JSON.stringify({ name: 'far from fig4a', notes: 'C1 and C2 moved together', tags: ['draft', 'C1=2'] }) &&
      stored.name === 'far from fig4a' &&
      JSON.stringify(stored.tags) === '["draft","C1=2"]' &&
      (await page.textContent('#run-name')) === 'far from fig4a' &&
      (await cell(named.far, 'label')).startsWith('far from fig4a'),
    `${JSON.stringify(sent)}; stored ${stored.name}, ${stored.tags}; row ${await cell(named.far, 'label')}`,
  );
  const byTag = await listed(() => page.fill('#job-search', 'draft'), { q: 'draft' });
  check('a search finds a run by its tag', byTag.length === 1 && byTag[0] === named.far, byTag.join(' '));
  await listed(() => page.fill('#job-search', ''), {});

  // ---- 500 stored jobs ----------------------------------------------------------------------
  const small = { preset: 'fig4a', overrides: { horizon: 1, after_horizon: 0, solver: { iterations: 1 } } };
  const have = (await api('jobs?limit=1000')).jobs.length;
  // Every tenth by lbfgsb: the lbfgsb runs reach far past the newest 50.
  const lbfgsbSmall = { ...small, overrides: { ...small.overrides, solver: { iterations: 1, method: 'lbfgsb' } } };
  // Every seventh at another θ: a θ range reaches far past the newest 50 too.
  const atTheta = (spec, k) => (k % 7 ? spec : { ...spec, overrides: { ...spec.overrides, game: { theta: 0.35 } } });
  for (let i = have; i < 500; i += 25)
    await Promise.all(
      Array.from({ length: Math.min(25, 500 - i) }, (_, j) =>
        post('jobs', atTheta((i + j) % 10 ? small : lbfgsbSmall, i + j)),
      ),
    );
  await settled();
  check('500 jobs are stored', (await api('jobs?limit=1000')).jobs.length === 500);
  const many = await load('500 stored jobs');
  check(
    `the request count at load does not grow with the stored jobs; the weight stays within ${WEIGHT_KIB} KiB`,
    many.requests === one.requests && many.bytes <= WEIGHT_KIB * 1024 && one.bytes <= WEIGHT_KIB * 1024,
    `1 job: ${(one.bytes / 1024).toFixed(1)} KiB, ${one.requests} requests; 500 jobs: ${(many.bytes / 1024).toFixed(1)} KiB, ${many.requests} requests`,
  );
  await page.waitForFunction(() => document.querySelectorAll('#job-table tbody tr[data-id]').length === 50);
  check('the table shows the newest 50 and offers More', await page.isVisible('#more-jobs'));
  await page.click('#more-jobs');
  await page.waitForFunction(() => document.querySelectorAll('#job-table tbody tr[data-id]').length === 100);
  const before = await rows();
  const newer = (await post('jobs', small)).id;
  await settled();
  await page.click('#refresh-jobs');
  await page.waitForSelector(`#job-table tr[data-id="${newer}"]`);
  const after = await rows();
  check(
    'a refresh keeps the rows loaded with More (and adds the new job)',
    after.length === 101 && before.every((id) => after.includes(id)),
    `${before.length} rows before, ${after.length} after`,
  );

  // ---- the server searches, filters and sorts all 500+ --------------------------------------
  const all = await every('include=spec');
  const lbfgsbAll = all.filter((j) => j.spec.solver.method === 'lbfgsb').map((j) => j.id);
  const hill = await listed(() => page.selectOption('#job-method', 'hill_climb'), { method: 'hill_climb' });
  const hillAll = all.filter((j) => j.spec.solver.method === 'hill_climb').map((j) => j.id);
  check(
    'the Method filter asks the server: the first page of every hill_climb run, newest first',
    hill.length === 50 && hill.every((id, i) => id === hillAll[i]),
    `${hill.length} rows of ${hillAll.length} hill_climb runs; first difference at row ${hill.findIndex((id, i) => id !== hillAll[i])}: ${hill.find((id, i) => id !== hillAll[i])} (${all.find((j) => j.id === hill.find((x, i) => x !== hillAll[i]))?.spec.solver.method}), the API's ${hillAll[hill.findIndex((id, i) => id !== hillAll[i])]}`,
  );
  const lb = await listed(() => page.selectOption('#job-method', 'lbfgsb'), { method: 'lbfgsb' });
  check(
    'the lbfgsb runs among 500 stored jobs: the newest 50 of them, reaching far past the newest 50 jobs',
    lbfgsbAll.length > 50 &&
      lb.length === 50 &&
      lb.every((id, i) => id === lbfgsbAll[i]) &&
      all.findIndex((j) => j.id === lb.at(-1)) > 400,
    `${lb.length} rows, ${lbfgsbAll.length} lbfgsb runs; the last shown is job ${all.findIndex((j) => j.id === lb.at(-1))} of ${all.length}`,
  );
  await listed(() => page.selectOption('#job-method', ''), {});
  const notConv = all.filter((j) => j.summary?.convergence === 'not_converged').map((j) => j.id);
  const nc = await listed(() => page.selectOption('#job-verdict', 'not_converged'), { convergence: 'not_converged' });
  check(
    'the Verdict filter: every run the server judged not converged',
    nc.length === Math.min(50, notConv.length) && nc.every((id) => notConv.includes(id)),
    `${nc.length} rows, ${notConv.length} not converged`,
  );
  await listed(() => page.selectOption('#job-verdict', ''), {});
  // A θ range: the server's answer over every stored job, also in the URL.
  const inTheta = all.filter((j) => j.spec.game.theta >= 0.3 && j.spec.game.theta <= 0.4).map((j) => j.id);
  await page.click('#job-ranges summary');
  await page.fill('#range-theta-min', '0.3');
  const th = await listed(() => page.fill('#range-theta-max', '0.4'), { range: '/game/theta:0.3:0.4' });
  check(
    'a θ range finds the runs in it among 500 stored jobs: the newest 50 of them, reaching past the newest 50 jobs',
    inTheta.length > 50 &&
      th.length === 50 &&
      th.every((id, i) => id === inTheta[i]) &&
      all.findIndex((j) => j.id === th.at(-1)) > 300 &&
      page.url().includes('ranges=theta:0.3:0.4'),
    `${th.length} rows, ${inTheta.length} runs with θ in [0.3, 0.4]; the last shown is job ${all.findIndex((j) => j.id === th.at(-1))} of ${all.length}; ${page.url()}`,
  );
  await page.fill('#range-theta-min', '');
  await listed(() => page.fill('#range-theta-max', ''), {});
  // Sorted by J on the server: the first row is the largest J of every stored job, not of the loaded rows.
  const byJ = await listed(() => page.click('#job-table th[data-key="J"] button'), {
    sort: '/summary/J',
    order: 'desc',
  });
  const maxJ = Math.max(...all.filter((j) => j.summary).map((j) => j.summary.J));
  check(
    'sorting by J sorts every stored job on the server',
    all.find((j) => j.id === byJ[0])?.summary.J === maxJ,
    `first row J ${all.find((j) => j.id === byJ[0])?.summary.J}, largest ${maxJ}`,
  );
  await listed(() => page.click('#job-table th[data-key="created"] button'), {});
  await page.screenshot({ path: path.join(ARTIFACTS, 'runs-500-1440x900.png') });

  check('no errors in the page', h.problems.length === 0, h.problems.join('; '));
  h.finish(
    0,
    `e2e_runs: PASS (${h.count} checks in ${h.elapsed()}; at load with 1 job ${(one.bytes / 1024).toFixed(1)} KiB in ${one.requests} requests, with 500 jobs ${(many.bytes / 1024).toFixed(1)} KiB in ${many.requests} requests)`,
  );
}

h.run(main);
