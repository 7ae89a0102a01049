// Live view: values change, match the REST data, the card shows state; rename from the card; tablet layout.
import { artifact, check, log, openBrowser, rest, run, startChain, waitFor } from './harness.mjs';

const SERIAL = 'RAMS-SIM-0001';

await run('live', async () => {
  // 10x speed of a 100 Hz device: 1000 samples per wall second reach the server, as from a 1 kHz source.
  // A second surface (other mounting, real-time-ish) shows how several cards and chart lines look.
  const chain = await startChain({ simArgs: ['--speed', '10', '--hold', '10'],
    extraSims: [['--serial', 'RAMS-SIM-0002', '--axis', '0.6,0,0.8', '--elevation', '10', '--speed', '2', '--hold', '1.5']] });
  await waitFor('both devices known to the server', async () => (await rest(chain, '/devices')).devices?.length === 2);
  const second = await rest(chain, '/devices/RAMS-SIM-0002/commands/calibrate', { method: 'POST', body: '{}' });
  const command = await rest(chain, `/devices/${SERIAL}/commands/calibrate`, { method: 'POST', body: '{}' });
  await waitFor('calibration done (REST)', async () => (await rest(chain, `/commands/${command.id}`)).state === 'done', 30000, 300);

  await waitFor('second calibration done (REST)', async () => (await rest(chain, `/commands/${second.id}`)).state === 'done', 40000, 300);
  // Each calibration is a proposal: accept it (anyway, when weak) so that the devices measure about the new axes.
  for (const serial of [SERIAL, 'RAMS-SIM-0002']) {
    const { proposal } = await rest(chain, `/devices/${serial}`);
    check(proposal !== null, `${serial}: a proposal waits`);
    await rest(chain, `/devices/${serial}/commands/accept_calibration`, { method: 'POST', body: JSON.stringify({ args: { accept_weak: proposal.weak } }) });
    await waitFor(`${serial}: proposal applied`, async () => {
      const device = await rest(chain, `/devices/${serial}`);
      return device.proposal === null && Array.isArray(device.info.axis);
    }, 15000, 200);
  }
  const { page } = await openBrowser();
  await page.goto(`${chain.base}/#token=${chain.operatorToken}`);
  const card = page.locator(`.card[data-serial="${SERIAL}"]`);
  await card.waitFor();
  await page.locator('#connection[data-state="connected"]').waitFor();
  check(await page.evaluate(() => localStorage.getItem('rams.token')) === chain.operatorToken, '#token= stored in localStorage');
  check(!(await page.evaluate(() => location.hash)).includes('token'), 'token removed from the address bar');

  const angle = card.locator('[data-testid=angle]');
  const seen = new Set();
  await waitFor('angle readout changes', async () => { seen.add(await angle.textContent()); return seen.size >= 3; }, 15000, 150);
  check([...seen].every((text) => text === '—' || /^-?\d+\.\d\d$/.test(text)), `angle shown to 0.01 deg (${[...seen].slice(0, 4)})`);
  check(await card.locator('.unit').textContent() === 'deg', 'angle labelled deg');

  // While the surface holds still, the card and REST must agree.
  await waitFor('card angle equals REST last_angle while stationary', async () => {
    const before = await angle.textContent();
    const device = await rest(chain, `/devices/${SERIAL}`);
    const after = await angle.textContent();
    const restDeg = (device.live.last_angle_rad * 180) / Math.PI;
    const match = before === after && device.live.stationary && Math.abs(Number(after) - restDeg) < 0.015;
    if (!match) log(`  ui ${before}/${after} rest ${restDeg.toFixed(3)} stationary ${device.live.stationary}`);
    return match;
  }, 20000, 250);
  await waitFor('stationary and moving both shown', async () => {
    seen.motion = seen.motion ?? new Set();
    seen.motion.add(await card.locator('[data-testid=motion]').textContent());
    return seen.motion.has('Stationary') && seen.motion.has('Moving');
  }, 15000, 100);
  check((await card.locator('[data-testid=link]').textContent()).startsWith('Link up'), 'link up shown');
  check(/data \d+ ms old|data \d\.\d s old/.test(await card.locator('[data-testid=age]').textContent()), 'data age shown');
  check((await card.locator('[data-testid=axis-quality]').textContent()).includes('σ'), 'axis quality shown');
  const points = await page.evaluate(() => document.querySelectorAll('#strip-chart canvas').length);
  check(points === 1, 'strip chart drawn');
  check(await page.locator('.card').count() === 2, 'a card per device');

  // Frames per second of the page while 1 kHz source data streams in (decimated by the server).
  const fps = await page.evaluate(() => new Promise((resolve) => {
    let frames = 0; const start = performance.now();
    const tick = () => { frames += 1; if (performance.now() - start < 2000) requestAnimationFrame(tick); else resolve(frames / 2); };
    requestAnimationFrame(tick);
  }));
  const decimation = await page.evaluate(() => window.ramsStore?.devices.get('RAMS-SIM-0001')?.decimation);
  log(`animation frames per second with the live chart: ${fps.toFixed(1)} (server decimation ${decimation} of ~1000 samples/s)`);
  check(fps >= 10, `strip chart keeps animating (${fps.toFixed(1)} frames/s; a loose bound, see web/README.md)`);
  await page.screenshot({ path: artifact('live.png') });

  await card.getByRole('button', { name: `Rename ${SERIAL}` }).click();
  await page.getByLabel(`Name of ${SERIAL}`, { exact: true }).fill('left elevator');
  await page.screenshot({ path: artifact('rename.png') });
  await page.keyboard.press('Enter');
  await waitFor('card shows the new name', async () => (await card.locator('.card-name').textContent()) === 'left elevator');
  check((await rest(chain, `/devices/${SERIAL}`)).name === 'left elevator', 'rename stored on the server');

  await page.setViewportSize({ width: 768, height: 1024 });
  await page.waitForTimeout(300);
  await page.screenshot({ path: artifact('live-tablet.png') });
  const small = await page.evaluate(() => [...document.querySelectorAll('button')].filter((b) => b.offsetParent && b.getBoundingClientRect().height < 36).length);
  check(small === 0, 'every visible button is a large touch target');
  await page.focus('#tab-live');
  await page.keyboard.press('ArrowRight');
  check(await page.evaluate(() => document.activeElement?.id === 'tab-calibration' && !document.getElementById('view-calibration').hidden),
    'views switch with the keyboard');
  await page.keyboard.press('ArrowLeft');
  check(await page.locator('#view-live').isVisible(), 'back to live with the keyboard');
  check(!page.errors, 'no page errors');
});
