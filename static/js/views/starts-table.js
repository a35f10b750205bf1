// The run card's table of a multi-start result's starts.
import { el, fmt } from '../util.js';
import { STOP_SHORT } from '../runs.js';

// Each start's outcome as a multi-start result lists it (the result is the best).
export function startsTable(starts) {
  const tr = (tag, vs) => el('tr', {}, ...vs.map((v) => el(tag, {}, v)));
  const guess = ({ type, threshold: x, value: v }) => type + (x != null ? ` x_c = ${x}` : v != null ? ` ${v}` : '');
  return el(
    'table',
    { id: 'run-starts', class: 'starts small' },
    el('caption', {}, `${starts.length} starts`),
    tr('th', ['Start', 'J', 'Stopped', el('abbr', { title: 'iterations' }, 'k')]),
    ...starts.map((s) => tr('td', [guess(s.guess), fmt(s.J, 8), STOP_SHORT[s.status] ?? s.status, s.iterations])),
  );
}
