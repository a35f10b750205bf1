// The composition root: one API client, the views over their parts of the
// page, the router, and the controller that owns the state between them.
// A new page (as sweeps is) is one more module and one more entry in `pages`.
import { Api } from './api.js';
import { Controller } from './controller.js';
import { Router } from './router.js';
import { FormView } from './views/form-view.js';
import { RunView } from './views/run-view.js';
import { CompareView } from './views/compare-view.js';
import { RunsTable } from './views/runs-table.js';
import { navView } from './views/nav.js';
import { SweepPage } from './sweep-page.js';

const $ = (id) => document.getElementById(id);
const api = new Api(new URL('api/v1/', document.baseURI));
const run = new RunView($('view-run'));
let controller = null;
const form = new FormView($('problem-panel'), run.regimeCard, (game) => controller.regimeOf(game));
// The pages: each is shown alone and keeps its own part of the URL (urlKeys).
const sweep = new SweepPage(api, $('view-sweep'), {
  spec: () => form.form.read().spec,
  open: (id) => controller.open(id),
  nameOf: (spec) => controller.nameOf(spec),
  fill: (spec, from) => controller.fillForm(spec, from),
  writeUrl: (push) => controller.writeUrl(push),
});
const pages = { run, compare: new CompareView($('view-compare')), sweep };
const views = { form, ...pages, pages, table: new RunsTable($('runs')), nav: navView($('top')) };
controller = new Controller(api, views, new Router(Object.keys(pages), 'run'));
controller.start();

// Skip links move the focus (and the view) to their target without touching
// the URL, whose fragment is the router's.
for (const a of document.querySelectorAll('a.skip'))
  a.addEventListener('click', (e) => {
    const target = document.querySelector(a.getAttribute('href'));
    if (!target) return;
    e.preventDefault();
    if (!target.hasAttribute('tabindex')) target.tabIndex = -1;
    target.focus({ preventScroll: true });
    target.scrollIntoView({ block: 'start' });
  });
