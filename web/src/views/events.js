// Events view: a live log filtered by kind, robot, wheel, level and action,
// and a timeline of the last five minutes, a row per robot.
import { h, clock, fixed } from '../dom.js';
import { kindColour } from '../kinds.js';

const TIMELINE_S = 300;
const LOG_ROWS = 300;

export function eventsView(store, stats) {
  const form = document.getElementById('event-filter');
  const body = document.querySelector('#event-log tbody');
  const timeline = document.getElementById('timeline');
  const known = { kind: new Set(), robot: new Set(), level: new Set(), action: new Set() };
  let visible = false;

  const filter = () => Object.fromEntries(new FormData(form).entries());
  const matches = (e, f) => ['kind', 'robot', 'wheel', 'level', 'action'].every((k) => !f[k] || e[k] === f[k]);
  const row = (e, fresh) => h('tr', { class: fresh ? 'fresh' : undefined, 'data-seq': e.seq, 'data-robot': e.robot, 'data-kind': e.kind },
    h('td', {}, clock(e.t_unix_us)), h('td', {}, e.robot), h('td', {}, e.wheel), h('td', {}, e.kind),
    h('td', {}, e.phase), h('td', {}, e.level), h('td', {}, e.action), h('td', {}, fixed(e.severity, 2)), h('td', {}, e.seq));

  function learn(e) {
    for (const key of Object.keys(known)) {
      if (e[key] === undefined || known[key].has(e[key])) continue;
      known[key].add(e[key]);
      const select = form.elements[key];
      select.append(h('option', { value: e[key] }, e[key]));
    }
  }

  function renderLog() {
    const f = filter();
    const shown = store.events.filter((e) => matches(e, f)).slice(-LOG_ROWS).reverse();
    body.replaceChildren(...shown.map((e) => row(e, false)));
  }

  function drawTimeline() {
    const ctx = timeline.getContext('2d');
    const { width: w, height: hgt } = timeline;
    ctx.clearRect(0, 0, w, hgt);
    const robots = [...store.robots.keys()].sort();
    const now = Date.now() / 1000;
    const f = filter();
    const rowH = (hgt - 20) / Math.max(1, robots.length);
    ctx.font = '12px system-ui';
    robots.forEach((r, i) => {
      ctx.fillStyle = '#111';
      ctx.fillText(r, 4, 14 + i * rowH + rowH / 2);
    });
    ctx.strokeStyle = '#8a8a8a';
    ctx.beginPath();
    ctx.moveTo(60, hgt - 18);
    ctx.lineTo(w, hgt - 18);
    ctx.stroke();
    ctx.fillStyle = '#4a4a4a';
    ctx.fillText(`−${TIMELINE_S / 60} min`, 60, hgt - 4);
    ctx.fillText('now', w - 30, hgt - 4);
    for (const e of store.events) {
      const age = now - e.t_unix_us / 1e6;
      if (age > TIMELINE_S || !matches(e, f) || e.phase === 'end') continue;
      const x = 60 + (1 - age / TIMELINE_S) * (w - 70);
      const y = 8 + robots.indexOf(e.robot) * rowH + rowH / 2;
      ctx.fillStyle = kindColour(e.kind);
      ctx.fillRect(x - 2, y - 6, 4, 12);
    }
  }

  store.onEvent((e) => {
    learn(e);
    if (!matches(e, filter())) return;
    body.prepend(row(e, true));
    while (body.children.length > LOG_ROWS) body.lastChild.remove();
    // Timed once the row is painted: publication to appearance on the page.
    requestAnimationFrame(() => {
      stats.eventDelaysMs.push(Date.now() - e.t_unix_us / 1000);
      if (stats.eventDelaysMs.length > 5000) stats.eventDelaysMs.splice(0, 1000);
    });
  });
  form.addEventListener('change', () => {
    renderLog();
    drawTimeline();
  });
  setInterval(() => visible && drawTimeline(), 500);

  return {
    show() {
      visible = true;
      for (const e of store.events) learn(e);
      for (const robot of store.robots.keys()) learn({ robot });
      renderLog();
      drawTimeline();
    },
    hide() {
      visible = false;
    },
    refresh: renderLog,
  };
}
