// Limits and alarms: limits set from the card are drawn on the live chart, the card and the tab title turn red when
// the surface passes one, the server stores the excursion as an alarm, and an operator acknowledges it (who, when,
// in the audit trail); a rate limit set in deg/s and a too fast sweep stored as a rate excursion.
import { artifact, check, openBrowser, rest, run, startChain, waitFor } from './harness.mjs';

const SERIAL = 'RAMS-SIM-0001';
const DEG = Math.PI / 180;

await run('limits', async () => {
  // The ground test holds 0, +40, -40 deg: limits at +-30 deg are passed on every cycle.
  const chain = await startChain({ simArgs: ['--speed', '4', '--hold', '1.5'] });
  await waitFor('device known to the server', async () => (await rest(chain, '/devices')).devices?.length);
  const command = await rest(chain, `/devices/${SERIAL}/commands/calibrate`, { method: 'POST', body: '{}' });
  await waitFor('calibration done (REST)', async () => (await rest(chain, `/commands/${command.id}`)).state === 'done', 30000, 300);
  const { proposal } = await rest(chain, `/devices/${SERIAL}`);
  await rest(chain, `/devices/${SERIAL}/commands/accept_calibration`, { method: 'POST', body: JSON.stringify({ args: { accept_weak: proposal.weak } }) });
  await waitFor('axis applied', async () => (await rest(chain, `/devices/${SERIAL}`)).proposal === null, 15000, 200);

  const { page } = await openBrowser();
  await page.goto(`${chain.base}/#token=${chain.operatorToken}`);
  const card = page.locator(`.card[data-serial="${SERIAL}"]`);
  await card.waitFor();
  await card.getByRole('button', { name: `Limits of ${SERIAL}` }).click();
  await page.getByLabel('Lowest angle (deg)').fill('-30');
  await page.getByLabel('Highest angle (deg)').fill('30');
  await page.getByLabel('Warning band inside each limit (deg)').fill('5');
  await page.click('#limits-save');
  await waitFor('the card shows the limits', async () => (await card.locator('[data-testid=limits]').textContent()) === 'Limits: -30.00 to 30.00 deg, warn within 5.00');
  const stored = (await rest(chain, `/devices/${SERIAL}/limits`)).limits;
  check(Math.abs(stored.max_rad - 30 * DEG) < 1e-9 && Math.abs(stored.tolerance_rad - 5 * DEG) < 1e-9 && stored.updated_by === 'op-test',
    'limits stored in rad, by the operator');

  // The +30 deg line is drawn across the plot in the surface's colour (dashed: most of a 40 px run).
  const drawn = await page.evaluate(() => {
    const u = window.ramsViews.live.plot;
    const y = Math.round(u.valToPos(30, 'y', true));
    const x0 = Math.round(u.bbox.left + u.bbox.width * 0.3);
    const pixels = u.ctx.getImageData(x0, y - 1, 40, 3).data;
    const colour = [0x4c, 0xc9, 0xf0];
    let hits = 0;
    for (let i = 0; i < 40; i += 1) {
      const near = [0, 1, 2].some((row) => { const p = (row * 40 + i) * 4; return colour.every((c, k) => Math.abs(pixels[p + k] - c) < 40); });
      if (near) hits += 1;
    }
    return hits;
  });
  check(drawn >= 20, `the limit line is on the chart (${drawn} of 40 px)`);

  // Card and title are read in one snapshot: the hold beyond the limit is short at speed 4, and two round trips
  // could straddle the render that brings the surface back inside.
  const over = await waitFor('card red beyond the limit', async () => {
    const seen = await page.evaluate((serial) => ({
      limit: document.querySelector(`.card[data-serial="${serial}"]`)?.dataset.limit, title: document.title,
    }), SERIAL);
    return seen.limit === 'over' ? seen : null;
  }, 20000, 100);
  check(over.title === 'LIMIT PASSED · RAMS', `the tab title says so (${over.title})`);
  await page.screenshot({ path: artifact('limits-over.png') });
  const excursion = await waitFor('the server stored the excursion', async () =>
    (await rest(chain, `/events?device=${SERIAL}`)).events.find((e) => e.kind === 'limit_excursion' && e.detail.end_ns), 20000, 300);
  check(Math.abs(excursion.detail.peak_rad) > 30 * DEG && excursion.detail.end_ns > excursion.detail.start_ns, 'excursion with peak beyond the limit, start and end');

  const alarms = page.locator('#alarm-count');
  await waitFor('alarm counter in the header', async () => alarms.isVisible(), 15000, 200);
  await alarms.click();
  const row = page.locator(`#events-table tr[data-event-id="${excursion.id}"]`);
  await row.waitFor();
  check((await row.textContent()).includes('Limit passed'), 'the alarm is listed');
  await row.getByRole('button', { name: /^Acknowledge/ }).click();
  await waitFor('the acknowledged alarm leaves the open ones', async () => (await row.count()) === 0, 5000, 100);
  const acked = (await rest(chain, `/events?device=${SERIAL}`)).events.find((e) => e.id === excursion.id);
  check(acked.acked_by === 'op-test' && acked.acked_ns > excursion.t_ns, 'the server has who and when');
  await page.selectOption('#events-kind', 'limit_excursion');
  check((await row.locator('td').last().textContent()).startsWith('op-test, 20'), 'the list says who acknowledged it and when');
  const trail = (await rest(chain, '/audit')).audit;
  check(trail.some((a) => a.action === 'event_acknowledged' && a.who === 'op-test' && a.target.startsWith(`event ${excursion.id} `))
    && trail.some((a) => a.action === 'limits_set' && a.who === 'op-test' && a.target === `device ${SERIAL}`), 'both in the audit trail');
  await page.screenshot({ path: artifact('limits-acknowledged.png') });

  // A rate limit from the same dialog, in deg/s (stored in rad/s): the sweeps between the holds pass 10 deg/s.
  await page.getByRole('tab', { name: 'Live' }).click();
  await card.getByRole('button', { name: `Limits of ${SERIAL}` }).click();
  await page.getByLabel('Highest rate (deg/s, empty: none)').fill('10');
  await page.click('#limits-save');
  await waitFor('the card shows the rate limit', async () => (await card.locator('[data-testid=limits]').textContent()).endsWith(', rate up to 10.00 deg/s'));
  check(Math.abs((await rest(chain, `/devices/${SERIAL}/limits`)).limits.max_rate_radps - 10 * DEG) < 1e-9, 'the rate limit stored in rad/s');
  const fast = await waitFor('the server stored a rate excursion', async () =>
    (await rest(chain, `/events?device=${SERIAL}`)).events.find((e) => e.kind === 'rate_excursion' && e.detail.end_ns), 20000, 300);
  check(Math.abs(fast.detail.peak_radps) > 10 * DEG && fast.detail.end_ns > fast.detail.start_ns, 'rate excursion with its peak beyond the limit, start and end');
  await page.getByRole('tab', { name: 'Events' }).click();
  await page.selectOption('#events-kind', 'rate_excursion');
  await waitFor('the rate alarm is listed', async () => (await page.locator(`#events-table tr[data-event-id="${fast.id}"]`).textContent()).includes('Rate limit passed'), 10000, 200);
  check(!page.errors, 'no page errors');
});
