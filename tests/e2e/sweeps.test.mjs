#!/usr/bin/env node
// End-to-end test of the dashboard's sweep page: the real otoc-server on a
// free port, the page in headless Chromium. Builds a two-axis sweep from the
// form (fig4a, C2 log-spaced by theta), watches the heatmap's cells fill,
// opens one cell's run in the run view, checks the CSV link is the server's,
// the one-axis line plot, the regime plane's boundaries, and axe-core at
// three sizes, light and dark.
//
//   node sweeps.test.mjs --server build/bin/otoc-server --static static [--shots DIR]
//
// --shots DIR also writes the pictures docs/sweeps.md shows (bigger sweeps,
// slower; not part of ctest). Exit 0 = pass, 1 = fail, 77 = skipped.
import fs from 'node:fs';
import path from 'node:path';
import { harness, HERE, ARTIFACTS } from './harness.mjs';

const h = harness('e2e_sweeps', { budgetS: 0 });
const SHOTS = h.opt.shots ? path.resolve(h.opt.shots) : null;
h.budget(Number(process.env.OTOC_E2E_TIMEOUT || (SHOTS ? 900 : 270)));
const { log, check } = h;

async function main() {
  const page = await h.browser({ width: 1280, height: 800 });
  if (!page) return;
  const base = await h.startServer();
  log(`server at ${base}`);
  const api = async (p) => (await fetch(new URL(`api/v1/${p}`, base))).json();
  const AXE = fs.readFileSync(path.join(HERE, 'node_modules', 'axe-core', 'axe.min.js'), 'utf8');
  const axeCheck = async (label) => {
    if (!(await page.evaluate(() => !!window.axe))) await page.evaluate(AXE); // not a script tag: the page's CSP refuses inline scripts
    const v = await page.evaluate(async () =>
      (await window.axe.run(document, { resultTypes: ['violations'] })).violations.map((x) => ({
        id: x.id,
        target: x.nodes[0]?.target?.join(' '),
        why: x.nodes[0]?.failureSummary?.split('\n').slice(0, 2).join(' '),
      })),
    );
    check(`axe-core: no violations on the sweep page at ${label}`, v.length === 0, JSON.stringify(v).slice(0, 1500));
  };
  const filled = () => page.evaluate(() => Number(document.querySelector('#sweep-map').dataset.filled || 0));
  const cells = () => page.evaluate(() => Number(document.querySelector('#sweep-map').dataset.cells || 0));
  const setAxis = async (i, { path: p, from, to, count: n, spacing }) => {
    await page.selectOption(`#sweep-axis${i}-path`, p);
    if (!p) return;
    await page.fill(`#sweep-axis${i}-from`, String(from));
    await page.fill(`#sweep-axis${i}-to`, String(to));
    await page.fill(`#sweep-axis${i}-count`, String(n));
    await page.selectOption(`#sweep-axis${i}-spacing`, spacing);
  };
  // Runs the axes over the form's problem; resolves with the sweep id once every cell is drawn.
  const runSweep = async (axes, timeout = 60000) => {
    for (const [i, a] of axes.entries()) await setAxis(i, a);
    if (axes.length === 1) await setAxis(1, { path: '' });
    const posted = page.waitForResponse((r) => r.url().endsWith('/api/v1/sweeps') && r.request().method() === 'POST');
    await page.click('#sweep-run');
    const res = await posted;
    check('POST /sweeps answers 202', res.status() === 202, String(res.status()));
    const id = (await res.json()).id;
    const total = axes.reduce((n, a) => n * a.count, 1);
    await page.waitForFunction(
      ([id, total]) =>
        location.hash.includes(`sweep=${id}`) && Number(document.querySelector('#sweep-map').dataset.filled) === total,
      [id, total],
      { timeout },
    );
    return id;
  };
  const choosePreset = async (name) => {
    await page.selectOption('#preset', name);
    await page.waitForSelector(`#preset-description[data-preset="${name}"]`, { timeout: 5000 });
  };

  // ---- a two-axis sweep from the form: the cells fill ------------------------------------
  await page.goto(`${base}#/sweep`);
  await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
  check('the sweep page is shown from its URL', await page.isVisible('#view-sweep'));
  await page.waitForTimeout(300); // the preset specs, fetched in the background
  const weight = await page.evaluate(() =>
    [performance.getEntriesByType('navigation')[0], ...performance.getEntriesByType('resource')].reduce(
      (s, e) => s + e.transferSize,
      0,
    ),
  );
  check(
    'page weight with the sweep page at most 120 KiB (as served; its own code loads on entering it)',
    weight > 20000 && weight <= 120 * 1024,
    `${(weight / 1024).toFixed(1)} KiB`,
  );
  await choosePreset('fig4a');
  // 100 iterations: about 0.2 s a point on a quiet machine (12 was over in 0.1 s in all), so the
  // page is seen part-filled whatever the machine's speed.
  await page.fill('#f-solver-iterations', '100');
  const C2 = { path: '/objective/C2', from: 0.01, to: 1, count: 4, spacing: 'logspace' };
  const TH = { path: '/game/theta', from: 0.3, to: 0.9, count: 3, spacing: 'linspace' };
  for (const [i, a] of [C2, TH].entries()) await setAxis(i, a);
  const posted = page.waitForResponse((r) => r.url().endsWith('/api/v1/sweeps') && r.request().method() === 'POST');
  await page.click('#sweep-run');
  const id = (await (await posted).json()).id;
  check('the sweep id is in the URL', await page.waitForFunction((id) => location.hash.includes(`sweep=${id}`), id));
  await page.waitForFunction(() => Number(document.querySelector('#sweep-map').dataset.cells) === 12);
  const seen = new Set();
  for (let k = 0; k < 400 && (await filled()) < 12; k++) {
    seen.add(await filled());
    await page.waitForTimeout(25);
  }
  seen.add(await filled());
  check('the cells fill live, all 12 in the end', (await filled()) === 12, `fill counts seen: ${[...seen].join(', ')}`);
  check(
    'the page drew the map part-filled on the way',
    [...seen].some((n) => n > 0 && n < 12),
  );
  const status = await api(`sweeps/${id}`);
  check('the server agrees: 12 points succeeded', status.counts.succeeded === 12, JSON.stringify(status.counts));
  // The text follows the event stream, which may lag the last cell by one event.
  await page
    .waitForFunction(() => document.querySelector('#sweep-progress-text').textContent.includes('12 of 12'), null, {
      timeout: 10000,
    })
    .catch(() => {}); // the check below then says what the text was
  const text = await page.textContent('#sweep-progress-text');
  check('the progress text says the sweep is done', text.includes('12 of 12'), text);
  const alt = await page.getAttribute('#sweep-canvas', 'aria-label');
  check('the heatmap has a text alternative naming both axes', alt.includes('C2 (log)') && alt.includes('θ'), alt);
  const verdicts = (await api(`sweeps/${id}/points?columns=convergence`)).columns.convergence;
  const unconverged = verdicts.filter((v) => v === 'not_converged').length;
  check(
    `the map dots the ${unconverged} point(s) the server judged not converged, and says so`,
    unconverged > 0 && unconverged < 12 && alt.includes(`dotted cells: ${unconverged} point(s) not converged`),
    `${verdicts.join(', ')}: ${alt}`,
  );
  const csvHref = await page.getAttribute('#sweep-csv', 'href');
  check('the CSV link is the server\u2019s table', csvHref.endsWith(`/api/v1/sweeps/${id}/points?format=csv`), csvHref);
  const csv = await (await fetch(csvHref)).text();
  check('the CSV has a header and 12 rows', csv.trim().split('\r\n').length === 13);
  await page.locator('.sweep-result').screenshot({ path: path.join(ARTIFACTS, 'sweep-heatmap.png') });

  // ---- the metric chooser, the hover, one cell's run -------------------------------------
  await page.selectOption('#sweep-metric', 'x_T');
  check('the metric is in the URL', await page.evaluate(() => location.hash.includes('metric=x_T')));
  const box = await page.locator('#sweep-canvas').boundingBox();
  // The canvas's frame: 64 px left, 96 right, 12 top, 46 bottom; cell (ix = 1, iy = 2) of 4 x 3.
  const [pw, ph] = [box.width - 160, box.height - 58];
  const at = { x: box.x + 64 + pw * (1.5 / 4), y: box.y + 12 + ph * (0.5 / 3) };
  await page.mouse.move(at.x, at.y);
  const tip = await page.textContent('#sweep-tip');
  check('hovering a cell shows its axis values', tip.includes('θ') && tip.includes('0.9') && tip.includes('x_T'), tip);
  const index = 1 * 3 + 2;
  const point = await api(`sweeps/${id}/points/${index}`);
  await page.mouse.click(at.x, at.y);
  await page.waitForFunction(
    (i) => location.hash.startsWith('#/run') && location.hash.includes(`pt:`) && location.hash.includes(`:${i}`),
    index,
    { timeout: 10000 },
  );
  await page.waitForFunction(() => Number(document.querySelector('#plot-states')?.dataset.points) > 0, null, {
    timeout: 20000,
  });
  // The run card's J, every digit.
  await page.waitForFunction(() => document.querySelector('#run-J')?.textContent.trim() !== '—');
  const shownJ = (await page.textContent('#run-J')).trim();
  check(
    'clicking a cell opens that point\u2019s run in the run view, with its J to every digit',
    shownJ === String(point.summary.J),
    `point J ${point.summary.J}; card J ${shownJ}`,
  );
  const pointLabel = await page.textContent('#run-label');
  check(
    'the point is named by what tells it apart and where it comes from',
    pointLabel.startsWith('fig4a: ') &&
      pointLabel.includes(`C2 = ${Number(point.spec.objective.C2.toPrecision(6))}`) &&
      pointLabel.endsWith(`(sweep ${id.slice(-6).toLowerCase()} point ${index})`),
    pointLabel,
  );
  check(
    'the form holds the point\u2019s spec',
    Number(await page.inputValue('#f-game-theta')) === point.spec.game.theta &&
      Number(await page.inputValue('#f-objective-C2')) === point.spec.objective.C2,
  );
  await page.goBack();
  const back = await page
    .waitForFunction(
      (id) =>
        location.hash.includes(`sweep=${id}`) &&
        !document.querySelector('#view-sweep').hidden &&
        Number(document.querySelector('#sweep-map').dataset.filled) === 12,
      id,
      { timeout: 15000 },
    )
    .then(
      () => true,
      () => false,
    );
  check(
    'Back returns to the sweep with its map',
    back,
    await page.evaluate(
      () =>
        `${location.hash}; sweep view ${document.querySelector('#view-sweep').hidden ? 'hidden' : 'shown'}; ` +
        `${document.querySelector('#sweep-map')?.dataset.filled} cells filled`,
    ),
  );
  // The keyboard: focus the map, arrows select a cell (its values announced).
  await page.focus('#sweep-canvas');
  await page.keyboard.press('ArrowRight');
  await page.keyboard.press('ArrowUp');
  const said = await page.textContent('#sweep-cell');
  check(
    'the arrow keys select a cell and say its values',
    said.includes('θ (theta) = 0.6') && said.includes('C2'),
    said,
  );

  // ---- a reload of the URL shows the same map; axe at three sizes, light and dark --------
  await page.reload();
  await page.waitForFunction(() => Number(document.querySelector('#sweep-map')?.dataset.filled) === 12, null, {
    timeout: 15000,
  });
  check('a reload of the URL redraws the sweep', (await page.inputValue('#sweep-metric')) === 'x_T');
  await page.waitForFunction(
    () => document.querySelector('#sweep-pc canvas') && document.querySelector('#sweep-list tbody tr[data-id]'),
  );
  for (const [w, h] of [
    [1440, 900],
    [1280, 800],
    [768, 1024],
    [390, 844],
  ])
    for (const scheme of ['light', 'dark']) {
      await page.setViewportSize({ width: w, height: h });
      await page.emulateMedia({ colorScheme: scheme });
      await page.waitForTimeout(150);
      await axeCheck(`${w}×${h} ${scheme}`);
      await page.screenshot({ path: path.join(ARTIFACTS, `sweep-${w}x${h}-${scheme}.png`), fullPage: true });
      if (w === 390) {
        const sideways = await page.evaluate(() => document.documentElement.scrollWidth - innerWidth);
        check(`390×844 ${scheme}: nothing scrolls sideways`, sideways <= 0, String(sideways));
        const xTicks = JSON.parse((await page.getAttribute('#sweep-canvas', 'data-x-ticks')) || '[]');
        check(
          `390×844 ${scheme}: the map's x labels do not overlap`,
          xTicks.length >= 2 && xTicks.every(([x0], i) => !i || x0 > xTicks[i - 1][1] + 2),
          JSON.stringify(xTicks),
        );
      }
    }
  await page.emulateMedia({ colorScheme: 'light' });
  await page.setViewportSize({ width: 1280, height: 800 });

  // ---- the stored sweeps; a sweep's link restores its problem and axes ---------------------
  const listed = await page.$$eval('#sweep-list tbody tr[data-id]', (trs) => trs.map((tr) => tr.dataset.id));
  check(
    'the stored sweeps are listed, each with a link that opens it',
    listed.includes(id) &&
      (await page.getAttribute(`#sweep-list tr[data-id="${id}"] a`, 'href')) === `#/sweep?sweep=${id}`,
    listed.join(' '),
  );
  await choosePreset('fig2a'); // another problem in the form: the link must bring the sweep's back
  await page.goto('about:blank');
  await page.goto(`${base}#/sweep?sweep=${id}`);
  await page.waitForFunction(() => Number(document.querySelector('#sweep-map')?.dataset.filled) === 12, null, {
    timeout: 15000,
  });
  await page.waitForSelector('#preset-description[data-preset="fig4a"]', { timeout: 10000 });
  const axesShown = await page.evaluate(() =>
    [0, 1].map((i) =>
      ['path', 'from', 'to', 'count', 'spacing'].map((k) => document.querySelector(`#sweep-axis${i}-${k}`).value),
    ),
  );
  check(
    'a sweep’s link restores its problem into the form and its axes into the chooser',
    (await page.inputValue('#f-solver-iterations')) === '100' &&
      (await page.inputValue('#f-problem')) === 'propaganda' &&
      JSON.stringify(axesShown) ===
        JSON.stringify([
          ['/objective/C2', '0.01', '1', '4', 'logspace'],
          ['/game/theta', '0.3', '0.9', '3', 'linspace'],
        ]),
    JSON.stringify(axesShown),
  );
  const again = page.waitForResponse((r) => r.url().endsWith('/api/v1/sweeps') && r.request().method() === 'POST');
  await page.click('#sweep-run');
  const id2 = (await (await again).json()).id;
  const [doc1, doc2] = [(await api(`sweeps/${id}`)).document, (await api(`sweeps/${id2}`)).document];
  check(
    'Run sweep on a restored sweep runs the same sweep (the same canonical document)',
    id2 !== id && JSON.stringify(doc1) === JSON.stringify(doc2),
    `${JSON.stringify(doc1).slice(0, 200)} vs ${JSON.stringify(doc2).slice(0, 200)}`,
  );
  await page.waitForFunction(
    (id2) =>
      location.hash.includes(`sweep=${id2}`) && Number(document.querySelector('#sweep-map').dataset.filled) === 12,
    id2,
    { timeout: 60000 },
  );
  const cols = (await api(`sweeps/${id2}/points`)).columns;
  const colAt = (index, col) => cols[col][cols.index.indexOf(index)];

  // ---- slices of the map; several metrics on one plot ----------------------------------------
  const lines = async () => JSON.parse((await page.getAttribute('#sweep-line', 'data-lines')) || '[]');
  check(
    'the two-axis map has slices: along C2, one line for each θ',
    JSON.stringify(await lines()) === JSON.stringify(['θ = 0.3', 'θ = 0.6', 'θ = 0.9']),
    JSON.stringify(await lines()),
  );
  await page.selectOption('#sweep-at', '1');
  await page.waitForFunction(() => JSON.parse(document.querySelector('#sweep-line').dataset.lines).length === 1);
  await page.focus('#sweep-lines-card .u-wrap');
  await page.keyboard.press('Home');
  const sliceRead = await page.getAttribute('#sweep-lines-card', 'data-readout');
  const J01 = colAt(1, 'J'); // C2 = 0.01 (the first), θ = 0.6 (the second): point 0 * 3 + 1
  check(
    'a slice with θ fixed at 0.6 holds the sweep’s J along C2 (read from the keyboard)',
    sliceRead?.startsWith('C2 (log) = 0.01:') && sliceRead.includes(String(Number(J01.toPrecision(5)))),
    `${sliceRead}; point 1 J = ${J01}`,
  );
  await page.selectOption('#sweep-along', '1');
  await page.waitForFunction(() => JSON.parse(document.querySelector('#sweep-line').dataset.lines).length === 4);
  check(
    'slices along θ: one line for each C2',
    (await lines()).every((l) => l.startsWith('C2 = ')),
    JSON.stringify(await lines()),
  );
  await page.selectOption('#sweep-along', '0');
  await page.selectOption('#sweep-at', '1');
  await page.check('.sweep-metrics input[data-metric="x_T"]');
  await page.waitForFunction(() => JSON.parse(document.querySelector('#sweep-line').dataset.lines).length === 2);
  const yAxes = await page.$$eval('#sweep-lines-card .u-axis', (a) => a.length);
  check(
    'two metrics on one line plot, each on its own y axis',
    JSON.stringify(await lines()) === JSON.stringify(['J (objective, maximised), θ = 0.6', 'x(T), θ = 0.6']) &&
      yAxes === 3,
    `${JSON.stringify(await lines())}; ${yAxes} axes`,
  );
  await page.locator('#sweep-lines-box').screenshot({ path: path.join(ARTIFACTS, 'sweep-slices.png') });
  await page.uncheck('.sweep-metrics input[data-metric="x_T"]');

  // ---- parallel coordinates: brushing filters the points table -----------------------------
  await page.waitForSelector('#sweep-pc canvas');
  const dims = (await page.getAttribute('#sweep-pc canvas', 'data-dims')).split(' ');
  check(
    'parallel coordinates over every axis, every metric with a number, and the verdict',
    ['/objective/C2', '/game/theta', 'J', 'theta', 'x_T', 'n_T', 'o_T', 'mean_abs_u', 'convergence'].every((d) =>
      dims.includes(d),
    ),
    dims.join(' '),
  );
  const geo = JSON.parse(await page.getAttribute('#sweep-pc canvas', 'data-axes'));
  await page.locator('#sweep-pc canvas').scrollIntoViewIfNeeded();
  const pcBox = await page.locator('#sweep-pc canvas').boundingBox();
  const xJ = pcBox.x + geo.xs[dims.indexOf('J')];
  await page.mouse.move(xJ, pcBox.y + geo.top + 1);
  await page.mouse.down();
  await page.mouse.move(xJ, pcBox.y + (geo.top + geo.bottom) / 2, { steps: 6 });
  await page.mouse.up();
  await page.waitForFunction(
    () => JSON.parse(document.querySelector('#sweep-pc').dataset.brushes || '[]').length === 1,
  );
  const [[bKey, [lo, hi]]] = JSON.parse(await page.getAttribute('#sweep-pc', 'data-brushes'));
  const inBrush = cols.index.filter((_, k) => cols.J[k] >= lo && cols.J[k] <= hi);
  const tableRows = await page.$$eval('#sweep-points tbody tr[data-index]', (trs) =>
    trs.map((tr) => Number(tr.dataset.index)),
  );
  check(
    'a brush on J keeps the points with J in its range, in the table and the plot',
    bKey === 'J' &&
      inBrush.length > 0 &&
      inBrush.length < 12 &&
      JSON.stringify(tableRows) === JSON.stringify(inBrush) &&
      Number(await page.getAttribute('#sweep-pc canvas', 'data-selected')) === inBrush.length,
    `J in [${lo}, ${hi}]: ${inBrush.join(',')}; table ${tableRows.join(',')}`,
  );
  check(
    'the brushed selection is a set to re-run',
    (await page.textContent('#rerun-which option[value="brushed"]')) === `the brushed selection (${inBrush.length})`,
  );
  await page.locator('#sweep-pc-box').screenshot({ path: path.join(ARTIFACTS, 'sweep-parallel-coordinates.png') });

  // ---- exports of the map and of the parallel coordinates -------------------------------------
  const grab = async (menu, format) => {
    await page.evaluate((m) => (document.querySelector(m).open = true), menu);
    const [dl] = await Promise.all([
      page.waitForEvent('download'),
      page.click(`${menu} button[data-format="${format}"]`),
    ]);
    await page.evaluate((m) => (document.querySelector(m).open = false), menu);
    return { name: dl.suggestedFilename(), text: fs.readFileSync(await dl.path(), 'latin1') };
  };
  const mapSvg = await grab('details:has(#sweep-map-export-w)', 'svg');
  const pcSvg = await grab('details:has(#sweep-pc-export-w)', 'svg');
  const mapPdf = await grab('details:has(#sweep-map-export-w)', 'pdf');
  const utf8 = (t) => Buffer.from(t, 'latin1').toString('utf8');
  check(
    'the map and the parallel coordinates export as SVG with their axes as text, the map as a one-page PDF',
    ['>C2 (log)<', '>θ (theta)<', '>J (objective, maximised)<'].every((t) => utf8(mapSvg.text).includes(t)) &&
      ['>C2<', '>θ<', '>J<', '>verdict<'].every((t) => utf8(pcSvg.text).includes(t)) &&
      (mapPdf.text.match(/\/Type \/Page(?!s)/g) || []).length === 1,
    `${mapSvg.name}, ${pcSvg.name}, ${mapPdf.name}`,
  );

  // ---- re-run the unconverged points with another method and more iterations -----------------
  const unconv = cols.index.filter((_, k) => cols.convergence[k] === 'not_converged');
  await page.selectOption('#rerun-which', 'unconverged');
  await page.selectOption('#rerun-method', 'lbfgsb');
  await page.fill('#rerun-iterations', '30');
  const rerunPost = page.waitForResponse((r) => r.url().endsWith('/api/v1/sweeps') && r.request().method() === 'POST');
  await page.click('#rerun');
  const rerunRes = await rerunPost;
  const sentDoc = JSON.parse(rerunRes.request().postData());
  const id3 = (await rerunRes.json()).id;
  check(
    'Re-run sends the unconverged points as a zip sweep with lbfgsb and K = 30',
    rerunRes.status() === 202 &&
      sentDoc.mode === 'zip' &&
      sentDoc.base.solver.method === 'lbfgsb' &&
      sentDoc.base.solver.iterations === 30 &&
      JSON.stringify(sentDoc.axes) ===
        JSON.stringify([
          { path: '/objective/C2', values: unconv.map((i) => colAt(i, '/objective/C2')) },
          { path: '/game/theta', values: unconv.map((i) => colAt(i, '/game/theta')) },
        ]),
    JSON.stringify(sentDoc.axes),
  );
  await page.waitForFunction(
    ([id3, n]) =>
      location.hash.includes(`sweep=${id3}`) && Number(document.querySelector('#sweep-map').dataset.filled) === n,
    [id3, unconv.length],
    { timeout: 60000 },
  );
  const rerun = await api(`sweeps/${id3}/points?columns=index,convergence,J`);
  log(
    `re-run of ${unconv.length} unconverged point(s) with lbfgsb, K = 30: ${rerun.columns.convergence.filter((v) => v === 'converged').length} now converged`,
  );
  check('the new sweep holds those points, solved', rerun.columns.index.length === unconv.length);

  // ---- the map's focus ring ----------------------------------------------------------------
  await page.goto(`${base}#/sweep?sweep=${id}`);
  await page.waitForFunction(() => Number(document.querySelector('#sweep-map')?.dataset.filled) === 12, null, {
    timeout: 15000,
  });
  await page.focus('#sweep-metric');
  for (let i = 0; i < 6 && (await page.evaluate(() => document.activeElement?.id)) !== 'sweep-canvas'; i++)
    await page.keyboard.press('Tab');
  const ring = await page.evaluate(() => {
    const c = document.querySelector('#sweep-canvas'),
      st = getComputedStyle(c);
    return {
      focused: document.activeElement === c && c.matches(':focus-visible'),
      style: st.outlineStyle,
      width: st.outlineWidth,
      offset: st.outlineOffset,
    };
  });
  check(
    'the map shows a focus ring, inside its box (the map clips what lies outside)',
    ring.focused &&
      ring.style === 'solid' &&
      parseFloat(ring.width) >= 2 &&
      parseFloat(ring.offset) <= -parseFloat(ring.width),
    JSON.stringify(ring),
  );
  await page.locator('.sweep-result').screenshot({ path: path.join(ARTIFACTS, 'sweep-focus.png') });

  // ---- one axis: a line plot --------------------------------------------------------------
  const lineId = await runSweep([{ path: '/game/theta', from: 0.3, to: 0.9, count: 5, spacing: 'linspace' }]);
  check(
    'one axis draws a line plot, not a heatmap',
    (await page.isVisible('#sweep-line')) && !(await page.isVisible('#sweep-canvas')),
  );
  check(
    'the line plot has a text alternative',
    (await page.getAttribute('#sweep-line', 'aria-label')).includes('Line plot'),
  );
  log(`line sweep ${lineId}`);
  await page.locator('#sweep-lines-box').screenshot({ path: path.join(ARTIFACTS, 'sweep-line.png') });

  // ---- the regime plane: payoff axes get the server's regime boundaries --------------------
  await choosePreset('fig2a');
  await page.fill('#f-solver-iterations', '1');
  await runSweep([
    { path: '/game/A0/0', from: -2, to: 4, count: 5, spacing: 'linspace' },
    { path: '/game/A0/1', from: -2, to: 4, count: 5, spacing: 'linspace' },
  ]);
  const regimeAlt = await page.getAttribute('#sweep-canvas', 'aria-label');
  const labels = new Set(
    (await api(`sweeps/${new URL(page.url()).hash.match(/sweep=(\w+)/)[1]}/points?columns=regime`)).columns.regime,
  );
  check(
    'payoff axes draw the regime boundaries (labels from the server)',
    labels.size < 2 || regimeAlt.includes('boundaries'),
    `${labels.size} regimes: ${[...labels].join(', ')}`,
  );
  await page.locator('.sweep-result').screenshot({ path: path.join(ARTIFACTS, 'sweep-regime.png') });

  if (SHOTS) await docShots();

  check('no errors in the page', h.problems.length === 0, h.problems.join('; '));
  h.finish(0, `e2e_sweeps: PASS (${h.count} checks in ${h.elapsed()})`);

  // The pictures of docs/sweeps.md: bigger sweeps of the paper's presets.
  async function docShots() {
    fs.mkdirSync(SHOTS, { recursive: true });
    const shot = async (name, metric) => {
      await page.selectOption('#sweep-metric', metric);
      await page.waitForTimeout(300);
      await page.locator('.sweep-result').screenshot({ path: path.join(SHOTS, `${name}.png`) });
      log(`wrote ${name}.png`);
    };
    await choosePreset('fig4a');
    await page.fill('#f-solver-iterations', '20');
    await runSweep(
      [
        { path: '/objective/C2', from: 0.001, to: 1, count: 13, spacing: 'logspace' },
        { path: '/game/theta', from: 0.3, to: 0.9, count: 7, spacing: 'linspace' },
      ],
      600000,
    );
    await shot('sweep-propaganda-J', 'J');
    // The same sweep in parallel coordinates, coloured by J (README's dashboard section).
    await page.selectOption('#sweep-pc-colour', 'J');
    await page.waitForTimeout(300);
    await page.locator('#sweep-pc-box').screenshot({ path: path.join(SHOTS, 'sweep-parallel-coordinates.png') });
    log('wrote sweep-parallel-coordinates.png');
    await choosePreset('fig2a');
    await page.fill('#f-solver-iterations', '20');
    await runSweep(
      [
        { path: '/control/u_max', from: 0.05, to: 1, count: 10, spacing: 'linspace' },
        { path: '/game/theta', from: 0.3, to: 0.9, count: 7, spacing: 'linspace' },
      ],
      600000,
    );
    await shot('sweep-incentive-J', 'J');
    await shot('sweep-incentive-switches', 'switches');
    await choosePreset('fig2a');
    await page.fill('#f-solver-iterations', '10');
    await runSweep(
      [
        { path: '/game/A0/0', from: -2, to: 4, count: 13, spacing: 'linspace' },
        { path: '/game/A0/1', from: -2, to: 4, count: 13, spacing: 'linspace' },
      ],
      600000,
    );
    await shot('sweep-regime-plane-J', 'J');
  }
}

h.run(main);
