// The trajectory of a result as CSV: one row per grid point, the control phase
// first (u held on [t_i, t_i+1), so the last control row has no u), then the
// uncontrolled after-horizon continuation. A simulation has no costates, no
// continuation and u only under a given control.
export function resultCSV(res) {
  const tr = res.trajectory,
    lam = tr.lambda ?? {},
    af = res.after ?? {};
  const u = tr.u ?? [];
  const hasO = 'o' in tr;
  const cols = [
    'segment',
    't',
    'x',
    'n',
    ...(hasO ? ['o'] : []),
    'u',
    'lambda_x',
    'lambda_n',
    ...(hasO ? ['lambda_o'] : []),
  ];
  const rows = [cols.join(',')];
  const v = (x) => (x == null ? '' : String(x));
  tr.t.forEach((t, i) => {
    rows.push(
      [
        'control',
        t,
        tr.x[i],
        tr.n[i],
        ...(hasO ? [tr.o[i]] : []),
        u[i],
        lam.x?.[i],
        lam.n?.[i],
        ...(hasO ? [lam.o?.[i]] : []),
      ]
        .map(v)
        .join(','),
    );
  });
  (af.t ?? []).forEach((t, i) => {
    rows.push(
      ['after', t, af.x[i], af.n[i], ...(hasO ? [af.o?.[i]] : []), '', '', '', ...(hasO ? [''] : [])].map(v).join(','),
    );
  });
  return rows.join('\n') + '\n';
}

// The J and Θ history as CSV: one row per iterate, as the API gives it.
export function historyCSV(history) {
  const cols = ['k', 'J', 'theta', 'step', 'backtracks'];
  const v = (x) => (x == null ? '' : String(x));
  return [cols.join(','), ...history.map((r) => cols.map((c) => v(r[c])).join(','))].join('\n') + '\n';
}
