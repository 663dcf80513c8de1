// Small inline charts for the team cards: a line over time and a bar of
// event counts by kind. Drawn as SVG so a test can read what they show.
import { svg } from './dom.js';
import { KINDS, kindColour, kindLabel } from './kinds.js';

const W = 200;
const H = 28;

/**
 * A line through `values` (null leaves a gap), spread over the width, on the
 * scale [min, max]; `label` names it for screen readers.
 */
export function sparkline(values, { min = 0, max = 1, label, kind }) {
  const n = values.length;
  const x = (i) => (n < 2 ? W : (i / (n - 1)) * W);
  // 3 px inside the box, so a line at the top or the foot stays whole.
  const y = (v) => H - 3 - ((Math.min(max, Math.max(min, v)) - min) / (max - min)) * (H - 6);
  const runs = [];
  let run = [];
  values.forEach((v, i) => {
    if (v === null || v === undefined || !Number.isFinite(v)) {
      if (run.length) runs.push(run);
      run = [];
    } else {
      run.push(`${x(i).toFixed(1)},${y(v).toFixed(1)}`);
    }
  });
  if (run.length) runs.push(run);
  const shown = values.filter((v) => Number.isFinite(v));
  return svg('svg', {
    class: 'sparkline', 'data-spark': kind, 'data-points': shown.length, viewBox: `0 0 ${W} ${H}`,
    preserveAspectRatio: 'none', role: 'img', 'aria-label': label,
  },
  svg('title', {}, label),
  svg('rect', { x: 0, y: 0, width: W, height: H, class: 'spark-box' }),
  runs.map((points) => (points.length === 1
    ? svg('circle', { cx: points[0].split(',')[0], cy: points[0].split(',')[1], r: 1.5 })
    : svg('polyline', { points: points.join(' '), 'vector-effect': 'non-scaling-stroke' }))));
}

/** Event starts of the last minute by kind as one stacked bar, the count after it. */
export function kindBar(countsByKind) {
  const counts = KINDS.map(([kind]) => [kind, Math.round(countsByKind?.[kind] ?? 0)]).filter(([, c]) => c > 0);
  const total = counts.reduce((sum, [, c]) => sum + c, 0);
  const label = total
    ? `events in the last minute: ${counts.map(([k, c]) => `${kindLabel(k)} ${c}`).join(', ')}`
    : 'no events in the last minute';
  let at = 0;
  const segments = counts.map(([kind, count]) => {
    const width = (count / Math.max(total, 1)) * (W - 30);
    const rect = svg('rect', { x: at, y: 4, width: Math.max(width, 1), height: H - 8, fill: kindColour(kind), 'data-kind': kind, 'data-count': count },
      svg('title', {}, `${kindLabel(kind)}: ${count}`));
    at += width;
    return rect;
  });
  return svg('svg', { class: 'kind-bar', viewBox: `0 0 ${W} ${H}`, role: 'img', 'aria-label': label, 'data-total': total },
    svg('title', {}, label),
    total ? segments : svg('rect', { x: 0, y: H / 2 - 1, width: W - 30, height: 2, fill: '#c8c8c8' }),
    svg('text', { x: W - 26, y: H / 2 + 5, class: 'kind-total' }, String(total)));
}
