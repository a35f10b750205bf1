#!/usr/bin/env node
// End-to-end test of the dashboard: starts the real otoc-server on a free port
// with a temporary data directory, drives the page in headless Chromium
// (Debian's /usr/bin/chromium through playwright-core), runs the fig4a preset
// and checks what the page shows against the API.
//
//   node dashboard.test.mjs --server build/bin/otoc-server --static static
//   node dashboard.test.mjs --url http://127.0.0.1:8080/     (a server already running)
//
// Exit 0 = pass, 1 = fail, 77 = skipped (no browser or no playwright-core).
// Screenshots go to tests/e2e/artifacts/.
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const ARTIFACTS = path.join(HERE, 'artifacts');
const CHROMIUM = process.env.OTOC_CHROMIUM || '/usr/bin/chromium';
const BUDGET_S = Number(process.env.OTOC_E2E_TIMEOUT || 90); // about 20 s on an idle 2-core machine
const started = Date.now();

const opt = parseArgs(process.argv.slice(2));
const checks = [];
const problems = []; // errors the page reported
let server = null,
  context = null,
  page = null,
  tmpDirs = [];

function parseArgs(argv) {
  const o = {};
  for (let i = 0; i < argv.length; i++) if (argv[i].startsWith('--')) ((o[argv[i].slice(2)] = argv[i + 1]), i++);
  return o;
}

function log(msg) {
  console.log(`[${((Date.now() - started) / 1000).toFixed(1)} s] ${msg}`);
}
function check(name, ok, detail = '') {
  checks.push({ name, ok });
  log(`${ok ? 'ok  ' : 'FAIL'} ${name}${detail ? ` — ${detail}` : ''}`);
  if (!ok) throw new Error(`check failed: ${name}${detail ? ` (${detail})` : ''}`);
}

async function cleanup() {
  if (context) {
    await context.close().catch(() => {});
    context = null;
  }
  if (server && server.exitCode === null && server.signalCode === null) {
    const proc = server;
    const gone = new Promise((r) => proc.once('exit', r));
    proc.kill('SIGTERM');
    const t = setTimeout(() => proc.kill('SIGKILL'), 5000);
    await gone;
    clearTimeout(t);
  }
  server = null;
  for (const d of tmpDirs) fs.rmSync(d, { recursive: true, force: true });
  tmpDirs = [];
}

let finishing = false;
function finish(code, summary) {
  if (finishing) return; // a signal and a failing step may both get here
  finishing = true;
  console.log(summary);
  cleanup().finally(() => process.exit(code));
}

for (const sig of ['SIGINT', 'SIGTERM'])
  process.on(sig, () => finish(1, `e2e_dashboard: FAIL (interrupted by ${sig})`));
process.on('exit', () => {
  if (server && server.exitCode === null) server.kill('SIGKILL');
});
const watchdog = setTimeout(() => finish(1, `e2e_dashboard: FAIL (timed out after ${BUDGET_S} s)`), BUDGET_S * 1000);

async function startServer() {
  const bin = opt.server,
    staticDir = opt.static;
  if (!bin || !staticDir) throw new Error('need --server PATH and --static DIR (or --url URL)');
  const dataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'otoc-e2e-data-'));
  tmpDirs.push(dataDir);
  server = spawn(
    bin,
    [
      '--host',
      '127.0.0.1',
      '--port',
      '0',
      '--data-dir',
      dataDir,
      '--static-dir',
      path.resolve(staticDir),
      '--workers',
      '2',
      '--shutdown-grace',
      '1',
    ],
    { stdio: ['ignore', 'pipe', 'pipe'] },
  );
  let out = '';
  const stderr = [];
  server.stderr.on('data', (d) => {
    stderr.push(String(d));
    if (stderr.length > 200) stderr.shift();
  });
  return new Promise((resolve, reject) => {
    const t = setTimeout(
      () => reject(new Error(`server did not say where it listens within 15 s; stdout: ${out.slice(-500)}`)),
      15000,
    );
    server.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/listening on (http:\/\/[^\s]+)/);
      if (m) {
        clearTimeout(t);
        resolve(m[1].replace(/\/?$/, '/'));
      }
    });
    server.once('exit', (code) => {
      clearTimeout(t);
      reject(new Error(`server exited (${code}) before listening: ${stderr.join('').slice(-800)}`));
    });
    server.once('error', (e) => {
      clearTimeout(t);
      reject(new Error(`cannot start ${bin}: ${e.message}`));
    });
  });
}

// Under CI (CI=true, as .ci/run runs) a missing browser is a broken install
// step, not a reason to skip: it fails, so a green run cannot hide it.
const SKIP = process.env.CI === 'true' ? 1 : 77;

async function main() {
  let chromium;
  try {
    ({ chromium } = await import(path.join(HERE, 'node_modules', 'playwright-core', 'index.mjs')));
  } catch {
    return finish(SKIP, 'e2e_dashboard: SKIP (playwright-core is not installed: run scripts/setup.sh --test)');
  }
  if (!fs.existsSync(CHROMIUM))
    return finish(SKIP, `e2e_dashboard: SKIP (no browser at ${CHROMIUM}: run scripts/setup.sh --test)`);
  fs.mkdirSync(ARTIFACTS, { recursive: true });

  const base = opt.url ? opt.url.replace(/\/?$/, '/') : await startServer();
  log(`server at ${base}`);
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'otoc-e2e-chromium-'));
  tmpDirs.push(profile);
  context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    viewport: { width: 1280, height: 800 },
    acceptDownloads: true,
    handleSIGINT: false,
    handleSIGTERM: false,
    handleSIGHUP: false, // our handlers clean up, then exit
    args: [
      '--headless',
      '--no-sandbox',
      '--disable-gpu',
      '--disable-quic',
      '--no-first-run',
      '--disable-background-networking',
      '--disable-component-update',
      '--disable-sync',
    ],
  });
  page = context.pages()[0] || (await context.newPage());
  page.on('pageerror', (e) => problems.push(`page error: ${e.message}`));
  // The browser logs every error answer as a console error; those are judged
  // from the responses instead: the bad-field step provokes a 422 on purpose (from /jobs and /regime),
  // and the page retries a result that is not stored yet (404/409).
  page.on('console', (m) => {
    if (m.type() === 'error' && !m.text().startsWith('Failed to load resource'))
      problems.push(`console error: ${m.text()}`);
  });
  page.on('response', (r) => {
    const expected =
      (r.status() === 422 && /\/api\/v1\/(jobs|regime)$/.test(r.url())) ||
      ([404, 409].includes(r.status()) && r.url().endsWith('/result'));
    if (r.status() >= 400 && !expected) problems.push(`HTTP ${r.status()} for ${r.request().method()} ${r.url()}`);
    if (r.status() === 404 && r.url().endsWith('/result'))
      log(`note: ${r.url()} answered 404 once (result not stored yet); the page retries`);
  });
  page.on('requestfailed', (r) => {
    if (!r.url().includes('/events')) problems.push(`request failed: ${r.url()}`);
  });
  const offsite = [];
  await context.route('**/*', (route) => {
    const u = new URL(route.request().url());
    if (u.origin === new URL(base).origin || u.protocol === 'data:' || u.protocol === 'blob:') return route.continue();
    offsite.push(u.href);
    return route.abort();
  });
  const api = async (p, init) => {
    const r = await fetch(new URL(`api/v1/${p}`, base), init);
    return { status: r.status, body: await r.json().catch(() => null) };
  };
  const post = (p, body) =>
    api(p, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
  // Subscribes to a job's event stream (resolves once the server has answered);
  // its read() gives [{event, data}] up to `done`.
  const subscribe = async (jobId) => {
    const r = await fetch(new URL(`api/v1/jobs/${jobId}/events`, base));
    const read = async () => {
      const out = [];
      let text = '';
      for await (const chunk of r.body) {
        text += Buffer.from(chunk).toString('utf8');
        let i;
        while ((i = text.indexOf('\n\n')) >= 0) {
          const frame = text.slice(0, i);
          text = text.slice(i + 2);
          const event = frame.match(/^event: (.*)$/m)?.[1],
            data = frame.match(/^data: (.*)$/m)?.[1];
          if (event) out.push({ event, data: JSON.parse(data) });
          if (event === 'done' || event === 'deleted') return out;
        }
      }
      return out;
    };
    return { read };
  };
  const streams = []; // event-stream URLs the page opened
  page.on('request', (r) => {
    if (r.url().endsWith('/events')) streams.push(r.url());
  });

  const loadPreset = async (name) => {
    await page.selectOption('#preset', name);
    await page.click('#load-preset');
    await page.waitForSelector(`#preset-description[data-preset="${name}"]`, { timeout: 5000 });
  };

  await page.goto(base);
  await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
  check('page loads and finds the presets', (await page.locator('#preset option[value="fig4a"]').count()) === 1);

  const unlabelled = await page.evaluate(() =>
    [...document.querySelectorAll('input, select, textarea, button')]
      .filter(
        (e) => !(e.labels?.length || e.getAttribute('aria-label') || (e.tagName === 'BUTTON' && e.textContent.trim())),
      )
      .map((e) => e.id || e.outerHTML.slice(0, 60)),
  );
  check('every control has a label', unlabelled.length === 0, unlabelled.join(', '));

  // An empty field shows the default GET /defaults says the server will use
  // (or "required"), for each problem and model.
  const defaults = (await api('defaults')).body;
  const shownDefaults = () =>
    page.evaluate(() =>
      [...document.querySelectorAll('#form-fields input[type="text"]')]
        .filter((e) => e.offsetParent && e.id !== 'f-game-A0-1')
        .map((e) => [e.closest('[data-ptr]').dataset.ptr, e.placeholder]),
    );
  const expectedPlaceholder = (doc, ptr, cell) => {
    const value = ptr
      .split('/')
      .slice(1)
      .reduce((o, k) => o?.[k], doc);
    const required = value === undefined || defaults.required.some((r) => ptr === r || ptr.startsWith(r + '/'));
    if (cell) return required ? '' : String(value);
    return required ? 'required' : `default ${value}`;
  };
  for (const [task, kind, what] of [
    ['solve', 'problem', 'incentive'],
    ['solve', 'problem', 'propaganda'],
    ['simulate', 'model', 'opinion'],
  ]) {
    await page.selectOption('#f-task', task);
    await page.selectOption(`#f-${kind}`, what);
    const doc = task === 'solve' ? defaults.problems[what] : defaults.simulations[what];
    const fields = await shownDefaults();
    const wrong = fields.filter(([ptr, ph]) => ph !== expectedPlaceholder(doc, ptr, /\/A[01]\/\d$/.test(ptr)));
    check(
      `${what}: every empty field shows the server's default`,
      fields.length >= 10 && wrong.length === 0,
      `${fields.length} fields; wrong: ${JSON.stringify(wrong)}`,
    );
  }
  await page.selectOption('#f-task', 'solve');

  // Run fig4a to completion.
  await loadPreset('fig4a');
  check(
    'fig4a fills the form',
    (await page.inputValue('#f-problem')) === 'propaganda' && (await page.inputValue('#f-game-A0-0')) !== '',
  );
  // The regime map's words are the server's.
  const fig4aGame = (await api('presets/fig4a')).body.spec.game;
  const regime = (await post('regime', { game: fig4aGame })).body;
  const readout = `A0 is ${regime.label}: ${regime.outcome}.`;
  const shownReadout = () => page.textContent('#plot-regime .readout');
  // The page asks the server 250 ms after the form changes.
  for (let i = 0; i < 50 && !(await shownReadout()).startsWith(readout); i++) await page.waitForTimeout(100);
  check(
    "the regime map shows the server's label and outcome for A0",
    (await shownReadout()).startsWith(readout),
    await shownReadout(),
  );
  const submitted = page.waitForResponse((r) => r.url().endsWith('/api/v1/jobs') && r.request().method() === 'POST');
  await page.click('#submit');
  const resp = await submitted;
  check('POST /jobs accepted', resp.status() === 202, `status ${resp.status()}`);
  const id = (await resp.json()).id;
  await page.waitForSelector('#run-status[data-status="succeeded"]', { timeout: 45000 });
  log(`job ${id} succeeded`);
  // The page then fetches the result (about 1 MB, gzip-compressed).
  await page.waitForFunction(() => Number(document.querySelector('#plot-states')?.dataset.points) > 0, null, {
    timeout: 30000,
  });
  log('result plotted');

  const result = await api(`jobs/${id}/result`);
  check('GET /jobs/{id}/result is 200', result.status === 200, `status ${result.status}`);
  const shownJ = await page.getAttribute('#run-J', 'data-value');
  const shownText = (await page.textContent('#run-J')).trim();
  check(
    'J shown equals the API result J',
    Number(shownJ) === result.body.J,
    `page ${shownJ} (${shownText}), API ${result.body.J}`,
  );
  check(
    'J text is the rounded J',
    Math.abs(Number(shownText) - result.body.J) <= 1e-5 * Math.abs(result.body.J),
    shownText,
  );
  const iterText = (await page.textContent('#run-iteration')).trim();
  const status = (await api(`jobs/${id}`)).body;
  const K = status.progress.iterations;
  check(
    'progress reads "k of K": the result\'s iterations_done of the status\'s iterations',
    K === 20 && result.body.iterations_done === K && iterText === `${result.body.iterations_done} of ${K}`,
    `${iterText}; API ${result.body.iterations_done} of ${K}`,
  );
  const interior = regime.fixed_points.filter((p) => p.x > 0 && p.x < 1 && p.n > 0 && p.n < 1);
  const phaseCaption = await page.textContent('#plot-phase figcaption');
  check(
    'the phase portrait marks the fixed point the server found',
    interior.length === 1 && phaseCaption.includes(`interior fixed point`) && phaseCaption.includes(interior[0].kind),
    phaseCaption,
  );

  for (const [plot, min] of [
    ['plot-states', 1000],
    ['plot-J', K + 1],
    ['plot-theta', 1],
    ['plot-phase', 1000],
  ]) {
    const n = Number(await page.getAttribute(`#${plot}`, 'data-points'));
    check(`${plot} holds data`, n >= min, `${n} values`);
  }
  const after = await page.getAttribute('#plot-states', 'data-after-horizon');
  check('the after-horizon continuation is marked on the states plot', after === '50..100', after);
  const inked = await page.evaluate(() =>
    [...document.querySelectorAll('#plots canvas')]
      .filter((c) => c.offsetParent)
      .map((c) => {
        const g = c.getContext('2d'),
          d = g.getImageData(0, 0, c.width, c.height).data;
        let ink = 0;
        for (let i = 0; i < d.length; i += 16)
          if (d[i + 3] > 0 && (d[i] < 200 || d[i + 1] < 200 || d[i + 2] < 200)) ink++;
        return ink;
      }),
  );
  check('every visible plot canvas has ink', inked.length >= 5 && inked.every((n) => n > 50), JSON.stringify(inked));
  await page.screenshot({ path: path.join(ARTIFACTS, 'fig4a-1280x800.png') });
  await page.screenshot({ path: path.join(ARTIFACTS, 'fig4a-full.png'), fullPage: true });

  // Downloads.
  const [dl] = await Promise.all([page.waitForEvent('download'), page.click('#download-csv')]);
  const csv = fs
    .readFileSync(await dl.path(), 'utf8')
    .trim()
    .split('\n');
  check(
    'trajectory CSV has a header and a row per grid point',
    csv[0].startsWith('segment,t,x,n,o,u') && csv.length > result.body.trajectory.t.length,
    `${csv.length} lines`,
  );

  const [png] = await Promise.all([page.waitForEvent('download'), page.click('#plot-states .card-head button')]);
  const head = fs
    .readFileSync(await png.path())
    .subarray(0, 8)
    .toString('hex');
  check('"PNG" saves the states plot as a PNG file', head === '89504e470d0a1a0a', png.suggestedFilename());
  await png.saveAs(path.join(ARTIFACTS, 'exported-plot-states.png'));

  // Live progress and cancel: a long incentive run (T_f = 300, K = 5000; about
  // 40 iterations a second), cancelled once progress shows.
  await loadPreset('fig2a');
  await page.fill('#f-horizon', '300');
  await page.fill('#f-solver-iterations', '5000');
  const longPost = page.waitForResponse((r) => r.url().endsWith('/api/v1/jobs') && r.request().method() === 'POST');
  await page.click('#submit');
  const longId = (await (await longPost).json()).id;
  await page.waitForFunction(
    () => /^[1-9]\d* of 5000$/.test(document.querySelector('#run-iteration')?.textContent || ''),
    null,
    { timeout: 15000 },
  );
  const live = await page.textContent('#run-iteration');
  const liveStatus = (await api(`jobs/${longId}`)).body;
  const liveK = Number(live.split(' ')[0]);
  check(
    'SSE progress shows "k of K" while the job runs',
    streams.some((u) => u.includes(`/jobs/${longId}/events`)) &&
      liveStatus.progress.iterations === 5000 &&
      liveK >= 1 &&
      liveK <= liveStatus.progress.iterate.k,
    `page ${live}, server at k = ${liveStatus.progress.iterate?.k}`,
  );
  await page.screenshot({ path: path.join(ARTIFACTS, 'running.png') });
  await page.click('#cancel');
  await page.waitForSelector('#run-status[data-status="cancelled"]', { timeout: 15000 });
  const cancelled = (await api(`jobs/${longId}`)).body;
  check(
    'Cancel ends the job as cancelled',
    cancelled.status === 'cancelled',
    `${cancelled.status} at iteration ${cancelled.progress.iterate?.k}`,
  );
  check('a cancelled job offers its partial result', await page.isVisible('#load-partial'));

  // A solve in coordinates "auto" that breaks down in plain coordinates restarts
  // in logit: the page says so and why, and drops the abandoned iterates. The
  // restart comes within a second, and a stream opened later sees only its
  // count: so both workers are kept busy until the page follows the job.
  const blockers = [];
  for (let i = 0; i < 2; i++)
    blockers.push(
      (await post('jobs', { preset: 'fig2a', overrides: { horizon: 300, solver: { iterations: 5000 } } })).body.id,
    );
  const restartSpec = {
    problem: 'incentive',
    game: { A0: [6, 4, 3, 3] },
    initial: { x: 0.5, n: 0.3 },
    horizon: 150,
    solver: { iterations: 10 },
  };
  await page.click('.json-box summary');
  await page.fill('#spec-json', JSON.stringify(restartSpec));
  await page.click('#apply-json');
  const restartPost = page.waitForResponse((r) => r.url().endsWith('/api/v1/jobs') && r.request().method() === 'POST');
  const pageStream = page.waitForResponse((r) => /\/api\/v1\/jobs\/[^/]+\/events$/.test(r.url()));
  await page.click('#submit');
  const restartId = (await (await restartPost).json()).id;
  const pageStreamUrl = (await pageStream).url();
  const stream = await subscribe(restartId);
  check(
    'the page follows the job while it waits for a worker',
    pageStreamUrl.endsWith(`/jobs/${restartId}/events`) && (await api(`jobs/${restartId}`)).body.status === 'queued',
  );
  for (const b of blockers) await api(`jobs/${b}`, { method: 'DELETE' });
  const streamed = stream.read();
  // The moment the note appears, the live J history must hold only k = 0.. of the new attempt.
  const atRestart = await (
    await page.waitForFunction(
      () => {
        const note = document.querySelector('#run-restart');
        if (!note) return false;
        const iter = document.querySelector('#run-iteration').textContent;
        return { note: note.textContent, iter, points: Number(document.querySelector('#plot-J').dataset.points) };
      },
      null,
      { timeout: 30000, polling: 'raf' },
    )
  ).jsonValue();
  const restartEvent = (await streamed).find((e) => e.event === 'restart')?.data;
  check(
    'a restart is shown with its coordinates and reason',
    restartEvent?.coordinates === 'logit' &&
      atRestart.note.includes(`restarted in logit coordinates: ${restartEvent.reason}`),
    atRestart.note,
  );
  const kAtRestart = atRestart.iter === '—' ? -1 : Number(atRestart.iter.split(' ')[0]);
  check(
    'a restart clears the live history',
    atRestart.points === kAtRestart + 1,
    `${atRestart.points} points at "${atRestart.iter}"`,
  );
  await page.waitForSelector('#run-coordinates', { timeout: 30000 });
  await page.locator('#run-card').screenshot({ path: path.join(ARTIFACTS, 'restart-run-card.png') });
  const restarted = (await api(`jobs/${restartId}/result`)).body;
  check(
    'the restarted solve ends in logit coordinates with k = 0..K',
    restarted.coordinates === 'logit' &&
      (await page.textContent('#run-coordinates')) === 'logit' &&
      restarted.history.map((r) => r.k).join() === '0,1,2,3,4,5,6,7,8,9,10' &&
      Number(await page.getAttribute('#plot-J', 'data-points')) === 11,
    `${restarted.coordinates}, ${restarted.history.length} iterates`,
  );

  // fig2b, then overlay the finished fig4a run on it.
  await loadPreset('fig2b');
  await page.click('#submit');
  await page.waitForSelector('#run-status[data-status="succeeded"]', { timeout: 20000 });
  await page.waitForFunction(() => !document.querySelector('#compare').disabled, null, { timeout: 30000 });
  await page.screenshot({ path: path.join(ARTIFACTS, 'fig2b-1280x800.png') });
  await page.selectOption('#compare', id);
  await page.waitForFunction(
    () => /\(fig4a\)/.test(document.querySelector('#plot-states .u-legend')?.textContent || ''),
    null,
    { timeout: 10000 },
  );
  check('overlay adds the second run to the plots', /\(fig4a\)/.test(await page.textContent('#plot-J .u-legend')));
  check(
    'incentive run shows its switching function',
    (await page.isVisible('#plot-switching')) &&
      Number(await page.getAttribute('#plot-switching', 'data-points')) > 1000,
  );
  await page.screenshot({ path: path.join(ARTIFACTS, 'overlay-full.png'), fullPage: true });

  // The job list shows both jobs; deleting the cancelled one removes it.
  await page.click('#refresh-jobs');
  await page.waitForSelector(`#job-table tr[data-id="${longId}"]`, { timeout: 5000 });
  const row = await page.$$eval(`#job-table tr[data-id="${id}"] td`, (tds) => tds.map((td) => td.textContent));
  check(
    'job list shows the fig4a job with its problem, J and age',
    row[1] === 'fig4a · propaganda' &&
      row[2] === String(Number(result.body.J.toPrecision(6))) &&
      /^\d+ (s|min)$/.test(row[3]),
    JSON.stringify(row.slice(0, 4)),
  );
  await page.click(`#job-table tr[data-id="${longId}"] button:has-text("Delete")`);
  await page.waitForSelector(`#job-table tr[data-id="${longId}"]`, { state: 'detached', timeout: 5000 });
  check('Delete removes a finished job', (await api(`jobs/${longId}`)).status === 404);
  await page.click(`#job-table tr[data-id="${id}"] button:has-text("Open")`);
  await page.waitForFunction((v) => document.querySelector('#run-J')?.dataset.value === v, String(result.body.J), {
    timeout: 10000,
  });
  check('Open reopens the fig4a job', (await page.textContent('.run-title')).includes('fig4a'));

  // The regime map sets A0 from the keyboard: up 0.1 in a0 = R0 - T0.
  const r0 = Number(await page.inputValue('#f-game-A0-0'));
  await page.focus('#plot-regime canvas');
  await page.keyboard.press('ArrowUp');
  await page.keyboard.press('Enter');
  const r0after = Number(await page.inputValue('#f-game-A0-0'));
  check('regime map: arrow + Enter sets A0', Math.abs(r0after - (r0 + 0.1)) < 1e-9, `R0 ${r0} -> ${r0after}`);

  // A number the page cannot read is marked in place, before anything is sent.
  await page.fill('#f-game-A0-1', 'four');
  await page.click('#submit');
  const cellErr = (await page.textContent('[data-ptr="/game/A0"] .field-error')).trim();
  check(
    'an unreadable A0 entry is marked next to A0',
    cellErr.startsWith('S0:') && (await page.getAttribute('#f-game-A0-1', 'aria-invalid')) === 'true',
    cellErr,
  );
  await page.fill('#f-game-A0-1', '4');

  // A bad field: the API's error shows next to it.
  await page.fill('#f-game-theta', '-1');
  const rejected = page.waitForResponse((r) => r.url().endsWith('/api/v1/jobs') && r.request().method() === 'POST');
  await page.click('#submit');
  const bad = await rejected;
  const badBody = await bad.json();
  check(
    'POST with theta = -1 is rejected with a field error',
    bad.status() >= 400 && (badBody.errors || []).some((e) => e.pointer === '/game/theta'),
    `status ${bad.status()}`,
  );
  const err = page.locator('[data-ptr="/game/theta"] .field-error');
  await err.waitFor({ state: 'visible', timeout: 5000 });
  const msg = (await err.textContent()).trim();
  const apiMsg = badBody.errors.find((e) => e.pointer === '/game/theta').message;
  check('the error is shown next to the theta field', msg.includes(apiMsg), `"${msg}"`);
  check(
    'the theta input is marked invalid and focused',
    (await page.getAttribute('#f-game-theta', 'aria-invalid')) === 'true' &&
      (await page.evaluate(() => document.activeElement?.id)) === 'f-game-theta',
  );
  await page.locator('#problem-panel').screenshot({ path: path.join(ARTIFACTS, 'field-error.png') });

  // Narrow window.
  await page.setViewportSize({ width: 420, height: 900 });
  await page.waitForTimeout(300);
  const overflow = await page.evaluate(
    () => document.documentElement.scrollWidth - document.documentElement.clientWidth,
  );
  await page.screenshot({ path: path.join(ARTIFACTS, 'narrow-420.png'), fullPage: true });
  check('no horizontal scrolling at 420 px', overflow <= 0, `${overflow} px too wide`);

  check('no requests left the server', offsite.length === 0, offsite.join(' '));
  check('no errors in the page', problems.length === 0, problems.join('; '));
  clearTimeout(watchdog);
  finish(
    0,
    `e2e_dashboard: PASS (${checks.length} checks in ${((Date.now() - started) / 1000).toFixed(1)} s; screenshots in ${ARTIFACTS})`,
  );
}

main().catch(async (e) => {
  clearTimeout(watchdog);
  for (const p of problems) log(p);
  if (page) await page.screenshot({ path: path.join(ARTIFACTS, 'failure.png'), fullPage: true }).catch(() => {});
  finish(
    1,
    `e2e_dashboard: FAIL (${e.message.split('\n')[0]}) after ${checks.filter((c) => c.ok).length} passing checks, ${((Date.now() - started) / 1000).toFixed(1)} s`,
  );
});
