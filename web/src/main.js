// The dashboard's entry: one store fed by the live stream and the team
// endpoint, hash routes to the six views, and the connection state. It
// reconnects by itself and reloads what it missed when the server returns.
import { Store } from './store.js';
import { get } from './api.js';
import { connectLive } from './live.js';
import { teamView } from './views/team.js';
import { robotView } from './views/robot.js';
import { eventsView } from './views/events.js';
import { thresholdsView } from './views/thresholds.js';
import { recordingsView } from './views/recordings.js';
import { reviewView } from './views/review.js';

const TEAM_REFRESH_MS = 1000;
const CARDS_REFRESH_MS = 250;
/** Wheel states per second per wheel the page asks the server for. */
const STATE_HZ = 25;

const store = new Store();
/** Measurements the browser tests read: frames per second, event delays. */
const stats = { fps: 0, eventDelaysMs: [], connected: 0, messages: 0 };
window.datcosStats = stats;

const views = {
  team: teamView(store),
  robot: robotView(store, stats),
  events: eventsView(store, stats),
  thresholds: thresholdsView(store),
  recordings: recordingsView({ onNewMatch: refreshTeam }),
  review: reviewView(),
};
let current = null;

function route() {
  const [, name = 'team', arg] = location.hash.match(/^#\/(\w+)(?:\/(.+))?/) ?? [];
  const view = views[name] ? name : 'team';
  if (current && current !== view) views[current].hide?.();
  for (const key of Object.keys(views)) {
    document.getElementById(`view-${key}`).hidden = key !== view;
  }
  for (const link of document.querySelectorAll('nav a')) {
    if (link.dataset.view === view) link.setAttribute('aria-current', 'page');
    else link.removeAttribute('aria-current');
  }
  current = view;
  views[view].show?.(arg ? decodeURIComponent(arg) : undefined);
}

// Team views asked for and the newest one taken: an answer overtaken by a
// later one is dropped, so a new match never reappears as the old one.
let teamAsked = 0;
let teamTaken = 0;

async function refreshTeam() {
  const asked = ++teamAsked;
  try {
    const team = await get('/api/v1/team');
    if (asked < teamTaken) return;
    teamTaken = asked;
    store.takeTeam(team);
    document.getElementById('team-name').textContent = store.team;
    document.title = `${store.team} — datcos traction`;
  } catch {
    // The live stream's state says the server is away.
  }
}

/** After a (re)connect: what happened while the page was not listening. */
async function catchUp() {
  await refreshTeam();
  // The robots the server knows now (a restarted one may not know all yet),
  // with every event it keeps, for the match timeline.
  for (const name of store.ranking) {
    try {
      store.takeEvents(await get(`/api/v1/robots/${encodeURIComponent(name)}/events?limit=5000`));
    } catch {
      // Gone between the two requests: the live stream brings it back.
    }
  }
  if (current === 'events') views.events.refresh();
}

const connection = document.getElementById('connection');
connectLive({
  query: `?state_hz=${STATE_HZ}`,
  onMessage: (message) => {
    stats.messages += 1;
    store.take(message);
  },
  onState: (state) => {
    connection.dataset.state = state;
    connection.textContent = { live: 'live', connecting: 'connecting…', lost: 'server lost — reconnecting' }[state];
  },
  onOpen: () => {
    stats.connected += 1;
    catchUp();
  },
});

setInterval(refreshTeam, TEAM_REFRESH_MS);
setInterval(() => current === 'team' && views.team.render(), CARDS_REFRESH_MS);
window.addEventListener('hashchange', route);
route();
