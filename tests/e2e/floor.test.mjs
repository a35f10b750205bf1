#!/usr/bin/env node
// End-to-end test of a floor under the resource on the dashboard: the real
// otoc-server on a free port, the page in headless Chromium.
//
// The run page: a solve with constraints.n_min draws the floor as a line on
// the states plot and shades the result's active arcs (as many tinted bands,
// at their times, as the result has arcs), both in the legend, light and dark.
// The sweep page: a one-axis sweep over /constraints/n_min draws the mean
// resource (n_mean) and the floor held (n_lowest) of each point, the rows'
// values to the digit; a click on a point opens its run. axe-core at 1280,
// 768 and 390 px, light and dark (screenshots floor-{run,sweep}-WxH-scheme.png).
//
//   node floor.test.mjs --server build/bin/otoc-server --static static [--shots docs]
//
// --shots DIR also writes the pictures docs/floor.md shows (floor-run.png,
// floor-sweep.png). Exit 0 = pass, 1 = fail, 77 = skipped.
import fs from 'node:fs';
import path from 'node:path';
import { harness, HERE, ARTIFACTS } from './harness.mjs';

const h = harness('e2e_floor', { budgetS: 0 });
const SHOTS = h.opt.shots ? path.resolve(h.opt.shots) : null;
h.budget(Number(process.env.OTOC_E2E_TIMEOUT || 330));
const { log, check } = h;

// fig4a's problem (propaganda, regime V2) on a coarse grid, so the solves take
// seconds on a loaded machine: n falls from 0.3, the floor at 0.2 binds.
const BASE = {
  preset: 'fig4a',
  overrides: { after_horizon: 0, solver: { method: 'lbfgsb', dt: 0.1, iterations: 300 } },
};
const FLOOR = 0.2;
// The docs' picture: a longer front, up to floors fig4a's problem cannot hold (n(0) = 0.3).
const FLOORS = SHOTS ? [0.02, 0.05, 0.08, 0.11, 0.14, 0.17, 0.2, 0.23, 0.26, 0.29] : [0.05, 0.1, 0.15, 0.2];
const fmt5 = (v) => String(Number(v.toPrecision(5)));
const SIZES = [
  [1280, 800],
  [768, 1024],
  [390, 844],
];

async function main() {
  const page = await h.browser({ width: 1280, height: 800 });
  if (!page) return;
  const base = await h.startServer();
  log(`server at ${base}`);
  const api = async (p, body) => {
    const r = await fetch(new URL(`api/v1/${p}`, base), {
      method: body ? 'POST' : 'GET',
      headers: body ? { 'Content-Type': 'application/json' } : {},
      body: body && JSON.stringify(body),
    });
    const j = await r.json();
    if (!r.ok) throw new Error(`${body ? 'POST' : 'GET'} ${p}: ${r.status} ${JSON.stringify(j).slice(0, 300)}`);
    return j;
  };
  // Polls until the job or sweep is no longer queued or running (the watchdog bounds it).
  const settled = async (p) => {
    for (;;) {
      const s = await api(p);
      if (!['queued', 'running'].includes(s.status)) return s;
      await new Promise((r) => setTimeout(r, 250));
    }
  };
  const AXE = fs.readFileSync(path.join(HERE, 'node_modules', 'axe-core', 'axe.min.js'), 'utf8');
  const axeCheck = async (label) => {
    if (!(await page.evaluate(() => !!window.axe))) await page.evaluate(AXE); // the page's CSP refuses inline scripts
    const v = await page.evaluate(async () =>
      (await window.axe.run(document, { resultTypes: ['violations'] })).violations.map((x) => ({
        id: x.id,
        target: x.nodes[0]?.target?.join(' '),
        why: x.nodes[0]?.failureSummary?.split('\n').slice(0, 2).join(' '),
      })),
    );
    check(`axe-core: no violations on ${label}`, v.length === 0, JSON.stringify(v).slice(0, 1500));
  };

  // ---- the run page: the floor and its active arcs ---------------------------------------
  const spec = { ...(await api('presets/fig4a')).spec, constraints: { n_min: FLOOR } };
  Object.assign(spec, BASE.overrides, { solver: { ...spec.solver, ...BASE.overrides.solver } });
  delete spec.solver.alpha;
  delete spec.solver.beta;
  const job = await api('jobs', spec);
  const done = await settled(`jobs/${job.id}`);
  check('the floor solve succeeds', done.status === 'succeeded', done.status);
  const result = await api(`jobs/${job.id}/result`);
  const c = result.constraints;
  check(
    'the result reports its floor and where it binds',
    c && c.n_min === FLOOR && c.feasible === true && c.active_arcs.length > 0,
    JSON.stringify({ ...c, multipliers: undefined }),
  );
  log(`floor ${FLOOR}: ${c.active_arcs.length} active arc(s) ${JSON.stringify(c.active_arcs)}, n_held ${c.n_held}`);

  const openRun = async () => {
    await page.goto('about:blank');
    await page.goto(`${base}#/run?run=${job.id}`);
    await page.waitForFunction(() => document.querySelector('#plot-states')?.dataset.floor, null, { timeout: 20000 });
    await page.waitForTimeout(200); // the next frame's layout
  };
  await openRun();
  const legend = await page.$$eval('#plot-states .u-legend .u-series th', (ths) => ths.map((t) => t.textContent));
  const arcsLabel = `floor binds (${c.active_arcs.length} arc${c.active_arcs.length === 1 ? '' : 's'})`;
  check(
    'the states plot’s legend names the floor and its active arcs',
    legend.some((l) => l.includes(`floor n_min = ${FLOOR}`)) && legend.some((l) => l.includes(arcsLabel)),
    JSON.stringify(legend),
  );
  const floorText = (await page.textContent('#run-floor')).trim();
  check(
    'the run card says the floor is held, its lowest n and its price, as the result has them',
    floorText === `n ≥ ${FLOOR} held (lowest n ${fmt5(c.n_held)}), price dJ*/dn_min = ${fmt5(c.price)}`,
    floorText,
  );
  // What is drawn: per canvas column of the plot area, is it tinted with the
  // theme's floor band (blended over the background) in most of its height?
  // Runs of tinted columns are the bands; each must sit where its arc's times map.
  const tEnd = result.trajectory.t.at(-1);
  const bands = () =>
    page.evaluate(
      async ([arcs, t1]) => {
        const { theme } = await import('/js/theme.js');
        const t = theme();
        const rgba = (s) => s.match(/[\d.]+/g).map(Number);
        const hex = (s) => [1, 3, 5].map((i) => parseInt(s.slice(i, i + 2), 16));
        const [r, g, b, a] = rgba(t.floorBand),
          bg = hex(t.bg);
        const want = [r, g, b].map((v, i) => v * a + bg[i] * (1 - a));
        const card = document.querySelector('#plot-states');
        const canvas = card.querySelector('canvas'),
          over = card.querySelector('.u-over');
        const cr = canvas.getBoundingClientRect(),
          or = over.getBoundingClientRect();
        const k = canvas.width / cr.width;
        const [left, top, w, hgt] = [(or.left - cr.left) * k, (or.top - cr.top) * k, or.width * k, or.height * k].map(
          Math.round,
        );
        const px = canvas.getContext('2d').getImageData(left, top, w, hgt).data;
        const rows = 40,
          tinted = [];
        for (let x = 0; x < w; x++) {
          let n = 0;
          for (let j = 0; j < rows; j++) {
            const y = Math.round(((j + 0.5) / rows) * (hgt - 1)),
              o = (y * w + x) * 4;
            const al = px[o + 3] / 255; // the canvas is transparent where nothing is drawn: composite over the page
            if (want.every((v, i) => Math.abs(px[o + i] * al + bg[i] * (1 - al) - v) <= 10)) n++;
          }
          tinted.push(n > rows * 0.5);
        }
        const runs = [];
        tinted.forEach((on, x) => {
          if (on && (x === 0 || !tinted[x - 1])) runs.push([x, x]);
          if (on) runs[runs.length - 1][1] = x;
        });
        const t0 = 0;
        const expected = arcs.map(([s, e]) => [((s - t0) / (t1 - t0)) * w, ((e - t0) / (t1 - t0)) * w]);
        return { runs, expected, width: w, k };
      },
      [c.active_arcs, tEnd],
    );
  const bandCheck = async (scheme) => {
    const { runs, expected, k } = await bands();
    // A one-point arc is a 3 px stripe; edges within 2 px (plus the stripe) of their times.
    const tol = 2 * k + 2;
    const fits =
      runs.length === expected.length &&
      runs.every(
        ([a, b], i) =>
          Math.abs((a + b) / 2 - (expected[i][0] + expected[i][1]) / 2) <= tol &&
          Math.abs(b - a - Math.max(3 * k, expected[i][1] - expected[i][0])) <= 2 * tol,
      );
    check(
      `the active arcs are shaded, as many bands as arcs, each at its times (${scheme})`,
      fits,
      `bands ${JSON.stringify(runs)}; arcs at ${JSON.stringify(expected.map((e) => e.map(Math.round)))}`,
    );
  };
  await bandCheck('light');
  const caption = await page.textContent('#plot-states figcaption');
  check('the states plot says in words where the floor binds', /floor binds|binds/.test(caption || ''), caption);
  const alt = (await page.getAttribute('#plot-states .u-wrap', 'aria-label')) || '';
  check(
    'the text alternative names the floor and every active arc',
    alt.includes(`floor n_min = ${FLOOR}`) && alt.includes(`${c.active_arcs.length} arc`),
    alt.slice(-400),
  );

  // ---- the sweep page: the front between the mean resource and the floor held -------------
  const sweep = await api('sweeps', {
    base: { preset: 'fig4a', overrides: { ...BASE.overrides, constraints: { n_min: FLOORS[0] } } },
    axes: [{ path: '/constraints/n_min', values: FLOORS }],
  });
  const sdone = await settled(`sweeps/${sweep.id}`);
  check('the floor sweep finishes', sdone.status === 'succeeded', sdone.status);
  const table = await api(`sweeps/${sweep.id}/points`);
  const cols = table.columns;
  check(
    'the sweep rows carry the mean resource and the lowest n',
    Array.isArray(cols.n_mean) && Array.isArray(cols.n_lowest) && cols.n_mean.every((v) => typeof v === 'number'),
    Object.keys(cols).join(' '),
  );
  const openSweep = async () => {
    await page.goto('about:blank');
    await page.goto(`${base}#/sweep?sweep=${sweep.id}`);
    await page.waitForFunction(
      (n) =>
        Number(document.querySelector('#sweep-map')?.dataset.filled) === n &&
        document.querySelector('#sweep-line canvas'),
      FLOORS.length,
      { timeout: 20000 },
    );
    await page.waitForTimeout(200);
  };
  await openSweep();
  const lines = JSON.parse((await page.getAttribute('#sweep-line', 'data-lines')) || '[]');
  check(
    'a floor sweep’s line plot shows the mean resource and the floor held (and nothing else)',
    lines.length === 2 && lines[0].startsWith('mean n') && lines[1].startsWith('lowest n'),
    JSON.stringify(lines),
  );
  await page.locator('#sweep-lines-box').screenshot({ path: path.join(ARTIFACTS, 'floor-sweep-lines.png') });
  if (SHOTS) await page.locator('#sweep-lines-box').screenshot({ path: path.join(SHOTS, 'floor-sweep.png') });
  // The drawn values, read from the plot with the keyboard (the readout is the chart's data).
  const plot = '#sweep-lines-card .u-wrap';
  await page.focus(plot);
  const order = FLOORS.map((_, i) => i).sort((a, b) => FLOORS[a] - FLOORS[b]);
  const read = [];
  for (let i = 0; i < FLOORS.length; i++) {
    await page.keyboard.press(i ? 'ArrowRight' : 'Home');
    read.push(await page.evaluate(() => document.querySelector('#sweep-lines-card').dataset.readout ?? ''));
  }
  const byIndex = new Map(cols.index.map((idx, k) => [idx, k]));
  const wantRead = order.map((p) => {
    const k = byIndex.get(p);
    return `= ${fmt5(FLOORS[p])}: mean n (the mean resource over [0, T_f]) ${fmt5(cols.n_mean[k])}, lowest n (the floor held) ${fmt5(cols.n_lowest[k])}`;
  });
  check(
    'each point’s mean n and lowest n are drawn as the rows have them',
    read.every((r, i) => r.endsWith(wantRead[i])),
    `${JSON.stringify(read)} vs ${JSON.stringify(wantRead)}`,
  );
  check(
    'the floor held never falls below the floor asked for where the floor is held',
    order.every((p) => cols.n_lowest[byIndex.get(p)] >= FLOORS[p] - 1e-6 || cols.max_violation[byIndex.get(p)] > 1e-6),
    JSON.stringify(cols.n_lowest),
  );
  const axisLabels = JSON.parse((await page.getAttribute('#sweep-line', 'data-y-axes')) || '[]');
  check(
    'the mean resource and the floor held share one y axis (one unit)',
    axisLabels.length === 1 && axisLabels[0] === 'n (resource)',
    JSON.stringify(axisLabels),
  );

  // A click on a point opens its run, whose states plot has that point's floor.
  const pick = order[2];
  const over = await page.locator('#sweep-line .u-over').boundingBox();
  const xs = [...FLOORS].sort((a, b) => a - b);
  const at = {
    x: over.x + ((FLOORS[pick] - xs[0]) / (xs.at(-1) - xs[0])) * over.width,
    y: over.y + over.height / 2,
  };
  await page.mouse.move(at.x, at.y);
  await page.mouse.click(at.x, at.y);
  // Waits for the run view, then says which point it opened.
  await page
    .waitForFunction(() => location.hash.startsWith('#/run') && location.hash.includes('pt:'), null, { timeout: 10000 })
    .catch(() => {});
  const hash = await page.evaluate(() => decodeURIComponent(location.hash));
  check(
    'a click on a point opens that point’s run',
    hash.startsWith('#/run') && Number(hash.match(new RegExp(`pt:${sweep.id}:(\\d+)`))?.[1]) === pick,
    `clicked point ${pick} (n_min ${FLOORS[pick]}); the URL is ${hash}`,
  );
  await page.waitForFunction(() => document.querySelector('#plot-states')?.dataset.floor, null, { timeout: 30000 });
  const opened = await page.getAttribute('#plot-states', 'data-floor');
  check(
    'a click on a point opens its run, its floor on the states plot',
    Number(opened) === FLOORS[pick],
    `clicked floor ${FLOORS[pick]}, the run shows ${opened}`,
  );

  // ---- three sizes, light and dark: axe-core, screenshots, the bands in the dark too ---------
  for (const scheme of ['light', 'dark'])
    for (const [w, hgt] of SIZES) {
      await page.setViewportSize({ width: w, height: hgt });
      await page.emulateMedia({ colorScheme: scheme });
      await openRun();
      if (w === 1280) await bandCheck(scheme);
      await axeCheck(`the run page with a floor at ${w}x${hgt}, ${scheme}`);
      await page.screenshot({ path: path.join(ARTIFACTS, `floor-run-${w}x${hgt}-${scheme}.png`), fullPage: true });
      await page.locator('#plot-states').screenshot({ path: path.join(ARTIFACTS, `floor-states-${w}-${scheme}.png`) });
      if (SHOTS && w === 1280 && scheme === 'light')
        await page.locator('#plot-states').screenshot({ path: path.join(SHOTS, 'floor-run.png') });
      await openSweep();
      await axeCheck(`the floor sweep at ${w}x${hgt}, ${scheme}`);
      await page.screenshot({ path: path.join(ARTIFACTS, `floor-sweep-${w}x${hgt}-${scheme}.png`), fullPage: true });
      await page
        .locator('#sweep-lines-box')
        .screenshot({ path: path.join(ARTIFACTS, `floor-lines-${w}-${scheme}.png`) });
      const wide = await page.evaluate(() => document.documentElement.scrollWidth - innerWidth);
      check(`nothing is wider than the screen at ${w}x${hgt} (${scheme})`, wide <= 0, `${wide} px too wide`);
    }

  check('no page errors, console errors or error answers', h.problems.length === 0, h.problems.join('; '));
  await h.finish(0, `e2e_floor: PASS (${h.count} checks, ${h.elapsed()})`);
}

h.run(main);
