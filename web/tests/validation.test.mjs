// The thresholds editor's checks, without a browser: the same ranges and
// ordering rules the server publishes and the agent applies.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { check } from '../src/views/thresholds.js';

const spec = {
  fields: [
    { path: 'events.slip_index_on', min: 0, max: 1 },
    { path: 'events.slip_index_off', min: 0, max: 1 },
    { path: 'observer.min_dwell_ms', min: 0, max: 1000 },
  ],
  rules: [{ low: 'events.slip_index_off', high: 'events.slip_index_on', reason: 'must not exceed events.slip_index_on' }],
};
const values = (on, off, dwell) => new Map([
  ['events.slip_index_on', on], ['events.slip_index_off', off], ['observer.min_dwell_ms', dwell],
]);

test('a valid set has no problem', () => {
  assert.equal(check(spec, values('0.3', '0.12', '5')).size, 0);
});

test('numbers out of range, not numbers and empty fields are named', () => {
  const problems = check(spec, values('1.5', 'abc', ''));
  assert.match(problems.get('events.slip_index_on'), /out of range \[0, 1\]/);
  assert.equal(problems.get('events.slip_index_off'), 'must be a finite number');
  assert.equal(problems.get('observer.min_dwell_ms'), 'must be a finite number');
  assert.equal(check(spec, values('0.3', '0.1', 'Infinity')).get('observer.min_dwell_ms'), 'must be a finite number');
  assert.match(check(spec, values('0.3', '0.1', '-1')).get('observer.min_dwell_ms'), /out of range/);
});

test('an ordering rule is reported on its lower field', () => {
  const problems = check(spec, values('0.2', '0.25', '5'));
  assert.deepEqual([...problems], [['events.slip_index_off', 'must not exceed events.slip_index_on']]);
  // Equal is allowed, as the agent allows it.
  assert.equal(check(spec, values('0.2', '0.2', '5')).size, 0);
});
