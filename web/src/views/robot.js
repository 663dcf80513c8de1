// Robot view: per-wheel strip charts at display rate with a pause and a time
// window, the quadrant plot, odometry and health figures, and snapshots of
// recent events opened as their own chart; `#/robot/NAME/snapshot/SEQ`
// opens the server's kept snapshot of that event.
import { h, clock, fixed } from '../dom.js';
import { get } from '../api.js';
import { RoadChart, StripChart, drawQuadrant, snapshotChart } from '../charts.js';

export function robotView(store, stats) {
  const select = document.getElementById('robot-select');
  const pause = document.getElementById('pause');
  const windowS = document.getElementById('window-s');
  const fps = document.getElementById('fps');
  const facts = document.getElementById('robot-facts');
  const snapshots = document.getElementById('snapshots');
  const quadrant = document.getElementById('quadrant');
  let charts = null;
  let robot = null;
  let paused = false;
  let frames = 0;
  let frameWindowStart = performance.now();
  let running = false;
  let shownSnapshots = '';

  pause.addEventListener('click', () => {
    paused = !paused;
    pause.setAttribute('aria-pressed', String(paused));
    pause.textContent = paused ? 'Resume' : 'Pause';
  });
  select.addEventListener('change', () => {
    location.hash = `#/robot/${encodeURIComponent(select.value)}`;
  });

  function renderFacts(r) {
    const health = r.lastHealth ?? {};
    const score = r.health?.health_score;
    const rows = [
      ['Online', r.online ? 'yes' : 'no'],
      ['Health score', fixed(score, 0)],
      ['Odometry degraded', health.odometry_degraded ? 'yes' : 'no'],
      ['Distance on degraded odometry', `${fixed(health.odometry_degraded_m ?? r.health?.odometry_degraded_m, 2)} m`],
      ['Reaction', health.reaction ?? '–'],
      ['Traction mode', health.traction_mode ?? '–'],
      ['Traction-limited', health.traction_limited ? 'yes' : 'no'],
      ['Wheels driven by', health.wheel_controller ?? '–'],
      ['Silent wheels', (health.silent_wheels ?? []).join(', ') || 'none'],
      ['Loop jitter p99', health.loop_jitter_p99_us === undefined ? '–' : `${health.loop_jitter_p99_us} µs`],
      ['Thresholds version', health.thresholds_version ?? '–'],
    ];
    facts.replaceChildren(...rows.flatMap(([k, v]) => [h('dt', {}, k), h('dd', {}, v)]));
  }

  function renderSnapshots(r) {
    const key = r.snapshots.map((s) => `${s.event_seq}/${s.wheel}`).join(',');
    if (key === shownSnapshots) return;
    shownSnapshots = key;
    snapshots.replaceChildren(...r.snapshots.map((s) => {
      const event = store.events.find((e) => e.robot === r.name && e.seq === s.event_seq);
      const label = `${event?.kind ?? 'event'} #${s.event_seq} ${s.wheel} ${clock(s.t0_unix_us)}`;
      return h('li', {}, h('button', {
        type: 'button',
        'data-snapshot': s.event_seq,
        onclick: () => showSnapshot(r.name, s),
      }, label));
    }));
  }

  function showSnapshot(r, s) {
    const event = store.events.find((e) => e.robot === r && e.seq === s.event_seq);
    snapshotChart(document.getElementById('snapshot-chart'), s, event);
    const title = document.getElementById('snapshot-title');
    title.textContent = `${event?.kind ?? 'event'} #${s.event_seq}, ${s.wheel} wheel, from ${clock(s.t0_unix_us)}`;
  }

  /** The server's snapshots of event `seq` of robot `r`, the first wheel's shown. */
  async function openSnapshot(r, seq) {
    const title = document.getElementById('snapshot-title');
    title.textContent = `loading the snapshot of event #${seq}…`;
    try {
      const kept = await get(`/api/v1/robots/${encodeURIComponent(r)}/snapshots/${seq}`);
      const wheels = document.getElementById('snapshot-wheels');
      wheels.replaceChildren(...kept.map((s) => h('button', { type: 'button', 'data-wheel': s.wheel, onclick: () => showSnapshot(r, s) }, `${s.wheel} wheel`)));
      showSnapshot(r, kept[0]);
    } catch (e) {
      document.getElementById('snapshot-chart').replaceChildren();
      title.textContent = e.status === 404 ? `No snapshot of event #${seq} is kept.` : `The snapshot could not be loaded: ${e.message}`;
    }
    document.getElementById('snapshot-panel').scrollIntoView({ block: 'start' });
  }

  function frame() {
    if (!running) return;
    requestAnimationFrame(frame);
    frames += 1;
    const now = performance.now();
    if (now - frameWindowStart >= 1000) {
      stats.fps = (frames * 1000) / (now - frameWindowStart);
      fps.textContent = `${fixed(stats.fps, 0)} fps`;
      frames = 0;
      frameWindowStart = now;
    }
    const r = store.robots.get(robot);
    if (!r || paused) return;
    const span = Number(windowS.value);
    const latest = Math.max(...['left', 'right'].map((w) => r.series[w]?.t.at(-1) ?? 0));
    // Follow the wall clock, so the charts scroll smoothly between bursts.
    const nowS = latest ? Math.min(Date.now() / 1000, latest + 1) : Date.now() / 1000;
    const events = store.events.filter((e) => e.robot === robot && e.t_unix_us / 1e6 > nowS - span);
    let roadPoints = 0;
    for (const wheel of ['left', 'right']) {
      charts[wheel].update(r.series[wheel], events.filter((e) => e.wheel === wheel || e.wheel === 'both'), nowS, span);
      const points = charts[`road-${wheel}`].update(r.series[wheel], nowS, span);
      document.getElementById(`road-note-${wheel}`).hidden = points > 0;
      roadPoints += points;
    }
    stats.road = { robot, points: roadPoints };
    drawQuadrant(quadrant, [
      { colour: '#0a4fb3', slopes: r.series.left?.slopes ?? [] },
      { colour: '#b45309', slopes: r.series.right?.slopes ?? [] },
    ]);
    stats.robotFrames = (stats.robotFrames ?? 0) + 1;
    stats.chart = { robot, nowS, points: r.series.left?.t.length ?? 0, lastSampleS: latest };
    if (stats.robotFrames % 15 === 0) {
      renderFacts(r);
      renderSnapshots(r);
    }
  }

  return {
    show(arg) {
      const [name, sub, seq] = (arg ?? '').split('/');
      const names = [...store.robots.keys()].sort();
      robot = name && store.robots.has(name) ? name : (name || names[0] || null);
      select.replaceChildren(...names.map((n) => h('option', { value: n, selected: n === robot }, n)));
      if (!charts) {
        charts = {
          left: new StripChart(document.getElementById('chart-left')),
          right: new StripChart(document.getElementById('chart-right')),
          'road-left': new RoadChart(document.getElementById('road-left')),
          'road-right': new RoadChart(document.getElementById('road-right')),
        };
      }
      shownSnapshots = '';
      if (sub === 'snapshot' && robot && /^\d+$/.test(seq ?? '')) openSnapshot(robot, Number(seq));
      if (!running) {
        running = true;
        frameWindowStart = performance.now();
        frames = 0;
        requestAnimationFrame(frame);
      }
    },
    hide() {
      running = false;
    },
    robot: () => robot,
  };
}
