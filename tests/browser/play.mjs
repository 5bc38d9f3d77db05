// End-to-end test of the game page in headless Chromium (issues 8, 19).
//
//   node play.mjs URL OUT.png [--kill-check]
//
// Opens URL (a running `playsafe play`, e.g. http://127.0.0.1:PORT/) and checks, in order:
//  1. the server put a page token into the page, and the course (Goal, Unsafe sets, Init) is on
//     the canvas before Play is pressed, from GET /scenario, which also says what the stick
//     commands (the assist checkbox only for a core-input command) (screenshot OUT-start.png);
//  2. entering the name "browser-test" and pressing Play connects, recorded as human; steering
//     with the arrow keys until the episode ends (Escape after 30 s so that an `end` still
//     arrives), the episode is recorded (`end.recorded`, "saved …" on the banner)
//     (OUT-running.png during the episode, OUT.png at its end);
//  3. a second episode given no input (aborted with Escape) is not recorded and the banner says
//     so (OUT-empty.png);
//  4. with --kill-check: prints the line PLAYSAFE-KILL-SERVER-NOW, the caller then kills the
//     server (SIGKILL), and the page must say the connection was lost and offer Reconnect
//     (OUT-lost.png).
//  5. with --map-check (a scenario whose Init is a box in p ≥ 3 dimensions): the episode
//     started at a p-D offset, the coverage message carries the map of the cover (dim, map)
//     and the coverage canvas draws it (OUT-map.png).
// Also: the canvas drew more than 10 frames and is not blank, a `state` message arrived, no
// console error. Prints one JSON summary line. Exit 0 on success, 1 with a message on failure.
// Uses Debian's chromium (PLAYSAFE_CHROMIUM or /usr/bin/chromium); playwright-core downloads no
// browser.
import { chromium } from 'playwright-core';

const args = process.argv.slice(2);
const killCheck = args.includes('--kill-check');
const mapCheck = args.includes('--map-check');
const [url, out] = args.filter(a => !a.startsWith('--'));
if (!url || !out) {
  console.error('usage: node play.mjs URL OUT.png [--kill-check] [--map-check]');
  process.exit(2);
}
const shot = tag => out.replace(/(\.png)?$/, `-${tag}.png`);
const executablePath = process.env.PLAYSAFE_CHROMIUM || '/usr/bin/chromium';
const sleep = ms => new Promise(r => setTimeout(r, ms));
const hookOf = page => page.evaluate(() => window.playsafe);

class Check extends Error {}
const check = (ok, msg) => { if (!ok) throw new Check(msg); };

/** Pixels of the world canvas in the course's colours: the Goal's green fill and the Unsafe sets'
 *  red fill (over the light background; the grid, the Init box and the text are grey or dark). */
function courseColours() {
  const cv = document.getElementById('world'), d = cv.getContext('2d').getImageData(0, 0, cv.width, cv.height).data;
  let green = 0, red = 0;
  for (let i = 0; i < d.length; i += 4) {
    const r = d[i], g = d[i + 1], b = d[i + 2];
    if (d[i + 3] < 40) continue;
    if (g - r > 25 && g - b > 10) green++;
    else if (r - g > 30 && r - b > 30) red++;
  }
  return { green, red, width: cv.width, height: cv.height };
}

const browser = await chromium.launch({ executablePath, args: ['--no-sandbox', '--headless=new'] });
const problems = [];           // console errors and uncaught page errors
const summary = { ok: false, url, screenshots: [] };
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  let expectLost = false;      // after the kill, the failed WebSocket's console error is expected
  page.on('console', m => { if (m.type() === 'error' && !expectLost) problems.push(`console: ${m.text()}`); });
  page.on('pageerror', e => problems.push(`page error: ${e.message}`));
  const snap = async tag => { const p = tag ? shot(tag) : out; await page.screenshot({ path: p }); summary.screenshots.push(p); };

  // 1. The start screen: the token, and the course drawn before Play.
  await page.goto(url, { waitUntil: 'load', timeout: 20000 });
  check((await hookOf(page)).token, 'the page has no token (the server left the __PLAYSAFE_PAGE_TOKEN__ placeholder)');
  await page.waitForFunction(() => window.playsafe.course !== null, null, { timeout: 15000 })
    .catch(() => { throw new Check('the course was not loaded from GET /scenario on the start screen'); });
  let hook = await hookOf(page);
  check(hook.course === 'scenario' && hook.state === 'start', `course from ${hook.course} in state ${hook.state}, not from /scenario on the start screen`);
  const f0 = hook.frames;      // a few frames after the course arrived, so it is surely drawn
  await page.waitForFunction(f => window.playsafe.frames >= f + 3, f0, { timeout: 10000 });
  const start = await page.evaluate(courseColours);
  summary.start = start;
  check(start.green >= 100, `the Goal is not drawn on the start screen (${start.green} green pixels)`);
  check(start.red >= 100, `no Unsafe set is drawn on the start screen (${start.red} red pixels)`);
  check(await page.isVisible('#play'), 'no Play button on the start screen');
  // What the stick commands, from GET /scenario: a velocity command (quadrotor, car) has its
  // assist always on, so the page offers no assist checkbox.
  summary.command = hook.command;
  check(['core-input', 'velocity'].includes(hook.command), `GET /scenario says no command kind (${JSON.stringify(hook.command)})`);
  const assistShown = await page.isVisible('#assistRow');
  check(assistShown === (hook.command !== 'velocity'), `the assist checkbox is ${assistShown ? 'shown' : 'hidden'} for a ${hook.command} command`);
  await snap('start');

  // The sentences for close codes (PROTOCOL.md): each code its own, none the bare number.
  const texts = await page.evaluate(() => [1000, 1001, 1003, 1008, 1009, 1011, 1013, 1006]
    .map(c => window.playsafe.describeClose(c, c === 1006 ? '' : 'why', true)).concat([window.playsafe.describeClose(1006, '', false)]));
  check(new Set(texts).size === texts.length && texts.every(t => !/code/.test(t)), `close-code sentences: ${JSON.stringify(texts)}`);
  check(/lost/.test(texts[7]) && /full/.test(texts[6]), `close-code sentences: ${JSON.stringify(texts)}`);

  // 2. Play an episode with input: recorded as human.
  await page.fill('#name', 'browser-test');
  await page.click('#play');
  await page.waitForFunction(() => ['countdown', 'running', 'ended'].includes(window.playsafe.state),
                             null, { timeout: 15000 });
  summary.plant = await page.evaluate(() => window.playsafe.scenario.plant.kind);
  const kind = await page.textContent('#sKind');
  check(kind === 'human', `the page does not say "recorded as human" (says ${JSON.stringify(kind)}; welcome.kind missing?)`);

  // Steer: right and up alternately (and both together) in short holds for a few seconds.
  const t0 = Date.now();
  const holds = [['ArrowRight'], ['ArrowUp'], ['ArrowRight', 'ArrowUp'], ['ArrowRight'], ['ArrowDown']];
  for (let i = 0; Date.now() - t0 < 8000; i++) {
    if (await page.evaluate(() => window.playsafe.episodesEnded >= 1)) break;
    const keys = holds[i % holds.length];
    for (const k of keys) await page.keyboard.down(k);
    await sleep(600);
    if (i === 2) await snap('running');
    for (const k of keys) await page.keyboard.up(k);
    await sleep(100);
  }
  // Wait for the end of the episode; abort it after 30 s so that an `end` arrives anyway.
  summary.aborted = false;
  while (!(await page.evaluate(() => window.playsafe.episodesEnded >= 1))) {
    const waited = Date.now() - t0;
    check(waited < 60000, 'no episode ended within 60 s');
    if (waited > 30000 && !summary.aborted) { await page.keyboard.press('Escape'); summary.aborted = true; }
    await sleep(200);
  }
  // Give the live certification a moment to arrive (it is not required).
  await page.waitForFunction(() => !/certifying/.test(document.getElementById('bannerCert').textContent), null, { timeout: 10000 }).catch(() => {});
  hook = await hookOf(page);
  const end1 = hook.lastEnd, info1 = await page.textContent('#bannerInfo');
  check(end1 && end1.recorded === true && end1.file, `the episode with input was not recorded: ${JSON.stringify(end1)}`);
  check(/saved /.test(info1), `the banner does not say where the episode was saved: ${info1}`);
  summary.outcome = await page.textContent('#bannerTitle');
  Object.assign(summary, { frames: hook.frames, steps: hook.lastState ? hook.lastState.k : 0, coverage: hook.coverage && hook.coverage.fraction });
  check(hook.frames > 10, `only ${hook.frames} canvas frames drawn`);
  check(summary.steps >= 1, 'no `state` message arrived');
  summary.colours = await page.evaluate(() => {
    // Distinct colours (quantised to 4 bits per channel to ignore anti-aliasing noise).
    const cv = document.getElementById('world'), d = cv.getContext('2d').getImageData(0, 0, cv.width, cv.height).data, seen = new Set();
    for (let i = 0; i < d.length; i += 4 * 7) seen.add(((d[i] >> 4) << 12) | ((d[i + 1] >> 4) << 8) | ((d[i + 2] >> 4) << 4) | (d[i + 3] >> 4));
    return seen.size;
  });
  check(summary.colours > 3, `the canvas looks blank (${summary.colours} distinct colours)`);
  await snap('');

  // 5. A p-D Init: the start is p-D, and the coverage map is sent and drawn.
  if (mapCheck) {
    const h5 = await hookOf(page), C = h5.coverage || {};
    summary.map = { dim: C.dim, offset: h5.offset, pixels: C.map && C.map.covered.length, next: C.next };
    check(C.dim >= 3 && Array.isArray(h5.offset) && h5.offset.length === C.dim, `the start is not ${C.dim}-D: ${JSON.stringify(h5.offset)}`);
    check(C.map && C.map.covered.length === C.map.n[0] * C.map.n[1] && C.map.axes.length === 2, `no coverage map: ${JSON.stringify(C.map)}`);
    check(Array.isArray(C.next) && C.next.length === C.dim, `the suggestion is not ${C.dim}-D: ${JSON.stringify(C.next)}`);
    const drawn = await page.evaluate(() => {
      // Map pixels: from pale red (uncovered) to green (covered), i.e. r ≥ g or g ≫ r.
      const cv = document.getElementById('cov'), d = cv.getContext('2d').getImageData(0, 0, cv.width, cv.height).data;
      let map = 0;
      for (let i = 0; i < d.length; i += 4) {
        const r = d[i], g = d[i + 1], b = d[i + 2];
        if (d[i + 3] > 200 && ((r > 200 && g < 235 && g > 120 && b < 235 && r - b > 15) || (g - r > 40 && g - b > 40))) map++;
      }
      return map;
    });
    summary.map.drawn = drawn;
    check(drawn > 2000, `the coverage canvas does not draw the map (${drawn} map pixels)`);
    await snap('map');
  }

  // 3. An episode without input is not recorded.
  await page.keyboard.press('Space');
  await page.waitForFunction(() => ['countdown', 'running'].includes(window.playsafe.state), null, { timeout: 15000 });
  await page.keyboard.press('Escape');
  await page.waitForFunction(() => window.playsafe.episodesEnded >= 2, null, { timeout: 15000 });
  const end2 = (await hookOf(page)).lastEnd, info2 = await page.textContent('#bannerInfo');
  check(end2.recorded === false && !end2.file, `an episode without input was recorded: ${JSON.stringify(end2)}`);
  check(/not recorded: no input was given/.test(info2), `the banner does not say the empty episode was not recorded: ${info2}`);
  await snap('empty');

  // 4. The server is killed: "connection lost" and a Reconnect button.
  if (killCheck) {
    expectLost = true;
    console.log('PLAYSAFE-KILL-SERVER-NOW');
    await page.waitForFunction(() => window.playsafe.state === 'closed', null, { timeout: 20000 })
      .catch(() => { throw new Check('the page did not notice that the server was killed'); });
    hook = await hookOf(page);
    const msg = await page.textContent('#closedMsg');
    summary.lost = { code: hook.closeCode, message: msg };
    check(hook.closeCode === 1006, `close code ${hook.closeCode}, not 1006, after the server was killed`);
    check(/connection to the game server was lost/.test(msg), `the page does not say the connection was lost: ${msg}`);
    check(await page.isVisible('#reconnect') && await page.isEnabled('#reconnect'), 'no Reconnect button');
    check(await page.evaluate(() => document.activeElement && document.activeElement.id === 'reconnect'), 'the Reconnect button has no keyboard focus');
    await snap('lost');
  }

  check(!problems.length, `console errors: ${problems.join(' | ')}`);
  summary.ok = true;
  summary.problems = problems;
  console.log(JSON.stringify(summary));
} catch (e) {
  console.error(`browser test FAILED: ${e instanceof Check ? '' : 'error: '}${e.message}` +
                (problems.length ? ` (console: ${problems.join(' | ')})` : ''));
  console.error(JSON.stringify(summary));
  process.exitCode = 1;
} finally {
  await browser.close();
}
