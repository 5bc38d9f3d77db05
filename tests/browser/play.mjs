// End-to-end test of the game page in headless Chromium (issue 8).
//
//   node play.mjs URL OUT.png
//
// Opens URL (a running `playsafe play`, e.g. http://127.0.0.1:PORT/), enters the name
// "browser-test", clicks Play, steers with the arrow keys until an episode ends (pressing Escape
// to abort after 30 s so that an `end` still arrives), checks that the canvas was drawn and is
// not blank, saves a screenshot to OUT.png and prints one JSON summary line. Exit 0 on success,
// 1 with a message on failure. Uses Debian's chromium (PLAYSAFE_CHROMIUM or /usr/bin/chromium);
// playwright-core downloads no browser.
import { chromium } from 'playwright-core';

const [url, out] = process.argv.slice(2);
if (!url || !out) {
  console.error('usage: node play.mjs URL OUT.png');
  process.exit(2);
}
const executablePath = process.env.PLAYSAFE_CHROMIUM || '/usr/bin/chromium';
const sleep = ms => new Promise(r => setTimeout(r, ms));

function fail(msg) {
  console.error(`browser test FAILED: ${msg}`);
  process.exitCode = 1;
}

const browser = await chromium.launch({ executablePath, args: ['--no-sandbox', '--headless=new'] });
const problems = [];           // console errors and uncaught page errors
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  page.on('console', m => { if (m.type() === 'error') problems.push(`console: ${m.text()}`); });
  page.on('pageerror', e => problems.push(`page error: ${e.message}`));

  await page.goto(url, { waitUntil: 'load', timeout: 20000 });
  await page.fill('#name', 'browser-test');
  await page.click('#play');
  // The welcome carries the scenario; then an episode starts after its countdown.
  await page.waitForFunction(() => window.playsafe && window.playsafe.scenario, null, { timeout: 15000 });
  const plant = await page.evaluate(() => window.playsafe.scenario.plant.kind);
  await page.waitForFunction(() => ['countdown', 'running', 'ended'].includes(window.playsafe.state), null, { timeout: 15000 });

  // Steer: right and up alternately (and both together) in short holds for a few seconds.
  const t0 = Date.now();
  const holds = [['ArrowRight'], ['ArrowUp'], ['ArrowRight', 'ArrowUp'], ['ArrowRight'], ['ArrowDown']];
  for (let i = 0; Date.now() - t0 < 8000; i++) {
    if (await page.evaluate(() => window.playsafe.episodesEnded >= 1)) break;
    const keys = holds[i % holds.length];
    for (const k of keys) await page.keyboard.down(k);
    await sleep(600);
    for (const k of keys) await page.keyboard.up(k);
    await sleep(100);
  }

  // Wait for the end of the episode; abort it after 30 s so that an `end` arrives anyway.
  let aborted = false;
  while (!(await page.evaluate(() => window.playsafe.episodesEnded >= 1))) {
    const waited = Date.now() - t0;
    if (waited > 60000) throw new Error('no episode ended within 60 s');
    if (waited > 30000 && !aborted) { await page.keyboard.press('Escape'); aborted = true; }
    await sleep(200);
  }
  // Give the live certification a moment to arrive (it is not required).
  await page.waitForFunction(() => window.playsafe.lastMessage && ['certified', 'coverage'].includes(window.playsafe.lastMessage.type),
                             null, { timeout: 10000 }).catch(() => {});
  await sleep(500);

  const hook = await page.evaluate(() => ({
    state: window.playsafe.state, frames: window.playsafe.frames, episodesEnded: window.playsafe.episodesEnded,
    lastType: window.playsafe.lastMessage && window.playsafe.lastMessage.type,
    steps: window.playsafe.lastState ? window.playsafe.lastState.k : 0,
    coverage: window.playsafe.coverage && window.playsafe.coverage.fraction,
  }));
  // Distinct colours on the world canvas (quantised to 4 bits per channel to ignore anti-aliasing noise).
  const colours = await page.evaluate(() => {
    const cv = document.getElementById('world'), ctx = cv.getContext('2d');
    const d = ctx.getImageData(0, 0, cv.width, cv.height).data, seen = new Set();
    for (let i = 0; i < d.length; i += 4 * 7) seen.add(((d[i] >> 4) << 12) | ((d[i + 1] >> 4) << 8) | ((d[i + 2] >> 4) << 4) | (d[i + 3] >> 4));
    return seen.size;
  });
  await page.screenshot({ path: out });

  const outcome = await page.evaluate(() => document.getElementById('bannerTitle').textContent);
  const summary = { ok: true, url, plant, outcome, aborted, frames: hook.frames, episodesEnded: hook.episodesEnded,
                    steps: hook.steps, state: hook.state, lastMessage: hook.lastType, coverage: hook.coverage,
                    colours, screenshot: out, problems };
  if (hook.frames <= 10) { summary.ok = false; fail(`only ${hook.frames} canvas frames drawn`); }
  if (colours <= 3) { summary.ok = false; fail(`the canvas looks blank (${colours} distinct colours)`); }
  if (hook.steps < 1) { summary.ok = false; fail('no `state` message arrived'); }
  if (problems.length) { summary.ok = false; fail(`console errors: ${problems.join(' | ')}`); }
  console.log(JSON.stringify(summary));
} catch (e) {
  fail(e.message + (problems.length ? ` (console: ${problems.join(' | ')})` : ''));
} finally {
  await browser.close();
}
