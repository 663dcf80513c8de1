// Recordings view: the MCAP files with size and span, a download link each,
// and 'new match', which closes the current file and starts a labelled one
// (and the team's match figures, which `onNewMatch` reloads).
import { h, fixed } from '../dom.js';
import { get, write } from '../api.js';

function span(r) {
  if (!r.start_ns || !r.end_ns) return r.recording ? 'recording…' : '–';
  const start = new Date(r.start_ns / 1e6);
  const seconds = (r.end_ns - r.start_ns) / 1e9;
  return `${start.toLocaleString([], { hour12: false })}, ${fixed(seconds / 60, 1)} min`;
}

export function recordingsView({ onNewMatch }) {
  const body = document.querySelector('#recording-list tbody');
  const form = document.getElementById('new-match');
  const result = document.getElementById('new-match-result');
  let timer = null;

  async function load() {
    try {
      const list = await get('/api/v1/recordings');
      body.replaceChildren(...list.slice().reverse().map((r) => h('tr', { 'data-name': r.name },
        h('td', {}, r.name, r.recording ? h('span', { class: 'badge online' }, ' recording') : null),
        h('td', {}, `${fixed(r.bytes / 1048576, 2)} MiB`), h('td', {}, span(r)),
        h('td', {}, r.messages ?? '–'),
        h('td', {}, h('a', { href: `/api/v1/recordings/${encodeURIComponent(r.name)}`, download: r.name }, 'Download')))));
    } catch (e) {
      result.textContent = `Could not list recordings: ${e.message}`;
    }
  }

  form.addEventListener('submit', async (event) => {
    event.preventDefault();
    const label = form.elements.label.value.trim();
    if (label && !/^[A-Za-z0-9_-]{1,64}$/.test(label)) {
      result.textContent = 'A label is 1 to 64 letters, digits, - or _.';
      return;
    }
    try {
      const answer = await write('POST', '/api/v1/recordings', label ? { label } : {});
      result.textContent = `Recording into ${answer.name}`;
      await onNewMatch();
      await load();
    } catch (e) {
      result.textContent = `Refused: ${e.message}`;
    }
  });

  return {
    show() {
      load();
      timer ??= setInterval(load, 5000);
    },
    hide() {
      clearInterval(timer);
      timer = null;
    },
  };
}
