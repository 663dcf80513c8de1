// The review report of the recorded fixture opens in headless Chromium with
// no script error and shows its plots, with nothing fetched from anywhere.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';
import { browser, serverBinary } from './harness.mjs';

const FIXTURE = resolve(import.meta.dirname, '../../tests/data/review-match.mcap');

test('the review report opens offline and shows its plots and tables', async () => {
  const out = mkdtempSync(join(tmpdir(), 'datcos-review-'));
  execFileSync(serverBinary(), ['review', FIXTURE, '--out', out], { stdio: 'pipe' });
  const chrome = await browser();
  try {
    const page = await chrome.newPage();
    const errors = [];
    const fetched = [];
    page.on('pageerror', (e) => errors.push(e.message));
    page.on('console', (m) => m.type() === 'error' && errors.push(m.text()));
    page.on('request', (r) => !r.url().startsWith('file:') && fetched.push(r.url()));
    await page.goto(`file://${join(out, 'report.html')}`);
    assert.deepEqual(errors, []);
    assert.deepEqual(fetched, []);
    const plots = await page.$$eval('svg', (svgs) => svgs.filter((s) => s.getBoundingClientRect().width > 300).length);
    assert.ok(plots >= 4, `${plots} plots shown`);
    const headings = await page.$$eval('h3', (h) => h.map((x) => x.textContent));
    for (const wanted of ['Worst moments', 'dI/dt versus dV/dt', 'Thresholds in force and changed', 'External tracker against wheel odometry']) {
      assert.ok(headings.some((h) => h.startsWith(wanted)), `${wanted} in ${headings}`);
    }
    const robots = await page.$$eval('table tr td[rowspan]', (cells) => cells.map((c) => c.textContent));
    assert.ok(robots.includes('r1') && robots.includes('r2'), robots.join());
  } finally {
    await chrome.close();
    rmSync(out, { recursive: true, force: true });
  }
});
