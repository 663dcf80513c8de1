// What the page knows, fed by the live stream and the REST API: robots and
// their health, the last wheel states, per-wheel sample buffers for the
// charts, events, snapshots and alerts. Views read it; only main.js writes.

/** Seconds of wheel state kept per wheel for the charts. */
export const KEEP_S = 60;
/** Events kept for the log and the timelines: a long match of a full team. */
export const KEEP_EVENTS = 25000;
/** Snapshots kept per robot. */
export const KEEP_SNAPSHOTS = 12;

export const STATES = ['adherence', 'slipping', 'accelerating', 'braking', 'steady'];

/** Samples of one wheel: parallel arrays, oldest first, times in s. */
export class WheelSeries {
  constructor() {
    this.t = [];
    this.current = [];
    this.speed = [];
    this.ref = [];
    this.state = [];
    /** Road condition where a ground-speed source exists, null where not. */
    this.slip = [];
    this.optimal = [];
    this.mu = [];
    this.gradientSign = [];
    /** [dI/dt, dV/dt] of consecutive samples, for the quadrant plot. */
    this.slopes = [];
  }

  push(m) {
    const t = m.t_unix_us / 1e6;
    const n = this.t.length;
    if (n && t <= this.t[n - 1]) return;
    if (n) {
      const dt = t - this.t[n - 1];
      if (dt > 0 && dt < 0.5) {
        this.slopes.push([(m.current_a - this.current[n - 1]) / dt, (m.speed_mps - this.speed[n - 1]) / dt]);
        if (this.slopes.length > 400) this.slopes.splice(0, this.slopes.length - 300);
      }
    }
    this.t.push(t);
    this.current.push(m.current_a);
    this.speed.push(m.speed_mps);
    this.ref.push(m.ref_mps);
    this.state.push(m.state);
    this.slip.push(m.slip_ratio ?? null);
    this.optimal.push(m.optimal_slip ?? null);
    this.mu.push(m.slip_ratio === undefined ? null : (m.mu_est ?? null));
    this.gradientSign.push(m.mu_gradient === undefined ? null : Math.sign(m.mu_gradient));
    // Trim in steps, not per sample.
    if (t - this.t[0] > KEEP_S * 1.5) {
      const cut = this.t.findIndex((x) => x >= t - KEEP_S);
      for (const a of [this.t, this.current, this.speed, this.ref, this.state, this.slip, this.optimal, this.mu, this.gradientSign]) {
        a.splice(0, cut);
      }
    }
  }
}

export class Store {
  constructor() {
    this.team = '';
    /** name -> { online, health (REST RobotHealth), lastHealth, wheels: {left, right}: last state, series, lastEvent, snapshots } */
    this.robots = new Map();
    this.events = [];
    this.alerts = new Map();
    this.ranking = [];
    /** The coach's last "New match", µs since the epoch, or null. */
    this.matchStartedUs = null;
    this.eventListeners = [];
  }

  robot(name) {
    let r = this.robots.get(name);
    if (!r) {
      r = { name, online: false, health: null, lastHealth: null, wheels: {}, series: {}, lastEvent: null, snapshots: [] };
      this.robots.set(name, r);
    }
    return r;
  }

  /** One live message `{type, robot, data}`. */
  take(message) {
    const { type, robot, data } = message;
    if (!robot && type !== 'alert') return;
    switch (type) {
      case 'state': {
        const r = this.robot(robot);
        r.online = true;
        r.wheels[data.wheel] = data;
        (r.series[data.wheel] ??= new WheelSeries()).push(data);
        break;
      }
      case 'event': {
        const r = this.robot(robot);
        r.lastEvent = data;
        this.events.push(data);
        if (this.events.length > KEEP_EVENTS) this.events.splice(0, this.events.length - KEEP_EVENTS);
        for (const listener of this.eventListeners) listener(data);
        break;
      }
      case 'snapshot': {
        const r = this.robot(robot);
        r.snapshots.unshift(data);
        r.snapshots.length = Math.min(r.snapshots.length, KEEP_SNAPSHOTS);
        break;
      }
      case 'health':
        this.robot(robot).lastHealth = data;
        break;
      case 'presence':
        this.robot(robot).online = data.online;
        break;
      case 'alert': {
        const key = `${data.robot}/${data.kind}`;
        if (data.active) this.alerts.set(key, data);
        else this.alerts.delete(key);
        break;
      }
      default:
    }
  }

  /** The REST team view (`GET /api/v1/team`). */
  takeTeam(view) {
    this.team = view.team;
    // Set once the coach has started a new match; before, the match is the server's run.
    this.matchStartedUs = view.match_started_unix_us ?? null;
    this.ranking = view.robots.map((r) => r.robot);
    for (const health of view.robots) {
      const r = this.robot(health.robot);
      r.health = health;
      r.online = health.online;
      for (const [wheel, w] of Object.entries(health.wheels ?? {})) {
        if (w.last_state && !r.wheels[wheel]) r.wheels[wheel] = w.last_state;
      }
      if (health.last_health) r.lastHealth = health.last_health;
    }
    this.alerts = new Map((view.alerts ?? []).map((a) => [`${a.robot}/${a.kind}`, a]));
  }

  /** Events of a robot, from `GET /api/v1/robots/{robot}` after a reconnect. */
  takeEvents(events) {
    const seen = new Set(this.events.map((e) => `${e.robot}/${e.boot_unix_us}/${e.seq}`));
    const fresh = events.filter((e) => !seen.has(`${e.robot}/${e.boot_unix_us}/${e.seq}`));
    if (!fresh.length) return;
    this.events.push(...fresh);
    this.events.sort((a, b) => a.t_unix_us - b.t_unix_us);
    for (const e of fresh) {
      const r = this.robot(e.robot);
      if (!r.lastEvent || r.lastEvent.t_unix_us < e.t_unix_us) r.lastEvent = e;
    }
  }

  onEvent(listener) {
    this.eventListeners.push(listener);
  }
}
