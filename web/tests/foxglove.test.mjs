// The Foxglove live endpoint of a real `datcos-server demo`, through a
// client nobody here wrote: `@foxglove/ws-protocol`'s FoxgloveClient over
// the `ws` package, with the subprotocol `foxglove.sdk.v1`. The advertised
// channels carry the recording's schemas (read back from a finished MCAP
// with `@mcap/core`), every robot sends every kind, wheel state is paced per
// client, a threshold parameter set through Foxglove reaches the robots'
// health, and a server without `--foxglove-writes` refuses the write.
import { after, before, test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import wsProtocol from '@foxglove/ws-protocol';
import { McapIndexedReader } from '@mcap/core';
import WebSocket from 'ws';

const { FoxgloveClient } = wsProtocol;
import { Demo } from './harness.mjs';

const ROBOTS = 3;
const KINDS = ['state', 'event', 'snapshot', 'health', 'pose'];
let demo;
let client;
const channels = new Map(); // id -> channel
const byTopic = new Map(); // topic -> channel
const received = []; // { topic, timestamp, data }
const parameterAnswers = [];
const statuses = [];

function connect(url) {
  const ws = new WebSocket(url, ['foxglove.sdk.v1']);
  const foxglove = new FoxgloveClient({ ws });
  const opened = new Promise((done, fail) => {
    foxglove.on('serverInfo', done);
    foxglove.on('error', fail);
  });
  return { foxglove, ws, opened };
}

async function until(what, check, timeoutMs = 60_000) {
  const deadline = Date.now() + timeoutMs;
  for (;;) {
    const value = await check();
    if (value) return value;
    if (Date.now() > deadline) throw new Error(`timed out waiting for ${what}`);
    await new Promise((r) => setTimeout(r, 100));
  }
}

/** Equal as f32 values are: the thresholds are single precision. */
function close(a, b) {
  return Math.abs(a - b) <= 1e-6 * Math.max(1, Math.abs(b));
}

function kindOf(topic) {
  return topic.endsWith('/state') ? 'state' : topic.split('/').at(-1);
}

function robotOf(topic) {
  return topic.split('/')[3];
}

before(async () => {
  demo = await Demo.start({ robots: ROBOTS, foxgloveWrites: true });
  const connection = connect(demo.foxgloveUrl);
  client = connection.foxglove;
  const decoder = new TextDecoder();
  const subscriptions = new Map();
  client.on('advertise', (advertised) => {
    for (const channel of advertised) {
      channels.set(channel.id, channel);
      byTopic.set(channel.topic, channel);
      subscriptions.set(client.subscribe(channel.id), channel);
    }
  });
  client.on('message', ({ subscriptionId, timestamp, data }) => {
    const channel = subscriptions.get(subscriptionId);
    const text = decoder.decode(data);
    received.push({ topic: channel.topic, timestamp, data: JSON.parse(text), at: Date.now() });
  });
  client.on('parameterValues', (message) => parameterAnswers.push(message));
  client.on('status', (status) => statuses.push(status));
  const info = await connection.opened;
  assert.ok(info.capabilities.includes('parameters'), JSON.stringify(info));
});

after(async () => {
  client?.close();
  await demo?.finish();
});

test('every robot advertises every kind, with the schemas of the recording', async () => {
  const wanted = [];
  for (let r = 1; r <= ROBOTS; r += 1) {
    for (const kind of KINDS) wanted.push([`r${r}`, kind]);
  }
  await until('a channel of every kind for every robot', () => wanted.every(([robot, kind]) =>
    [...byTopic.keys()].some((t) => robotOf(t) === robot && kindOf(t) === kind)));
  for (const channel of channels.values()) {
    assert.equal(channel.encoding, 'json', channel.topic);
    assert.equal(channel.schemaEncoding, 'jsonschema', channel.topic);
    assert.ok(JSON.parse(channel.schema).properties, channel.topic);
  }

  // Finish the recording so far (a new one starts) and read its channels back.
  const headers = { authorization: `Bearer ${demo.token}`, 'content-type': 'application/json' };
  const before = await (await fetch(`${demo.url}api/v1/recordings`)).json();
  const current = before.find((r) => r.current) ?? before.at(-1);
  const rotated = await fetch(`${demo.url}api/v1/recordings`, { method: 'POST', headers, body: '{}' });
  assert.equal(rotated.status, 201);
  const bytes = new Uint8Array(await (await fetch(`${demo.url}api/v1/recordings/${current.name}`)).arrayBuffer());
  const reader = await McapIndexedReader.Initialize({
    readable: {
      size: async () => BigInt(bytes.length),
      read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
    },
  });
  const recorded = new Map();
  for (const channel of reader.channelsById.values()) {
    recorded.set(channel.topic, { channel, schema: reader.schemasById.get(channel.schemaId) });
  }
  let compared = 0;
  for (const channel of channels.values()) {
    const inFile = recorded.get(channel.topic);
    if (!inFile) continue; // advertised after the file was finished
    compared += 1;
    assert.equal(channel.encoding, inFile.channel.messageEncoding, channel.topic);
    assert.equal(channel.schemaName, inFile.schema.name, channel.topic);
    assert.equal(channel.schemaEncoding, inFile.schema.encoding, channel.topic);
    assert.deepEqual(JSON.parse(channel.schema), JSON.parse(new TextDecoder().decode(inFile.schema.data)), channel.topic);
  }
  assert.ok(compared >= ROBOTS * 4, `only ${compared} channels were in the recording`);
});

test('the live layout names only topics the endpoint advertises', async () => {
  const layout = JSON.parse(readFileSync(new URL('../../deploy/foxglove/datcos-live-layout.json', import.meta.url)));
  const topics = Object.values(layout.configById)
    .flatMap((panel) => [...(panel.paths ?? []).map((p) => p.value), panel.topicPath].filter(Boolean))
    .map((path) => path.split('"')[1]);
  assert.ok(topics.length >= 8, JSON.stringify(topics));
  for (const topic of topics) assert.ok(byTopic.has(topic), `${topic} is not advertised`);
  assert.ok(layout.configById['Parameters!thresholds'], 'a Parameters panel for the thresholds');
});

test('messages of every kind arrive for every robot, stamped with their own time', async () => {
  await until('a message of every kind from every robot', () => {
    const seen = new Set(received.map((m) => `${robotOf(m.topic)}/${kindOf(m.topic)}`));
    for (let r = 1; r <= ROBOTS; r += 1) {
      for (const kind of KINDS) if (!seen.has(`r${r}/${kind}`)) return false;
    }
    return true;
  });
  const health = received.filter((m) => kindOf(m.topic) === 'health');
  assert.ok(health.length > 0);
  for (const m of health) {
    assert.equal(m.timestamp, BigInt(m.data.t_unix_us) * 1000n, m.topic);
  }
  const states = received.filter((m) => kindOf(m.topic) === 'state');
  for (const m of states.slice(0, 50)) {
    assert.equal(m.timestamp, BigInt(m.data.t_unix_us) * 1000n, m.topic);
    assert.equal(typeof m.data.speed_mps, 'number');
  }
});

test('wheel state is paced for this client: at most 25 a second per wheel', async () => {
  const topic = [...byTopic.keys()].find((t) => t.endsWith('/r1/wheel/left/state'));
  assert.ok(topic);
  const start = Date.now();
  await new Promise((r) => setTimeout(r, 4000));
  const end = Date.now();
  const count = received.filter((m) => m.topic === topic && m.at >= start && m.at <= end).length;
  const seconds = (end - start) / 1000;
  // The robots publish 50 a second per wheel; this client gets about half.
  assert.ok(count <= 25 * seconds * 1.15 + 2, `${count} in ${seconds} s`);
  assert.ok(count >= 25 * seconds * 0.8, `${count} in ${seconds} s`);
});

test('a threshold set as a Foxglove parameter reaches the robots and their health says so', async () => {
  const { fields } = await (await fetch(`${demo.url}api/v1/thresholds/fields`)).json();
  const field = fields.find((f) => f.path === 'events.uneven_force_std_n') ?? fields.find((f) => f.max > f.default);
  const name = `team.${field.path}`;
  const overrides = Array.from({ length: ROBOTS }, (_, i) => `robots.r${i + 1}.is_override`);
  client.getParameters([name, 'team.version', ...overrides], 'read');
  const read = await until('the parameters read', () => parameterAnswers.find((a) => a.id === 'read'));
  const now = Object.fromEntries(read.parameters.map((p) => [p.name, p.value]));
  assert.ok(close(now[name], field.default), `${now[name]} vs ${field.default}`);
  // The team set reaches the robots without an override of their own.
  const following = Array.from({ length: ROBOTS }, (_, i) => `r${i + 1}`)
    .filter((robot) => now[`robots.${robot}.is_override`] === false);
  assert.ok(following.length >= ROBOTS - 1, JSON.stringify(now));
  const value = Math.min(field.max, field.default + (field.max - field.default) / 10);
  client.setParameters([{ name, value }], 'write');
  const answer = await until('the write answered', () => parameterAnswers.find((a) => a.id === 'write'));
  assert.ok(close(answer.parameters.find((p) => p.name === name).value, value));
  const team = await (await fetch(`${demo.url}api/v1/thresholds`)).json();
  assert.ok(team.version > now['team.version']);
  const [section, key] = field.path.split('.');
  assert.ok(close(team[section][key], value), `${team[section][key]} vs ${value}`);
  const status = await until('the answer as a status', () => statuses.find((s) => s.id === 'thresholds'));
  assert.match(status.message, new RegExp(`thresholds v${team.version} \\(team\\): `));
  for (const robot of following) assert.match(status.message, new RegExp(`${robot} (applied|pending) v${team.version}`));
  // Each of them reports the new version in its health.
  await until('every robot running the new version', () => following.every((robot) =>
    received.filter((m) => m.topic.endsWith(`/${robot}/health`)).at(-1)?.data.thresholds_version === team.version), 30_000);
});

test('a wrong value is refused with its reason and the parameter keeps its value', async () => {
  const { fields } = await (await fetch(`${demo.url}api/v1/thresholds/fields`)).json();
  const field = fields[0];
  const name = `team.${field.path}`;
  const errors = statuses.length;
  client.setParameters([{ name, value: field.max * 10 + 1 }], 'too-big');
  const answer = await until('the refusal answered', () => parameterAnswers.find((a) => a.id === 'too-big'));
  const kept = answer.parameters.find((p) => p.name === name).value;
  assert.notEqual(kept, field.max * 10 + 1);
  const refusal = await until('the refusal', () => statuses.slice(errors).find((s) => s.level === 2));
  assert.match(refusal.message, new RegExp(field.path.replace('.', '\\.')));
});

test('a server without --foxglove-writes refuses a write, and its alerts are statuses', async () => {
  // Every robot under a health score of 100 raises an alert.
  const readOnly = await Demo.start({ robots: 1, args: ['--alert-health-score', '100'] });
  try {
    const connection = connect(readOnly.foxgloveUrl);
    const answers = [];
    const seen = [];
    connection.foxglove.on('parameterValues', (m) => answers.push(m));
    connection.foxglove.on('status', (s) => seen.push(s));
    await connection.opened;
    const { fields } = await (await fetch(`${readOnly.url}api/v1/thresholds/fields`)).json();
    const field = fields.find((f) => f.max > f.default);
    const name = `team.${field.path}`;
    connection.foxglove.setParameters([{ name, value: field.max }], 'refused');
    const answer = await until('the answer', () => answers.find((a) => a.id === 'refused'));
    assert.ok(close(answer.parameters.find((p) => p.name === name).value, field.default));
    const refusal = await until('the refusal', () => seen.find((s) => s.level === 2));
    assert.match(refusal.message, /--foxglove-writes/);
    const team = await (await fetch(`${readOnly.url}api/v1/thresholds`)).json();
    const [section, key] = field.path.split('.');
    assert.ok(close(team[section][key], field.default));
    const alert = await until('the alert', () => seen.find((s) => s.id === 'alert/r1/health_score'));
    assert.equal(alert.level, 1);
    assert.match(alert.message, /^r1: health_score \d/);
    connection.foxglove.close();
  } finally {
    await readOnly.finish();
  }
});
