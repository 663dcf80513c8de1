// Regenerates the README's screenshots of the dashboard under the 5-robot
// demo: `npm run screenshot` in web/ (after the server is built).
import { resolve } from 'node:path';
import { Demo, browser } from './harness.mjs';

const OUT = resolve(import.meta.dirname, '../../docs');
const demo = await Demo.start({ robots: 5 });
const chrome = await browser();
try {
  const page = await chrome.newPage({ viewport: { width: 1280, height: 900 } });
  await page.goto(demo.url);
  await page.waitForFunction(() => document.querySelectorAll('.card:not(.offline)').length === 5, null, { timeout: 30_000 });
  // Let the match run so scores, sparklines, events and the timeline have
  // something to show.
  await page.waitForTimeout(Number(process.env.DATCOS_SCREENSHOT_AFTER_S ?? 150) * 1000);
  await page.screenshot({ path: `${OUT}/dashboard-team.png`, fullPage: true });
  await page.goto(`${demo.url}#/robot/r1`);
  await page.waitForTimeout(12_000);
  const snapshot = await page.$('#snapshots button');
  if (snapshot) await snapshot.click();
  await page.waitForTimeout(500);
  await page.screenshot({ path: `${OUT}/dashboard-robot.png`, fullPage: true });
  console.log(`wrote ${OUT}/dashboard-team.png and ${OUT}/dashboard-robot.png`);
} finally {
  await chrome.close();
  await demo.finish();
}
