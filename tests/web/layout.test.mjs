// The live chart an engineer works with: in the first screenful on a laptop and a phone, not moving while the
// cards change state, pause (the buffer keeps filling), the UTC cursor read-out, the history range picker asking
// for 2 points per pixel, what a cold load of four surfaces transfers, and the light/print theme.
import { artifact, check, log, openBrowser, rest, run, startChain, waitFor } from './harness.mjs';

const SERIALS = ['RAMS-SIM-0001', 'RAMS-SIM-0002', 'RAMS-SIM-0003', 'RAMS-SIM-0004'];
const BUDGET_BYTES = 400 * 1024;

await run('layout', async () => {
  const chain = await startChain({ simArgs: ['--hold', '1.5'],
    extraSims: SERIALS.slice(1).map((serial, i) => ['--serial', serial, '--axis', ['0.6,0,0.8', '0,1,0', '0.8,0.6,0'][i], '--hold', '1.5']) });
  await waitFor('four devices known to the server', async () => (await rest(chain, '/devices')).devices?.length === 4);
  const { browser, page } = await openBrowser({ width: 1366, height: 768 });
  const historyRequests = [];
  page.on('request', (request) => { if (request.url().includes('/measurements?')) historyRequests.push(request.url()); });
  await page.goto(`${chain.base}/`);
  await waitFor('four cards', async () => (await page.locator('.card').count()) === 4);
  await page.locator('#connection[data-state="connected"]').waitFor();
  const width = await page.evaluate(() => window.ramsViews.live.plot.bbox.width / devicePixelRatio);
  const box = async () => page.locator('#strip-chart').boundingBox();
  const laptop = await box();
  check(laptop.y + laptop.height <= 768, `chart within the first 768 px on a laptop (bottom at ${laptop.y + laptop.height})`);
  await page.screenshot({ path: artifact('layout-laptop.png') });

  // 20 s live, with a calibration making one card change (Calibrating, the proposal note) and the surfaces
  // switching between moving and stationary: the chart and the cards do not move or resize by a pixel.
  await rest(chain, `/devices/${SERIALS[0]}/commands/calibrate`, { method: 'POST', body: '{}' });
  const first = await box();
  const cardBoxes = async () => page.evaluate(() => [...document.querySelectorAll('.card')].map((c) => { const r = c.getBoundingClientRect(); return [r.y, r.height]; }));
  const firstCards = await cardBoxes();
  let moved = 0;
  let cardMoved = 0;
  const motions = new Set();
  const flags = new Set();
  const until = Date.now() + 20000;
  while (Date.now() < until) {
    const now = await box();
    moved = Math.max(moved, Math.abs(now.x - first.x), Math.abs(now.y - first.y), Math.abs(now.width - first.width), Math.abs(now.height - first.height));
    const cards = await cardBoxes();
    cards.forEach(([y, h], i) => { cardMoved = Math.max(cardMoved, Math.abs(y - firstCards[i][0]), Math.abs(h - firstCards[i][1])); });
    for (const text of await page.locator('[data-testid=motion]').allTextContents()) motions.add(text);
    flags.add(await page.locator(`.card[data-serial="${SERIALS[0]}"] [data-testid=flags]`).textContent());
    await page.waitForTimeout(100);
  }
  log(`motion badges seen: ${[...motions]}; flags seen: ${[...flags].map((f) => JSON.stringify(f))}`);
  check(motions.has('Stationary') && motions.has('Moving') && flags.size >= 2, 'the cards changed state during the 20 s');
  check(moved === 0, `the chart moved by ${moved} px over 20 s`);
  check(cardMoved === 0, `the cards moved or resized by ${cardMoved} px over 20 s`);

  // Frame rate and the JS heap after a garbage collection, four surfaces live (the figures in web/README.md).
  const fps = await page.evaluate(() => new Promise((resolve) => {
    let frames = 0; const start = performance.now();
    const tick = () => { frames += 1; if (performance.now() - start < 2000) requestAnimationFrame(tick); else resolve(frames / 2); };
    requestAnimationFrame(tick);
  }));
  const heapCdp = await page.context().newCDPSession(page);
  await heapCdp.send('HeapProfiler.collectGarbage');
  const { usedSize } = await heapCdp.send('Runtime.getHeapUsage');
  log(`four surfaces live: ${fps.toFixed(1)} animation frames per second, JS heap after GC ${(usedSize / 1048576).toFixed(1)} MB`);
  // A loose bound: 35-50 fps in CI, 14 at load 18 (four browser tests beside two builds); a render loop that
  // stopped or got several times slower still fails it. The figures are in web/README.md.
  check(fps >= 10, `the chart keeps animating (${fps.toFixed(1)} frames/s)`);
  check(usedSize < 8 * 1048576, 'the JS heap stays under 8 MB');

  // Pause: the x span stays, the store keeps every sample; Resume: back to now.
  const scale = () => page.evaluate(() => window.ramsViews.live.plot.scales.x.max);
  const kept = () => page.evaluate((s) => window.ramsStore.devices.get(s).history.length, SERIALS[1]);
  await page.click('#live-pause');
  await page.waitForTimeout(200);
  const pausedMax = await scale();
  const pausedLength = await kept();
  await page.waitForTimeout(1500);
  check(await scale() === pausedMax, 'paused: the chart span stays');
  check(await kept() > pausedLength, 'paused: the buffer keeps filling');
  // The cursor read-out: the time in UTC to the millisecond and every surface's value.
  const chartBox = await box();
  await page.mouse.move(chartBox.x + chartBox.width * 0.6, chartBox.y + chartBox.height / 2);
  await page.waitForTimeout(200);
  const legend = await page.locator('#strip-legend').textContent();
  check(/\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{3} UTC/.test(legend), `cursor read-out in UTC to the ms (${legend.slice(0, 60)}…)`);
  check(SERIALS.every((s) => legend.includes(s)), 'the read-out names every surface');
  await page.click('#live-pause');
  await page.waitForTimeout(300);
  check(Math.abs(await scale() - Date.now() / 1000) < 2, 'resumed: the chart follows now again');

  // Range picker: the last 5 minutes of the four devices, min/max at the plot's width.
  historyRequests.length = 0;
  await page.selectOption('#strip-window', '5min');
  await waitFor('the 5-minute span drawn', async () => Number(await page.locator('#strip-chart').getAttribute('data-points')) > 0, 10000, 100);
  const span = await page.evaluate(() => window.ramsViews.live.plot.scales.x);
  check(Math.abs(span.max - span.min - 300) < 1, `the chart spans 5 min (${(span.max - span.min).toFixed(1)} s)`);
  const rangeAsked = historyRequests.map((url) => new URL(url).searchParams);
  check(rangeAsked.length === 4 && rangeAsked.every((q) => Number(q.get('max_points')) <= 2 * Math.ceil(width) + 2 && q.get('to_ns')),
    `one request per device with from/to and max_points <= 2 x width (${rangeAsked.map((q) => q.get('max_points'))})`);
  check(await page.locator('#live-pause').isDisabled(), 'no pause on a stored span');
  await page.screenshot({ path: artifact('layout-range.png') });
  await page.selectOption('#strip-window', '30');

  // Cold load in a fresh context (empty cache) once a full live window (30 s) is stored: every HTTP byte until the
  // chart is filled (the live WebSocket is not counted).
  const context = await browser.newContext({ viewport: { width: 1366, height: 768 } });
  const cold = await context.newPage();
  const cdp = await context.newCDPSession(cold);
  await cdp.send('Network.enable');
  let transferred = 0;
  const sizes = [];
  const urls = new Map();
  cdp.on('Network.responseReceived', (e) => urls.set(e.requestId, e.response.url));
  cdp.on('Network.loadingFinished', (e) => { transferred += e.encodedDataLength; sizes.push([urls.get(e.requestId), e.encodedDataLength]); });
  const coldHistory = [];
  cold.on('request', (request) => { if (request.url().includes('/measurements?')) coldHistory.push(request.url()); });
  await cold.goto(`${chain.base}/`);
  await waitFor('the cold page filled its chart from history', async () => coldHistory.length >= 4
    && cold.evaluate(() => [...window.ramsStore.devices.values()].filter((d) => d.history.length > 100).length === 4), 15000, 200);
  await cold.waitForTimeout(500);
  for (const [url, bytes] of sizes) log(`  ${bytes} B ${url?.replace(chain.base, '')}`);
  log(`cold load transferred ${transferred} bytes (${(transferred / 1024).toFixed(1)} kB) over ${sizes.length} responses`);
  const asked = coldHistory.map((url) => Number(new URL(url).searchParams.get('max_points')));
  check(asked.every((n) => n > 0 && n <= 2 * Math.ceil(width) + 2), `history asks max_points <= 2 x plot width (${asked} for ${width} px)`);
  check(transferred <= BUDGET_BYTES, `cold load <= ${BUDGET_BYTES / 1024} kB (${(transferred / 1024).toFixed(1)} kB)`);

  // A phone: the chart starts in the first viewport.
  await page.setViewportSize({ width: 390, height: 844 });
  await page.waitForTimeout(500);
  const phone = await box();
  check(phone.y >= 0 && phone.y + phone.height <= 844, `chart within the first 844 px on a phone (${phone.y.toFixed(0)}-${(phone.y + phone.height).toFixed(0)})`);
  await page.screenshot({ path: artifact('layout-phone.png') });

  // Light theme, and print (which hides the controls): the chart stays, drawn in the light theme's colours.
  await page.setViewportSize({ width: 1366, height: 768 });
  await page.click('#theme-button');
  const background = await page.evaluate(() => getComputedStyle(document.documentElement).backgroundColor);
  check(background === 'rgb(255, 255, 255)', `light theme (${background})`);
  await page.emulateMedia({ media: 'print' });
  check(await page.locator('#live-pause').isHidden() && await page.locator('#strip-chart canvas').isVisible(), 'print: controls hidden, the chart kept');
  await page.screenshot({ path: artifact('layout-print.png') });
  await page.emulateMedia({ media: 'screen' });
  check(!page.errors, 'no page errors');
});
