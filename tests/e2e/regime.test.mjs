// The dashboard's regime classifier (static/js/regime.js, which labels every
// pixel of the regime map) against every case of tests/data/regime_cases.json,
// the table the core's regime tests read too. Node's built-in runner:
//
//   node --test tests/e2e/regime.test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import { classify, COLORS } from '../../static/js/regime.js';

const table = JSON.parse(fs.readFileSync(new URL('../data/regime_cases.json', import.meta.url), 'utf8'));

test('the table has a case for every label the map draws', () => {
  const labels = new Set(table.cases.map((c) => c.label));
  assert.deepEqual([...labels].sort(), Object.keys(COLORS).sort());
});

for (const { A0, A1, theta, label } of table.cases) {
  const [R0, S0, T0, P0] = A0;
  test(`A0 = [${A0}], A1 = [${A1}], theta = ${theta}: ${label}`, () => {
    assert.equal(classify(R0 - T0, S0 - P0, theta, A1), label);
  });
}
