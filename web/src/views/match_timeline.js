// The team view's match timeline: a lane per robot, each event's start as a
// mark in its kind's colour over the match so far. Hovering a mark names the
// event; clicking it opens the event's snapshot in the robot view.
import { h, svg, clock, fixed } from '../dom.js';
import { KINDS, kindColour, kindLabel } from '../kinds.js';

const LANE_H = 22;
const LABEL_W = 44;
const AXIS_H = 18;

/** When the match began: the coach's last "New match", else the first point
 * of any robot's score history or the first event kept. */
function matchStartUs(store) {
  if (store.matchStartedUs) return store.matchStartedUs;
  let start = Infinity;
  for (const r of store.robots.values()) {
    const first = r.health?.health_history?.[0]?.[0];
    if (first !== undefined) start = Math.min(start, first);
  }
  // The store keeps events oldest first.
  if (store.events.length) start = Math.min(start, store.events[0].t_unix_us);
  return Number.isFinite(start) ? start : null;
}

function minutes(us) {
  const s = Math.max(0, Math.round(us / 1e6));
  return `${Math.floor(s / 60)}:${String(s % 60).padStart(2, '0')}`;
}

export function matchTimeline(store) {
  const holder = document.getElementById('match-timeline');
  const detail = document.getElementById('match-timeline-detail');
  const legend = document.getElementById('match-timeline-legend');
  legend.replaceChildren(...KINDS.map(([kind]) => h('span', { class: 'legend-item' },
    h('span', { class: 'swatch', style: `background:${kindColour(kind)}` }), kindLabel(kind))));
  let drawn = '';

  function describe(e) {
    const duration = e.duration_ms ? `, ${fixed(e.duration_ms, 0)} ms` : '';
    return `${e.robot}: ${kindLabel(e.kind)} (${e.wheel}) at ${clock(e.t_unix_us)}, severity ${fixed(e.severity, 2)}${duration}, #${e.seq}`;
  }

  function mark(e, x, y) {
    return svg('rect', {
      x: x - 1.5, y: y + 3, width: 3, height: LANE_H - 6, fill: kindColour(e.kind), class: 'mark',
      'data-robot': e.robot, 'data-seq': e.seq, 'data-kind': e.kind, 'data-t': e.t_unix_us, tabindex: 0, role: 'button',
      'aria-label': describe(e),
      onmouseenter: () => { detail.textContent = describe(e); },
      onfocus: () => { detail.textContent = describe(e); },
      onclick: () => { location.hash = `#/robot/${encodeURIComponent(e.robot)}/snapshot/${e.seq}`; },
      onkeydown: (k) => { if (k.key === 'Enter') location.hash = `#/robot/${encodeURIComponent(e.robot)}/snapshot/${e.seq}`; },
    }, svg('title', {}, describe(e)));
  }

  return {
    render() {
      const robots = [...store.robots.keys()].sort();
      const start = matchStartUs(store);
      const width = Math.max(200, holder.clientWidth);
      const now = Date.now() * 1000;
      const starts = store.events.filter((e) => e.phase !== 'end' && start !== null && e.t_unix_us >= start);
      // Redrawn when something shows differently: a new event, a robot, a
      // second of match time or a new width.
      const key = `${robots.join()}|${starts.length}|${starts.at(-1)?.seq}|${Math.floor(now / 1e6)}|${width}`;
      if (key === drawn) return;
      drawn = key;
      if (start === null) {
        holder.replaceChildren(h('p', { class: 'muted small' }, 'The match begins with the robots\' first messages.'));
        return;
      }
      const span = Math.max(60e6, now - start);
      const plotW = width - LABEL_W - 8;
      const x = (t) => LABEL_W + ((t - start) / span) * plotW;
      const height = robots.length * LANE_H + AXIS_H;
      const lanes = robots.map((r, i) => svg('g', { 'data-lane': r },
        svg('rect', { x: LABEL_W, y: i * LANE_H, width: plotW, height: LANE_H, class: i % 2 ? 'lane odd' : 'lane' }),
        svg('text', { x: 4, y: i * LANE_H + LANE_H / 2 + 4, class: 'lane-label' }, r)));
      const marks = starts.map((e) => {
        const lane = robots.indexOf(e.robot);
        return lane < 0 ? null : mark(e, x(e.t_unix_us), lane * LANE_H);
      });
      const ticks = [];
      const step = span > 20 * 60e6 ? 5 * 60e6 : span > 5 * 60e6 ? 60e6 : 30e6;
      for (let t = 0; t <= span; t += step) {
        ticks.push(svg('text', { x: x(start + t), y: height - 4, class: 'tick', 'text-anchor': t === 0 ? 'start' : 'middle' }, minutes(t)));
      }
      holder.replaceChildren(svg('svg', {
        width, height, viewBox: `0 0 ${width} ${height}`, class: 'match-timeline', 'data-events': starts.length,
        role: 'group', 'aria-label': `Match timeline: ${starts.length} events of ${robots.length} robots over ${minutes(span)}`,
      }, lanes, ticks, marks));
    },
  };
}
