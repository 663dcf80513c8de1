// The dashboard in headless Chromium against a real `datcos-server demo`
// with five simulated robots: robots appear, charts advance, events reach
// the log, thresholds go out through the page and come back applied, a bad
// value is refused in the page, and the page survives a server restart.
// It prints the robot view's frames per second and the delay from an
// event's publication to its row on the page.
import { after, before, test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdirSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { Demo, browser, percentile } from './harness.mjs';

const ROBOTS = 5;
let demo;
let chrome;
let page;
const pageErrors = [];
const figures = {};

before(async () => {
  demo = await Demo.start({ robots: ROBOTS });
  chrome = await browser();
  page = await chrome.newPage({ viewport: { width: 1280, height: 900 } });
  page.on('pageerror', (e) => pageErrors.push(e.message));
  page.on('console', (m) => m.type() === 'error' && pageErrors.push(m.text()));
  await page.goto(demo.url);
});

after(async () => {
  await chrome?.close();
  await demo?.finish();
  if (Object.keys(figures).length) {
    console.log('\n| dashboard figure | value |\n|---|---|');
    for (const [name, value] of Object.entries(figures)) console.log(`| ${name} | ${value} |`);
  }
});

test('every robot of the demo gets its card, online, with a score and wheel states', async () => {
  await page.waitForFunction((n) => document.querySelectorAll('.card:not(.offline)').length === n, ROBOTS, { timeout: 20_000 });
  const names = await page.$$eval('.card', (cards) => cards.map((c) => c.dataset.robot));
  assert.deepEqual(names, Array.from({ length: ROBOTS }, (_, i) => `r${i + 1}`));
  await page.waitForFunction(() => [...document.querySelectorAll('.card .score')].every((s) => s.textContent !== '–'), null, { timeout: 10_000 });
  const wheel = await page.$eval('.card[data-robot="r1"] .wheel[data-wheel="left"]', (w) => w.className);
  assert.match(wheel, /st-(adherence|slipping|accelerating|braking|steady)/);
  assert.equal(await page.$$eval('#ranking tbody tr', (rows) => rows.length), ROBOTS);
  assert.equal(await page.textContent('#connection'), 'live');
});

test('the robot view charts advance, and it reports its frame rate', async () => {
  await page.click('.card[data-robot="r2"]');
  await page.waitForFunction(() => window.datcosStats.chart?.robot === 'r2' && window.datcosStats.chart.points > 10, null, { timeout: 20_000 });
  const first = await page.evaluate(() => ({ ...window.datcosStats.chart }));
  await page.waitForTimeout(5000);
  const later = await page.evaluate(() => ({ ...window.datcosStats.chart, fps: window.datcosStats.fps }));
  assert.ok(later.nowS > first.nowS + 3, `the time axis moved: ${first.nowS} -> ${later.nowS}`);
  assert.ok(later.lastSampleS > first.lastSampleS + 3, 'new samples arrived');
  assert.ok(later.fps > 0, 'frames were drawn');
  const canvases = await page.$$eval('#chart-left canvas, #chart-right canvas', (c) => c.length);
  assert.ok(canvases >= 2, 'both wheels have a chart');
  figures['robot view, frames per second (5 s, 5-robot demo)'] = later.fps.toFixed(1);
  // r2 has no ground-speed source: no road condition; the demo's last robot
  // (a free measuring wheel, the optimal-slip loop) charts it.
  assert.equal(await page.evaluate(() => window.datcosStats.road?.points), 0);
  assert.equal(await page.isVisible('#road-note-left'), true);
  // The robot's health says how its traction control runs, and r2's wheels
  // are on the demo's simulated VESCs.
  await page.waitForFunction(() => /Traction modedatcosTraction-limitedno/
    .test(document.getElementById('robot-facts').textContent), null, { timeout: 10_000 });
  await page.waitForFunction(() => /Wheels driven byvescSilent wheelsnone/
    .test(document.getElementById('robot-facts').textContent), null, { timeout: 10_000 });
  const lastRobot = `r${ROBOTS}`;
  await page.selectOption('#robot-select', lastRobot);
  await page.waitForFunction((name) => window.datcosStats.road?.robot === name && window.datcosStats.road.points > 10, lastRobot, { timeout: 20_000 });
  assert.equal(await page.isVisible('#road-note-left'), false);
  await page.waitForFunction(() => /Traction modeoptimal_slip.*Wheels driven bydatcos/.test(document.getElementById('robot-facts').textContent), null, { timeout: 10_000 });
  const roadCanvases = await page.$$eval('#road-left canvas, #road-right canvas', (c) => c.length);
  assert.ok(roadCanvases >= 2, 'both wheels chart their road condition');
});

test('events reach the log within a second of being published', async () => {
  await page.click('nav a[data-view="events"]');
  await page.evaluate(() => { window.datcosStats.eventDelaysMs.length = 0; });
  await page.waitForFunction(() => window.datcosStats.eventDelaysMs.length >= 20, null, { timeout: 60_000 });
  const delays = await page.evaluate(() => [...window.datcosStats.eventDelaysMs]);
  const rows = await page.$$eval('#event-log tbody tr', (r) => r.length);
  assert.ok(rows >= 20, `${rows} rows in the log`);
  const median = percentile(delays, 0.5);
  assert.ok(median < 1000, `median delay ${median} ms`);
  figures[`event publication to page, median (${delays.length} events)`] = `${median.toFixed(1)} ms`;
  figures['event publication to page, p99'] = `${percentile(delays, 0.99).toFixed(1)} ms`;
  // The filter keeps only what it names.
  const kind = await page.$eval('#event-log tbody tr', (r) => r.dataset.kind);
  await page.selectOption('#event-filter select[name="kind"]', kind);
  const kinds = await page.$$eval('#event-log tbody tr', (r) => [...new Set(r.map((x) => x.dataset.kind))]);
  assert.deepEqual(kinds, [kind]);
  await page.selectOption('#event-filter select[name="kind"]', '');
});

test('a bad value is refused in the page and nothing is sent', async () => {
  await page.click('nav a[data-view="thresholds"]');
  const field = '#th-observer-min_dwell_ms';
  await page.waitForSelector(field);
  const puts = [];
  const watch = (request) => request.method() === 'PUT' && puts.push(request.url());
  page.on('request', watch);
  await page.fill(field, '-5');
  assert.equal(await page.getAttribute(field, 'aria-invalid'), 'true');
  assert.match(await page.textContent(`${field} ~ .problem`), /out of range/);
  assert.equal(await page.isDisabled('#threshold-send'), true);
  await page.fill(field, 'abc');
  assert.match(await page.textContent(`${field} ~ .problem`), /finite number/);
  // An ordering rule between two fields, as the agent checks it.
  await page.fill(field, '20');
  const on = await page.inputValue('#th-events-slip_index_on');
  await page.fill('#th-events-slip_index_off', String(Number(on) + 0.1));
  assert.match(await page.textContent('#th-events-slip_index_off ~ .problem'), /must not exceed events.slip_index_on/);
  await page.press('#th-events-slip_index_off', 'Enter');
  await page.waitForTimeout(300);
  page.off('request', watch);
  assert.deepEqual(puts, []);
  await page.click('nav a[data-view="team"]');
});

test('a threshold change made in the page is reported applied by every robot on the team set', async () => {
  // The demo's last robot runs the optimal-slip loop on a set of its own:
  // a team change is not its to take.
  const onTeamSet = ROBOTS - 1;
  await page.click('nav a[data-view="thresholds"]');
  const field = '#th-observer-min_dwell_ms';
  await page.waitForFunction((f) => document.querySelector(f)?.getAttribute('aria-invalid') === 'false', field);
  const before = Number(await page.inputValue(field));
  const wanted = before === 6 ? 7 : 6;
  await page.fill(field, String(wanted));
  await page.click('#threshold-send');
  // The token is asked once.
  await page.waitForSelector('#token-dialog[open]');
  await page.fill('#token-input', demo.token);
  await page.click('#token-ok');
  await page.waitForFunction((n) => document.querySelectorAll('#threshold-results .result-applied').length === n, onTeamSet, { timeout: 20_000 });
  const version = Number(await page.textContent('#threshold-results tbody tr td:nth-child(3)'));
  const robots = await page.$$eval('#threshold-results tbody tr', (r) => r.map((x) => x.dataset.robot).sort());
  assert.deepEqual(robots, Array.from({ length: onTeamSet }, (_, i) => `r${i + 1}`));
  // The robots run it: their next health messages carry the version.
  const deadline = Date.now() + 10_000;
  let seen;
  while (Date.now() < deadline) {
    const r1 = await (await fetch(`${demo.url}api/v1/robots/r1`)).json();
    seen = r1.last_health?.thresholds_version;
    if (seen === version) break;
    await new Promise((r) => setTimeout(r, 250));
  }
  assert.equal(seen, version);
  const team = await (await fetch(`${demo.url}api/v1/thresholds`)).json();
  assert.equal(team.observer.min_dwell_ms, wanted);
  // A second change does not ask for the token again.
  await page.fill(field, String(before));
  await page.click('#threshold-send');
  await page.waitForFunction((v) => Number(document.querySelector('#threshold-results tbody tr td:nth-child(3)')?.textContent) > v, version, { timeout: 20_000 });
  assert.equal(await page.isVisible('#token-dialog[open]'), false);
});

test('a robot override is edited and applied by that robot alone', async () => {
  await page.selectOption('#threshold-scope', 'r3');
  const field = '#th-events-slip_min_ms';
  await page.waitForFunction(() => document.getElementById('threshold-version').textContent.startsWith('version'));
  const before = Number(await page.inputValue(field));
  await page.fill(field, String(before + 1));
  await page.click('#threshold-send');
  await page.waitForFunction(() => {
    const rows = document.querySelectorAll('#threshold-results tbody tr');
    return rows.length === 1 && rows[0].dataset.robot === 'r3' && rows[0].querySelector('.result-applied');
  }, null, { timeout: 20_000 });
  const view = await (await fetch(`${demo.url}api/v1/robots/r3/thresholds`)).json();
  assert.equal(view.is_override, true);
  assert.equal(view.thresholds.events.slip_min_ms, before + 1);
  assert.equal(view.status.result, 'applied');
  const r1 = await (await fetch(`${demo.url}api/v1/robots/r1/thresholds`)).json();
  assert.equal(r1.is_override, false);
  assert.equal(r1.thresholds.events.slip_min_ms, before);
  await page.selectOption('#threshold-scope', '');
});

test('recordings are listed, downloadable, and a new match starts a labelled file', async () => {
  await page.click('nav a[data-view="recordings"]');
  await page.waitForSelector('#recording-list tbody tr');
  await page.fill('#match-label', 'vs-browser');
  await page.click('#new-match button');
  await page.waitForFunction(() => /Recording into .*vs-browser/.test(document.getElementById('new-match-result').textContent), null, { timeout: 10_000 });
  await page.waitForSelector('#recording-list tbody tr[data-name*="vs-browser"]');
  const href = await page.getAttribute('#recording-list tbody tr:not([data-name*="vs-browser"]) a', 'href');
  const download = await fetch(new URL(href, demo.url));
  assert.equal(download.status, 200);
  const bytes = new Uint8Array(await download.arrayBuffer());
  assert.deepEqual([...bytes.slice(0, 8)], [0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a], 'an MCAP file');
  // The team view shows the new match as soon as it is shown: a score's
  // point every 5 s, so no card has more than one yet.
  await page.click('nav a[data-view="team"]');
  // Shown by the hash's change, which draws the view in the same turn.
  await page.waitForSelector('#view-team', { state: 'visible' });
  const points = await page.$$eval('.card .sparkline[data-spark="health"]', (all) => all.map((s) => Number(s.dataset.points)));
  assert.equal(points.length, ROBOTS);
  assert.ok(points.every((n) => n <= 1), `health points just after a new match: ${points}`);
});

test('a recording is reviewed in the page with a stricter set, which then goes to the robots', async () => {
  await page.click('nav a[data-view="review"]');
  await page.waitForFunction(() => document.querySelectorAll('#review-recording option').length > 0 && document.getElementById('review-set').value.length > 10);
  // A bad set is refused in the page.
  const good = await page.inputValue('#review-set');
  const set = JSON.parse(good);
  set.events.slip_index_on = 7;
  await page.fill('#review-set', JSON.stringify(set));
  await page.click('#review-run');
  assert.match(await page.textContent('#review-error'), /events.slip_index_on .*out of range/);
  // Stricter detectors: more event starts than with the recorded set.
  set.events.slip_index_on = 0.1;
  set.events.slip_index_off = 0.05;
  set.events.reversal_min_delta_mps = 0.2;
  set.events.braking_decel_mps2 = 3;
  await page.fill('#review-set', JSON.stringify(set));
  // The first file, the longest: the demo has recorded snapshots in it.
  const oldest = await page.$eval('#review-recording option:last-child', (o) => o.value);
  await page.selectOption('#review-recording', oldest);
  const deadline = Date.now() + 30_000;
  let totals = { recorded: 0, proposed: 0 };
  while (Date.now() < deadline) {
    await page.click('#review-run');
    await page.waitForFunction(() => /compared over|Refused/.test(document.getElementById('review-status').textContent + document.getElementById('review-error').textContent));
    totals = await page.$$eval('#review-whatif tbody tr', (rows) => rows.reduce((t, r) => ({
      recorded: t.recorded + Number(r.children[2].textContent), proposed: t.proposed + Number(r.children[3].textContent),
    }), { recorded: 0, proposed: 0 }));
    if (totals.recorded > 0 && totals.proposed > totals.recorded) break;
    await page.waitForTimeout(2000);
  }
  assert.ok(totals.recorded > 0, 'events found in the snapshots');
  assert.ok(totals.proposed > totals.recorded, `stricter: ${totals.proposed} > ${totals.recorded}`);
  await page.click('#review-push');
  await page.waitForFunction(() => /version \d+ sent: .*applied/.test(document.getElementById('review-status').textContent), null, { timeout: 20_000 });
  const team = await (await fetch(`${demo.url}api/v1/thresholds`)).json();
  assert.equal(team.events.reversal_min_delta_mps, 0.2);
});

test('each card draws its robot\'s health over the match, its slip and its events of the last minute, and the robots differ', async () => {
  await page.click('nav a[data-view="team"]');
  await page.waitForFunction((n) => [...document.querySelectorAll('.card')].filter((c) =>
    Number(c.querySelector('.sparkline[data-spark="health"]')?.dataset.points) >= 2
    && Number(c.querySelector('.sparkline[data-spark="slip"]')?.dataset.points) >= 10
    && c.querySelector('.kind-bar')).length === n, ROBOTS, { timeout: 60_000 });
  const cards = await page.$$eval('.card', (all) => all.map((c) => ({
    robot: c.dataset.robot,
    health: c.querySelector('.sparkline[data-spark="health"]').getAttribute('aria-label'),
    line: c.querySelector('.sparkline[data-spark="health"] polyline')?.getAttribute('points') ?? '',
    events: c.querySelector('.kind-bar').getAttribute('aria-label'),
    total: Number(c.querySelector('.kind-bar').dataset.total),
    segments: [...c.querySelectorAll('.kind-bar rect[data-kind]')].map((r) => [r.dataset.kind, Number(r.dataset.count)]),
  })));
  for (const c of cards) {
    assert.match(c.health, /^health score over the match: from \d+ to \d+, lowest \d+$/, c.robot);
    assert.ok(c.line.split(' ').length >= 2, `${c.robot}: a line through the score`);
    assert.equal(c.segments.reduce((sum, [, n]) => sum + n, 0), c.total, `${c.robot}: the bar adds up`);
  }
  // The team view is for telling robots apart: their minutes differ.
  const deadline = Date.now() + 60_000;
  let distinct = 0;
  while (Date.now() < deadline) {
    const labels = await page.$$eval('.card .kind-bar', (bars) => bars.map((b) => b.getAttribute('aria-label')));
    distinct = new Set(labels).size;
    if (distinct >= 3) break;
    await page.waitForTimeout(2000);
  }
  assert.ok(distinct >= 3, `only ${distinct} different event mixes among ${ROBOTS} robots`);
  // The sparklines are the server's series (a point every 5 s from the new match on).
  const drawn = (team) => team.robots.every((r) => r.health_history.length >= 2 && r.slip_share_last_minute.length === 60);
  let team = await (await fetch(`${demo.url}api/v1/team`)).json();
  for (const until = Date.now() + 30_000; !drawn(team) && Date.now() < until;) {
    await page.waitForTimeout(1000);
    team = await (await fetch(`${demo.url}api/v1/team`)).json();
  }
  assert.ok(drawn(team), JSON.stringify(team.robots.map((r) => [r.robot, r.health_history.length])));
});

test('the match timeline has a lane per robot, names an event on hover and opens its snapshot on click', async () => {
  await page.click('nav a[data-view="team"]');
  await page.waitForFunction(() => document.querySelectorAll('#match-timeline .mark').length >= 10, null, { timeout: 60_000 });
  // The match is the one started in the recordings view: nothing from before it.
  const { match_started_unix_us: started } = await (await fetch(`${demo.url}api/v1/team`)).json();
  assert.ok(started > 0, 'the new match is known');
  const early = await page.$$eval('#match-timeline .mark', (marks, t) => marks.filter((m) => Number(m.dataset.t) < t).length, started);
  assert.equal(early, 0, 'marks from before the new match');
  const lanes = await page.$$eval('#match-timeline [data-lane]', (l) => l.map((x) => x.dataset.lane));
  assert.deepEqual(lanes, Array.from({ length: ROBOTS }, (_, i) => `r${i + 1}`));
  // Every mark sits in its robot's lane.
  const misplaced = await page.$$eval('#match-timeline .mark', (marks) => marks.filter((m) => {
    const lane = document.querySelector(`#match-timeline [data-lane="${m.dataset.robot}"] rect`).getBBox();
    const y = Number(m.getAttribute('y'));
    return y < lane.y || y > lane.y + lane.height;
  }).length);
  assert.equal(misplaced, 0);
  // The timeline is drawn again each second, so the mark under the pointer
  // may be a new element: hover where the newest mark is until it is named.
  const named = /^r\d+: .+ \((left|right|both)\) at .+, severity \d\.\d\d.*, #\d+$/;
  let detail = '';
  for (let tries = 0; tries < 10 && !named.test(detail); tries += 1) {
    const at = await page.evaluate(() => {
      const m = [...document.querySelectorAll('#match-timeline .mark')].at(-1);
      m.scrollIntoView({ block: 'center', inline: 'center' });
      const r = m.getBoundingClientRect();
      return { x: r.left + r.width / 2, y: r.top + r.height / 2 };
    });
    await page.mouse.move(0, 0);
    await page.mouse.move(at.x, at.y);
    detail = await page.textContent('#match-timeline-detail');
  }
  assert.match(detail, named);
  // An event the server kept a snapshot of, the newest first.
  const marks = await page.$$eval('#match-timeline .mark', (all) => all.map((m) => [m.dataset.robot, Number(m.dataset.seq)]).reverse());
  let chosen = null;
  for (const [robot, seq] of marks.slice(0, 300)) {
    const answer = await fetch(`${demo.url}api/v1/robots/${robot}/snapshots/${seq}`);
    if (answer.status === 200) {
      chosen = [robot, seq];
      break;
    }
  }
  assert.ok(chosen, 'some event on the timeline has a kept snapshot');
  const [robot, seq] = chosen;
  await page.dispatchEvent(`#match-timeline .mark[data-robot="${robot}"][data-seq="${seq}"]`, 'click');
  await page.waitForFunction(() => !document.getElementById('view-robot').hidden);
  assert.equal(await page.evaluate(() => location.hash), `#/robot/${robot}/snapshot/${seq}`);
  await page.waitForFunction((n) => document.getElementById('snapshot-title').textContent.includes(`#${n},`), seq, { timeout: 10_000 });
  assert.equal(await page.inputValue('#robot-select'), robot);
  assert.ok(await page.$('#snapshot-chart canvas'), 'the snapshot is drawn');
  // An event whose snapshot is gone says so (the browser logs the 404 it
  // was answered: asked for here, so not an error of the page's).
  const logged = pageErrors.length;
  await page.evaluate((r) => { location.hash = `#/robot/${r}/snapshot/99999999`; }, robot);
  await page.waitForFunction(() => /No snapshot of event #99999999 is kept/.test(document.getElementById('snapshot-title').textContent), null, { timeout: 10_000 });
  const asked = pageErrors.splice(logged).filter((e) => !/status of 404/.test(e));
  pageErrors.push(...asked);
  await page.click('nav a[data-view="team"]');
});

test('every view fits a 1280x720 laptop and a 1024-wide tablet without sideways scrolling', async () => {
  const shots = process.env.DATCOS_SCREENSHOTS ?? join(tmpdir(), 'datcos-screenshots');
  mkdirSync(shots, { recursive: true });
  for (const [width, height] of [[1280, 720], [1024, 768]]) {
    const sized = await chrome.newPage({ viewport: { width, height } });
    for (const view of ['team', 'robot/r1', 'events', 'thresholds', 'recordings', 'review']) {
      await sized.goto(`${demo.url}#/${view}`);
      await sized.waitForTimeout(view === 'team' ? 2500 : 1000);
      const problems = await sized.evaluate(() => {
        const found = [];
        if (document.documentElement.scrollWidth > window.innerWidth) {
          found.push(`the page is ${document.documentElement.scrollWidth - window.innerWidth} px too wide`);
        }
        const visible = [...document.querySelectorAll('main .view:not([hidden]) *')].filter((e) => e.getClientRects().length);
        for (const e of visible) {
          const box = e.getBoundingClientRect();
          if (box.right > window.innerWidth + 0.5) found.push(`${e.tagName.toLowerCase()}#${e.id}.${e.className?.baseVal ?? e.className} ends at ${Math.round(box.right)}`);
          const scrolls = ['auto', 'scroll'].includes(getComputedStyle(e).overflowX);
          if (scrolls && e.scrollWidth > e.clientWidth + 1) found.push(`${e.tagName.toLowerCase()}#${e.id}.${e.className} scrolls sideways by ${e.scrollWidth - e.clientWidth} px`);
        }
        return found.slice(0, 5);
      });
      assert.deepEqual(problems, [], `#/${view} at ${width}x${height}`);
      await sized.screenshot({ path: join(shots, `${view.replace('/', '-')}-${width}x${height}.png`), fullPage: true });
    }
    await sized.close();
  }
  figures['screenshots at 1280x720 and 1024x768'] = shots;
});

test('the page shows the server lost, and recovers by itself when it is back', async () => {
  await page.click('nav a[data-view="team"]');
  const connected = await page.evaluate(() => window.datcosStats.connected);
  await demo.stop('SIGKILL');
  await page.waitForFunction(() => document.getElementById('connection').dataset.state !== 'live', null, { timeout: 10_000 });
  await demo.launch();
  await page.waitForFunction((c) => window.datcosStats.connected > c && document.getElementById('connection').dataset.state === 'live', connected, { timeout: 30_000 });
  // Fresh data flows again: the robots come back online on their cards.
  await page.waitForFunction((n) => document.querySelectorAll('.card:not(.offline)').length === n, ROBOTS, { timeout: 30_000 });
  const messages = await page.evaluate(() => window.datcosStats.messages);
  await page.waitForFunction((m) => window.datcosStats.messages > m + 50, messages, { timeout: 10_000 });
});

/** WCAG contrast of each element's text against its own opaque background. */
function contrasts(selector) {
  const luminance = (rgb) => {
    const [r, g, b] = rgb.match(/\d+(\.\d+)?/g).slice(0, 3).map(Number).map((v) => {
      const c = v / 255;
      return c <= 0.03928 ? c / 12.92 : ((c + 0.055) / 1.055) ** 2.4;
    });
    return 0.2126 * r + 0.7152 * g + 0.0722 * b;
  };
  const background = (element) => {
    for (let e = element; e; e = e.parentElement) {
      const colour = getComputedStyle(e).backgroundColor;
      if (!/rgba\(.*, 0\)$/.test(colour) && colour !== 'transparent') return colour;
    }
    return 'rgb(255, 255, 255)';
  };
  return [...document.querySelectorAll(selector)].map((e) => {
    const [a, b] = [luminance(getComputedStyle(e).color), luminance(background(e))].sort((x, y) => y - x);
    return { text: e.textContent.trim().slice(0, 30), ratio: (a + 0.05) / (b + 0.05) };
  });
}

test('text keeps a daylight contrast of 4.5:1, and a phone-sized screen needs no sideways scroll', async () => {
  await page.click('nav a[data-view="team"]');
  await page.waitForSelector('.card .wheel');
  const measured = await page.evaluate(contrasts, '.wheel, nav a, #connection, .card h3, .score, .badge, #ranking td, .small');
  assert.ok(measured.length > 20, `${measured.length} elements measured`);
  const poor = measured.filter((m) => m.ratio < 4.5);
  assert.deepEqual(poor, []);
  const small = await chrome.newPage({ viewport: { width: 390, height: 844 } });
  for (const view of ['team', 'robot/r1', 'events', 'thresholds', 'recordings']) {
    await small.goto(`${demo.url}#/${view}`);
    await small.waitForTimeout(800);
    const overflow = await small.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
    assert.ok(overflow <= 0, `#/${view} is ${overflow} px wider than the screen`);
  }
  await small.close();
});

test('the page is usable by keyboard and raised no script error', async () => {
  await page.focus('nav a[data-view="events"]');
  await page.keyboard.press('Enter');
  await page.waitForFunction(() => !document.getElementById('view-events').hidden);
  // The browser logs each request refused while the server was down, or
  // cut when it was killed (the stream reconnecting, the team view
  // refreshing): network, not script.
  const unexpected = pageErrors.filter((e) => !/ERR_CONNECTION_(REFUSED|RESET)/.test(e));
  assert.deepEqual(unexpected, []);
});
