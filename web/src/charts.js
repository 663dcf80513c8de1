// The robot view's plots: uPlot strip charts of current, speed and reference
// with the observer state as a coloured band and events as markers; the road
// condition where a ground speed is known; the dI/dt versus dV/dt quadrant
// plot; a snapshot's own chart.
import uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';

const STATE_COLOURS = {
  adherence: '#2e7d32',
  slipping: '#c62828',
  accelerating: '#1565c0',
  braking: '#b45309',
  steady: '#616161',
};
const BAND_PX = 12;

/** Draws `states[i]` over [xs[i], xs[i+1]) as a strip along the plot's foot. */
function bandPlugin(getStates) {
  return {
    hooks: {
      draw: (u) => {
        const states = getStates();
        const xs = u.data[0];
        if (!states || xs.length < 2) return;
        const { ctx } = u;
        const { left, top, width, height } = u.bbox;
        const y = top + height - BAND_PX * devicePixelRatio;
        ctx.save();
        ctx.beginPath();
        ctx.rect(left, top, width, height);
        ctx.clip();
        let start = 0;
        for (let i = 1; i <= xs.length; i++) {
          if (i < xs.length && states[i] === states[start]) continue;
          const x0 = u.valToPos(xs[start], 'x', true);
          const x1 = u.valToPos(xs[Math.min(i, xs.length - 1)], 'x', true);
          ctx.fillStyle = STATE_COLOURS[states[start]] ?? '#999';
          ctx.fillRect(x0, y, Math.max(1, x1 - x0), BAND_PX * devicePixelRatio);
          start = i;
        }
        ctx.restore();
      },
    },
  };
}

/** Vertical lines with the kind's name at each event time. */
function markerPlugin(getEvents) {
  return {
    hooks: {
      draw: (u) => {
        const events = getEvents();
        if (!events?.length) return;
        const { ctx } = u;
        const { left, top, width, height } = u.bbox;
        const [min, max] = [u.scales.x.min, u.scales.x.max];
        ctx.save();
        ctx.beginPath();
        ctx.rect(left, top, width, height);
        ctx.clip();
        ctx.strokeStyle = '#111';
        ctx.fillStyle = '#111';
        ctx.lineWidth = 2 * devicePixelRatio;
        ctx.font = `${11 * devicePixelRatio}px system-ui`;
        for (const e of events) {
          const t = e.t_unix_us / 1e6;
          if (t < min || t > max) continue;
          const x = u.valToPos(t, 'x', true);
          ctx.beginPath();
          ctx.setLineDash(e.phase === 'end' ? [4, 4] : []);
          ctx.moveTo(x, top);
          ctx.lineTo(x, top + height - BAND_PX * devicePixelRatio);
          ctx.stroke();
          if (e.phase !== 'end') ctx.fillText(e.kind, x + 3, top + 12 * devicePixelRatio);
        }
        ctx.restore();
      },
    },
  };
}

function chartOptions(width, plugins) {
  return {
    width,
    height: 240,
    plugins,
    scales: { x: { time: true }, a: { auto: true }, mps: { auto: true } },
    axes: [
      {},
      { scale: 'a', label: 'current A', size: 50 },
      { scale: 'mps', label: 'speed m/s', side: 1, grid: { show: false }, size: 50 },
    ],
    series: [
      {},
      { label: 'current A', scale: 'a', stroke: '#6a1b9a', width: 1.5 },
      { label: 'speed m/s', scale: 'mps', stroke: '#0a4fb3', width: 1.5 },
      { label: 'reference m/s', scale: 'mps', stroke: '#111', width: 1, dash: [6, 4] },
    ],
    legend: { live: false },
  };
}

/** A live strip chart of one wheel; `update(series, events, now_s, window_s)` per frame. */
export class StripChart {
  constructor(element) {
    this.series = null;
    this.events = [];
    const width = Math.max(300, element.clientWidth || 500);
    this.plot = new uPlot(
      chartOptions(width, [bandPlugin(() => this.series?.state), markerPlugin(() => this.events)]),
      [[], [], [], []],
      element,
    );
    new ResizeObserver(() => {
      const w = element.clientWidth;
      if (w > 0 && Math.abs(w - this.plot.width) > 4) this.plot.setSize({ width: w, height: 240 });
    }).observe(element);
  }

  update(series, events, nowS, windowS) {
    this.series = series;
    this.events = events;
    const data = series
      ? [series.t, series.current, series.speed, series.ref]
      : [[], [], [], []];
    this.plot.batch(() => {
      this.plot.setData(data, false);
      this.plot.setScale('x', { min: nowS - windowS, max: nowS });
    });
  }
}

function roadOptions(width) {
  return {
    width,
    height: 200,
    scales: { x: { time: true }, ratio: { auto: true }, sign: { range: [-1.5, 1.5] } },
    axes: [
      {},
      { scale: 'ratio', label: 'slip, mu', size: 50 },
      { scale: 'sign', label: 'sign of dmu/dslip', side: 1, grid: { show: false }, size: 50, values: (u, vals) => vals.map((v) => (v === 1 ? '+' : v === -1 ? '-' : '')) },
    ],
    series: [
      {},
      { label: 'slip ratio', scale: 'ratio', stroke: '#c62828', width: 1.5 },
      { label: 'optimal slip', scale: 'ratio', stroke: '#2e7d32', width: 1.5, dash: [6, 4] },
      { label: 'mu', scale: 'ratio', stroke: '#0a4fb3', width: 1.5 },
      { label: 'gradient sign', scale: 'sign', stroke: '#616161', width: 1, paths: uPlot.paths.stepped({ align: 1 }) },
    ],
    legend: { live: false },
  };
}

/** One wheel's road condition (paper Fig. 9 and 11): slip ratio, optimal slip, mu and the gradient's sign. */
export class RoadChart {
  constructor(element) {
    const width = Math.max(300, element.clientWidth || 500);
    this.plot = new uPlot(roadOptions(width), [[], [], [], [], []], element);
    new ResizeObserver(() => {
      const w = element.clientWidth;
      if (w > 0 && Math.abs(w - this.plot.width) > 4) this.plot.setSize({ width: w, height: 200 });
    }).observe(element);
  }

  /** Draws `series`; returns how many of its samples carry a slip ratio. */
  update(series, nowS, windowS) {
    const data = series
      ? [series.t, series.slip, series.optimal, series.mu, series.gradientSign]
      : [[], [], [], [], []];
    this.plot.batch(() => {
      this.plot.setData(data, false);
      this.plot.setScale('x', { min: nowS - windowS, max: nowS });
    });
    return series ? series.slip.reduce((n, s) => n + (s === null ? 0 : 1), 0) : 0;
  }
}

/** The snapshot of an event, as its own chart, in `element`. */
export function snapshotChart(element, snapshot, event) {
  element.replaceChildren();
  const t0 = snapshot.t0_unix_us / 1e6;
  const dt = snapshot.dt_us / 1e6;
  const xs = snapshot.current_a.map((_, i) => t0 + i * dt);
  const width = Math.max(300, element.clientWidth || 700);
  const plot = new uPlot(
    chartOptions(width, [bandPlugin(() => snapshot.state), markerPlugin(() => (event ? [event] : []))]),
    [xs, snapshot.current_a, snapshot.speed_mps, snapshot.ref_mps],
    element,
  );
  return plot;
}

/** The paper's dI/dt versus dV/dt plane, one colour per wheel. */
export function drawQuadrant(canvas, wheels) {
  const ctx = canvas.getContext('2d');
  const { width: w, height: h } = canvas;
  ctx.clearRect(0, 0, w, h);
  let maxI = 1;
  let maxV = 0.5;
  for (const { slopes } of wheels) {
    for (const [di, dv] of slopes) {
      maxI = Math.max(maxI, Math.abs(di));
      maxV = Math.max(maxV, Math.abs(dv));
    }
  }
  const cx = w / 2;
  const cy = h / 2;
  ctx.strokeStyle = '#8a8a8a';
  ctx.lineWidth = 1;
  ctx.beginPath();
  ctx.moveTo(0, cy);
  ctx.lineTo(w, cy);
  ctx.moveTo(cx, 0);
  ctx.lineTo(cx, h);
  ctx.stroke();
  ctx.fillStyle = '#111';
  ctx.font = '12px system-ui';
  ctx.fillText('dV/dt →', w - 52, cy - 6);
  ctx.fillText('dI/dt ↑', cx + 6, 14);
  ctx.fillText(`±${maxV.toFixed(1)} m/s²`, w - 80, h - 6);
  ctx.fillText(`±${maxI.toFixed(0)} A/s`, 4, 14);
  for (const { colour, slopes } of wheels) {
    ctx.fillStyle = colour;
    for (const [di, dv] of slopes) {
      const x = cx + (dv / maxV) * (w / 2 - 4);
      const y = cy - (di / maxI) * (h / 2 - 4);
      ctx.fillRect(x - 1.5, y - 1.5, 3, 3);
    }
  }
}
