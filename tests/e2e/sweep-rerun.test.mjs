// The sweep page's re-run document (static/js/sweep-page.js rerunDocument):
// which axis values a point has (grid: the first axis slowest; zip: the axes
// together, docs/sweeps.md) and what the new sweep changes. Node's runner:
//
//   node --test tests/e2e/sweep-rerun.test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { coordinates, rerunDocument } from '../../static/js/sweep-page.js';

const grid = {
  mode: 'grid',
  axes: [
    { path: '/objective/C2', values: [0.1, 1] },
    { path: '/game/theta', values: [0.3, 0.6, 0.9] },
    { path: '/solver/iterations', values: [5, 10] },
  ],
  document: {
    base: { problem: 'propaganda', solver: { method: 'lbfgsb', iterations: 20, lbfgsb: { memory: 5 } } },
    mode: 'grid',
    keep: 'full',
  },
};

test('grid coordinates: the first axis varies slowest', () => {
  // 2 x 3 x 2 points: index = (i0 * 3 + i1) * 2 + i2
  for (let i0 = 0; i0 < 2; i0++)
    for (let i1 = 0; i1 < 3; i1++)
      for (let i2 = 0; i2 < 2; i2++) assert.deepEqual(coordinates(grid, (i0 * 3 + i1) * 2 + i2), [i0, i1, i2]);
});

test('zip coordinates: every axis at the index', () => {
  assert.deepEqual(coordinates({ ...grid, mode: 'zip' }, 1), [1, 1, 1]);
});

test('a re-run lists the points as a zip sweep; an axis on K takes the new K', () => {
  const doc = rerunDocument(grid, [0, 7, 11], { method: 'hill_climb', iterations: 40 });
  assert.equal(doc.mode, 'zip');
  assert.equal(doc.keep, 'full');
  assert.deepEqual(doc.axes, [
    { path: '/objective/C2', values: [0.1, 1, 1] },
    { path: '/game/theta', values: [0.3, 0.3, 0.9] },
    { path: '/solver/iterations', values: [40, 40, 40] },
  ]);
  // The method's own settings go with it; the base is a copy.
  assert.deepEqual(doc.base.solver, { method: 'hill_climb', iterations: 40 });
  assert.equal(grid.document.base.solver.method, 'lbfgsb');
});

test('a re-run "as before" keeps the base and the axis values', () => {
  const doc = rerunDocument(grid, [3], {}); // (0 * 3 + 1) * 2 + 1
  assert.deepEqual(doc.base, grid.document.base);
  assert.deepEqual(
    doc.axes.map((a) => a.values),
    [[0.1], [0.6], [10]],
  );
});
