// Team view: a card per robot (online, health score with its sparkline over
// the match, wheel states as colour, slip over the last minute, events of
// the last minute by kind, last event, alerts), the active alerts, the match
// timeline and the team ranking.
import { h, clock, fixed } from '../dom.js';
import { kindBar, sparkline } from '../sparklines.js';
import { matchTimeline } from './match_timeline.js';

function wheelChip(name, state) {
  const label = state ? state.state : 'no data';
  return h('span', { class: `wheel st-${state?.state ?? 'steady'}`, title: `${name}: ${label}`, 'data-wheel': name },
    `${name[0].toUpperCase()} ${label}`);
}

function card(store, r) {
  const score = r.health?.health_score;
  const alerts = [...store.alerts.values()].filter((a) => a.robot === r.name);
  return h('a', { class: `card${r.online ? '' : ' offline'}`, href: `#/robot/${encodeURIComponent(r.name)}`, 'data-robot': r.name },
    h('h3', {}, r.name, h('span', { class: `badge ${r.online ? 'online' : 'offline'}` }, r.online ? 'online' : 'offline')),
    h('div', { class: 'score', 'aria-label': 'health score' }, score === undefined ? '–' : fixed(score, 0)),
    h('div', { class: 'spark-row' }, h('span', { class: 'small muted' }, 'health, match'),
      sparkline((r.health?.health_history ?? []).map((p) => p[1]), { min: 0, max: 100, kind: 'health', label: healthLabel(r) })),
    h('div', { class: 'wheels' }, wheelChip('left', r.wheels.left), wheelChip('right', r.wheels.right)),
    h('div', { class: 'spark-row' }, h('span', { class: 'small muted' }, 'slip, 1 min'),
      sparkline(r.health?.slip_share_last_minute ?? [], { min: 0, max: 0.5, kind: 'slip', label: slipLabel(r) })),
    h('div', { class: 'spark-row' }, h('span', { class: 'small muted' }, 'events, 1 min'), kindBar(r.health?.events_per_min)),
    h('div', { class: 'small' }, 'Last event: ',
      r.lastEvent ? `${r.lastEvent.kind} (${r.lastEvent.wheel}) ${clock(r.lastEvent.t_unix_us)}` : 'none'),
    alerts.map((a) => h('div', { class: 'alert small' }, cardAlertText(r, a))));
}

function healthLabel(r) {
  const history = r.health?.health_history ?? [];
  if (!history.length) return 'health score over the match: not yet';
  const scores = history.map((p) => p[1]);
  return `health score over the match: from ${fixed(scores[0], 0)} to ${fixed(scores.at(-1), 0)}, lowest ${fixed(Math.min(...scores), 0)}`;
}

function slipLabel(r) {
  const bins = (r.health?.slip_share_last_minute ?? []).filter((v) => v !== null);
  if (!bins.length) return 'slip share over the last minute: no samples';
  return `slip share over the last minute: up to ${fixed(Math.max(...bins) * 100, 0)} % of a second`;
}

// A card's alert in a few words: a silent node says which wheel.
function cardAlertText(r, a) {
  if (a.kind === 'node') {
    const wheels = r.lastHealth?.silent_wheels ?? [];
    return `⚠ ${wheels.length ? wheels.join(' and ') : 'a'} wheel silent`;
  }
  return `⚠ ${a.kind.replace('_', ' ')} ${fixed(a.value, 2)} (limit ${a.limit})`;
}

// What the value of each of the server's own alerts counts.
const SERVER_ALERT_VALUE = { recording: 'messages held', zenoh_router: 's without a router' };

// The server's own alerts (a stalled recording, no Zenoh router) say why in
// words.
function alertText(a) {
  if (a.reason) {
    const counts = SERVER_ALERT_VALUE[a.kind];
    return counts ? `${a.robot}: ${a.reason} (${fixed(a.value, 0)} ${counts})` : `${a.robot}: ${a.reason}`;
  }
  return `${a.robot}: ${a.kind.replace('_', ' ')} at ${fixed(a.value, 2)}, limit ${a.limit}`;
}

export function teamView(store) {
  const cards = document.getElementById('robot-cards');
  const alerts = document.getElementById('alerts');
  const ranking = document.querySelector('#ranking tbody');
  const timeline = matchTimeline(store);
  const view = {
    // At once: the cards drawn when the view was last shown are stale.
    show() {
      view.render();
    },
    render() {
      timeline.render();
      const names = [...store.robots.keys()].sort();
      cards.replaceChildren(...names.map((n) => card(store, store.robots.get(n))));
      alerts.replaceChildren(...[...store.alerts.values()].map((a) =>
        h('div', { class: 'alert', role: 'alert' }, alertText(a))));
      const ranked = store.ranking.map((n) => store.robots.get(n)).filter(Boolean);
      ranking.replaceChildren(...ranked.map((r, i) => {
        const wheels = Object.entries(r.health?.wheels ?? {});
        const worst = wheels.reduce((m, [, w]) => Math.max(m, w.slip_share_window ?? 0), 0);
        const perMin = Object.values(r.health?.events_per_min ?? {}).reduce((a, b) => a + b, 0);
        return h('tr', { 'data-robot': r.name },
          h('td', {}, i + 1), h('td', {}, r.name), h('td', {}, fixed(r.health?.health_score, 0)),
          h('td', {}, `${fixed(worst * 100, 1)} %`), h('td', {}, fixed(perMin, 1)),
          h('td', {}, `${fixed(r.health?.odometry_degraded_m, 2)} m`));
      }));
    },
  };
  return view;
}
