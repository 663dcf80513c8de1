// Thresholds view: an editor for the team defaults or one robot's override,
// checked in the page against the server's field ranges and ordering rules
// before anything is sent; the robots' answers (applied with the version,
// rejected with the reason, pending) shown as they come back.
import { h } from '../dom.js';
import { get, write, ApiError } from '../api.js';

/** Problems of `values` (path -> text) against the spec: path -> reason. */
export function check(spec, values) {
  const problems = new Map();
  const numbers = new Map();
  for (const field of spec.fields) {
    const text = String(values.get(field.path) ?? '').trim();
    const value = text === '' ? NaN : Number(text);
    if (!Number.isFinite(value)) problems.set(field.path, 'must be a finite number');
    else if (value < field.min || value > field.max) problems.set(field.path, `${value} is out of range [${field.min}, ${field.max}]`);
    else numbers.set(field.path, value);
  }
  for (const rule of spec.rules) {
    const [low, high] = [numbers.get(rule.low), numbers.get(rule.high)];
    if (low !== undefined && high !== undefined && low > high) problems.set(rule.low, rule.reason);
  }
  return problems;
}

/** A set's value at a dotted field path (`events.slip_index_on`). */
export const at = (object, path) => path.split('.').reduce((o, k) => o?.[k], object);

export function thresholdsView(store) {
  const scope = document.getElementById('threshold-scope');
  const form = document.getElementById('threshold-form');
  const container = document.getElementById('threshold-fields');
  const error = document.getElementById('threshold-error');
  const send = document.getElementById('threshold-send');
  const versionText = document.getElementById('threshold-version');
  const results = document.querySelector('#threshold-results tbody');
  let spec = null;
  let base = null;
  let timer = null;
  const inputs = new Map();

  function values() {
    return new Map([...inputs].map(([path, input]) => [path, input.value]));
  }

  function validate() {
    const problems = check(spec, values());
    for (const [path, input] of inputs) {
      const problem = problems.get(path);
      input.setAttribute('aria-invalid', String(Boolean(problem)));
      input.parentElement.querySelector('.problem').textContent = problem ?? '';
    }
    send.disabled = problems.size > 0;
    error.textContent = problems.size ? `${problems.size} value(s) to fix before sending` : '';
    return problems;
  }

  function build(set) {
    base = set;
    inputs.clear();
    const sections = new Map();
    for (const field of spec.fields) {
      const [section] = field.path.split('.');
      if (!sections.has(section)) sections.set(section, []);
      const id = `th-${field.path.replace('.', '-')}`;
      const input = h('input', {
        id, name: field.path, inputmode: 'decimal', value: at(set, field.path),
        'aria-describedby': `${id}-doc`, 'data-min': field.min, 'data-max': field.max,
      });
      input.addEventListener('input', validate);
      inputs.set(field.path, input);
      sections.get(section).push(h('div', { class: 'field' },
        h('label', { for: id }, field.path.split('.')[1]), input,
        h('span', { class: 'doc', id: `${id}-doc` }, `${field.doc.trim()} [${field.min} – ${field.max}]`),
        h('span', { class: 'problem', 'aria-live': 'polite' })));
    }
    container.replaceChildren(...[...sections].map(([name, fields]) =>
      h('fieldset', {}, h('legend', {}, name), fields)));
    versionText.textContent = `version ${set.version}`;
    validate();
  }

  function showResult(robot, result) {
    let row = results.querySelector(`tr[data-robot="${CSS.escape(robot)}"]`);
    const cells = [
      h('td', {}, robot),
      h('td', { class: `result-${result.result}` }, result.result),
      h('td', {}, result.version),
      h('td', {}, [result.reason, result.field ? `(${result.field})` : null].filter(Boolean).join(' ')),
    ];
    if (!row) {
      row = h('tr', { 'data-robot': robot });
      results.append(row);
    }
    row.replaceChildren(...cells);
  }

  async function load() {
    error.textContent = '';
    spec ??= await get('/api/v1/thresholds/fields');
    const robot = scope.value;
    const set = robot
      ? (await get(`/api/v1/robots/${encodeURIComponent(robot)}/thresholds`)).thresholds
      : await get('/api/v1/thresholds');
    build(set);
  }

  /** Pending answers turn into applied ones as robots come back. */
  async function poll() {
    for (const row of results.querySelectorAll('tr')) {
      if (!row.querySelector('.result-pending')) continue;
      try {
        const view = await get(`/api/v1/robots/${encodeURIComponent(row.dataset.robot)}/thresholds`);
        if (view.status) showResult(row.dataset.robot, view.status);
      } catch {
        // Offline server: the next poll tries again.
      }
    }
  }

  scope.addEventListener('change', () => load().catch((e) => { error.textContent = e.message; }));
  form.addEventListener('submit', async (event) => {
    event.preventDefault();
    if (validate().size) return;
    const set = structuredClone(base);
    for (const [path, input] of inputs) {
      const [section, field] = path.split('.');
      set[section][field] = Number(input.value);
    }
    const robot = scope.value;
    send.disabled = true;
    error.textContent = 'sending…';
    try {
      const answer = robot
        ? await write('PUT', `/api/v1/robots/${encodeURIComponent(robot)}/thresholds`, { thresholds: set })
        : await write('PUT', '/api/v1/thresholds', set);
      error.textContent = '';
      versionText.textContent = `version ${answer.version}`;
      base = { ...set, version: answer.version };
      results.replaceChildren();
      for (const [r, result] of Object.entries(answer.robots)) showResult(r, result);
      if (!Object.keys(answer.robots).length) error.textContent = 'saved; no robot to send it to';
    } catch (e) {
      const field = e instanceof ApiError && e.field ? ` (${e.field})` : '';
      error.textContent = `Refused: ${e.message}${field}`;
    } finally {
      send.disabled = validate().size > 0;
    }
  });

  return {
    show() {
      const names = [...store.robots.keys()].sort();
      const current = scope.value;
      scope.replaceChildren(h('option', { value: '' }, 'team defaults'),
        ...names.map((n) => h('option', { value: n, selected: n === current }, `robot ${n}`)));
      load().catch((e) => { error.textContent = `Could not load: ${e.message}`; });
      timer ??= setInterval(poll, 2000);
    },
    hide() {
      clearInterval(timer);
      timer = null;
    },
  };
}
