// The static HTML report (issue 9) in headless Chromium.
//
//   node report.mjs file:///abs/path/index.html OUT.png
//
// Opens the report straight from disk, checks that it needs nothing else (no request other than
// file: or data:, no console or page error), that it has at least 4 <svg> figures each with a
// non-zero bounding box and more than 10 child elements, takes a full-page screenshot to OUT.png
// and checks that the screenshot is not blank (many distinct colours, read back through a canvas).
// Prints one JSON line; exit 0 on success, 1 on failure, 2 on bad usage. Uses Debian's chromium
// (PLAYSAFE_CHROMIUM or /usr/bin/chromium); playwright-core downloads no browser.
import { chromium } from 'playwright-core';

const [url, out] = process.argv.slice(2);
if (!url || !out) {
  console.error('usage: node report.mjs file:///abs/path/index.html OUT.png');
  process.exit(2);
}
const executablePath = process.env.PLAYSAFE_CHROMIUM || '/usr/bin/chromium';

const browser = await chromium.launch({ executablePath, args: ['--no-sandbox', '--headless=new'] });
const problems = [];
const summary = { ok: false, url };
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  page.on('console', m => { if (m.type() === 'error') problems.push(`console: ${m.text()}`); });
  page.on('pageerror', e => problems.push(`page error: ${e.message}`));
  page.on('request', r => {
    const u = r.url();
    if (!u.startsWith('file:') && !u.startsWith('data:')) problems.push(`network request: ${u}`);
  });
  await page.goto(url, { waitUntil: 'load', timeout: 20000 });

  const svgs = await page.$$eval('svg', list => list.map(s => {
    const r = s.getBoundingClientRect();
    return { width: r.width, height: r.height, elements: s.querySelectorAll('*').length,
             figure: s.closest('figure') ? s.closest('figure').id : null };
  }));
  summary.svgs = svgs.length;
  summary.figures = svgs.map(s => s.figure);
  summary.elements = svgs.map(s => s.elements);
  if (svgs.length < 4) problems.push(`${svgs.length} svg elements, want at least 4`);
  svgs.forEach((s, i) => {
    if (!(s.width > 0 && s.height > 0)) problems.push(`svg ${i} (${s.figure}) has an empty box ${s.width}×${s.height}`);
    if (!(s.elements > 10)) problems.push(`svg ${i} (${s.figure}) has only ${s.elements} elements`);
  });
  summary.title = await page.title();
  summary.badge = await page.$eval('.verdict .badge', e => e.textContent).catch(() => null);
  if (!summary.badge) problems.push('no verdict badge');

  const png = await page.screenshot({ path: out, fullPage: true });
  summary.screenshotBytes = png.length;
  // Read the screenshot back through a canvas and count distinct colours (4 bits per channel).
  const probe = await browser.newPage();
  const pixels = await probe.evaluate(async b64 => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const cv = document.createElement('canvas');
    cv.width = img.naturalWidth; cv.height = img.naturalHeight;
    const ctx = cv.getContext('2d');
    ctx.drawImage(img, 0, 0);
    const d = ctx.getImageData(0, 0, cv.width, cv.height).data, seen = new Set();
    let nonWhite = 0;
    for (let i = 0; i < d.length; i += 4 * 5) {
      seen.add(((d[i] >> 4) << 8) | ((d[i + 1] >> 4) << 4) | (d[i + 2] >> 4));
      if (d[i] < 240 || d[i + 1] < 240 || d[i + 2] < 240) nonWhite++;
    }
    return { width: cv.width, height: cv.height, colours: seen.size, inked: nonWhite / (d.length / 20) };
  }, png.toString('base64'));
  Object.assign(summary, { width: pixels.width, height: pixels.height, colours: pixels.colours,
                           inked: Math.round(pixels.inked * 1000) / 1000 });
  if (pixels.colours < 30) problems.push(`screenshot looks blank: ${pixels.colours} distinct colours`);
  if (pixels.height < 1500) problems.push(`screenshot only ${pixels.height} px tall`);
} catch (e) {
  problems.push(`error: ${e && e.stack ? e.stack : e}`);
} finally {
  await browser.close();
}
summary.ok = problems.length === 0;
if (problems.length) summary.problems = problems;
console.log(JSON.stringify(summary));
if (!summary.ok) {
  console.error(`report browser test FAILED:\n  ${problems.join('\n  ')}`);
  process.exitCode = 1;
}
