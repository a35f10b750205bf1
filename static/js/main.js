// The composition root: one API client, the views over their parts of the
// page, the router, and the controller that owns the state between them.
// A new view (e.g. sweeps) is one more module here and in the router's list.
import { Api } from './api.js';
import { Controller } from './controller.js';
import { Router } from './router.js';
import { FormView } from './views/form-view.js';
import { RunView } from './views/run-view.js';
import { CompareView } from './views/compare-view.js';
import { RunsTable } from './views/runs-table.js';
import { navView } from './views/nav.js';

const $ = (id) => document.getElementById(id);
const api = new Api(new URL('api/v1/', document.baseURI));
const run = new RunView($('view-run'));
let controller = null;
const form = new FormView($('problem-panel'), run.regimeCard, (game) => controller.regimeOf(game));
const views = {
  form,
  run,
  compare: new CompareView($('view-compare')),
  table: new RunsTable($('runs')),
  nav: navView($('top')),
};
controller = new Controller(api, views, new Router(['run', 'compare'], 'run'));
controller.start();
