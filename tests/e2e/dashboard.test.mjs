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
const BUDGET_S = Number(process.env.OTOC_E2E_TIMEOUT || 330); // see the README for the time it takes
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
      // No express worker: the restart check needs a small job to wait behind two long ones.
      '--express-work',
      '0',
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
  // The server sends Content-Security-Policy: default-src 'self', so the test
  // injects nothing into the page itself: axe-core comes as an init script
  // (not subject to the page's policy) and screenshots keep the caret
  // (hiding it injects an inline style).
  await context.addInitScript({ path: path.join(HERE, 'node_modules', 'axe-core', 'axe.min.js') });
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
  // A stream ends by design, and a reload aborts what was in flight.
  page.on('requestfailed', (r) => {
    if (!r.url().includes('/events') && r.failure()?.errorText !== 'net::ERR_ABORTED')
      problems.push(`request failed: ${r.url()} (${r.failure()?.errorText})`);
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

  const axeReport = [];
  // axe-core's default rule set (WCAG 2 A/AA and best practices) on the page as it is.
  const axeCheck = async (label) => {
    const v = await page.evaluate(async () =>
      (await window.axe.run(document, { resultTypes: ['violations'] })).violations.map((x) => ({
        id: x.id,
        impact: x.impact,
        nodes: x.nodes.length,
        target: x.nodes[0]?.target?.join(' '),
        why: x.nodes[0]?.failureSummary?.split('\n').slice(0, 2).join(' '),
      })),
    );
    axeReport.push(`${label}: ${v.length} violations`);
    check(`axe-core: no violations at ${label}`, v.length === 0, JSON.stringify(v).slice(0, 1500));
  };
  // A fresh page at a URL of the dashboard (as a link or a reload would open it).
  const reloadAt = async (hash) => {
    await page.evaluate((h) => history.replaceState(null, '', h), hash);
    await page.reload();
  };
  const shot = (name, opts = {}) =>
    page.screenshot({ path: path.join(ARTIFACTS, `${name}.png`), caret: 'initial', ...opts });
  const choosePreset = async (name) => {
    await page.selectOption('#preset', name);
    await page.waitForSelector(`#preset-description[data-preset="${name}"]`, { timeout: 5000 });
  };
  const jobPost = () =>
    page.waitForResponse((r) => r.url().endsWith('/api/v1/jobs') && r.request().method() === 'POST');
  const statesPlotted = () =>
    page.waitForFunction(() => Number(document.querySelector('#plot-states')?.dataset.points) > 0, null, {
      timeout: 30000,
    });
  const points = async (sel) => Number(await page.getAttribute(sel, 'data-points'));
  // Solve the preset loaded in the form; resolves with the job id once the result is drawn.
  const solve = async (status = 'succeeded') => {
    const posted = jobPost();
    await page.click('#submit');
    const id = (await (await posted).json()).id;
    await page.waitForFunction(
      ([id, status]) =>
        location.hash.includes(`run=${id}`) && document.querySelector('#run-status')?.dataset.status === status,
      [id, status],
      { timeout: 45000 },
    );
    if (status === 'succeeded') await page.waitForSelector('#run-reason', { timeout: 30000 });
    return id;
  };

  // ---- the first load: page weight -------------------------------------------------------
  await page.goto(base);
  await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
  await page.waitForTimeout(300); // the preset specs, fetched in the background
  const weight = await page.evaluate(() => {
    const entries = [performance.getEntriesByType('navigation')[0], ...performance.getEntriesByType('resource')];
    const api = entries.filter((e) => e.name.includes('/api/v1/'));
    const sum = (es) => es.reduce((s, e) => s + e.transferSize, 0);
    return { total: sum(entries), requests: entries.length, api: sum(api), apiRequests: api.length };
  });
  const kb = (b) => `${(b / 1024).toFixed(1)} KB`;
  check(
    'page weight at most 120 KiB (everything transferred until ready, as served)',
    weight.total > 20000 && weight.total <= 120 * 1024,
    `${kb(weight.total)} over ${weight.requests} requests (${kb(weight.total - weight.api)} static, ${kb(weight.api)} in ${weight.apiRequests} API answers)`,
  );
  check('page loads and lists the presets', (await page.locator('#preset option[value="fig4a"]').count()) === 1);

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
        .map((e) => [e.closest('[data-ptr]').dataset.ptr, e.placeholder, e.closest('[data-optional]') !== null]),
    );
  // A member the spec may leave out (a floor) shows "optional" where the defaults lack it.
  const expectedPlaceholder = (doc, ptr, cell, optional) => {
    const value = ptr
      .split('/')
      .slice(1)
      .reduce((o, k) => o?.[k], doc);
    if (optional && value === undefined) return 'optional';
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
    const wrong = fields.filter(
      ([ptr, ph, optional]) => ph !== expectedPlaceholder(doc, ptr, /\/A[01]\/\d$/.test(ptr), optional),
    );
    check(
      `${what}: every empty field shows the server's default`,
      fields.length >= 10 && wrong.length === 0,
      `${fields.length} fields; wrong: ${JSON.stringify(wrong)}`,
    );
  }
  await page.selectOption('#f-task', 'solve');

  // ---- fig4a: choosing the preset is enough ---------------------------------------------------
  await choosePreset('fig4a');
  const fig4aPreset = (await api('presets/fig4a')).body;
  check(
    'choosing fig4a fills the form, no Load needed',
    (await page.inputValue('#f-problem')) === 'propaganda' && (await page.inputValue('#f-game-A0-0')) === '4.5',
  );
  const regime = (await post('regime', { game: fig4aPreset.spec.game })).body;
  const readout = `A0 is ${regime.label}: ${regime.outcome}.`;
  const shownReadout = () => page.textContent('#plot-regime .readout');
  for (let i = 0; i < 50 && !(await shownReadout()).startsWith(readout); i++) await page.waitForTimeout(100);
  check(
    "the regime map shows the server's label and outcome for A0",
    (await shownReadout()).startsWith(readout),
    await shownReadout(),
  );
  const resultUrls = [];
  page.on('request', (r) => /\/result(\?|$)/.test(r.url()) && resultUrls.push(decodeURIComponent(r.url())));
  const firstPost = jobPost();
  const id = await solve();
  const body = JSON.parse((await firstPost).request().postData());
  // {preset, overrides}: the preset it came from (the server's search finds it by name) and the whole spec.
  const sent = body.overrides;
  check(
    "Solve sends the chosen preset's name and problem",
    body.preset === 'fig4a' &&
      sent.problem === 'propaganda' &&
      JSON.stringify(sent.game.A0) === JSON.stringify(fig4aPreset.spec.game.A0),
    JSON.stringify(body).slice(0, 120),
  );
  await statesPlotted();
  await page.waitForFunction(() => document.querySelector('#plot-states').dataset.afterHorizon !== '', null, {
    timeout: 20000,
  });
  log(`job ${id} succeeded and is plotted`);

  const result = await api(`jobs/${id}/result`);
  const shownJ = await page.getAttribute('#run-J', 'data-value');
  check('J shown equals the API result J', Number(shownJ) === result.body.J, `page ${shownJ}, API ${result.body.J}`);
  const jText = (await page.textContent('#run-J')).trim();
  check(
    'the run card shows J to every digit the API sends',
    jText === String(result.body.J) && jText.replace(/^-?0\.|[.-]/g, '').length >= 15,
    `${jText} (API ${result.body.J})`,
  );
  const iterText = (await page.textContent('#run-iteration')).trim();
  const K = (await api(`jobs/${id}`)).body.progress.iterations;
  check('progress reads "k of K"', K === 20 && iterText === `${result.body.iterations_done} of ${K}`, iterText);
  check(
    'the stop reason is in words',
    (await page.textContent('#run-reason')) === 'the iteration limit K' &&
      (await page.getAttribute('#run-reason', 'data-status')) === result.body.status,
    await page.textContent('#run-reason'),
  );
  check(
    'fig4a (|Θ| fell 3500-fold) carries no convergence warning',
    (await page.locator('#run-convergence').count()) === 0,
  );
  check(
    "the card shows the server's convergence verdict and its reason (the page judges nothing)",
    result.body.convergence === 'converged' &&
      (await page.getAttribute('#run-verdict', 'data-verdict')) === result.body.convergence &&
      (await page.getAttribute('#run-verdict', 'title')) === result.body.convergence_reason &&
      result.body.convergence_reason.startsWith('Converged: stopped by the iteration limit K at k = 20'),
    `${result.body.convergence}: ${result.body.convergence_reason}`,
  );
  check(
    "the paper's J is shown for a preset run",
    (await page.textContent('#run-paper')) === `J = ${fig4aPreset.published_J}`,
  );
  check(
    'the page asks only for what it draws (no costates)',
    resultUrls.length === 2 &&
      resultUrls.every((u) => u.includes('exclude=trajectory.lambda,after') || u.endsWith('fields=after')),
    resultUrls.join(' '),
  );
  const interior = regime.fixed_points.filter((p) => p.x > 0 && p.x < 1 && p.n > 0 && p.n < 1);
  await page.waitForFunction(
    () => document.querySelector('#plot-phase figcaption').textContent.includes('fixed point'),
    null,
    { timeout: 10000 },
  );
  const phaseCaption = await page.textContent('#plot-phase figcaption');
  check(
    'the phase portrait marks the fixed point the server found',
    interior.length === 1 && phaseCaption.includes(interior[0].kind),
    phaseCaption,
  );
  for (const [plot, min] of [
    ['#plot-states', 3 * 5001],
    ['#plot-control', 5000],
    ['#plot-J', K + 1],
    ['#plot-theta', K + 1],
    ['#plot-phase', 5001],
  ]) {
    const n = await points(plot);
    check(`${plot} holds data`, n >= min, `${n} values`);
  }
  const legend = (sel) => page.$$eval(`${sel} .u-legend .u-series`, (s) => s.map((e) => e.textContent));
  const statesLegend = (await legend('#plot-states')).join('|');
  check(
    'u has its own panel: the state plot draws x, n, o only',
    /x cooperators/.test(statesLegend) &&
      /o opinion/.test(statesLegend) &&
      !/u control/.test(statesLegend) &&
      /u control/.test((await legend('#plot-control')).join('|')),
    statesLegend,
  );
  check(
    'the after-horizon continuation is marked on the states plot',
    (await page.getAttribute('#plot-states', 'data-after-horizon')) === '50..100',
  );
  const inked = await page.evaluate(() =>
    [...document.querySelectorAll('#plots canvas')]
      .filter((c) => c.offsetParent)
      .map((c) => {
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let ink = 0;
        for (let i = 0; i < d.length; i += 16)
          if (d[i + 3] > 0 && (d[i] < 200 || d[i + 1] < 200 || d[i + 2] < 200)) ink++;
        return ink;
      }),
  );
  check('every visible plot canvas has ink', inked.length >= 6 && inked.every((n) => n > 50), JSON.stringify(inked));

  // Colour-blind-safe: the lines differ under simulated deuteranopia (Machado et al. 2009, severity 1).
  const strokes = await page.evaluate(() =>
    Object.fromEntries(
      [...document.querySelectorAll('#plot-states .u-series, #plot-control .u-series')]
        .map((s) => [s.textContent.trim()[0], getComputedStyle(s.querySelector('.u-marker') || s).borderColor])
        .filter(([k, c]) => 'xnou'.includes(k) && c),
    ),
  );
  const deut = (css) => {
    const [r, g, b] = css
      .match(/\d+/g)
      .map((v) => Number(v) / 255)
      .map((c) => (c <= 0.04045 ? c / 12.92 : ((c + 0.055) / 1.055) ** 2.4));
    return [
      0.367322 * r + 0.860646 * g - 0.227968 * b,
      0.280085 * r + 0.672501 * g + 0.047413 * b,
      -0.01182 * r + 0.04294 * g + 0.968881 * b,
    ];
  };
  const lab = ([r, g, b]) => {
    const f = (t) => (t > 0.008856 ? Math.cbrt(t) : 7.787 * t + 16 / 116);
    const X = f((0.4124 * r + 0.3576 * g + 0.1805 * b) / 0.9505),
      Y = f(0.2126 * r + 0.7152 * g + 0.0722 * b),
      Z = f((0.0193 * r + 0.1192 * g + 0.9505 * b) / 1.089);
    return [116 * Y - 16, 500 * (X - Y), 200 * (Y - Z)];
  };
  const dE = (a, b) => Math.hypot(...lab(deut(a)).map((v, i) => v - lab(deut(b))[i]));
  const pairs = [
    ['x', 'u'],
    ['n', 'o'],
    ['x', 'n'],
    ['x', 'o'],
  ].map(([a, b]) => [`${a}/${b}`, strokes[a] && strokes[b] ? dE(strokes[a], strokes[b]) : 0]);
  check(
    'x, n, o and u stay apart under simulated deuteranopia (ΔE > 20)',
    pairs.every(([, d]) => d > 20),
    pairs.map(([p, d]) => `${p} ${d.toFixed(0)}`).join(', '),
  );
  await page.evaluate(() => window.scrollTo(0, 0));
  await shot('fig4a-1280x800');
  await shot('fig4a-full', { fullPage: true });

  // Exact values without a mouse: the states plot takes the arrow keys.
  await page.focus('#plot-states .u-wrap');
  await page.keyboard.press('End');
  const said = await page.getAttribute('#plot-states', 'data-readout');
  check(
    'a focused plot reads its values from the keyboard',
    said?.startsWith('t = 100:') &&
      said.includes('x cooperators') &&
      (await page.getAttribute('#plot-states .u-wrap', 'role')) === 'img',
    said,
  );
  check(
    'a plot has a text alternative',
    /x cooperators|x from/.test(await page.getAttribute('#plot-states .u-wrap', 'aria-label')),
  );

  // The control's scale: linear or a symmetric log (asinh), for spikes next to small values.
  await page.selectOption('#plot-control .card-tools select', 'asinh');
  const uScale = await page.getAttribute('#plot-control', 'data-y-scale');
  check(
    'the control plot switches to a symmetric-log scale',
    uScale === 'asinh' && (await points('#plot-control')) >= 5000,
    uScale,
  );
  await page.selectOption('#plot-control .card-tools select', 'linear');

  // Downloads: trajectory CSV (with the costates), J/Θ history CSV, a high-resolution PNG named after run and plot.
  const grab = async (sel) => {
    const [dl] = await Promise.all([page.waitForEvent('download'), page.click(sel)]);
    return { name: dl.suggestedFilename(), data: fs.readFileSync(await dl.path()) };
  };
  const csv = (await grab('#download-csv')).data.toString('utf8').trim().split('\n');
  check(
    'trajectory CSV has a header and a row per grid point',
    csv[0].startsWith('segment,t,x,n,o,u,lambda_x') && csv.length > 5001,
    `${csv.length} lines`,
  );
  const hist = await grab('#download-history');
  const histRows = hist.data.toString('utf8').trim().split('\n');
  check(
    'J/Θ history as CSV, one row per iterate',
    histRows[0] === 'k,J,theta,step,backtracks' &&
      histRows.length === K + 2 &&
      hist.name === `fig4a-${id.slice(-6).toLowerCase()}-history.csv`,
    hist.name,
  );
  const cssWidth = await page.evaluate(() => document.querySelector('#plot-states .card-body').clientWidth);
  // An export: open the plot's (or figure's) menu, set the size if asked, press a format.
  const exportAs = async (menu, format, size) => {
    await page.evaluate((m) => (document.querySelector(m).open = true), menu);
    if (size) {
      await page.fill(`${menu} input[id$="-w"]`, String(size[0]));
      await page.fill(`${menu} input[id$="-h"]`, String(size[1]));
    }
    const got = await grab(`${menu} button[data-format="${format}"]`);
    await page.evaluate((m) => (document.querySelector(m).open = false), menu);
    return got;
  };
  const png = await exportAs('#plot-states .export', 'png');
  const pngW = png.data.readUInt32BE(16),
    pngH = png.data.readUInt32BE(20);
  check(
    'PNG: at least twice the screen resolution, named after the run and the plot',
    png.data.subarray(0, 8).toString('hex') === '89504e470d0a1a0a' &&
      pngW >= 2 * cssWidth &&
      png.name === `fig4a-${id.slice(-6).toLowerCase()}-states.png`,
    `${png.name} ${pngW}×${pngH} for a ${cssWidth} px wide plot`,
  );
  fs.writeFileSync(path.join(ARTIFACTS, 'exported-states.png'), png.data);
  // SVG at a chosen size: it opens in the browser, its axis labels, title and legend are text.
  const svg = await exportAs('#plot-states .export', 'svg', [640, 400]);
  fs.writeFileSync(path.join(ARTIFACTS, 'exported-states.svg'), svg.data);
  const svgPage = await context.newPage();
  await svgPage.goto(`data:image/svg+xml;base64,${svg.data.toString('base64')}`); // as a file would open
  const svgSeen = await svgPage.evaluate(() => ({
    root: document.documentElement.tagName,
    width: document.documentElement.getAttribute('width'),
    height: document.documentElement.getAttribute('height'),
    texts: [...document.querySelectorAll('text')].map((t) => t.textContent),
    paths: document.querySelectorAll('path').length,
    box: document.documentElement.getBBox ? document.documentElement.getBBox().width : 0,
  }));
  await svgPage.screenshot({ path: path.join(ARTIFACTS, 'exported-states-svg.png') });
  await svgPage.close();
  const want = ['time t', 'state (fraction)', 'x cooperators', 'n environment', 'o opinion', 'States x, n, o: fig4a'];
  check(
    'SVG: opens in Chromium at the chosen size, with the axis labels, title and legend as text',
    svgSeen.root === 'svg' &&
      svgSeen.width === '640' &&
      svgSeen.height === '400' &&
      want.every((w) => svgSeen.texts.includes(w)) &&
      svgSeen.paths >= 8 &&
      svg.name === `fig4a-${id.slice(-6).toLowerCase()}-states.svg`,
    `${svg.name}: ${svgSeen.root} ${svgSeen.width}×${svgSeen.height}, ${svgSeen.paths} paths, texts ${svgSeen.texts.slice(0, 12).join(' | ')}`,
  );
  // PDF: one page of the chosen size (pt), the plot drawn as vectors, its labels as text.
  const pdf = await exportAs('#plot-states .export', 'pdf', [640, 400]);
  fs.writeFileSync(path.join(ARTIFACTS, 'exported-states.pdf'), pdf.data);
  const pdfText = pdf.data.toString('latin1');
  const pages = pdfText.match(/\/Type \/Page(?!s)/g) || [];
  const media = pdfText.match(/\/MediaBox \[0 0 ([\d.]+) ([\d.]+)\]/);
  const pdfStrokes = (pdfText.match(/\nS\n/g) || []).length;
  check(
    'PDF: one page of the chosen size with the plot (strokes) and its axis labels (text)',
    pdfText.startsWith('%PDF-1.4') &&
      pdfText.trimEnd().endsWith('%%EOF') &&
      pages.length === 1 &&
      media &&
      Number(media[1]) === 480 &&
      Number(media[2]) === 300 &&
      pdfStrokes >= 8 &&
      ['(time t)', '(state \\(fraction\\))', '(x cooperators)'].every((t) => pdfText.includes(t)),
    `${pdf.name}: ${pages.length} page(s), MediaBox ${media?.[1]}×${media?.[2]} pt, ${pdfStrokes} strokes`,
  );
  // The paper's layouts as one multi-panel figure each.
  for (const [key, titles] of [
    ['states-control', ['States x, n, o', 'Control u(t)', 'time t', 'control u']],
    ['J-theta', ['Objective J(u_k) per iteration', '|Θ(u_k)| per iteration', 'iteration k']],
  ]) {
    const fig = await exportAs(`details:has(#figure-${key}-w)`, 'svg');
    const text = fig.data.toString('utf8');
    fs.writeFileSync(path.join(ARTIFACTS, `exported-${key}.svg`), fig.data);
    const missing = titles.filter((t) => !text.includes(`>${t.replace(/&/g, '&amp;')}<`));
    check(
      `the figure layout "${key}" exports as one SVG holding both panels`,
      !missing.length && fig.name === `fig4a-${id.slice(-6).toLowerCase()}-${key}.svg`,
      `${fig.name}; missing: ${missing.join(', ')}`,
    );
  }
  const figPdf = await exportAs('details:has(#figure-states-control-w)', 'pdf');
  check(
    'the states-and-control figure exports as a one-page PDF',
    (figPdf.data.toString('latin1').match(/\/Type \/Page(?!s)/g) || []).length === 1,
    figPdf.name,
  );

  // ---- click to state plot, several times (the machine is shared: the median is reported) ---
  // The first state plot is u_0's states from the job's event stream (`states`), drawn
  // while it solves; the result's replace them. Both are timed from the click.
  await page.evaluate(() => {
    document.addEventListener('click', (e) => e.target.id === 'submit' && (window.__clicked = performance.now()), true);
    new MutationObserver(() => {
      const card = document.querySelector('#plot-states');
      if (!window.__clicked || !(Number(card.dataset.points) > 0)) return;
      const at = performance.now() - window.__clicked;
      if (!window.__plotted)
        window.__plotted = { ms: at, run: location.hash, preview: card.dataset.preview, points: card.dataset.points };
      if (!window.__final && card.dataset.preview === '' && card.dataset.afterHorizon) window.__final = at;
    }).observe(document.querySelector('#plot-states'), { attributes: true });
  });
  const timings = [];
  for (let i = 0; i < 5; i++) {
    await page.evaluate(() => (window.__plotted = window.__final = null));
    const posted = jobPost();
    await page.click('#submit');
    const tid = (await (await posted).json()).id;
    await page.waitForFunction(() => window.__plotted, null, { timeout: 30000 });
    const first = await page.evaluate(() => window.__plotted);
    if (!first.run.includes(tid)) throw new Error(`timed the wrong plot: ${first.run}, not ${tid}`);
    // The next click only once this run is drawn in full (its continuation too).
    await page.waitForSelector('#run-reason', { timeout: 20000 });
    await page.waitForFunction(() => window.__final, null, { timeout: 20000 });
    const st = (await api(`jobs/${tid}`)).body;
    // When the page asked for the result and when it had it, from the click.
    const [resultStart, resultEnd, final] = await page.evaluate((tid) => {
      const e = performance.getEntriesByType('resource').find((x) => x.name.includes(`/jobs/${tid}/result?exclude`));
      return e
        ? [e.startTime - window.__clicked, e.responseEnd - window.__clicked, window.__final]
        : [NaN, NaN, window.__final];
    }, tid);
    timings.push({
      id: tid,
      ms: first.ms,
      preview: first.preview === 'u0',
      previewPoints: first.preview === 'u0' ? Number(first.points) : null,
      final,
      server: Date.parse(st.finished_at) - Date.parse(st.created_at),
      solve: st.summary.solve_ms,
      resultStart,
      resultEnd,
    });
  }
  const median = (xs) => [...xs].sort((a, b) => a - b)[Math.floor(xs.length / 2)];
  const clickMs = median(timings.map((t) => t.ms));
  const finalMs = median(timings.map((t) => t.final));
  const previews = timings.filter((t) => t.preview);
  // The stream's states are u_0's trajectory, a solve of no iterations at every s-th grid point.
  {
    // A fig4a job's stream (one opened after the job started replays it from its start).
    const stream = await subscribe((await post('jobs', { preset: 'fig4a' })).body.id);
    const events = await stream.read();
    const states = events.find((e) => e.event === 'states')?.data;
    check(
      "a fig4a job's stream carries its states before its first iteration",
      !!states && events.findIndex((e) => e.event === 'states') < events.findIndex((e) => e.event === 'iteration'),
      events
        .map((e) => e.event)
        .slice(0, 4)
        .join(', '),
    );
    const none = (await post('jobs', { preset: 'fig4a', overrides: { solver: { iterations: 0 } } })).body.id;
    for (let i = 0; i < 300 && (await api(`jobs/${none}`)).body.status !== 'succeeded'; i++)
      await new Promise((r) => setTimeout(r, 100)); // the result check below says if it never came
    const u0 = (await api(`jobs/${none}/result?fields=trajectory`)).body.trajectory;
    const N = u0.t.length - 1,
      stride = Math.ceil(N / 2000);
    const at = (j) => Math.min(j * stride, N);
    const same = ['t', 'x', 'n', 'o'].every((v) => states[v].every((y, j) => y === u0[v][at(j)]));
    check(
      "the states event holds u_0's trajectory (a solve of no iterations) at every s-th point",
      same && states.t.at(-1) === u0.t.at(-1) && states.t.length <= 2001,
      `${states.t.length} points, stride ${stride}`,
    );
  }
  const TOLERATED = Number(process.env.OTOC_E2E_PLOT_MS || 2000);
  check(
    `click to state plot for fig4a: median of 5 at most ${TOLERATED} ms here (target 400 ms)`,
    clickMs <= TOLERATED,
    // A stream that connects only after its job ended (under load) has no states: then the result's come first.
    `first state plot median ${clickMs.toFixed(0)} ms (u_0's in ${previews.length} of 5) [${timings.map((t) => t.ms.toFixed(0)).join(', ')}]; the result's state plot median ${finalMs.toFixed(0)} ms [${timings.map((t) => t.final.toFixed(0)).join(', ')}]; server submit to finish median ${median(timings.map((t) => t.server))} ms, solve ${median(timings.map((t) => t.solve)).toFixed(0)} ms; result request from click median ${median(timings.map((t) => t.resultStart)).toFixed(0)}–${median(timings.map((t) => t.resultEnd)).toFixed(0)} ms; load average ${os
      .loadavg()
      .map((x) => x.toFixed(2))
      .join(' ')}`,
  );

  // ---- URL restore after reload ----------------------------------------------------------
  check('the run is in the URL', page.url().includes('#/run?') && page.url().includes(`run=`), page.url());
  const lastId = new URL(page.url().replace('#/run?', '?')).searchParams.get('run');
  await reloadAt(`#/run?run=${id}`);
  await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
  await page.waitForFunction((v) => document.querySelector('#run-J')?.dataset.value === v, String(result.body.J), {
    timeout: 15000,
  });
  await statesPlotted();
  check(
    'a reload restores the run from the URL: label, J, plots and form',
    (await page.textContent('#run-label')) === 'fig4a' &&
      (await page.getAttribute('#preset-description', 'data-preset')) === 'fig4a',
  );

  // A job far from every preset is named by its problem alone, once, when opened by URL.
  const farId = (
    await post('jobs', {
      preset: 'fig5a',
      overrides: { horizon: 10, objective: { C1: 2, C2: 0.5 }, initial: { x: 0.4 }, solver: { iterations: 3 } },
    })
  ).body.id;
  await reloadAt(`#/run?run=${farId}`);
  await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
  await page.waitForFunction(() => document.querySelector('#run-J')?.dataset.value, null, { timeout: 15000 });
  const farTitle = (await page.textContent('.run-title')).replace(/\s+/g, ' ').trim();
  check(
    'a job far from every preset is titled by its problem once',
    (await page.textContent('#run-label')) === 'awareness' && !farTitle.includes('awareness awareness'),
    farTitle,
  );
  const farForm = await page.textContent('#preset-description');
  check(
    'the form says which job it was filled from',
    farForm === `Filled from job ${farId.slice(-6).toLowerCase()}, which no preset is within three changes of.` &&
      (await page.inputValue('#f-horizon')) === '10',
    farForm,
  );

  // ---- a solve that has not converged (item 5) -------------------------------------------
  await choosePreset('fig2a');
  for (const [i, v] of ['4', '2.5', '3', '3'].entries()) await page.fill(`#f-game-A0-${i}`, v);
  await page.waitForFunction(() => document.querySelector('#preset-description').dataset.edited === 'true', null, {
    timeout: 5000,
  });
  check(
    'the description says what was changed from the preset',
    (await page.textContent('#preset-description')).startsWith('Edited from fig2a: /game/A0 = [4,2.5,3,3]'),
    await page.textContent('#preset-description'),
  );
  const stallId = await solve();
  const stall = (await api(`jobs/${stallId}/result?fields=convergence,convergence_reason`)).body;
  await page.waitForSelector('#run-convergence', { timeout: 10000 });
  check(
    "a solve that stopped with |Θ| far from 0 is marked not converged, in the server's words",
    stall.convergence === 'not_converged' &&
      (await page.textContent('#run-convergence')) === stall.convergence_reason &&
      stall.convergence_reason.startsWith('Not converged') &&
      Math.abs(stall.theta) > 1,
    `${stall.status}, Θ = ${stall.theta}: ${await page.textContent('#run-convergence')}`,
  );
  check(
    'its label says what differs from the preset',
    (await page.textContent('#run-label')) === 'fig2a: A0 = [4, 2.5, 3, 3]',
    await page.textContent('#run-label'),
  );

  // ---- live progress and cancel ------------------------------------------------------------
  await choosePreset('fig2a');
  await page.fill('#f-horizon', '300');
  await page.fill('#f-solver-iterations', '5000');
  const longPost = jobPost();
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
  // While it runs, the state plot shows u_0's states from the stream (every 15th of 30000 intervals).
  await page.waitForFunction(() => document.querySelector('#plot-states').dataset.preview === 'u0', null, {
    timeout: 15000,
  });
  check(
    "while a job runs, the state plot shows u_0's states from its stream, said so in its title",
    (await points('#plot-states')) === 2 * 2001 &&
      (await page.textContent('#plot-states h3')) === 'States x, n under the initial control u_0',
    `${await points('#plot-states')} points; ${await page.textContent('#plot-states h3')}`,
  );
  await shot('running');
  await page.click('#cancel');
  await page.waitForSelector('#run-status[data-status="cancelled"]', { timeout: 15000 });
  check('Cancel ends the job as cancelled', (await api(`jobs/${longId}`)).body.status === 'cancelled');
  check('a cancelled job offers its partial result', await page.isVisible('#load-partial'));

  // A solve in coordinates "auto" that breaks down in plain coordinates restarts
  // in logit: the page says so and why, and drops the abandoned iterates. Both
  // workers are kept busy until the page follows the job, so its stream sees the restart.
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
  const restartPost = jobPost();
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
  await page.waitForSelector('#run-reason', { timeout: 30000 });
  await page.locator('#run-card').screenshot({ path: path.join(ARTIFACTS, 'restart-run-card.png'), caret: 'initial' });
  await page.click('#run-details summary');
  const detail = (f) => page.textContent(`#run-details [data-field="${f}"]`);
  const restarted = (await api(`jobs/${restartId}/result`)).body;
  check(
    'the restarted solve ends in logit coordinates with k = 0..K; its details show passes and solve time',
    restarted.coordinates === 'logit' &&
      (await detail('Coordinates')) === 'logit' &&
      restarted.history.map((r) => r.k).join() === '0,1,2,3,4,5,6,7,8,9,10' &&
      (await detail('Passes')) ===
        `${restarted.stats.forward_passes} forward, ${restarted.stats.backward_passes} backward` &&
      /^\d/.test(await detail('Solve time')) &&
      (await detail('otoc version')).length > 0,
    `${restarted.coordinates}, ${restarted.history.length} iterates; version: ${await detail('otoc version')}, method: ${await detail('Method')}`,
  );

  // ---- N-run compare: two fig4a solves, fig2b, and a Figure 3 simulation -------------------
  await choosePreset('fig2b');
  const fig2bId = await solve();
  await page.waitForSelector('#plot-switching[data-points]:not([data-points="0"])', { timeout: 20000 });
  check('incentive run shows its switching function', (await points('#plot-switching')) > 1000);
  await shot('fig2b-1280x800');
  await choosePreset('fig3-v2');
  await page.click('#submit');
  await page.waitForSelector('#run-regime', { timeout: 20000 });
  const simTitle = await page.textContent('#plot-states h3');
  check(
    'a simulation is titled without a control and has no control panel',
    /no control/.test(simTitle) && !(await page.isVisible('#plot-control')),
    simTitle,
  );
  const simId = 'sim:fig3-v2';
  await page.waitForSelector(`#job-table tr[data-id="${simId}"]`, { timeout: 5000 });
  for (const rid of [id, lastId, fig2bId, simId])
    await page.check(`#job-table tr[data-id="${rid}"] input[type="checkbox"]`);
  // The table's filter must not touch the comparison (it once reset the overlay picker).
  await page.selectOption('#job-filter', 'failed');
  await page.waitForFunction(() => !document.querySelector('#job-table tr[data-id]'), null, { timeout: 5000 });
  await page.selectOption('#job-filter', '');
  await page.waitForSelector(`#job-table tr[data-id="${id}"]`, { timeout: 5000 });
  await page.click('#nav-compare');
  await page.waitForSelector('#view-compare[data-loaded="true"] #cmp-phase', { timeout: 30000 });
  await page.waitForFunction(
    () => document.querySelectorAll('#compare-runs tbody tr').length === 4 && document.querySelector('#cmp-J'),
    null,
    { timeout: 30000 },
  );
  const cmpUrl = page.url();
  check(
    'the comparison is in the URL and survived the filter',
    cmpUrl.includes('#/compare?') && cmpUrl.includes(`runs=${id},${lastId},${fig2bId},sim:fig3-v2`),
    cmpUrl,
  );
  const oLegend = (await legend('#cmp-o')).join('|'),
    jLegend = await legend('#cmp-J');
  check(
    'o is drawn only for the runs that have it, J only for solves, each run once',
    !oLegend.includes('fig2b') && oLegend.includes('fig3-v2') && jLegend.length === 4 && new Set(jLegend).size === 4,
    `o: ${oLegend}; J: ${jLegend.join('|')}`,
  );
  const note = await page.textContent('#compare-notes');
  check(
    'the comparison says the runs are of different problems',
    /different problems/.test(note) && /fig2b has none/.test(note),
    note,
  );
  const diffPtrs = await page.$$eval('#spec-diff tr[data-ptr]', (rows) => rows.map((r) => r.dataset.ptr));
  check(
    'a diff of the specs',
    diffPtrs.includes('/problem') && diffPtrs.includes('/solver/initial_guess/type') && !diffPtrs.includes('/game/A1'),
    diffPtrs.join(' '),
  );
  await shot('compare-1280x800', { fullPage: true });
  await page.selectOption('#compare-layout', 'side');
  await page.waitForSelector('#cmp-states-3', { timeout: 10000 });
  check(
    'side by side: one states panel per run',
    (await page.locator('[id^="cmp-states-"]').count()) === 4 && page.url().includes('layout=side'),
  );
  // Time plots zoom together, with a visible reset.
  const box = await page.locator('#cmp-states-0 .u-over').boundingBox();
  await page.mouse.move(box.x + box.width * 0.2, box.y + box.height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width * 0.5, box.y + box.height / 2, { steps: 5 });
  await page.mouse.up();
  const ranges = () =>
    page.evaluate(() =>
      [...document.querySelectorAll('[id^="cmp-states-"] .card-tools button')]
        .filter((b) => b.textContent === 'Reset zoom')
        .map((b) => b.disabled),
    );
  const zoomed = await ranges();
  await page.click('#cmp-states-2 .card-tools button:has-text("Reset zoom")');
  const reset = await ranges();
  check(
    'a zoom applies to every time plot and Reset undoes it',
    zoomed.every((d) => !d) && reset.every((d) => d),
    `${zoomed} -> ${reset}`,
  );
  await shot('compare-side-1280x800', { fullPage: true });
  await page.reload();
  await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
  await page.waitForFunction(
    () =>
      document.querySelector('#view-compare').dataset.loaded === 'true' &&
      document.querySelectorAll('[id^="cmp-states-"]').length === 4,
    null,
    {
      timeout: 30000,
    },
  );
  check(
    'a reload restores the comparison, the simulation and the layout',
    (await page.locator('#compare-runs tbody tr').count()) === 4,
  );
  await axeCheck('1280×800 light, compare view');

  // ---- the run table: labels, paper J, sort, search, delete ---------------------------------
  await page.click('#nav-run');
  await page.waitForSelector('#view-run:not([hidden])');
  await page.waitForSelector(`#job-table tr[data-id="${longId}"]`, { timeout: 5000 });
  const cells = await page.$$eval(`#job-table tr[data-id="${id}"] td`, (tds) =>
    Object.fromEntries(tds.map((td) => [td.className.split(' ')[0], td.textContent])),
  );
  check(
    'the run table names a job after its preset, with parameters, regime, J, paper J and age',
    cells['c-label'] === 'fig4a' &&
      cells['c-problem'] === 'propaganda' &&
      cells['c-theta'] === '0.5' &&
      cells['c-C2'] === '1' &&
      cells['c-A0'] === '[4.5, 4, 3, 3]' &&
      cells['c-regime'] === regime.label &&
      cells['c-J'] === String(Number(result.body.J.toPrecision(6))) &&
      cells['c-paper'] === String(fig4aPreset.published_J) &&
      /^\d+ (s|min)$/.test(cells['c-created']),
    JSON.stringify(cells),
  );
  // The table asks the server (GET /jobs with the query) and draws its answer.
  const listed = async (change, want) => {
    const asked = page.waitForResponse((r) => {
      const u = new URL(r.url());
      return u.pathname.endsWith('/api/v1/jobs') && Object.entries(want).every(([k, v]) => u.searchParams.get(k) === v);
    });
    await change();
    await asked;
    await page.waitForTimeout(100);
  };
  await listed(() => page.click('#job-table th[data-key="J"] button'), { sort: '/summary/J', order: 'desc' });
  const Js = await page.$$eval('#job-table td.c-J', (tds) =>
    tds.map((td) => Number(td.textContent)).filter(Number.isFinite),
  );
  check(
    'sorting by J orders the rows',
    Js.length > 5 && Js.every((v, i) => !i || Js[i - 1] >= v) && page.url().includes('sort=-J'),
    Js.join(' '),
  );
  await listed(() => page.fill('#job-search', 'fig2b'), { q: 'fig2b' });
  const found = await page.$$eval('#job-table tr[data-id] td.c-label', (tds) => tds.map((td) => td.textContent));
  check('search narrows the table', found.length === 1 && found[0] === 'fig2b', found.join(' | '));
  await listed(() => page.fill('#job-search', ''), {});
  await page.click(`#job-table tr[data-id="${longId}"] button:has-text("Delete")`);
  await page.waitForSelector(`#job-table tr[data-id="${longId}"]`, { state: 'detached', timeout: 5000 });
  check('Delete removes a finished job', (await api(`jobs/${longId}`)).status === 404);
  await page.click(`#job-table tr[data-id="${id}"] button:has-text("Open")`);
  await page.waitForFunction((v) => document.querySelector('#run-J')?.dataset.value === v, String(result.body.J), {
    timeout: 10000,
  });
  check('Open reopens the fig4a job', (await page.textContent('#run-label')) === 'fig4a');
  await statesPlotted();

  // A job submitted elsewhere (curl) is named after its preset too.
  const elsewhere = (await post('jobs', { preset: 'fig4a' })).body.id;
  await page.click('#refresh-jobs');
  await page.waitForSelector(`#job-table tr[data-id="${elsewhere}"]`, { timeout: 10000 });
  const named = () => page.textContent(`#job-table tr[data-id="${elsewhere}"] td.c-label`);
  for (let i = 0; i < 30 && (await named()) !== 'fig4a'; i++) await page.waitForTimeout(100); // its spec is fetched after the list
  check('a job from another client is named after its preset', (await named()) === 'fig4a', await named());

  // ---- the form: regime map, field errors ------------------------------------------------
  await page.waitForSelector('#preset-description[data-preset="fig4a"]');
  const r0 = Number(await page.inputValue('#f-game-A0-0'));
  await page.focus('#plot-regime canvas');
  await page.keyboard.press('ArrowUp');
  await page.keyboard.press('Enter');
  const r0after = Number(await page.inputValue('#f-game-A0-0'));
  check('regime map: arrow + Enter sets A0', Math.abs(r0after - (r0 + 0.1)) < 1e-9, `R0 ${r0} -> ${r0after}`);
  check(
    'after a pick on the map the description says the preset was edited',
    (await page.textContent('#preset-description')).startsWith('Edited from fig4a: /game/A0'),
    await page.textContent('#preset-description'),
  );

  await page.fill('#f-game-A0-1', 'four');
  await page.click('#submit');
  const cellErr = (await page.textContent('[data-ptr="/game/A0"] .field-error')).trim();
  check(
    'an unreadable A0 entry is marked next to A0',
    cellErr.startsWith('S0:') && (await page.getAttribute('#f-game-A0-1', 'aria-invalid')) === 'true',
    cellErr,
  );
  await page.fill('#f-game-A0-1', '4');

  // An unknown field is the summary's, not A0's.
  await page.evaluate(() => (document.querySelector('.json-box').open = true));
  const { spec: curSpec } = await page.evaluate(() => ({
    spec: JSON.parse(document.querySelector('#spec-json').value),
  }));
  await page.fill('#spec-json', JSON.stringify({ ...curSpec, game: { ...curSpec.game, foo: 1 } }));
  await page.click('#apply-json');
  const unknown = page.waitForResponse((r) => r.url().endsWith('/api/v1/jobs') && r.request().method() === 'POST');
  await page.click('#submit');
  const unknownBody = await (await unknown).json();
  await page.waitForSelector('#form-errors:not([hidden])');
  const marked = await page.$$eval('[aria-invalid="true"]', (es) => es.map((e) => e.id));
  check(
    'an unknown field is named in the summary and marks no valid field',
    (unknownBody.errors || []).some((e) => e.pointer === '/game/foo') &&
      (await page.textContent('#form-errors')).includes('/game/foo') &&
      marked.length === 0,
    `marked: ${marked.join(',')}; ${await page.textContent('#form-errors')}`,
  );
  await page.fill('#spec-json', JSON.stringify(curSpec));
  await page.click('#apply-json');

  await page.fill('#f-game-theta', '-1');
  const rejected = jobPost();
  await page.click('#submit');
  const bad = await rejected;
  const badBody = await bad.json();
  check(
    'POST with theta = -1 is rejected with a field error',
    bad.status() === 422 && (badBody.errors || []).some((e) => e.pointer === '/game/theta'),
  );
  const err = page.locator('[data-ptr="/game/theta"] .field-error');
  await err.waitFor({ state: 'visible', timeout: 5000 });
  const apiMsg = badBody.errors.find((e) => e.pointer === '/game/theta').message;
  check('the error is shown next to the theta field', (await err.textContent()).includes(apiMsg));
  check(
    'the theta input is marked invalid and focused',
    (await page.getAttribute('#f-game-theta', 'aria-invalid')) === 'true' &&
      (await page.evaluate(() => document.activeElement?.id)) === 'f-game-theta',
  );
  await page.locator('#problem-panel').screenshot({ path: path.join(ARTIFACTS, 'field-error.png'), caret: 'initial' });
  await page.fill('#f-game-theta', '0.5');

  // ---- the solver's method and starts -----------------------------------------------------
  await choosePreset('fig4a');
  await page.selectOption('#f-solver-method', 'lbfgsb');
  const lbfgsbPost = jobPost();
  const lbfgsbId = await solve();
  const lbfgsbSent = JSON.parse((await lbfgsbPost).request().postData()).overrides;
  const lbfgsb = (await api(`jobs/${lbfgsbId}/result?fields=gradient_norm`)).body;
  await page.click('#run-details summary');
  const methodShown = () => page.textContent('#run-details [data-field="Method"]');
  for (let i = 0; i < 50 && (await methodShown()) !== 'lbfgsb'; i++) await page.waitForTimeout(100); // the job's spec follows its result
  check(
    'lbfgsb: the form sends solver.method; the run shows the method, J and the gradient norm',
    lbfgsbSent.solver.method === 'lbfgsb' &&
      (await methodShown()) === 'lbfgsb' &&
      Number(await page.getAttribute('#run-J', 'data-value')) === lbfgsb.J &&
      lbfgsb.gradient_norm > 0 &&
      Number(await page.getAttribute('#run-gradient', 'data-value')) === lbfgsb.gradient_norm &&
      (await page.locator('#run-starts').count()) === 0,
    `sent ${lbfgsbSent.solver.method}, shown ${await methodShown()}, gradient norm ${await page.textContent('#run-gradient')}`,
  );

  // Two starts: the form sends them instead of u₀, the run lists each start's outcome.
  const starts = [{ type: 'zero' }, { type: 'constant', value: 0.5 }];
  await page.fill('#f-solver-starts', JSON.stringify(starts));
  check('a list of starts replaces u₀ in the form', await page.isHidden('#f-solver-initial_guess-type'));
  const startsPost = jobPost();
  const startsId = await solve();
  const startsSent = JSON.parse((await startsPost).request().postData()).overrides;
  const multi = (await api(`jobs/${startsId}/result?fields=starts`)).body;
  await page.waitForSelector('#run-starts', { timeout: 10000 });
  const startRows = await page.$$eval('#run-starts tr:has(td)', (rs) =>
    rs.map((r) => [...r.cells].map((c) => c.textContent)),
  );
  const wantRows = multi.starts.map((o, i) => [
    ['zero', 'constant 0.5'][i],
    String(Number(o.J.toPrecision(8))),
    { iterations: 'K reached', tolerance: 'tolerance', line_search_stalled: 'stalled' }[o.status],
    String(o.iterations),
  ]);
  check(
    'two starts give a starts table: each start with its J, stop reason and iterations',
    JSON.stringify(startsSent.solver.starts) === JSON.stringify(starts) &&
      !startsSent.solver.initial_guess &&
      multi.starts.length === 2 &&
      JSON.stringify(startRows) === JSON.stringify(wantRows),
    `${JSON.stringify(startRows)} vs ${JSON.stringify(wantRows)}`,
  );
  await page.locator('#run-card').screenshot({ path: path.join(ARTIFACTS, 'starts-run-card.png'), caret: 'initial' });
  await axeCheck('1280×800 light, a multi-start run');

  // A bad start: the server's 422 names /solver/starts/1/value, shown next to the starts field.
  await page.fill('#f-solver-starts', JSON.stringify([{ type: 'zero' }, { type: 'zero', value: 1 }]));
  const badStartsPost = jobPost();
  await page.click('#submit');
  const badStarts = await badStartsPost;
  const badStartsErr = ((await badStarts.json()).errors || []).find((e) => e.pointer === '/solver/starts/1/value');
  const startsErr = page.locator('[data-ptr="/solver/starts"] .field-error');
  await startsErr.waitFor({ state: 'visible', timeout: 5000 });
  check(
    "a bad start shows the server's error next to the starts field, marked and focused",
    badStarts.status() === 422 &&
      badStartsErr &&
      (await startsErr.textContent()) === `1/value: ${badStartsErr.message}` &&
      (await page.getAttribute('#f-solver-starts', 'aria-invalid')) === 'true' &&
      (await page.evaluate(() => document.activeElement?.id)) === 'f-solver-starts',
    await startsErr.textContent(),
  );
  await page.fill('#f-solver-starts', '[{"type": "zero"');
  await page.click('#submit');
  check(
    'starts that are not JSON are caught by the page, next to the field',
    (await startsErr.textContent()).startsWith('not JSON'),
    await startsErr.textContent(),
  );
  await page.fill('#f-solver-starts', '');
  await page.selectOption('#f-solver-method', 'hill_climb');

  // ---- the phone path: after Solve the view moves to the result, and back on demand ------------
  for (const [w, h, stacked] of [
    [390, 844, true],
    [768, 1024, true],
    [1440, 900, false],
  ]) {
    await page.setViewportSize({ width: w, height: h });
    await reloadAt(`#/run?run=${id}`);
    await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
    await page.waitForSelector('#preset-description[data-preset="fig4a"]', { timeout: 15000 });
    await page.evaluate(() => window.scrollTo(0, 0));
    const pathId = await solve();
    await statesPlotted();
    const seen = await page.evaluate(() => ({
      run: document.querySelector('#view-run').getBoundingClientRect().top,
      plot: document.querySelector('#plot-states').getBoundingClientRect().top,
      scrollY,
      toForm: !!document.querySelector('#to-form').offsetParent,
    }));
    check(
      stacked
        ? `${w}×${h}: after Solve the view is on the live result (its card and first plot)`
        : `${w}×${h}: form and result side by side, nothing moves after Solve`,
      stacked
        ? seen.run >= -1 && seen.run < 40 && seen.plot < h - 100 && seen.scrollY > 200 && seen.toForm
        : seen.scrollY === 0 && !seen.toForm && seen.plot < h,
      `${pathId.slice(-6)}: ${JSON.stringify(seen)}`,
    );
    if (stacked) {
      await page.click('#to-form');
      const back = await page.evaluate(() => ({
        form: document.querySelector('#problem-panel').getBoundingClientRect().top,
        focus: document.activeElement?.id,
      }));
      check(
        `${w}×${h}: "Edit the problem" goes back to the form`,
        Math.abs(back.form) < 2 && back.focus === 'preset',
        JSON.stringify(back),
      );
    }
  }

  // ---- the keyboard: Compare and Sweep a few presses from the top ------------------------------
  await page.setViewportSize({ width: 1440, height: 900 });
  await reloadAt(`#/run?run=${id}`);
  await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
  const presses = {};
  for (const target of ['nav-compare', 'nav-sweep']) {
    // From a fresh page: the Tab order starts at the top.
    await page.reload();
    await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
    let n = 0;
    while (n < 40 && (await page.evaluate(() => document.activeElement?.id)) !== target) {
      await page.keyboard.press('Tab');
      n++;
    }
    presses[target] = n;
  }
  check(
    'Compare and Sweep are a few Tab presses from the top (after the three skip links)',
    presses['nav-compare'] <= 5 && presses['nav-sweep'] <= 6,
    JSON.stringify(presses),
  );
  await page.reload();
  await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
  await page.keyboard.press('Tab');
  await page.keyboard.press('Tab');
  await page.keyboard.press('Tab');
  const skip = await page.evaluate(() => document.activeElement?.getAttribute('href'));
  const hashBefore = await page.evaluate(() => location.hash);
  await page.keyboard.press('Enter');
  const landed = await page.evaluate(() => ({
    focus: document.activeElement?.id,
    top: Math.round(document.querySelector('#runs').getBoundingClientRect().top),
    hash: location.hash,
  }));
  check(
    'the third skip link leads to the runs table and leaves the URL (the router’s) alone',
    skip === '#runs' && landed.focus === 'runs' && landed.top >= 0 && landed.top < 900 && landed.hash === hashBefore,
    `${skip}, ${JSON.stringify(landed)}, the URL before: ${hashBefore}`,
  );

  // ---- sizes and themes: axe-core on every view, screenshots ------------------------------------
  // Each view is loaded once; sizes and themes change in place (the page follows both).
  const cmpHash = new URL(cmpUrl).hash;
  const SIZES = [
    [1440, 900, true],
    [1280, 800, false], // screenshots only
    [768, 1024, true],
    [390, 844, true],
  ];
  for (const view of ['run', 'compare']) {
    await page.setViewportSize({ width: 1440, height: 900 });
    await reloadAt(view === 'run' ? `#/run?run=${id}` : cmpHash);
    await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
    if (view === 'run') await statesPlotted();
    else await page.waitForSelector('#view-compare[data-loaded="true"] #cmp-phase', { timeout: 30000 });
    for (const [w, h, axe] of SIZES)
      for (const scheme of ['light', 'dark']) {
        await page.setViewportSize({ width: w, height: h });
        await page.emulateMedia({ colorScheme: scheme });
        await page.evaluate(() => window.scrollTo(0, 0));
        await page.waitForTimeout(200);
        if (axe) await axeCheck(`${w}×${h} ${scheme}, ${view} view`);
        if (view === 'run' && w === 390) {
          const layout = await page.evaluate(() => {
            const b = document.querySelector('#submit').getBoundingClientRect();
            const hit = document.elementFromPoint(b.left + b.width / 2, b.top + b.height / 2);
            const wide = [...document.querySelectorAll('body *')]
              .filter((e) => e.offsetParent && !e.closest('.sr-only, .skip') && e.getBoundingClientRect().width > 0)
              .filter(
                (e) => e.getBoundingClientRect().right > innerWidth + 0.5 || e.getBoundingClientRect().left < -0.5,
              )
              .map((e) => e.id || e.className || e.tagName);
            const scrollers = [...document.querySelectorAll('#runs .table-wrap')].filter(
              (e) => e.scrollWidth > e.clientWidth + 1,
            ).length;
            return {
              top: b.top,
              bottom: b.bottom,
              hit: hit?.id || hit?.closest('button')?.id,
              sideways: document.documentElement.scrollWidth - innerWidth,
              wide: wide.slice(0, 8),
              scrollers,
            };
          });
          check(
            `390×844 ${scheme}: Solve is in the first screen`,
            layout.top >= 0 && layout.bottom <= 844 && layout.hit === 'submit',
            JSON.stringify(layout),
          );
          check(
            `390×844 ${scheme}: nothing scrolls sideways`,
            layout.sideways <= 0 && !layout.wide.length && !layout.scrollers,
            JSON.stringify(layout),
          );
          if (scheme === 'light')
            await page
              .locator('#view-run')
              .screenshot({ path: path.join(ARTIFACTS, 'phone-390x844-run.png'), caret: 'initial' });
        }
        await shot(`${view}-${w}x${h}-${scheme}`, { fullPage: view === 'compare' });
      }
  }
  await page.emulateMedia({ colorScheme: 'light' });
  // A long label ("fig2a: A0 = [4, 2.5, 3, 3]", the stalled run's) wraps on a phone.
  await page.setViewportSize({ width: 390, height: 844 });
  await reloadAt(`#/run?run=${stallId}`);
  await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
  await page.waitForFunction(() => document.querySelector('#run-label')?.textContent.startsWith('fig2a: A0'), null, {
    timeout: 15000,
  });
  const phone = await page.evaluate(() => ({
    sideways: document.documentElement.scrollWidth - innerWidth,
    title: document.querySelector('.run-title').getBoundingClientRect().right,
    label: document.querySelector('#run-label').textContent,
  }));
  check(
    '390×844: the card of a run with a long label scrolls nothing sideways',
    phone.sideways <= 0 && phone.title <= 390.5,
    JSON.stringify(phone),
  );
  log(
    `axe-core ${JSON.parse(fs.readFileSync(path.join(HERE, 'node_modules', 'axe-core', 'package.json'))).version}: ${axeReport.join('; ')}`,
  );

  check('no requests left the server', offsite.length === 0, offsite.join(' '));
  check('no errors in the page', problems.length === 0, problems.join('; '));
  clearTimeout(watchdog);
  finish(
    0,
    `e2e_dashboard: PASS (${checks.length} checks in ${((Date.now() - started) / 1000).toFixed(1)} s; page ${kb(weight.total)}, click to state plot median ${clickMs.toFixed(0)} ms (the result's ${finalMs.toFixed(0)} ms); screenshots in ${ARTIFACTS})`,
  );
}

main().catch(async (e) => {
  clearTimeout(watchdog);
  for (const p of problems) log(p);
  if (page)
    await page
      .screenshot({ path: path.join(ARTIFACTS, 'failure.png'), fullPage: true, caret: 'initial' })
      .catch(() => {});
  finish(
    1,
    `e2e_dashboard: FAIL (${e.message.split('\n')[0]}) after ${checks.filter((c) => c.ok).length} passing checks, ${((Date.now() - started) / 1000).toFixed(1)} s`,
  );
});
