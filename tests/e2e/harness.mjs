// What the e2e tests that drive one otoc-server and one Chromium share: the
// command line (--server PATH --static DIR, more --key value pairs allowed),
// a log with the time since the start, checks that stop the test on the
// first failure, the server on a free port in a temporary data directory,
// the browser (Debian's chromium through playwright-core), a watchdog, and a
// finish that closes both and removes what was made, however the test ends.
//
// Exit 0 = pass, 1 = fail, 77 = skipped (no browser or no playwright-core;
// under CI=true a missing browser is a broken install and fails instead).
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

export const HERE = path.dirname(fileURLToPath(import.meta.url));
export const ARTIFACTS = path.join(HERE, 'artifacts');
const CHROMIUM = process.env.OTOC_CHROMIUM || '/usr/bin/chromium';
const SKIP = process.env.CI === 'true' ? 1 : 77;

// name: the test's name in its last line (e2e_runs); budgetS: the watchdog.
export function harness(name, { budgetS }) {
  const started = Date.now();
  const opt = {};
  for (let i = 2; i < process.argv.length; i += 2) opt[process.argv[i].replace(/^--/, '')] = process.argv[i + 1];
  const h = { opt, problems: [], count: 0, server: null, context: null, page: null, dirs: [] };
  h.elapsed = () => `${((Date.now() - started) / 1000).toFixed(1)} s`;
  h.log = (m) => console.log(`[${h.elapsed()}] ${m}`);
  h.check = (what, ok, detail = '') => {
    h.count++;
    h.log(`${ok ? 'ok  ' : 'FAIL'} ${what}${detail ? ` — ${detail}` : ''}`);
    if (!ok) throw new Error(`check failed: ${what}${detail ? ` (${detail})` : ''}`);
  };
  let finishing = false,
    watchdog = null;
  h.finish = async (code, summary) => {
    if (finishing) return;
    finishing = true;
    clearTimeout(watchdog);
    console.log(summary);
    await h.context?.close().catch(() => {});
    const s = h.server;
    if (s && s.exitCode === null && s.signalCode === null) {
      const gone = new Promise((r) => s.once('exit', r));
      s.kill('SIGTERM');
      const t = setTimeout(() => s.kill('SIGKILL'), 5000);
      await gone;
      clearTimeout(t);
    }
    for (const d of h.dirs) fs.rmSync(d, { recursive: true, force: true });
    process.exit(code);
  };
  // The watchdog: the test fails after s seconds, whatever it waits for.
  h.budget = (s) => {
    clearTimeout(watchdog);
    watchdog = setTimeout(() => h.finish(1, `${name}: FAIL (timed out after ${s} s)`), s * 1000);
  };
  if (budgetS) h.budget(budgetS);
  process.on('exit', () => h.server?.exitCode === null && h.server.kill('SIGKILL'));
  for (const sig of ['SIGINT', 'SIGTERM']) process.on(sig, () => h.finish(1, `${name}: FAIL (interrupted by ${sig})`));

  // The server on a free port; resolves with its base URL (ending in /).
  h.startServer = (extra = ['--workers', '2', '--shutdown-grace', '1']) => {
    const dataDir = fs.mkdtempSync(path.join(os.tmpdir(), `otoc-${name}-`));
    h.dirs.push(dataDir);
    const args = [
      '--host',
      '127.0.0.1',
      '--port',
      '0',
      '--data-dir',
      dataDir,
      '--static-dir',
      path.resolve(opt.static),
    ];
    h.server = spawn(opt.server, [...args, ...extra], { stdio: ['ignore', 'pipe', 'pipe'] });
    let out = '',
      err = '';
    h.server.stderr.on('data', (d) => (err = (err + d).slice(-2000)));
    return new Promise((resolve, reject) => {
      const t = setTimeout(() => reject(new Error('server did not start within 15 s')), 15000);
      h.server.stdout.on('data', (d) => {
        out += d;
        const m = out.match(/listening on (http:\/\/[^\s]+)/);
        if (m) (clearTimeout(t), resolve(m[1].replace(/\/?$/, '/')));
      });
      h.server.once('exit', (c) => reject(new Error(`server exited (${c}): ${err}`)));
    });
  };

  // The browser with one page; null when it cannot run here (finish has been called).
  // Page errors, console errors and error answers are gathered in h.problems.
  h.browser = async (viewport) => {
    let chromium;
    try {
      ({ chromium } = await import(path.join(HERE, 'node_modules', 'playwright-core', 'index.mjs')));
    } catch {
      await h.finish(SKIP, `${name}: SKIP (playwright-core is not installed: run scripts/setup.sh --test)`);
      return null;
    }
    if (!fs.existsSync(CHROMIUM)) {
      await h.finish(SKIP, `${name}: SKIP (no browser at ${CHROMIUM}: run scripts/setup.sh --test)`);
      return null;
    }
    if (!opt.server || !opt.static) throw new Error('need --server PATH and --static DIR');
    fs.mkdirSync(ARTIFACTS, { recursive: true });
    const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'otoc-e2e-chromium-'));
    h.dirs.push(profile);
    h.context = await chromium.launchPersistentContext(profile, {
      executablePath: CHROMIUM,
      headless: true,
      viewport,
      acceptDownloads: true,
      args: ['--headless', '--no-sandbox', '--disable-gpu', '--no-first-run', '--disable-background-networking'],
    });
    const page = (h.page = h.context.pages()[0] || (await h.context.newPage()));
    page.on('pageerror', (e) => h.problems.push(`page error: ${e.message}`));
    page.on('console', (m) => {
      if (m.type() === 'error' && !m.text().startsWith('Failed to load resource'))
        h.problems.push(`console: ${m.text()}`);
    });
    page.on('response', (r) => {
      if (r.status() >= 400) h.problems.push(`HTTP ${r.status()} for ${r.request().method()} ${r.url()}`);
    });
    return page;
  };

  // Runs the test body; a throw fails the test with a screenshot of the page.
  h.run = (body) =>
    body().catch(async (e) => {
      for (const p of h.problems) h.log(p);
      if (h.page)
        await h.page.screenshot({ path: path.join(ARTIFACTS, `${name}-failure.png`), fullPage: true }).catch(() => {});
      await h.finish(1, `${name}: FAIL (${e.message.split('\n')[0]})`);
    });
  return h;
}
