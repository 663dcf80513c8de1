// Review view: a recording's match figures and the what-if comparison of a
// proposed thresholds set (POST /api/v1/recordings/{name}/review), checked
// in the page first; the chosen set can then be sent to the robots.
import { h, fixed } from '../dom.js';
import { ApiError, get, post, write } from '../api.js';
import { at, check } from './thresholds.js';

export function reviewView() {
  const select = document.getElementById('review-recording');
  const form = document.getElementById('review-form');
  const text = document.getElementById('review-set');
  const error = document.getElementById('review-error');
  const status = document.getElementById('review-status');
  const table = document.querySelector('#review-whatif tbody');
  const matchInfo = document.getElementById('review-match');
  let spec = null;

  /** The proposed set parsed and checked, or null with the reason shown. */
  function proposed() {
    let set;
    try {
      set = JSON.parse(text.value);
    } catch (e) {
      error.textContent = `Not JSON: ${e.message}`;
      return null;
    }
    const problems = check(spec, new Map(spec.fields.map((f) => [f.path, at(set, f.path)])));
    if (problems.size) {
      const [path, reason] = problems.entries().next().value;
      error.textContent = `${path} ${reason}`;
      return null;
    }
    error.textContent = '';
    return set;
  }

  form.addEventListener('submit', async (event) => {
    event.preventDefault();
    const set = proposed();
    if (!set || !select.value) return;
    status.textContent = 'comparing…';
    try {
      const summary = await post(`/api/v1/recordings/${encodeURIComponent(select.value)}/review`, set);
      const m = summary.matches[0];
      matchInfo.replaceChildren(h('p', {},
        `${m.robots.length} robots, ${m.what_if.snapshots} snapshots; health scores `,
        m.robots.map((r) => `${r.robot} ${fixed(r.health_score, 0)}`).join(', ')));
      const rows = [];
      for (const [robot, kinds] of Object.entries(m.what_if.by_robot)) {
        for (const [kind, c] of Object.entries(kinds)) {
          rows.push(h('tr', { 'data-robot': robot, 'data-kind': kind },
            h('td', {}, robot), h('td', {}, kind), h('td', {}, c.recorded_set), h('td', {}, c.proposed_set),
            h('td', {}, c.added), h('td', {}, c.removed)));
        }
      }
      table.replaceChildren(...rows);
      status.textContent = `compared over ${m.what_if.snapshots} snapshots`;
    } catch (e) {
      status.textContent = '';
      const field = e instanceof ApiError && e.field ? ` (${e.field})` : '';
      error.textContent = `Refused: ${e.message}${field}`;
    }
  });

  document.getElementById('review-push').addEventListener('click', async () => {
    const set = proposed();
    if (!set) return;
    try {
      const answer = await write('PUT', '/api/v1/thresholds', set);
      const results = Object.entries(answer.robots).map(([r, x]) => `${r} ${x.result}`);
      status.textContent = `version ${answer.version} sent: ${results.join(', ') || 'no robot'}`;
    } catch (e) {
      error.textContent = `Refused: ${e.message}`;
    }
  });

  return {
    async show() {
      try {
        spec ??= await get('/api/v1/thresholds/fields');
        const list = await get('/api/v1/recordings');
        const current = select.value;
        select.replaceChildren(...list.slice().reverse().map((r) =>
          h('option', { value: r.name, selected: r.name === current }, r.name)));
        if (!text.value) text.value = JSON.stringify(await get('/api/v1/thresholds'), null, 2);
      } catch (e) {
        error.textContent = `Could not load: ${e.message}`;
      }
    },
  };
}
